// What `aptk view` shows of a file: a transport to relight, a shade tree to edit, or a
// factorization to browse. Each kind answers the page's requests with images and JSON the
// library computes; the HTTP server (view_server.h) only routes to it, so the content is
// tested without a network.
#pragma once

#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

namespace aptk::view {

/// A request of the page, after the server has checked its token and origin.
struct Request {
  std::string method;  ///< GET or POST
  std::string path;    ///< below /api/, e.g. "transport/relight"
  std::map<std::string, std::string> query;
  std::string body;

  /// query[name] as a number or integer; `fallback` when absent, InputError when malformed.
  double number(const std::string& name, double fallback) const;
  int integer(const std::string& name, int fallback) const;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  /// When set, the browser saves the body under this name (Content-Disposition).
  std::string filename;
  /// Further headers (X-Aptk-*: figures of an image, such as its negative pixels).
  std::map<std::string, std::string> headers;

  static Response json(const nlohmann::json& j);
  static Response png(std::string bytes, std::string filename = {});
};

class Content {
 public:
  virtual ~Content() = default;
  /// "transport", "shade_tree" or "factorization": which page the browser builds.
  virtual std::string kind() const = 0;
  /// What the page needs to build itself (sizes, views, materials, components, errors).
  virtual nlohmann::json info() const = 0;
  /// The answer to `request`; a 404 Response for a path this kind does not serve. InputError
  /// for a malformed request (the server answers 400 with its message).
  virtual Response handle(const Request& request) = 0;
};

/// The content of `file`, by what it holds: /transport (CSR, H-matrix or dense), a shade
/// tree (kind = shade-tree), or a factorization (/W and /H). InputError naming the file and
/// what was found otherwise.
std::unique_ptr<Content> open_content(const std::string& file);

}  // namespace aptk::view
