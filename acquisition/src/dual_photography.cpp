#include "aptk/acquisition/dual_photography.h"

#include <algorithm>
#include <limits>
#include <cmath>
#include <cstring>
#include <numeric>
#include <utility>
#ifdef __F16C__
#include <immintrin.h>
#endif

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::VectorXd;

void DualPhotographyOptions::validate() const {
  if (!(noise_floor > 0)) throw InputError(concat("DualPhotographyOptions::noise_floor = ", noise_floor, ": must be > 0"));
  if (!(refine >= noise_floor))
    throw InputError(concat("DualPhotographyOptions::refine = ", refine, ": must be >= noise_floor (", noise_floor, ")"));
  if (max_coarse_block < 1)
    throw InputError(concat("DualPhotographyOptions::max_coarse_block = ", max_coarse_block, ": must be >= 1"));
  if (max_level < -1) throw InputError(concat("DualPhotographyOptions::max_level = ", max_level, ": must be >= -1"));
  if (!(refit_spread > 0))
    throw InputError(concat("DualPhotographyOptions::refit_spread = ", refit_spread, ": must be > 0"));
  if (refit_max_unknowns < 1)
    throw InputError(concat("DualPhotographyOptions::refit_max_unknowns = ", refit_max_unknowns, ": must be >= 1"));
}

DualPhotographyPlanner::DualPhotographyPlanner(const ProjectorDescription& projector, Index camera_pixels,
                                               DualPhotographyOptions options)
    : projector_(projector), camera_pixels_(camera_pixels), options_(options) {
  projector_.validate();
  require_single_view(projector_, "the dual-photography planner");
  options_.validate();
  if (camera_pixels < 1) throw InputError("dual photography: the camera has no pixels");
  if (camera_pixels > Index(std::numeric_limits<int>::max()) || projector_.pixels() > Index(std::numeric_limits<int>::max()))
    throw InputError(concat("dual photography: ", camera_pixels, " camera and ", projector_.pixels(),
                            " projector pixels; at most 2^31 - 1 each (the transport's sparse indices)"));
}

DualPhotographyPlanner::NoiseFactors DualPhotographyPlanner::difference_noise(double exposure) {
  // A difference image I - I0 (I0 the mean of two frames at the base exposure) has variance
  // about sigma^2(I) + sigma^2(I0) / 2, with sigma^2(I) = a + b I at the base exposure; a frame
  // taken e times longer, in radiance, has a / e^2 + b I / e.
  return {1 / (exposure * exposure) + 0.5, 1 / exposure};
}

std::vector<double> DualPhotographyPlanner::predicted_peaks() const {
  // A child sends every camera pixel at most what its parent did (light is non-negative), and a
  // pattern lights the children of parents that share no refined camera pixel: so the brightest
  // refined reading among the lit children's parents bounds the frame (the light of recorded
  // blocks, each below tau_s, aside; a frame that saturates all the same is taken again).
  if (phase_ != 1 || lit_.empty()) return {};  // calibration frames: the base exposure
  std::vector<double> peaks(lit_.size(), 0.0);
  for (std::size_t k = 0; k < lit_.size(); ++k)
    for (std::size_t child : lit_[k]) peaks[k] = std::max(peaks[k], parents_[parent_of_[child]].peak);
  return peaks;
}

inline void DualPhotographyPlanner::classify(const Block& b, Index c, double energy, double variance, std::vector<Index>& refine) {
  // energy <= tau_0 sigma, compared squared: no square root for the many pixels a block misses.
  if (below_floor(energy, variance)) {
    stats_.pruned_energy += std::max(0.0, energy);
    return;
  }
  const bool leaf = b.pixels() == 1 || (options_.max_level >= 0 && stats_.level >= options_.max_level);
  const double tau_s = options_.refine;
  if (leaf || (energy * energy < tau_s * tau_s * variance && b.pixels() <= options_.max_coarse_block)) {
    // Kept at this block's resolution, split evenly over its pixels (expanded by transport()).
    record(b, c, energy / (1.0 - projector_.black_level) / double(b.pixels()));
    stats_.recorded_energy += energy;
    return;
  }
  refine.push_back(c);
}

void DualPhotographyPlanner::record(const Block& b, Index c, double share) {
  if (last_recorded_ != &b) {  // a block's pixels are classified together (observe resets this per block)
    if (recorded_blocks_.size() >= std::size_t(std::numeric_limits<std::uint32_t>::max()))
      throw InputError("dual photography: more than 2^32 - 1 recorded blocks");
    recorded_blocks_.push_back({b.x0, b.y0, b.x1, b.y1});
    recorded_ids_.push_back(b.id);
    last_recorded_ = &b;
  }
  if (recorded_.empty() || recorded_.back().size() == kChunk) {
    recorded_.emplace_back();
    recorded_.back().reserve(kChunk);
  }
  recorded_.back().push_back({std::uint32_t(c), std::uint32_t(recorded_blocks_.size() - 1), share});
}

void DualPhotographyPlanner::mark_lit_ancestors(std::size_t k) {
  ++stamp_;
  lit_area_.resize(block_parent_.size());
  for (std::size_t child : lit_[k]) {
    const Block& b = children_[child];
    for (std::int32_t a = block_parent_[std::size_t(b.id)]; a >= 0; a = block_parent_[std::size_t(a)]) {
      LitArea& l = lit_area_[std::size_t(a)];
      if (l.stamp != stamp_) l = {stamp_, 0};
      l.area += std::int32_t(b.pixels());
    }
  }
}

inline double DualPhotographyPlanner::crosstalk(Index c) const {
  if (crosstalk_start_.empty()) return 0;
  double light = 0;
  for (std::int64_t e = crosstalk_start_[std::size_t(c)]; e < crosstalk_start_[std::size_t(c) + 1]; ++e) {
    const CrosstalkEntry& x = crosstalk_[std::size_t(e)];
    if (const LitArea& l = lit_area_[std::size_t(x.block)]; l.stamp == stamp_) light += x.share * double(l.area);
  }
  return (1.0 - projector_.black_level) * light;
}

void DualPhotographyPlanner::regroup_crosstalk() {
  // Counting sort by camera pixel of the live old entries and the entries recorded since; the
  // rest are dropped for good (nothing below their block is lit again).
  auto live = [&](std::int32_t block) { return live_level_[std::size_t(block)] == stats_.level; };
  const std::size_t total = entries();
  auto for_new = [&](auto&& f) {
    for (std::size_t e = regrouped_entries_; e < total; ++e) {
      const Recorded& r = entry(e);
      f(r.camera, recorded_ids_[r.block], r.share);
    }
  };
  std::vector<std::int64_t>& start = regroup_start_;
  start.assign(std::size_t(camera_pixels_) + 1, 0);
  const bool had = !crosstalk_start_.empty();
  for (std::size_t c = 0; had && c < std::size_t(camera_pixels_); ++c)
    for (std::int64_t e = crosstalk_start_[c]; e < crosstalk_start_[c + 1]; ++e)
      start[c + 1] += live(crosstalk_[std::size_t(e)].block);
  for_new([&](std::uint32_t c, std::int32_t block, double) { start[std::size_t(c) + 1] += live(block); });
  for (std::size_t c = 0; c < std::size_t(camera_pixels_); ++c) start[c + 1] += start[c];
  regrouped_.resize(std::size_t(start.back()));
  regroup_at_.assign(start.begin(), start.end() - 1);
  std::vector<std::int64_t>& at = regroup_at_;
  for (std::size_t c = 0; had && c < std::size_t(camera_pixels_); ++c)
    for (std::int64_t e = crosstalk_start_[c]; e < crosstalk_start_[c + 1]; ++e)
      if (live(crosstalk_[std::size_t(e)].block)) regrouped_[std::size_t(at[c]++)] = crosstalk_[std::size_t(e)];
  for_new([&](std::uint32_t c, std::int32_t block, double share) {
    if (live(block)) regrouped_[std::size_t(at[c]++)] = {block, float(share)};
  });
  regrouped_entries_ = total;
  std::swap(crosstalk_, regrouped_);
  std::swap(crosstalk_start_, regroup_start_);
}

std::size_t DualPhotographyPlanner::entries() const {
  return recorded_.empty() ? 0 : (recorded_.size() - 1) * kChunk + recorded_.back().size();
}

std::int32_t DualPhotographyPlanner::keep_readings(const VectorXd& frame, NoiseFactors noise) {
  if (!options_.refit || readings_dropped_) return -1;
  kept_bytes_ += std::size_t(camera_pixels_) * sizeof(Eigen::half);
  if (kept_bytes_ > options_.refit_memory || kept_.size() >= std::size_t(std::numeric_limits<std::int32_t>::max())) {
    readings_dropped_ = true;  // the transport keeps the even split; stats say why
    std::vector<KeptFrame>().swap(kept_);
    std::fill(node_frame_.begin(), node_frame_.end(), -1);
    return -1;
  }
  // Whole frames: nearly every camera value is still refined or holds a recorded block being
  // refined (95% at 256 x 256), so a list of the useful ones would save little.
  // One scale for every frame: no pattern lights more than the flood (the first frame kept), so
  // twice its largest reading leaves room for noise and no value overflows.
  if (kept_.empty()) {
    const double largest = (frame - black_).cwiseAbs().maxCoeff();
    kept_scale_ = largest > 0 ? 2 * largest : 1.0;
  }
  KeptFrame k{Eigen::Matrix<Eigen::half, Eigen::Dynamic, 1>(camera_pixels_), kept_scale_, noise};
  const double inverse = 1.0 / k.scale;
  Index c = 0;
#ifdef __F16C__
  // Eigen 3.4 converts to half one value at a time; F16C does eight (5 ms a frame less at 1024 x 768).
  static_assert(sizeof(Eigen::half) == 2, "Eigen::half holds the IEEE binary16 bits");
  for (; c + 8 <= camera_pixels_; c += 8) {
    alignas(32) float v[8];
    for (int i = 0; i < 8; ++i) v[i] = float((frame(c + i) - black_(c + i)) * inverse);
    const __m128i h = _mm256_cvtps_ph(_mm256_load_ps(v), _MM_FROUND_TO_NEAREST_INT);
    std::memcpy(static_cast<void*>(k.readings.data() + c), &h, sizeof h);
  }
#endif
  for (; c < camera_pixels_; ++c) k.readings(c) = Eigen::half(float((frame(c) - black_(c)) * inverse));
  kept_.push_back(std::move(k));
  return std::int32_t(kept_.size() - 1);
}

std::vector<Pattern> DualPhotographyPlanner::next() {
  std::vector<Pattern> batch;
  next_into(batch);
  return batch;
}

void DualPhotographyPlanner::next_into(std::vector<Pattern>& out) {
  if (done_) {
    out.clear();
    return;
  }
  APTK_CHECK(lit_.empty(), "observe() the previous batch first");
  const Index P = projector_.pixels();
  // Patterns already in `out` keep their storage: only their values are rewritten.
  auto reset = [&](std::size_t count) {
    out.resize(count);
    for (Pattern& p : out) {
      if (p.size() != P) p.resize(P);
      p.setZero();
    }
  };
  if (phase_ == 0) {
    reset(4);
    out[2].setOnes();
    out[3].setOnes();
    lit_.assign(4, {});
  } else {
    plan_level();
    if (done_) {
      out.clear();
      return;
    }
    reset(lit_.size());
    for (std::size_t k = 0; k < lit_.size(); ++k) {
      Pattern& p = out[k];
      for (std::size_t child : lit_[k]) {
        const Block& b = children_[child];
        for (int y = b.y0; y < b.y1; ++y) p.segment(Index(y) * projector_.width + b.x0, b.x1 - b.x0).setOnes();
      }
      stats_.max_blocks_in_parallel = std::max(stats_.max_blocks_in_parallel, lit_[k].size());
    }
    stats_.patterns_per_level.push_back(out.size());
    stats_.blocks_per_level.push_back(children_.size());
  }
  stats_.patterns += out.size();
}

void DualPhotographyPlanner::plan_level() {
  // Children of every block with something to refine; conflicts at the parents' level.
  children_.clear();
  parent_of_.clear();
  lit_.clear();
  if (parents_.empty()) {
    done_ = true;
    return;
  }
  ++stats_.level;
  const std::size_t np = parents_.size();
  if (options_.subtract_crosstalk) {
    // The blocks whose subtree holds a parent: only their recorded entries can see crosstalk.
    live_level_.resize(block_parent_.size(), -1);
    for (const Block& b : parents_)
      for (std::int32_t a = b.id; a >= 0 && live_level_[std::size_t(a)] != stats_.level; a = block_parent_[std::size_t(a)])
        live_level_[std::size_t(a)] = stats_.level;
    regroup_crosstalk();
  }
  // Parents reaching each camera pixel, in compressed rows (the workspaces persist across levels).
  reach_start_.assign(std::size_t(camera_pixels_) + 1, 0);
  for (const Block& b : parents_)
    for (Index c : b.footprint) ++reach_start_[std::size_t(c) + 1];
  for (std::size_t c = 0; c < std::size_t(camera_pixels_); ++c) reach_start_[c + 1] += reach_start_[c];
  reach_.resize(std::size_t(reach_start_.back()));
  reach_cursor_.assign(reach_start_.begin(), reach_start_.end() - 1);
  for (std::size_t a = 0; a < np; ++a)
    for (Index c : parents_[a].footprint) reach_[std::size_t(reach_cursor_[std::size_t(c)]++)] = std::uint32_t(a);
  // Conflicts: parents that share a camera pixel, each parent's distinct neighbours found with
  // a marker (no edge list to sort), in compressed rows.
  adj_start_.assign(np + 1, 0);
  adj_.clear();
  std::vector<std::size_t> seen_by(np, std::size_t(-1));  // seen_by[b] == a: b already listed for a
  for (std::size_t a = 0; a < np; ++a) {
    seen_by[a] = a;
    for (Index c : parents_[a].footprint)
      for (Index i = reach_start_[std::size_t(c)]; i < reach_start_[std::size_t(c) + 1]; ++i)
        if (const std::uint32_t b = reach_[std::size_t(i)]; seen_by[b] != a) {
          seen_by[b] = a;
          adj_.push_back(b);
        }
    adj_start_[a + 1] = adj_.size();
  }
  auto degree = [&](std::size_t a) { return adj_start_[a + 1] - adj_start_[a]; };
  // The children, each parent's in quadrant order.
  std::vector<std::size_t> first_child(np + 1, 0);
  children_.reserve(4 * np);
  parent_of_.reserve(4 * np);
  for (std::size_t a = 0; a < np; ++a) {
    const Block& b = parents_[a];
    const int xm = b.x1 - b.x0 > 1 ? (b.x0 + b.x1) / 2 : b.x1, ym = b.y1 - b.y0 > 1 ? (b.y0 + b.y1) / 2 : b.y1;
    const std::array<std::array<int, 4>, 4> quads{{{b.x0, b.y0, xm, ym}, {xm, b.y0, b.x1, ym},
                                                   {b.x0, ym, xm, b.y1}, {xm, ym, b.x1, b.y1}}};
    for (const auto& q : quads) {
      if (q[2] <= q[0] || q[3] <= q[1]) continue;
      if (block_parent_.size() >= std::size_t(std::numeric_limits<std::int32_t>::max()))
        throw InputError("dual photography: more than 2^31 - 1 blocks");
      children_.push_back({q[0], q[1], q[2], q[3], {}, std::int32_t(block_parent_.size())});
      block_parent_.push_back(b.id);
      node_rect_.push_back({q[0], q[1], q[2], q[3]});
      node_frame_.push_back(-1);
      parent_of_.push_back(a);
    }
    first_child[a + 1] = children_.size();
  }
  // Greedy colouring of the children, parents of largest degree first: siblings share their
  // parent's footprint and children of conflicting parents may share camera pixels, so both
  // conflict. Colouring the children themselves (rather than giving each parent's children 4
  // sub-colours of the parent's colour) lets a parent of one or two children leave colours to
  // its neighbours.
  std::vector<std::size_t> order(np);
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return degree(a) > degree(b); });
  std::vector<int> colour(children_.size(), -1);
  std::vector<std::size_t> used_by(children_.size() + 1, std::size_t(-1));  // used_by[k] == a: taken for a's children
  int colours = 0;
  for (std::size_t a : order) {
    for (std::size_t e = adj_start_[a]; e < adj_start_[a + 1]; ++e)
      for (std::size_t i = first_child[adj_[e]]; i < first_child[adj_[e] + 1]; ++i)
        if (const int k = colour[i]; k >= 0) used_by[std::size_t(k)] = a;
    int c = 0;
    for (std::size_t i = first_child[a]; i < first_child[a + 1]; ++i) {
      while (used_by[std::size_t(c)] == a) ++c;
      colour[i] = c;
      used_by[std::size_t(c)] = a;  // a sibling takes the next free one
      colours = std::max(colours, c + 1);
    }
  }
  lit_.assign(std::size_t(colours), {});
  for (std::size_t i = 0; i < children_.size(); ++i) lit_[std::size_t(colour[i])].push_back(i);
  lit_.erase(std::remove_if(lit_.begin(), lit_.end(), [](const auto& g) { return g.empty(); }), lit_.end());
}

void DualPhotographyPlanner::observe(const std::vector<VectorXd>& r) { observe(r, {}); }

void DualPhotographyPlanner::observe(const std::vector<VectorXd>& r, const std::vector<double>& relative_exposure) {
  if (!relative_exposure.empty() && relative_exposure.size() != r.size())
    throw InputError(concat("dual photography: ", relative_exposure.size(), " exposures for ", r.size(), " frames"));
  for (double e : relative_exposure)
    if (!(e > 0) || !std::isfinite(e))
      throw InputError(concat("dual photography: a frame's relative exposure is ", e, ": must be finite and > 0"));
  auto exposure = [&](std::size_t k) { return relative_exposure.empty() ? 1.0 : relative_exposure[k]; };
  if (r.size() != lit_.size())
    throw InputError(concat("dual photography: observed ", r.size(), " frames for a batch of ", lit_.size(), " patterns"));
  for (std::size_t i = 0; i < r.size(); ++i)
    if (r[i].size() != camera_pixels_)
      throw InputError(concat("dual photography: frame ", i, " has ", r[i].size(), " pixels, the camera ", camera_pixels_));
  if (phase_ == 0) {
    // Noise model from the repeated frames: a from the black pair, b by least squares on the full pair.
    black_ = 0.5 * (r[0] + r[1]);
    noise_a_ = (r[0] - r[1]).squaredNorm() / (2.0 * double(camera_pixels_));
    const VectorXd full = 0.5 * (r[2] + r[3]);
    const VectorXd var = (r[2] - r[3]).array().square() / 2.0;
    const VectorXd excess = (var.array() - noise_a_).matrix();
    const VectorXd signal = full.cwiseMax(0.0);
    noise_b_ = signal.squaredNorm() > 0 ? std::max(0.0, excess.dot(signal) / signal.squaredNorm()) : 0.0;
    Block root{0, 0, projector_.width, projector_.height, {}, 0};
    block_parent_.assign(1, -1);
    const VectorXd E = full - black_;
    // The flood less the black frame, both means of two: variance a + b I / 2.
    node_rect_.assign(1, {root.x0, root.y0, root.x1, root.y1});
    node_frame_.assign(1, keep_readings(full, {1.0, 0.5}));  // means of two: a + b I / 2
    last_recorded_ = nullptr;
    for (Index c = 0; c < camera_pixels_; ++c) {
      classify(root, c, E(c), noise_variance(difference_noise(1), full(c)), root.footprint);
      if (!root.footprint.empty() && root.footprint.back() == c) root.peak = std::max(root.peak, full(c));
    }
    last_recorded_ = nullptr;  // root is about to move
    if (!root.footprint.empty()) parents_.push_back(std::move(root));
    stats_.patterns_per_level.push_back(4);
    stats_.blocks_per_level.push_back(1);
    phase_ = 1;
    lit_.clear();
    return;
  }
  std::vector<Block> next_parents;
  const bool subtract = options_.subtract_crosstalk && !crosstalk_.empty();
  for (std::size_t k = 0; k < lit_.size(); ++k) {
    const VectorXd& frame = r[k];  // only the footprints' pixels are read: no full difference image
    if (subtract) mark_lit_ancestors(k);
    const NoiseFactors noise = difference_noise(exposure(k));
    if (options_.refit && !readings_dropped_) {
      const std::int32_t kept = keep_readings(frame, noise);
      for (std::size_t child : lit_[k]) node_frame_[std::size_t(children_[child].id)] = kept;
    }
    for (std::size_t child : lit_[k]) {
      Block& b = children_[child];
      last_recorded_ = nullptr;
      for (Index c : parents_[parent_of_[child]].footprint) {
        // The reading's noise is that of all the light it holds, crosstalk included; one below
        // the floor is dropped whatever its crosstalk, so that is looked up only above it.
        const double reading = frame(c) - black_(c), variance = noise_variance(noise, frame(c));
        const double xt = subtract && !below_floor(reading, variance) ? crosstalk(c) : 0.0;
        classify(b, c, reading - xt, variance, b.footprint);
        if (!b.footprint.empty() && b.footprint.back() == c) b.peak = std::max(b.peak, frame(c));
      }
    }
  }
  for (Block& b : children_)
    if (!b.footprint.empty()) next_parents.push_back(std::move(b));
  parents_ = std::move(next_parents);
  children_.clear();
  lit_.clear();
  if (parents_.empty()) done_ = true;
}

Eigen::SparseMatrix<double> DualPhotographyPlanner::transport() const {
  // A (camera pixel, projector pixel) pair is recorded at most once: a camera pixel recorded
  // in a block leaves that block's footprint, and sibling blocks are disjoint. So the rows
  // (camera pixels) are filled in place, with no triplet list (half a gigabyte at 1024 x 768),
  // and the conversion to column-major order sorts every column. Each entry's block is
  // written leaf by leaf, at the values the refit gave them (the even split without it).
  const std::size_t n = entries();
  std::vector<std::int64_t> start(std::size_t(camera_pixels_) + 1, 0);
  for (std::size_t e = 0; e < n; ++e) {
    const Recorded& r = entry(e);
    const Rect& b = recorded_blocks_[r.block];
    start[std::size_t(r.camera) + 1] += std::int64_t(b.x1 - b.x0) * (b.y1 - b.y0);
  }
  for (std::size_t c = 0; c < std::size_t(camera_pixels_); ++c) start[c + 1] += start[c];
  if (start.back() > std::int64_t(std::numeric_limits<int>::max()))
    throw InputError(concat("dual photography: the transport has ", start.back(), " entries; at most 2^31 - 1 fit"));
  std::vector<std::int64_t> leaf_start, value_start;
  std::vector<std::int32_t> leaves;
  measured_leaves(leaf_start, leaves);
  const std::vector<double> values = refit_leaves(leaf_start, leaves, value_start);
  RowMajor R(camera_pixels_, projector_.pixels());
  R.resizeNonZeros(Index(start.back()));
  for (std::size_t c = 0; c <= std::size_t(camera_pixels_); ++c) R.outerIndexPtr()[c] = int(start[c]);
  for (std::size_t e = 0; e < n; ++e) {
    const Recorded& r = entry(e);
    std::int64_t& at = start[r.camera];
    for (std::int64_t i = leaf_start[r.block]; i < leaf_start[r.block + 1]; ++i) {
      const Rect& b = node_rect_[std::size_t(leaves[std::size_t(i)])];
      const double v = values[std::size_t(value_start[e] + (i - leaf_start[r.block]))];
      for (int y = b.y0; y < b.y1; ++y)
        for (int x = b.x0; x < b.x1; ++x, ++at) {
          R.innerIndexPtr()[at] = y * projector_.width + x;
          R.valuePtr()[at] = v;
        }
    }
  }
  return Eigen::SparseMatrix<double>(R);
}

}  // namespace aptk::acquisition
