// aptk view: a local web server for one file, on the loopback address only. The page
// (view/web, compiled into the library) asks the file's Content for images and JSON.
//
// Safety: it listens on 127.0.0.1 alone, every /api/ request must carry the session's
// random token (printed in the URL, sent by the page as X-Aptk-Token), and the Host header
// must name the loopback address, so another site in the same browser can neither read the
// file nor make the server write one (cross-site requests, DNS rebinding).
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "aptk/view/view_content.h"

namespace aptk::view {

struct ViewOptions {
  std::string file;          ///< What to show (open_content).
  int port = 0;              ///< 0: a free port chosen by the system.
  std::string token;         ///< Empty: a random one (32 hex digits).
  /// Called for each request handled (method, path, status), e.g. for a log; may be empty.
  std::function<void(const std::string&, const std::string&, int)> on_request;
};

class ViewServer {
 public:
  /// Opens the file and binds the port (InputError for the file, IoError when the port
  /// cannot be bound); serves nothing until run() or start().
  explicit ViewServer(ViewOptions options);
  ~ViewServer();
  ViewServer(const ViewServer&) = delete;
  ViewServer& operator=(const ViewServer&) = delete;

  int port() const;
  const std::string& token() const;
  /// http://127.0.0.1:PORT/?token=TOKEN
  std::string url() const;
  const Content& content() const;

  /// Serves until stop() (from another thread or a signal handler's thread).
  void run();
  /// Serves on a background thread (tests); stop() or the destructor ends it.
  void start();
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aptk::view
