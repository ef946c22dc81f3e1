// Helpers of the transport verbs (aptk acquire, relight, dual, dataset scene|symmetric):
// image sizes, transport files with their statistics, and pictures of light images.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "aptk/acquisition/planner.h"
#include "aptk/acquisition/transport_io.h"
#include "aptk/core/image.h"

namespace aptk::cli {

/// --device sim:FILE | dir:FOLDER | cmd:PROGRAM
struct DeviceSpec {
  std::string kind, where;
};
DeviceSpec parse_device(const std::string& text);

/// WIDTHxHEIGHT; throws InputError naming `flag`.
std::pair<int, int> parse_size(const std::string& text, const std::string& flag);
/// Writes the transport with the attributes (strings and numbers) and the planner's statistics,
/// through a temporary renamed into place.
void write_transport_file(const std::string& path, const acquisition::TransportFile& t,
                          const std::vector<std::string>& inputs, const nlohmann::json& attributes,
                          const acquisition::PlannerStats* stats = nullptr);
/// A light image (one value per pixel) as a gray picture, scaled by `exposure`.
Image gray_image(const Eigen::VectorXd& v, int w, int h, double exposure);
/// Pictures of small transports, enlarged by whole pixels to at least 256 wide.
Image enlarged(const Image& img);
/// A pattern or light image from a picture file (its size must match; channels are averaged).
Eigen::VectorXd read_plane(const std::string& path, int w, int h, const std::string& flag);

}  // namespace aptk::cli
