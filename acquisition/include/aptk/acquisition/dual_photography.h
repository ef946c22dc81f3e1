// The adaptive hierarchical planner of dual photography (Sen et al. 2005), as
// the notes reconstruct it: start from the whole projector, split every block
// that still matters into its quadtree children, predict each child's camera
// footprint from its parent's, light mutually independent children (disjoint
// footprints) in the same pattern by colouring the conflict graph, attribute
// each camera pixel's energy to the one child that can reach it, and per
// (camera pixel, block): drop energy below the noise floor tau_0, keep energy
// below tau_s at the block's resolution, refine the rest, down to single
// projector pixels. Blocks that never become independent get patterns of their
// own, so they are scanned with the fewest patterns the colouring allows.
//
// Noise awareness: the planner first captures two black and two full frames and
// fits the sensor's noise model sigma^2(I) = a + b I (read and shot noise);
// tau_0 and tau_s are multiples of the noise of a difference image at each pixel.
//
// Beyond the paper, crosstalk subtraction: a camera pixel kept at a block's
// resolution leaves that block's footprint, but the block's descendants are still
// lit for other pixels, in patterns shared with the blocks that do refine it. Their
// light (below tau_s, so not a conflict) would be credited to the refining block a
// second time: on a path-traced scene that added 0.8% to the transport's total (and
// half of its floodlit image's error), on a planted one with uniform interreflection
// 15%. The planner subtracts it, estimated from the recorded entries (their share
// times the lit pixels they overlap), before it attributes a reading.
//
// Beyond the paper, the least-squares refit (dual_photography_refit.cpp): a camera pixel
// kept at a block's resolution is still read in every later pattern that lights a part of
// that block for other pixels, and those readings say how its light is spread inside the
// block. Splitting it evenly ignores them; on a path-traced scene that even split was 90% of
// the dual image's error (dim indirect light summed over many camera pixels shows the
// projector-side structure every block averaged away). Once the capture is done, each camera
// pixel's entries are refitted to all of its readings (each weighted by its noise), under a
// prior that keeps a block's pixels near their block's mean where the readings say nothing.
//
// Colouring: the children themselves are coloured greedily (siblings conflict, and
// children of conflicting parents), rather than the parents with four sub-colours
// each, so a parent with fewer than four children leaves colours to its neighbours.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "aptk/acquisition/planner.h"

namespace aptk::acquisition {

struct DualPhotographyOptions {
  double noise_floor = 4;  ///< tau_0 in noise standard deviations: below it, energy is absent.
  double refine = 12;      ///< tau_s in noise standard deviations: below it, a block is not split further.
  int max_level = -1;      ///< Deepest quadtree level (-1: down to single projector pixels).
  /// Blocks larger than this (pixels) are always split rather than kept at their resolution:
  /// a dim camera pixel would otherwise spread over the whole projector in the transport.
  Eigen::Index max_coarse_block = 256;
  /// Subtract, from a camera pixel's reading, the light its already-recorded blocks send it
  /// through the other blocks lit in the same pattern (beyond the paper; see the planner).
  bool subtract_crosstalk = true;
  /// Refit every camera pixel's entries to all of its readings once the capture is done
  /// (beyond the paper; see the planner). Off: a block's energy is split evenly over its pixels.
  bool refit = true;
  /// The refit's prior: a pixel's value inside a kept block has this standard deviation,
  /// relative to the block's mean. Smaller trusts the even split more, larger the readings.
  double refit_spread = 2;
  /// Camera pixels whose entries need more unknowns than this keep the even split (the refit
  /// solves a dense system of that size per camera pixel).
  Eigen::Index refit_max_unknowns = 512;
  /// Bytes of frames the refit keeps (half precision per camera value and frame); past it they are
  /// dropped and the transport keeps the even split (stats say so).
  std::size_t refit_memory = std::size_t(2) << 30;

  void validate() const;
};

class DualPhotographyPlanner final : public SparsePlanner {
 public:
  DualPhotographyPlanner(const ProjectorDescription& projector, Eigen::Index camera_pixels,
                         DualPhotographyOptions options = {});
  std::vector<Pattern> next() override;
  void next_into(std::vector<Pattern>& batch) override;
  void observe(const std::vector<Eigen::VectorXd>& radiance) override;
  /// Frames taken longer (per-level HDR) have less noise, in the thresholds and the refit.
  void observe(const std::vector<Eigen::VectorXd>& radiance, const std::vector<double>& relative_exposure) override;
  /// Per-level HDR: each frame's brightest reading is bounded by the lit children's parents'.
  std::vector<double> predicted_peaks() const override;
  bool done() const override { return done_; }
  Eigen::SparseMatrix<double> transport() const override;
  const PlannerStats& stats() const override { return stats_; }
  std::string name() const override { return "dual-photography"; }

  /// The fitted noise model: sigma^2(I) = a + b I in radiance units.
  double noise_a() const noexcept { return noise_a_; }
  double noise_b() const noexcept { return noise_b_; }

 private:
  struct Block {
    int x0, y0, x1, y1;  // [x0, x1) x [y0, y1)
    std::vector<Eigen::Index> footprint;  // camera pixels to refine
    std::int32_t id = 0;                   // index into block_parent_
    double peak = 0;                       // brightest reading (radiance) of a refined camera pixel
    Eigen::Index pixels() const { return Eigen::Index(x1 - x0) * (y1 - y0); }
  };
  /// A camera pixel's energy kept at a block's resolution: `share` on each pixel of
  /// recorded_blocks_[block]. Stored in chunks that never move (no copies, no page faults of
  /// a doubled vector), and expanded to pixels only by transport().
  struct Recorded {
    std::uint32_t camera, block;
    double share;
  };
  struct Rect {
    int x0, y0, x1, y1;
  };
  void record(const Block& b, Eigen::Index c, double share);
  /// Marks the lit area inside every ancestor of the blocks pattern k lights (lit_area_).
  void mark_lit_ancestors(std::size_t k);
  /// Light that camera pixel c's recorded entries receive from the pattern just marked.
  double crosstalk(Eigen::Index c) const;
  /// Noise variance of a difference image at a pixel of this signal.
  /// The noise model's factors for a difference image: variance = read a + shot b I.
  struct NoiseFactors {
    double read, shot;
  };
  /// A frame taken `exposure` times the base exposure, less the black frame.
  static NoiseFactors difference_noise(double exposure);
  double noise_variance(NoiseFactors f, double signal) const {
    return std::max(0.0, f.read * noise_a_ + f.shot * noise_b_ * std::max(0.0, signal));
  }
  /// `energy`: the reading less its crosstalk; `variance`: the reading's noise variance.
  void classify(const Block& b, Eigen::Index c, double energy, double variance, std::vector<Eigen::Index>& refine);
  /// Below the noise floor: a reading that would be dropped whatever its crosstalk.
  bool below_floor(double energy, double variance) const {
    return energy <= 0 || energy * energy <= options_.noise_floor * options_.noise_floor * variance;
  }
  void plan_level();
  /// Keeps a frame's readings (less the black frame) for the refit. Returns its index among the
  /// kept frames, or -1 where the refit keeps none.
  std::int32_t keep_readings(const Eigen::VectorXd& frame, NoiseFactors noise);
  /// The kept reading of camera value c in kept frame f.
  double kept_reading(std::size_t f, Eigen::Index c) const {
    const KeptFrame& k = kept_[f];
    return k.scale * double(static_cast<float>(k.readings(c)));
  }
  using RowMajor = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  /// Per recorded entry, the values of its block's leaves (dual_photography_refit.cpp).
  /// `value_start`: per recorded entry, where its leaves' values begin.
  std::vector<double> refit_leaves(const std::vector<std::int64_t>& leaf_start, const std::vector<std::int32_t>& leaves,
                                   std::vector<std::int64_t>& value_start) const;
  /// Every recorded block's measured leaves: the blocks under it with no children (itself if
  /// none), in compressed rows per recorded block.
  void measured_leaves(std::vector<std::int64_t>& start, std::vector<std::int32_t>& leaves) const;
  const Recorded& entry(std::size_t e) const { return recorded_[e / kChunk][e % kChunk]; }
  std::size_t entries() const;
  static constexpr std::size_t kChunk = std::size_t(1) << 18;  // recorded_'s chunks: 4 MiB

  ProjectorDescription projector_;
  Eigen::Index camera_pixels_;
  DualPhotographyOptions options_;
  int phase_ = 0;  // 0: calibration frames next, 1: levels, 2: done
  bool done_ = false;
  Eigen::VectorXd black_;
  double noise_a_ = 0, noise_b_ = 0;
  std::vector<Block> parents_;                  // measured blocks with something left to refine
  std::vector<Block> children_;                 // the level being captured
  std::vector<std::vector<std::size_t>> lit_;   // children per pattern of the current batch
  std::vector<std::size_t> parent_of_;          // per child
  std::vector<std::vector<Recorded>> recorded_;
  // Crosstalk: the recorded entries whose block's subtree still holds a block being refined,
  // grouped by camera pixel (rebuilt each level from the last and recorded_'s new ones), every
  // block's parent (blocks nest, so a recorded block's lit area in a pattern is the area of its
  // lit descendants), that area, valid where its stamp is the current pattern's, and the last
  // level at which a block's subtree held a parent.
  struct CrosstalkEntry {
    std::int32_t block;
    float share;  // a correction's precision
  };
  std::vector<std::int64_t> crosstalk_start_, regroup_start_, regroup_at_;
  std::vector<CrosstalkEntry> crosstalk_, regrouped_;  // regroup_crosstalk() swaps them: memory faulted in once
  std::vector<std::int32_t> recorded_ids_;  // per recorded block, its id
  std::size_t regrouped_entries_ = 0;       // entries of recorded_ already regrouped
  struct LitArea {
    std::int32_t stamp = 0, area = 0;
  };
  std::vector<std::int32_t> block_parent_, live_level_;
  std::vector<LitArea> lit_area_;  // per block: one load reads both
  /// Regroups the live entries and the level's new ones by camera pixel (plan_level()).
  void regroup_crosstalk();
  std::int32_t stamp_ = 0;
  std::vector<Rect> recorded_blocks_;
  // The refit's record: every block's rectangle and the kept frame it was lit in (-1: none),
  // the frames' readings and their noise model's factors (variance = va a + vb b I).
  std::vector<Rect> node_rect_;
  std::vector<std::int32_t> node_frame_;
  // Half precision over twice the flood's largest reading: 11 significant bits (subnormal far
  // below), several times finer than the shot noise of the brightest pixel of a 16-bit camera,
  // at half the memory (and the page faults, which cost the planner most) of floats.
  struct KeptFrame {
    Eigen::Matrix<Eigen::half, Eigen::Dynamic, 1> readings;  // per camera value, over scale
    double scale;
    NoiseFactors noise;
  };
  std::vector<KeptFrame> kept_;
  std::size_t kept_bytes_ = 0;
  double kept_scale_ = 1;
  bool readings_dropped_ = false;
  const Block* last_recorded_ = nullptr;  // the block recorded_blocks_.back() is
  // plan_level()'s workspaces, kept across levels: camera pixel -> parents reaching it (CSR).
  std::vector<Eigen::Index> reach_start_, reach_cursor_;
  std::vector<std::uint32_t> reach_;
  std::vector<std::size_t> adj_start_;  // the conflict graph (compressed rows)
  std::vector<std::uint32_t> adj_;
  mutable PlannerStats stats_;  // transport() records the refit's counts
};

}  // namespace aptk::acquisition
