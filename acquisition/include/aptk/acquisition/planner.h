// Acquisition planners behind one pull-style interface, so that the CLI, a test
// or a rig's own program can drive them:
//
//   while (!planner.done()) {
//     auto patterns = planner.next();          (or planner.next_into(patterns), reusing their storage)
//     planner.observe(linearized frames of those patterns);
//   }
//   T = planner.transport();   (a SparsePlanner; the symmetric planner gives an H-matrix)
//
// A planner is deterministic given the frames it observes, which is what makes
// a capture journal resumable: replaying the journaled frames restores its state.
#pragma once

#include "aptk/core/eigen.h"
#include <Eigen/SparseCore>
#include <string>
#include <vector>

#include "aptk/acquisition/device.h"

namespace aptk::acquisition {

struct PlannerStats {
  std::size_t patterns = 0;                 ///< Patterns requested so far.
  std::vector<std::size_t> patterns_per_level;
  std::vector<std::size_t> blocks_per_level;  ///< Blocks measured at each level.
  std::size_t max_blocks_in_parallel = 0;   ///< Most blocks lit in one pattern.
  double pruned_energy = 0;                 ///< Energy dropped below the noise floor (radiance units).
  double recorded_energy = 0;               ///< Energy in the transport.
  int level = 0;
  /// Dual photography's least-squares refit (set by transport()): camera values refitted, those
  /// left at the even split (for want of memory, more unknowns than refit_max_unknowns, or a
  /// singular system).
  std::size_t refitted_rows = 0, unrefitted_rows = 0;
  std::string refit_note;  ///< Why the refit was skipped altogether (empty: it ran).
};

class Planner {
 public:
  virtual ~Planner() = default;
  /// The next batch of patterns; empty once done().
  virtual std::vector<Pattern> next() = 0;
  /// next() into `batch`, reusing the storage of the patterns already in it: a capture loop
  /// that keeps its batch from call to call allocates (and faults in) no pattern memory after
  /// the first batch. The default moves next()'s result in.
  virtual void next_into(std::vector<Pattern>& batch) { batch = next(); }
  /// Linearized frames (radiance, camera pixels) of the batch next() returned, in order.
  virtual void observe(const std::vector<Eigen::VectorXd>& radiance) = 0;
  /// Per-level HDR: the brightest radiance the planner expects in each frame of the batch
  /// next() returned, from what it has measured (empty: no prediction, every frame at the base
  /// exposure). The capture loop lengthens the exposure of frames predicted dim.
  virtual std::vector<double> predicted_peaks() const { return {}; }
  /// observe() with each frame's exposure over the base exposure the planner calibrated at
  /// (the radiance is already divided by the exposure; a longer one only lowers its noise).
  virtual void observe(const std::vector<Eigen::VectorXd>& radiance, const std::vector<double>& relative_exposure) {
    (void)relative_exposure;
    observe(radiance);
  }
  virtual bool done() const = 0;
  virtual const PlannerStats& stats() const = 0;
  virtual std::string name() const = 0;
};

/// A planner whose result is a sparse transport.
class SparsePlanner : public Planner {
 public:
  /// The measured transport, camera pixels x projector pixels.
  virtual Eigen::SparseMatrix<double> transport() const = 0;
};

/// One projector pixel per pattern, `batch` patterns per call (the baseline and the ground
/// truth for small scenes), after two black frames: their mean is subtracted, their
/// difference sets the noise floor below which entries are not stored.
class BruteForcePlanner final : public SparsePlanner {
 public:
  /// Entries at or below floor_sigmas x the black frames' noise are not stored.
  BruteForcePlanner(const ProjectorDescription& projector, Eigen::Index camera_pixels, int batch = 64,
                    double floor_sigmas = 4);
  std::vector<Pattern> next() override;
  void observe(const std::vector<Eigen::VectorXd>& radiance) override;
  bool done() const override { return started_ && next_pixel_ >= projector_.pixels() && pending_ == 0; }
  Eigen::SparseMatrix<double> transport() const override;
  const PlannerStats& stats() const override { return stats_; }
  std::string name() const override { return "brute-force"; }

 private:
  ProjectorDescription projector_;
  Eigen::Index camera_pixels_;
  int batch_;
  bool started_ = false;
  Eigen::Index next_pixel_ = 0, pending_first_ = 0, pending_ = 0;
  Eigen::VectorXd black_;
  std::vector<Eigen::Triplet<double>> entries_;
  double floor_sigmas_, floor_ = 0;
  PlannerStats stats_;
};

/// Fixed-block scan (Masselus et al. 2003): blocks of block x block pixels lit one at a
/// time; the transport at block resolution, each block's response split evenly over its pixels.
class FixedBlockPlanner final : public SparsePlanner {
 public:
  FixedBlockPlanner(const ProjectorDescription& projector, Eigen::Index camera_pixels, int block, int batch = 64);
  std::vector<Pattern> next() override;
  void observe(const std::vector<Eigen::VectorXd>& radiance) override;
  bool done() const override { return started_ && next_block_ >= blocks_ && pending_ == 0; }
  Eigen::SparseMatrix<double> transport() const override;
  const PlannerStats& stats() const override { return stats_; }
  std::string name() const override { return "fixed-block"; }

 private:
  Pattern block_pattern(Eigen::Index b) const;
  ProjectorDescription projector_;
  Eigen::Index camera_pixels_;
  int block_, batch_, bx_, by_;
  Eigen::Index blocks_;
  bool started_ = false;
  Eigen::Index next_block_ = 0, pending_first_ = 0, pending_ = 0;
  Eigen::VectorXd black_;
  std::vector<Eigen::Triplet<double>> entries_;
  PlannerStats stats_;
};

}  // namespace aptk::acquisition
