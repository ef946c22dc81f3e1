#include "aptk/view/view_server.h"

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <random>
#include <thread>

#include "aptk/core/error.h"
#include "web_assets.h"

namespace aptk::view {

using detail::concat;

namespace {

std::string random_token() {
  std::random_device device;  // the system's entropy source
  static const char* hex = "0123456789abcdef";
  std::string t;
  for (int i = 0; i < 32; ++i) t.push_back(hex[device() % 16]);
  return t;
}

void send_json_error(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  // replace: a file name or value that is not UTF-8 must not turn an error into another
  res.set_content(nlohmann::json{{"error", message}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace),
                  "application/json");
}

}  // namespace

struct ViewServer::Impl {
  ViewOptions options;
  std::unique_ptr<Content> content;
  std::mutex content_mutex;  // the content keeps state (edits, caches); the server has a thread pool
  httplib::Server server;
  int port = 0;
  std::thread thread;
  std::atomic<bool> exited{false};  // the serving thread has returned

  bool host_allowed(const httplib::Request& req) const {
    const std::string host = req.get_header_value("Host");
    return host == concat("127.0.0.1:", port) || host == concat("localhost:", port);
  }

  void serve_api(const httplib::Request& req, httplib::Response& res) {
    Request r;
    r.method = req.method;
    r.path = req.matches[1];
    for (const auto& [k, v] : req.params) r.query[k] = v;
    r.body = req.body;
    try {
      const std::lock_guard lock(content_mutex);
      Response out;
      if (r.path == "info")
        out = Response::json({{"kind", content->kind()}, {"file", options.file}, {"info", content->info()}});
      else
        out = content->handle(r);
      res.status = out.status;
      if (!out.filename.empty())
        res.set_header("Content-Disposition", concat("attachment; filename=\"", out.filename, "\""));
      for (const auto& [name, value] : out.headers) res.set_header(name, value);
      res.set_header("Cache-Control", "no-store");
      res.set_content(std::move(out.body), out.content_type);
    } catch (const InputError& e) {
      send_json_error(res, 400, e.what());
    } catch (const std::exception& e) {
      send_json_error(res, 500, e.what());
    }
  }
};

ViewServer::ViewServer(ViewOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (options.token.empty()) options.token = random_token();
  if (options.port < 0 || options.port > 65535)
    throw InputError(concat("port ", options.port, ": expected 0 (a free one) or 1..65535"));
  m.options = std::move(options);
  m.content = open_content(m.options.file);

  m.server.set_payload_max_length(std::size_t(64) << 20);  // a pattern or weight map is far smaller
  // Before any body is read: the loopback host, and for the API the session's token.
  m.server.set_pre_routing_handler([&m](const httplib::Request& req, httplib::Response& res) {
    if (!m.host_allowed(req)) {
      send_json_error(res, 403, "this server answers only to 127.0.0.1 and localhost");
      return httplib::Server::HandlerResponse::Handled;
    }
    if (req.path.rfind("/api/", 0) == 0 && req.get_header_value("X-Aptk-Token") != m.options.token) {
      send_json_error(res, 403, "missing or wrong session token (open the URL aptk view printed)");
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  m.server.set_logger([&m](const httplib::Request& req, const httplib::Response& res) {
    if (m.options.on_request) m.options.on_request(req.method, req.path, res.status);
  });
  auto serve_asset = [](const std::string& name, httplib::Response& res) {
    const WebAsset* a = find_web_asset(name);
    if (!a) return send_json_error(res, 404, "no such page file: " + name);
    res.set_header("Cache-Control", "no-store");
    res.set_content(reinterpret_cast<const char*>(a->data), a->size, a->content_type);
  };
  m.server.Get("/", [serve_asset](const httplib::Request&, httplib::Response& res) { serve_asset("index.html", res); });
  m.server.Get(R"(/static/([A-Za-z0-9_.-]+))", [serve_asset](const httplib::Request& req, httplib::Response& res) {
    serve_asset(req.matches[1], res);
  });
  m.server.Get(R"(/api/([A-Za-z0-9_./-]+))", [&m](const httplib::Request& req, httplib::Response& res) { m.serve_api(req, res); });
  m.server.Post(R"(/api/([A-Za-z0-9_./-]+))", [&m](const httplib::Request& req, httplib::Response& res) { m.serve_api(req, res); });

  if (m.options.port == 0) {
    m.port = m.server.bind_to_any_port("127.0.0.1");
    if (m.port <= 0) throw IoError("aptk view: cannot bind a port on 127.0.0.1");
  } else {
    if (!m.server.bind_to_port("127.0.0.1", m.options.port))
      throw IoError(concat("aptk view: cannot listen on 127.0.0.1:", m.options.port, " (in use? try --port 0)"));
    m.port = m.options.port;
  }
}

ViewServer::~ViewServer() {
  stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

int ViewServer::port() const { return impl_->port; }
const std::string& ViewServer::token() const { return impl_->options.token; }
std::string ViewServer::url() const { return concat("http://127.0.0.1:", impl_->port, "/?token=", impl_->options.token); }
const Content& ViewServer::content() const { return *impl_->content; }

void ViewServer::run() { impl_->server.listen_after_bind(); }

void ViewServer::start() {
  impl_->thread = std::thread([this] {
    impl_->server.listen_after_bind();
    impl_->exited = true;
  });
  // stop() is a no-op until the server runs: return only once it does (or could not).
  while (!impl_->server.is_running() && !impl_->exited) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (impl_->exited) throw IoError(concat("aptk view: the server on 127.0.0.1:", impl_->port, " stopped at once"));
}

void ViewServer::stop() { impl_->server.stop(); }

}  // namespace aptk::view
