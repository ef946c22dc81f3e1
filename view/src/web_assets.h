// The page's files (view/web), compiled in by cmake/EmbedWebAssets.cmake.
#pragma once

#include <cstddef>
#include <string>

namespace aptk::view {

struct WebAsset {
  const char* name;
  const char* content_type;
  const unsigned char* data;
  std::size_t size;
};

/// The file named `name` (e.g. "view.js"), or null.
const WebAsset* find_web_asset(const std::string& name);

}  // namespace aptk::view
