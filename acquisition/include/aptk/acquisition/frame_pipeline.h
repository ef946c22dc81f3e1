// Radiometry of captured frames: dark-frame subtraction, HDR merge of exposure
// brackets, and the projector's response measured from a step pattern (so that
// patterns can be sent as linear light).
#pragma once

#include "aptk/core/eigen.h"
#include <vector>

#include "aptk/acquisition/device.h"

namespace aptk::acquisition {

/// The frame less a dark frame of the same exposure (the camera's black level added back,
/// so linearize() still applies): removes fixed-pattern offsets and ambient light.
Frame subtract_dark(const Frame& frame, const Frame& dark, const CameraDescription& camera);

struct HdrResult {
  Eigen::VectorXd radiance;             ///< Per pixel, in the units of linearize().
  std::vector<char> saturated;          ///< Saturated in every exposure: radiance is a lower bound.
  std::vector<char> dark;               ///< Near black in every exposure: radiance is noise.
};

/// Merges frames of one scene at different exposures: per pixel the weighted mean of
/// (DN - black) / (gain sensitivity exposure), with hat weights on the normalized DN that
/// are zero at saturation (above 98% of the range) and near black (below 0.2%).
HdrResult merge_hdr(const std::vector<Frame>& brackets, const CameraDescription& camera);

/// The projector's response, emitted = black + (1 - black) v^gamma, fitted to the mean
/// radiance of a region lit by full-screen patterns at `levels` (which must include 0 and 1).
struct ProjectorResponse {
  double black_level = 0;
  double gamma = 1;
  double rms = 0;  ///< Of the fit, relative to the full-white radiance.
};
ProjectorResponse fit_projector_response(const std::vector<double>& levels, const std::vector<double>& radiance);
/// Steps 0, 1/(n - 1), ..., 1 for fit_projector_response.
std::vector<double> response_levels(int n = 17);

/// The pattern values that make the projector emit `light` (fractions of white above black):
/// v = light^(1 / gamma), clamped to [0, 1].
Pattern linear_light_pattern(const Eigen::VectorXd& light, const ProjectorResponse& response);

}  // namespace aptk::acquisition
