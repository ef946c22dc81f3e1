// A simulated projector-camera rig: frames rendered from a ground-truth transport
// T (camera pixels x projector pixels) with a realistic sensor:
//
//   light  = black_level + (1 - black_level) p^gamma          (projector response)
//   light' = (1 - leakage) light + leakage (mean of the 4-neighbours)   (pixel leakage)
//   e-     = Poisson(sensitivity exposure T light')            (shot noise, in photo-electrons)
//   DN     = round(clamp(black + gain (e- + N(0, read_noise)), 0, 2^bits - 1))
//
// with one fixed seed, so a run is reproducible; every captured frame is counted.
// A coaxial rig (pairs of projector and camera views sharing rays) renders a
// symmetric transport, optionally seen through a camera gain that differs from
// the projector's (SensorModel's calibration mismatch).
#pragma once

#include "aptk/core/eigen.h"
#include <Eigen/SparseCore>
#include <cstdint>
#include <memory>

#include "aptk/acquisition/device.h"
#include "aptk/core/linear_operator.h"
#include "aptk/core/rng.h"

namespace aptk::acquisition {

struct SensorModel {
  double read_noise = 3.0;           ///< Standard deviation in electrons.
  double leakage = 0;                ///< Fraction of a projector pixel's light spilled to its neighbours.
  bool shot_noise = true;
  std::uint64_t seed = 0;
  /// Coaxial rigs: how far each camera's gain departs from its own projector's, so the measured
  /// transport is only approximately symmetric, as on a real rig. A camera pixel's gain is
  /// (1 + view_gain_mismatch N(0, 1)) (1 + pixel_gain_mismatch (2 x / (width - 1) - 1)):
  /// a random factor per view and a ramp across the image (uneven beam-splitter coating).
  double view_gain_mismatch = 0;
  double pixel_gain_mismatch = 0;

  void validate() const;
};

class SimulatedRig final : public Device {
 public:
  /// T: camera.values() (pixels x channels) x projector.pixels(), non-negative.
  SimulatedRig(Eigen::SparseMatrix<double> transport, ProjectorDescription projector, CameraDescription camera,
               SensorModel sensor = {});
  /// Any transport y = T x: CSR, dense, an H-matrix, a procedural scene. CSR and dense entries
  /// are checked to be finite and >= 0; an H-matrix's small negative entries (compression
  /// error) give no negative light, as radiance is clamped at 0. coaxial: projector and camera
  /// views pair up pixel for pixel (equal sizes and view counts).
  SimulatedRig(std::shared_ptr<const LinearOperator> transport, ProjectorDescription projector,
               CameraDescription camera, SensorModel sensor = {}, bool coaxial = false);

  const ProjectorDescription& projector() const override { return projector_; }
  const CameraDescription& camera() const override { return camera_; }
  std::vector<Frame> capture(const std::vector<Pattern>& patterns) override;
  std::uint64_t frames_captured() const override { return frames_; }
  bool coaxial() const override { return coaxial_; }
  bool set_exposure(double seconds) override;
  /// Frames are numbered (and their noise drawn) after the replayed ones.
  void resume_after(std::uint64_t frames) override { sequence_ = frames; }

  /// The noise-free radiance a pattern produces (what linearize() estimates).
  Eigen::VectorXd expected_radiance(const Pattern& p) const;

 private:
  Eigen::VectorXd emitted(const Pattern& p) const;
  /// T light (one column per pattern), through the camera gains.
  Eigen::MatrixXd radiance(const Eigen::Ref<const Eigen::MatrixXd>& light) const;
  std::shared_ptr<const LinearOperator> T_;
  ProjectorDescription projector_;
  CameraDescription camera_;
  SensorModel sensor_;
  bool coaxial_ = false;
  Eigen::VectorXd camera_gain_;  // per camera pixel: the calibration mismatch (empty: none)
  std::uint64_t frames_ = 0;
  std::uint64_t sequence_ = 0;  // the next frame's number (noise stream)
};

}  // namespace aptk::acquisition
