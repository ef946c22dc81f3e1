#include "aptk/acquisition/dual_photography.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_set>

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
}

DualPhotographyPlanner::DualPhotographyPlanner(const ProjectorDescription& projector, Index camera_pixels,
                                               DualPhotographyOptions options)
    : projector_(projector), camera_pixels_(camera_pixels), options_(options) {
  projector_.validate();
  require_single_view(projector_, "the dual-photography planner");
  options_.validate();
  if (camera_pixels < 1) throw InputError("dual photography: the camera has no pixels");
}

double DualPhotographyPlanner::noise_sigma(double signal) const {
  // A difference image I - I0 (I0 the mean of two frames) has variance about
  // sigma^2(I) + sigma^2(I0) / 2, with sigma^2(I) = a + b I.
  return std::sqrt(std::max(0.0, 1.5 * noise_a_ + noise_b_ * std::max(0.0, signal)));
}

void DualPhotographyPlanner::classify(const Block& b, Index c, double energy, std::vector<Index>& refine) {
  const double sigma = noise_sigma(energy + black_(c));
  if (energy <= options_.noise_floor * sigma) {
    stats_.pruned_energy += std::max(0.0, energy);
    return;
  }
  const bool leaf = b.pixels() == 1 || (options_.max_level >= 0 && stats_.level >= options_.max_level);
  if (leaf || (energy < options_.refine * sigma && b.pixels() <= options_.max_coarse_block)) {
    // Kept at this block's resolution, split evenly over its pixels.
    const double share = energy / (1.0 - projector_.black_level) / double(b.pixels());
    for (int y = b.y0; y < b.y1; ++y)
      for (int x = b.x0; x < b.x1; ++x) entries_.emplace_back(c, Index(y) * projector_.width + x, share);
    stats_.recorded_energy += energy;
    return;
  }
  refine.push_back(c);
}

std::vector<Pattern> DualPhotographyPlanner::next() {
  if (done_) return {};
  APTK_CHECK(lit_.empty(), "observe() the previous batch first");
  const Index P = projector_.pixels();
  std::vector<Pattern> out;
  if (phase_ == 0) {
    out = {Pattern::Zero(P), Pattern::Zero(P), Pattern::Ones(P), Pattern::Ones(P)};
    lit_.assign(4, {});
  } else {
    plan_level();
    if (done_) return {};
    for (const auto& group : lit_) {
      Pattern p = Pattern::Zero(P);
      for (std::size_t child : group) {
        const Block& b = children_[child];
        for (int y = b.y0; y < b.y1; ++y)
          for (int x = b.x0; x < b.x1; ++x) p(Index(y) * projector_.width + x) = 1;
      }
      out.push_back(std::move(p));
      stats_.max_blocks_in_parallel = std::max(stats_.max_blocks_in_parallel, group.size());
    }
    stats_.patterns_per_level.push_back(out.size());
    stats_.blocks_per_level.push_back(children_.size());
  }
  stats_.patterns += out.size();
  return out;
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
  std::vector<std::vector<std::size_t>> at(static_cast<std::size_t>(camera_pixels_));  // parents reaching c
  for (std::size_t a = 0; a < np; ++a)
    for (Index c : parents_[a].footprint) at[std::size_t(c)].push_back(a);
  std::vector<std::unordered_set<std::size_t>> adj(np);
  for (const auto& list : at)
    for (std::size_t i = 0; i < list.size(); ++i)
      for (std::size_t j = i + 1; j < list.size(); ++j) {
        adj[list[i]].insert(list[j]);
        adj[list[j]].insert(list[i]);
      }
  // Greedy colouring, largest degree first; every parent's children take 4 sub-colours.
  std::vector<std::size_t> order(np);
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return adj[a].size() > adj[b].size(); });
  std::vector<int> colour(np, -1);
  int colours = 0;
  for (std::size_t a : order) {
    std::vector<char> used(adj[a].size() + 1, 0);
    for (std::size_t n : adj[a])
      if (colour[n] >= 0 && colour[n] < int(used.size())) used[std::size_t(colour[n])] = 1;
    int c = 0;
    while (used[std::size_t(c)]) ++c;
    colour[a] = c;
    colours = std::max(colours, c + 1);
  }
  lit_.assign(std::size_t(colours) * 4, {});
  for (std::size_t a = 0; a < np; ++a) {
    const Block& b = parents_[a];
    const int xm = b.x1 - b.x0 > 1 ? (b.x0 + b.x1) / 2 : b.x1, ym = b.y1 - b.y0 > 1 ? (b.y0 + b.y1) / 2 : b.y1;
    const std::array<std::array<int, 4>, 4> quads{{{b.x0, b.y0, xm, ym}, {xm, b.y0, b.x1, ym},
                                                   {b.x0, ym, xm, b.y1}, {xm, ym, b.x1, b.y1}}};
    int sub = 0;
    for (const auto& q : quads) {
      if (q[2] <= q[0] || q[3] <= q[1]) continue;
      children_.push_back({q[0], q[1], q[2], q[3], {}});
      parent_of_.push_back(a);
      lit_[std::size_t(colour[a]) * 4 + std::size_t(sub++)].push_back(children_.size() - 1);
    }
  }
  lit_.erase(std::remove_if(lit_.begin(), lit_.end(), [](const auto& g) { return g.empty(); }), lit_.end());
}

void DualPhotographyPlanner::observe(const std::vector<VectorXd>& r) {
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
    Block root{0, 0, projector_.width, projector_.height, {}};
    const VectorXd E = full - black_;
    for (Index c = 0; c < camera_pixels_; ++c) classify(root, c, E(c), root.footprint);
    if (!root.footprint.empty()) parents_.push_back(std::move(root));
    stats_.patterns_per_level.push_back(4);
    stats_.blocks_per_level.push_back(1);
    phase_ = 1;
    lit_.clear();
    return;
  }
  std::vector<Block> next_parents;
  for (std::size_t k = 0; k < lit_.size(); ++k) {
    const VectorXd& frame = r[k];  // only the footprints' pixels are read: no full difference image
    for (std::size_t child : lit_[k]) {
      Block& b = children_[child];
      const auto& footprint = parents_[parent_of_[child]].footprint;
      b.footprint.reserve(footprint.size() / 2);
      for (Index c : footprint) classify(b, c, frame(c) - black_(c), b.footprint);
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
  Eigen::SparseMatrix<double> T(camera_pixels_, projector_.pixels());
  T.setFromTriplets(entries_.begin(), entries_.end());  // duplicates (c, pixel) sum
  return T;
}

}  // namespace aptk::acquisition
