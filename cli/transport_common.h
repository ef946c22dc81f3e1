// What the transport verbs share (aptk acquire dual|symmetric, relight, dual, dataset
// scene|symmetric): the rig's flags onto the library's AcquisitionOptions, pictures of
// light images and the report of a run. The measuring itself is the library's
// (aptk/acquisition/acquire_transport.h).
#pragma once

#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "aptk/acquisition/acquire_transport.h"
#include "aptk/core/image.h"
#include "aptk/core/pictures.h"
#include "common.h"

namespace aptk::cli {

/// The flags of both acquire verbs, filling an AcquisitionOptions (its defaults are the flags').
struct RigFlags {
  acquisition::AcquisitionOptions options;
  std::string output;
  double picture_exposure = 1.0;
  bool no_pictures = false;
  /// --exposure-time fixes the exposure unless --auto-exposure meters from it.
  bool exposure_given = false, auto_exposure = false, no_auto_exposure = false;
  CommonFlags common;
};
void add_rig_flags(CLI::App* app, RigFlags& flags);
/// The library fields the rig flags set, for error messages.
void name_rig_flags();
/// After parsing: the exchange folder of a cmd: device (--exchange, or OUTPUT.exchange) and
/// whether the exposure is metered (by default, and with --auto-exposure) or fixed
/// (--exposure-time alone, --no-auto-exposure).
void finish_rig_flags(RigFlags& flags);

/// How many values are negative, the most negative and the largest (for relight/dual reports).
nlohmann::json negative_entries(const Eigen::VectorXd& v);
/// InputError unless 0 <= view < views ("--camera-view 3: the transport has views 0..1").
void check_view(int view, int views, const char* flag);
/// A pattern or light image from a picture file (its size must match; channels are averaged).
Eigen::VectorXd read_plane(const std::string& path, int w, int h, const std::string& flag);
/// `channels` planes of a picture file: 1, its channels averaged; 3, its R, G and B planes (a
/// gray picture's one plane thrice).
Eigen::VectorXd read_planes(const std::string& path, int w, int h, int channels, const std::string& flag);

/// The files the run reads (sim:'s), never to be overwritten by its outputs.
std::vector<std::string> rig_inputs(const RigFlags& flags);
/// The transport, then OUT-primal.png (projector 0 floodlit, camera 0 seen, scaled by
/// --picture-exposure), OUT-dual.png (its dual image, brightest pixel 1) and OUT-blocks.png
/// for an H-matrix; all appear together.
void write_acquisition(const RigFlags& flags, const acquisition::AcquisitionResult& r, Outputs& out);
/// The run as JSON (what --json prints) and as the text lines.
void report_acquisition(const RigFlags& flags, const acquisition::AcquisitionResult& r,
                        const std::vector<std::string>& pictures);

}  // namespace aptk::cli
