// aptk view FILE: a local web page for a transport, a shade tree or a factorization
// (aptk/view/view_server.h). The server is the library's; this verb starts it, prints the
// URL and serves until Ctrl-C.
#include <chrono>
#include <iostream>
#include <thread>

#include "aptk/core/error.h"
#include "aptk/view/view_server.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {

struct ViewArgs {
  std::string file;
  int port = 0;
  bool log = false;
  CommonFlags common;
};

void run_view(const ViewArgs& a) {
  view::ViewOptions o;
  o.file = a.file;
  o.port = a.port;
  if (a.log)
    o.on_request = [](const std::string& method, const std::string& path, int status) {
      std::cerr << method << " " << path << " " << status << "\n";
    };
  view::ViewServer server(std::move(o));
  server.start();
  const std::string kind = server.content().kind();
  // The URL goes out at once (a script or test reads it from the first line).
  report(a.common, {{"url", server.url()}, {"port", server.port()}, {"kind", kind}, {"file", a.file}},
         detail::concat("aptk view: ", a.file, " (", kind, ") at ", server.url(),
                        "\nopen it in a browser on this machine; Ctrl-C stops the server"));
  std::cout.flush();
  while (!interrupted()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  server.stop();
}

}  // namespace

void add_view_command(CLI::App& app) {
  auto a = std::make_shared<ViewArgs>();
  CLI::App* c = app.add_subcommand("view", "A local web page to relight a transport, edit a shade tree or browse a factorization");
  c->footer(
      "Serves one page on 127.0.0.1 only, with a session token in the URL; nothing is fetched from the network.\n"
      "Transport (CSR, H-matrix, dense): paint a projector pattern and see the relit camera image; paint camera-side\n"
      "light and see the dual image; save the pattern (16-bit PNG, as aptk relight --pattern reads it) and the images.\n"
      "Shade tree: drag its theta-h and theta-d curves, make a highlight shinier, repaint or swap weight maps, and\n"
      "save the edited tree (the edits of aptk tree edit). Factorization: weight maps and components with the\n"
      "error each explains. Example: aptk view T.h5 --port 8080");
  c->add_option("file", a->file, "T.h5, TREE.h5 or a factorization result")->required();
  c->add_option("--port", a->port, "Port on 127.0.0.1 (0: a free one)")->capture_default_str();
  c->add_flag("--log", a->log, "Print each request on stderr");
  add_common_flags(c, a->common, false);
  c->callback([a] { run_view(*a); });
}

}  // namespace aptk::cli
