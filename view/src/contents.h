// The kinds of content (internal): one file each.
#pragma once

#include <memory>
#include <string>

#include "aptk/core/eigen.h"
#include "aptk/core/h5file.h"
#include "aptk/view/view_content.h"

namespace aptk::view {

std::unique_ptr<Content> transport_content(const h5::File& file);
std::unique_ptr<Content> shade_tree_content(const h5::File& file);
std::unique_ptr<Content> factorization_content(const h5::File& file);

/// A request body of float32 values (little-endian, as a Float32Array sends them), checked
/// to hold `count` finite values; `what` names it in the error.
Eigen::VectorXd float32_body(const std::string& body, Eigen::Index count, const std::string& what);
/// A 404 for a path the content does not serve.
Response not_found(const Request& request);

}  // namespace aptk::view
