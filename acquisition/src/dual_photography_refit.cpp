// Dual photography's least-squares refit (beyond Sen et al. 2005; see dual_photography.h).
//
// A camera pixel c records its light from a block B at B's resolution once that light falls
// below tau_s. B's descendants are still lit, for other camera pixels, in later patterns, and c
// reads each of those frames too. Every block of the quadtree is lit in exactly one frame (the
// root in the flood), so a frame that lights any part of c's support lights whole leaves of
// the measured subtrees below c's recorded blocks: c's reading in frame f is
//
//     y_f = sum over c's leaves l whose path to the root holds f's block of  |l| z_l
//
// with z_l the per-pixel value on leaf l. The refit solves, per camera pixel, the weighted
// least squares of all those readings (each at its noise variance a + b I) under a Gaussian
// prior that holds a block's leaves near the block's mean, with standard deviation
// `refit_spread` times the planner's even split: where the readings tell nothing about a
// block's inside the even split stays, and where they do the light is placed where it was
// read. Values are clamped at zero (light is non-negative). Light outside c's support (what
// the planner pruned below the noise floor) is taken as zero, as in the transport itself.
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "aptk/acquisition/dual_photography.h"
#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;

void DualPhotographyPlanner::measured_leaves(std::vector<std::int64_t>& start, std::vector<std::int32_t>& leaves) const {
  const std::size_t blocks = recorded_blocks_.size();
  start.assign(blocks + 1, 0);
  leaves.clear();
  const bool refit = options_.refit && !readings_dropped_;
  if (!refit) {  // every block is its own leaf: the even split
    leaves.assign(recorded_ids_.begin(), recorded_ids_.end());
    for (std::size_t r = 0; r < blocks; ++r) start[r + 1] = std::int64_t(r + 1);
    return;
  }
  // The block tree's children in compressed rows, from every block's parent.
  const std::size_t nodes = block_parent_.size();
  std::vector<std::int64_t> child_start(nodes + 1, 0);
  for (std::size_t a = 1; a < nodes; ++a) ++child_start[std::size_t(block_parent_[a]) + 1];
  for (std::size_t a = 0; a < nodes; ++a) child_start[a + 1] += child_start[a];
  std::vector<std::int32_t> children(nodes > 0 ? nodes - 1 : 0);
  std::vector<std::int64_t> cursor(child_start.begin(), child_start.end() - 1);
  for (std::size_t a = 1; a < nodes; ++a) children[std::size_t(cursor[std::size_t(block_parent_[a])]++)] = std::int32_t(a);
  std::vector<std::int32_t> stack;
  for (std::size_t r = 0; r < blocks; ++r) {
    stack.assign(1, recorded_ids_[r]);
    while (!stack.empty()) {
      const std::int32_t a = stack.back();
      stack.pop_back();
      if (child_start[std::size_t(a)] == child_start[std::size_t(a) + 1]) {
        leaves.push_back(a);
        continue;
      }
      for (std::int64_t i = child_start[std::size_t(a)]; i < child_start[std::size_t(a) + 1]; ++i)
        stack.push_back(children[std::size_t(i)]);
    }
    start[r + 1] = std::int64_t(leaves.size());
  }
}

namespace {

/// One camera pixel's workspace, kept per thread across pixels.
struct RowSolve {
  struct Unknown {
    std::int32_t leaf;
    double pixels;
    std::size_t group;  // the recorded entry it belongs to
  };
  std::vector<Unknown> unknowns;
  std::vector<std::int32_t> equation_of_frame;  // -1: no equation yet
  std::vector<std::int32_t> frames;             // per equation
  std::vector<std::array<std::int32_t, 2>> terms;  // (equation, unknown)
  Eigen::MatrixXd M, N;  // weighted equations, normal matrix
  Eigen::VectorXd weight, b, rhs;
};

}  // namespace

std::vector<double> DualPhotographyPlanner::refit_leaves(const std::vector<std::int64_t>& leaf_start,
                                                         const std::vector<std::int32_t>& leaves,
                                                         std::vector<std::int64_t>& value_start) const {
  const std::size_t n = entries();
  value_start.assign(n + 1, 0);
  for (std::size_t e = 0; e < n; ++e) {
    const std::uint32_t r = entry(e).block;
    value_start[e + 1] = value_start[e] + (leaf_start[r + 1] - leaf_start[r]);
  }
  std::vector<double> values(static_cast<std::size_t>(value_start[n]));
  for (std::size_t e = 0; e < n; ++e)
    std::fill(values.begin() + value_start[e], values.begin() + value_start[e + 1], entry(e).share);
  stats_.refitted_rows = stats_.unrefitted_rows = 0;
  stats_.refit_note.clear();
  if (!options_.refit) return values;
  // The recorded entries of every camera pixel, by counting sort.
  const std::size_t C = std::size_t(camera_pixels_);
  std::vector<std::int64_t> row_start(C + 1, 0);
  for (std::size_t e = 0; e < n; ++e) ++row_start[std::size_t(entry(e).camera) + 1];
  for (std::size_t c = 0; c < C; ++c) row_start[c + 1] += row_start[c];
  if (readings_dropped_) {
    for (std::size_t c = 0; c < C; ++c) stats_.unrefitted_rows += row_start[c + 1] > row_start[c];
    stats_.refit_note = concat("the refit's frames would exceed DualPhotographyOptions::refit_memory (",
                               options_.refit_memory >> 20, " MiB): blocks kept at their even split");
    return values;
  }
  std::vector<std::size_t> row_entries(n);
  {
    std::vector<std::int64_t> at(row_start.begin(), row_start.end() - 1);
    for (std::size_t e = 0; e < n; ++e) row_entries[std::size_t(at[entry(e).camera]++)] = e;
  }
  // A reading's variance is at least that of its half-precision rounding (2^-11 relative, 2^-24
  // of the scale absolute) and about one photo-electron's at the flood's scale: a camera
  // without read noise (a = 0) would otherwise give exact zeros the weight of 1e150.
  const double half_rounding = std::ldexp(1.0, -22), quantum = kept_scale_ * std::ldexp(1.0, -24);
  const double variance_floor = std::max(quantum * quantum, 1e-5 * noise_b_ * kept_scale_) + 1e-300;
  const double light = 1.0 - projector_.black_level;  // a lit pixel sends (1 - black level) of white
  std::size_t refitted = 0, too_large = 0;
#pragma omp parallel reduction(+ : refitted, too_large)
  {
    RowSolve w;
    w.equation_of_frame.assign(kept_.size(), -1);
#pragma omp for schedule(dynamic, 16)
    for (std::int64_t ci = 0; ci < std::int64_t(C); ++ci) {
      const std::size_t c = std::size_t(ci);
      if (row_start[c] == row_start[c + 1]) continue;
      // Unknowns: the leaves under each recorded block of this camera pixel.
      w.unknowns.clear();
      for (std::int64_t k = row_start[c]; k < row_start[c + 1]; ++k) {
        const std::size_t e = row_entries[std::size_t(k)];
        const std::uint32_t r = entry(e).block;
        for (std::int64_t i = leaf_start[r]; i < leaf_start[r + 1]; ++i) {
          const Rect& l = node_rect_[std::size_t(leaves[std::size_t(i)])];
          w.unknowns.push_back({leaves[std::size_t(i)], double(l.x1 - l.x0) * double(l.y1 - l.y0), e});
        }
      }
      const Index na = Index(w.unknowns.size());
      if (na > options_.refit_max_unknowns) {
        ++too_large;
        continue;
      }
      // Equations: every kept frame that lit a block on a leaf's path to the root.
      w.frames.clear();
      w.terms.clear();
      for (Index u = 0; u < na; ++u)
        for (std::int32_t a = w.unknowns[std::size_t(u)].leaf; a >= 0; a = block_parent_[std::size_t(a)]) {
          const std::int32_t f = node_frame_[std::size_t(a)];
          if (f < 0) continue;
          std::int32_t& q = w.equation_of_frame[std::size_t(f)];
          if (q < 0) {
            q = std::int32_t(w.frames.size());
            w.frames.push_back(f);
          }
          w.terms.push_back({q, std::int32_t(u)});
        }
      const Index neq = Index(w.frames.size());
      w.weight.resize(neq);
      w.b.resize(neq);
      for (Index q = 0; q < neq; ++q) {
        const std::size_t f = std::size_t(w.frames[std::size_t(q)]);
        w.equation_of_frame[f] = -1;  // reset for the next camera pixel
        const double y = kept_reading(f, Index(c));
        const double variance =
            std::max(noise_variance(kept_[f].noise, y + black_(Index(c))), variance_floor + half_rounding * y * y);
        w.weight(q) = 1.0 / std::sqrt(variance);
        w.b(q) = w.weight(q) * y;
      }
      w.M.setZero(neq, na);
      for (const auto& t : w.terms) w.M(t[0], t[1]) = w.weight(t[0]) * light * w.unknowns[std::size_t(t[1])].pixels;
      // Normal equations, then the prior: per block of g leaves with pixels p (sum P) and
      // even split s, (1 / (spread s))^2 (diag(p) - p p^T / P) penalizes the leaves'
      // pixel-weighted deviation from their mean.
      w.N.setZero(na, na);
      w.N.selfadjointView<Eigen::Lower>().rankUpdate(w.M.transpose());
      Eigen::VectorXd& rhs = w.rhs;
      rhs.noalias() = w.M.transpose() * w.b;
      for (Index u0 = 0; u0 < na;) {
        Index u1 = u0;
        double P = 0;
        while (u1 < na && w.unknowns[std::size_t(u1)].group == w.unknowns[std::size_t(u0)].group)
          P += w.unknowns[std::size_t(u1++)].pixels;
        if (u1 - u0 > 1) {
          const double s = entry(w.unknowns[std::size_t(u0)].group).share * options_.refit_spread;
          const double coefficient = 1.0 / (s * s);
          for (Index i = u0; i < u1; ++i) {
            const double pi = w.unknowns[std::size_t(i)].pixels;
            w.N(i, i) += coefficient * pi;
            for (Index j = u0; j <= i; ++j) w.N(i, j) -= coefficient * pi * w.unknowns[std::size_t(j)].pixels / P;
          }
        }
        u0 = u1;
      }
      // A whisper of ridge toward the even split keeps N positive definite where two
      // unknowns were only ever lit together.
      const double ridge = 1e-9 * std::max(w.N.diagonal().maxCoeff(), 1e-300);
      for (Index u = 0; u < na; ++u) {
        w.N(u, u) += ridge;
        rhs(u) += ridge * entry(w.unknowns[std::size_t(u)].group).share;
      }
      Eigen::LLT<Eigen::MatrixXd, Eigen::Lower> llt(w.N);
      if (llt.info() != Eigen::Success) {
        ++too_large;
        continue;
      }
      const Eigen::VectorXd z = llt.solve(rhs);
      // Write back: unknowns are in the order of the entries and of their leaves.
      Index u = 0;
      for (std::int64_t k = row_start[c]; k < row_start[c + 1]; ++k) {
        const std::size_t e = row_entries[std::size_t(k)];
        for (std::int64_t i = value_start[e]; i < value_start[e + 1]; ++i, ++u)
          values[std::size_t(i)] = std::max(0.0, z(u));
      }
      ++refitted;
    }
  }
  stats_.refitted_rows = refitted;
  stats_.unrefitted_rows = too_large;
  return values;
}

}  // namespace aptk::acquisition
