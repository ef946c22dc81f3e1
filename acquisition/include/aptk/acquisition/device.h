// The device interface a planner drives: descriptions of the projector and the
// camera, and a Device that captures one camera frame per projector pattern.
// Real rigs (a folder shared with capture software, an external command) and
// the simulated rig implement the same interface, so the same planner runs in
// tests and in a lab.
#pragma once

#include "aptk/core/eigen.h"
#include <cstdint>
#include <string>
#include <vector>

namespace aptk::acquisition {

/// A rig may hold several projectors (and cameras) of one size: `views` of them, each
/// width x height. Patterns and frames then hold every view's pixels, view after view,
/// each row-major.
struct ProjectorDescription {
  int width = 64;
  int height = 64;
  int views = 1;            ///< Projectors in the rig (1 .. 64).
  int bit_depth = 8;        ///< Levels of the pattern images (8 or 16).
  double gamma = 1.0;       ///< Emitted light = black_level + (1 - black_level) v^gamma for a pattern value v.
  double black_level = 0;   ///< Fraction of full white emitted by an all-black pattern (>= 0, < 1).

  Eigen::Index view_pixels() const noexcept { return Eigen::Index(width) * height; }
  Eigen::Index pixels() const noexcept { return view_pixels() * views; }
  void validate() const;
};

struct CameraDescription {
  int width = 64;
  int height = 64;
  int views = 1;                 ///< Cameras in the rig (1 .. 64).
  int bit_depth = 12;            ///< Digital numbers 0 .. 2^bit_depth - 1.
  double black_level = 64;       ///< DN offset of a dark pixel.
  double gain = 1.0;             ///< DN per photo-electron.
  double sensitivity = 2000;     ///< Photo-electrons per unit of transported light per second.
  double exposure = 1.0;         ///< Seconds; scales the light collected.
  /// 1 (monochrome) or 3 (RGB). A colour camera's frames and transports hold one plane of
  /// every view's pixels per channel, R first (docs/file-format.md, "Transports").
  int channels = 1;

  Eigen::Index view_pixels() const noexcept { return Eigen::Index(width) * height; }
  Eigen::Index pixels() const noexcept { return view_pixels() * views; }
  /// Values of a frame: pixels() per channel.
  Eigen::Index values() const noexcept { return pixels() * channels; }
  double max_dn() const noexcept { return double((std::uint64_t(1) << bit_depth) - 1); }
  void validate() const;
};

/// A projector pattern: values in [0, 1], row-major over the projector's pixels.
using Pattern = Eigen::VectorXd;

/// A camera frame: digital numbers, row-major over the camera's pixels (every view), one such
/// plane per channel.
struct Frame {
  Eigen::VectorXd dn;
  std::uint64_t sequence = 0;  ///< The device's frame counter when it was captured.
  double exposure = 1.0;
};

class Device {
 public:
  virtual ~Device() = default;
  virtual const ProjectorDescription& projector() const = 0;
  virtual const CameraDescription& camera() const = 0;
  /// One frame per pattern, in order. Throws DeviceError naming what failed
  /// (a timeout, a frame of the wrong size, a dropped or duplicated frame).
  virtual std::vector<Frame> capture(const std::vector<Pattern>& patterns) = 0;
  /// Frames captured so far (patterns shown).
  virtual std::uint64_t frames_captured() const = 0;
  /// Coaxial: projector view v and camera view v share their rays pixel for pixel (a beam
  /// splitter per pair), so the transport is symmetric by Helmholtz reciprocity.
  virtual bool coaxial() const { return false; }
  /// A resumed run replayed `frames` journaled frames before asking for more: devices that
  /// number their files continue after them.
  virtual void resume_after(std::uint64_t frames) { (void)frames; }
  /// Asks for `seconds` of exposure from the next frame on (auto-exposure, per-level HDR).
  /// True when the device passes the request on (camera().exposure is then the new one and
  /// frames carry the exposure they were taken at); false for a fixed exposure (the default).
  virtual bool set_exposure(double seconds) {
    (void)seconds;
    return false;
  }
};

/// Radiance estimate of a frame in the units of the transport:
/// (DN - black) / (gain sensitivity exposure),
/// and which pixels are saturated (at the top code).
Eigen::VectorXd linearize(const Frame& frame, const CameraDescription& camera, std::vector<char>* saturated = nullptr);

/// Throws InputError unless the projector is a single view (`what` names who needs it).
void require_single_view(const ProjectorDescription& projector, const char* what);

/// Checks a pattern against the projector (size, values in [0, 1]); throws InputError.
void validate_pattern(const Pattern& p, const ProjectorDescription& projector, std::size_t index);

}  // namespace aptk::acquisition
