// Auto-exposure: the exposure at which the floodlit scene's brightest camera pixel sits near
// a target fraction of the camera's range, found by metering through the device (a black
// and a floodlit frame per step) before a planner starts. Real rigs differ in brightness by
// orders of magnitude; a transport measured at a few percent of the sensor's range is
// noise-bound however good the planner.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "aptk/acquisition/device.h"

namespace aptk::acquisition {

struct AutoExposureOptions {
  /// Where the floodlit scene's brightest pixel should sit, as a fraction of the range above
  /// the camera's black level. Every pattern is at most the flood, so none saturates.
  double target_fill = 0.8;
  /// A metering within [low_fill, high_fill] is accepted; 0 (the default): min(0.55, target_fill)
  /// and max(0.9, target_fill) capped at 0.99.
  double low_fill = 0;
  double high_fill = 0;
  int max_meterings = 8;        ///< Steps at most (two frames each).
  double min_exposure = 1e-6;   ///< Seconds.
  double max_exposure = 600;    ///< Seconds.

  void validate() const;  ///< InputError "AutoExposureOptions::field = value: rule".
  double low() const;     ///< The accepted band, defaults filled in.
  double high() const;
};

struct AutoExposure {
  double exposure = 0;       ///< The exposure chosen (s); the device is left at it.
  double fill = 0;           ///< The floodlit scene's brightest pixel at that exposure (fraction of the range).
  int meterings = 0;
  std::uint64_t frames = 0;  ///< Frames the metering captured.
  bool settled = false;      ///< The fill is within [low_fill, high_fill].
  /// (exposure, fill) of every metering, in order; fill > 1 marks a saturated flood.
  std::vector<std::pair<double, double>> history;
  /// Why it stopped short of the band, empty when it settled: an exposure limit, a device
  /// with a fixed exposure, a rig that does not change its exposure when asked.
  std::string note;
};

/// Meters from the device's current exposure. A device whose exposure is fixed is left as it
/// is (note says so, no frame captured). A rig that ignores the request (the fill does not
/// follow the exposures asked, or the flood saturates at every one of them over a range of
/// 1000, while frames report no exposure of their own) and a scene with no light above the
/// noise at any exposure are set back to the starting exposure, with a note.
AutoExposure meter_exposure(Device& device, const AutoExposureOptions& options = {});

}  // namespace aptk::acquisition
