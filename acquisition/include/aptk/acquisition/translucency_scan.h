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
// the profile. One camera view (the first) and a single-view projector.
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
  RadialProfileOptions profile;  ///< pixel_size: the camera's length per pixel on the surface
  DipoleFitOptions fit;
  ProgressCallback progress;
  void validate() const;
  OptionValues describe() const;
};

struct TranslucencyScanResult {
  Eigen::MatrixXd points;   ///< K x 2 projector pixels (x, y) of the points
  Eigen::MatrixXd centres;  ///< K x 2 the spots' centres in the camera (x, y pixels)
  std::vector<DipoleChannelFit> fits;  ///< K, one per point (NaN where a point could not be fitted: see warnings)
  std::vector<RadialProfile> profiles;  ///< K
  Eigen::Index saturated_pixels = 0;   ///< over every frame, left out of the profiles
  /// The brightest profiled pixel (beyond min_radius) over all points, as a fraction of the
  /// camera's range above black: below 0.1 the fall-off's tail is noise (lengthen the exposure).
  double signal_fill = 0;
  std::vector<std::string> warnings;
  int columns = 0, rows = 0;
  double eta = 1.3;
  Summary summary;
};

TranslucencyScanResult scan_translucency(Device& device, const TranslucencyScanOptions& options);

/// /translucency/{points, centres} and the fits' columns (write_dipole_channels), one row per point; attributes columns, rows, eta, the summary.
void write_translucency_scan(h5::File& file, const TranslucencyScanResult& result);

}  // namespace aptk::acquisition
