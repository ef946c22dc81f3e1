#include "aptk/view/view_content.h"

#include <charconv>
#include <cmath>
#include <cstring>

#include "aptk/core/error.h"
#include "contents.h"

namespace aptk::view {

using detail::concat;

double Request::number(const std::string& name, double fallback) const {
  const auto it = query.find(name);
  if (it == query.end()) return fallback;
  double v = 0;
  const std::string& s = it->second;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v))
    throw InputError(concat("request ", path, ": ", name, " = '", s, "' is not a finite number"));
  return v;
}

int Request::integer(const std::string& name, int fallback) const {
  const auto it = query.find(name);
  if (it == query.end()) return fallback;
  int v = 0;
  const std::string& s = it->second;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size())
    throw InputError(concat("request ", path, ": ", name, " = '", s, "' is not an integer"));
  return v;
}

Response Response::json(const nlohmann::json& j) {
  Response r;
  r.body = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);  // paths need not be UTF-8
  return r;
}

Response Response::png(std::string bytes, std::string filename) {
  Response r;
  r.content_type = "image/png";
  r.body = std::move(bytes);
  r.filename = std::move(filename);
  return r;
}

Response not_found(const Request& request) {
  Response r = Response::json({{"error", concat("no such request: ", request.method, " /api/", request.path)}});
  r.status = 404;
  return r;
}

Eigen::VectorXd float32_body(const std::string& body, Eigen::Index count, const std::string& what) {
  if (body.size() != std::size_t(count) * sizeof(float))
    throw InputError(concat(what, ": ", body.size(), " bytes, expected ", count, " float32 values (", count * 4, " bytes)"));
  Eigen::VectorXd v(count);
  for (Eigen::Index i = 0; i < count; ++i) {
    float x = 0;
    std::memcpy(&x, body.data() + std::size_t(i) * sizeof(float), sizeof(float));
    if (!std::isfinite(x)) throw InputError(concat(what, ": value ", i, " is ", x, ", expected finite values"));
    v(i) = x;
  }
  return v;
}

std::unique_ptr<Content> open_content(const std::string& path) {
  const h5::File file = h5::File::open(path);
  if (file.exists("/transport")) return transport_content(file);
  if (file.string_attribute("/", "kind").value_or("") == "shade-tree") return shade_tree_content(file);
  if (file.exists("/W") && file.exists("/H")) return factorization_content(file);
  throw InputError(concat("aptk view: '", path, "' holds no transport (/transport), shade tree (kind = shade-tree) ",
                          "or factorization (/W and /H)"));
}

}  // namespace aptk::view
