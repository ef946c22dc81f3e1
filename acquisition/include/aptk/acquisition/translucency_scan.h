// Measuring translucency across a surface with a projector and a camera: points of light
// scanned over the surface through the device interface, each one's radial fall-off in the
// camera frame fitted with the dipole diffusion model (aptk/algorithms/dipole_fit.h), which
// gives sigma_a and sigma_s' where each point lands (after Jensen et al. 2001's point-source
// measurement; Tariq et al. 2006 measure faces this way with patterns).
//
// Patterns: one black frame (ambient light and the projector's black level, subtracted from
// every other frame), then one pattern per point of a columns x rows grid over the projector
// (inset by `margin` so that each fall-off has room), each a disc of spot_radius pixels.
// The spot's centre in the camera is found in its frame; saturated pixels are left out of
// the profile. One camera view (the first) and a single-view projector. A colour camera's
// channels are fitted each on its own (light of longer wavelengths travels farther in skin
// and marble), around the centre found in their sum.
#pragma once

#include <string>
#include <vector>

#include "aptk/acquisition/device.h"
#include "aptk/algorithms/dipole_fit.h"
#include "aptk/core/h5file.h"
#include "aptk/core/progress.h"
#include "aptk/core/summary.h"

namespace aptk::acquisition {

struct TranslucencyScanOptions {
  int columns = 4, rows = 4;    ///< points of light over the projector
  double margin = 0.25;         ///< fraction of the projector's width and height left out at each side, [0, 0.5)
  int spot_radius = 0;          ///< projector pixels lit around each point (0: one pixel)
  /// Meter the exposure on the grid's middle point first (pairs of a black and a lit frame),
  /// so that the brightest pixel beyond profile.min_radius + spot_radius fills target_fill of the
  /// camera's range: the fall-off's tail is then above the noise, while the spot itself may
  /// saturate (it is left out). Off: the device's exposure as it is.
  bool auto_exposure = true;
  double target_fill = 0.5;     ///< in (0, 1)
  int max_meterings = 8;        ///< metering pairs at most
  RadialProfileOptions profile;  ///< pixel_size: the camera's length per pixel on the surface
  DipoleFitOptions fit;
  ProgressCallback progress;
  void validate() const;
  OptionValues describe() const;
};

struct TranslucencyScanResult {
  Eigen::MatrixXd points;   ///< K x 2 projector pixels (x, y) of the points
  Eigen::MatrixXd centres;  ///< K x 2 the spots' centres in the camera (x, y pixels)
  /// K x channels, point after point (fits[k * channels + c]); NaN where a point could not be
  /// fitted (see warnings).
  std::vector<DipoleChannelFit> fits;
  int channels = 1;  ///< The camera's
  std::vector<RadialProfile> profiles;  ///< K
  Eigen::Index saturated_pixels = 0;   ///< over every frame, left out of the profiles
  /// The brightest profiled pixel (beyond min_radius) over all points, as a fraction of the
  /// camera's range above black: below 0.1 the fall-off's tail is noise (lengthen the exposure).
  double signal_fill = 0;
  double exposure = 0;          ///< the camera exposure of the scan (s)
  int meterings = 0;            ///< metering pairs taken (auto_exposure)
  std::vector<std::string> warnings;
  int columns = 0, rows = 0;
  double eta = 1.3;
  Summary summary;
};

TranslucencyScanResult scan_translucency(Device& device, const TranslucencyScanOptions& options);

/// /translucency/{points, centres} and the fits' columns (write_dipole_channels), one row per
/// point (K x channels for colour); attributes columns, rows, eta, channels, the summary.
void write_translucency_scan(h5::File& file, const TranslucencyScanResult& result);

}  // namespace aptk::acquisition
