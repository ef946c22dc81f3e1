// Helpers of the transport verbs (aptk acquire, relight, dual, dataset scene|symmetric):
// image sizes, transport files with their statistics, and pictures of light images.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "aptk/acquisition/device.h"
#include "aptk/acquisition/journal.h"
#include "aptk/acquisition/planner.h"
#include "aptk/acquisition/simulated_rig.h"
#include "aptk/acquisition/transport_io.h"
#include "aptk/core/image.h"

namespace aptk::cli {

/// --device sim:FILE | dir:FOLDER | cmd:PROGRAM
struct DeviceSpec {
  std::string kind, where;
};
DeviceSpec parse_device(const std::string& text);

/// What every `aptk acquire` verb shares: the rig's radiometry, the exchange with a real rig,
/// the journal and the pictures.
struct RigFlags {
  acquisition::CameraDescription camera;  ///< 16 bits, 20000 e- per unit of light by default (HDR-like)
  acquisition::ProjectorDescription projector;
  acquisition::SensorModel sensor;        ///< The simulated rig's noise.
  std::string journal, exchange;
  double timeout = 60, picture_exposure = 1.0;
  bool resume = false, no_pictures = false;
  RigFlags();
  /// The radiometry the frames depend on, for the journal's run key.
  std::string key() const;
};
void add_rig_flags(CLI::App* app, RigFlags& flags);
/// The folder device of dir: or cmd: (its exchange folder --exchange or OUTPUT.exchange);
/// `run_id` names it for the journal.
std::unique_ptr<acquisition::Device> exchange_device(const DeviceSpec& spec, const RigFlags& flags,
                                                     const std::string& output, bool coaxial, std::string& run_id);
/// The journal of --journal (refusing --resume without one).
std::optional<acquisition::Journal> open_journal(const RigFlags& flags, const std::string& run);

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
