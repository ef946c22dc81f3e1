#include "aptk/acquisition/planner.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::VectorXd;

namespace {

void check_batch(const std::vector<VectorXd>& r, Index expected, Index camera_pixels, const char* who) {
  if (Index(r.size()) != expected)
    throw InputError(concat(who, ": observed ", r.size(), " frames for a batch of ", expected, " patterns"));
  for (std::size_t i = 0; i < r.size(); ++i)
    if (r[i].size() != camera_pixels)
      throw InputError(concat(who, ": frame ", i, " has ", r[i].size(), " pixels, the camera ", camera_pixels));
}

Eigen::SparseMatrix<double> assemble(Index rows, Index cols, const std::vector<Eigen::Triplet<double>>& e) {
  Eigen::SparseMatrix<double> T(rows, cols);
  T.setFromTriplets(e.begin(), e.end());
  return T;
}

}  // namespace

BruteForcePlanner::BruteForcePlanner(const ProjectorDescription& projector, Index camera_pixels, int batch,
                                     double floor_sigmas)
    : projector_(projector), camera_pixels_(camera_pixels), batch_(batch), floor_sigmas_(floor_sigmas) {
  projector_.validate();
  if (batch < 1) throw InputError(concat("brute-force planner: batch = ", batch, ", must be >= 1"));
}

std::vector<Pattern> BruteForcePlanner::next() {
  if (done()) return {};
  APTK_CHECK(pending_ == 0, "observe() the previous batch first");
  std::vector<Pattern> out;
  if (!started_) {
    out = {Pattern::Zero(projector_.pixels()), Pattern::Zero(projector_.pixels())};
    pending_ = 2;
  } else {
    pending_first_ = next_pixel_;
    for (; next_pixel_ < projector_.pixels() && Index(out.size()) < batch_; ++next_pixel_) {
      Pattern p = Pattern::Zero(projector_.pixels());
      p(next_pixel_) = 1;
      out.push_back(std::move(p));
    }
    pending_ = Index(out.size());
  }
  stats_.patterns += out.size();
  return out;
}

void BruteForcePlanner::observe(const std::vector<VectorXd>& r) {
  check_batch(r, pending_, camera_pixels_, "brute-force planner");
  const double scale = 1.0 / (1.0 - projector_.black_level);  // a lit pixel adds (1 - b) over black
  if (!started_) {
    black_ = 0.5 * (r[0] + r[1]);
    // A difference from the mean of two black frames: variance 1.5 x a frame's.
    floor_ = floor_sigmas_ * std::sqrt(1.5 * (r[0] - r[1]).squaredNorm() / (2.0 * double(camera_pixels_)));
    started_ = true;
  } else {
    for (Index k = 0; k < pending_; ++k) {
      const VectorXd d = (r[std::size_t(k)] - black_) * scale;
      for (Index c = 0; c < d.size(); ++c)
        if (d(c) > floor_) entries_.emplace_back(c, pending_first_ + k, d(c));
    }
  }
  pending_ = 0;
}

Eigen::SparseMatrix<double> BruteForcePlanner::transport() const {
  return assemble(camera_pixels_, projector_.pixels(), entries_);
}

FixedBlockPlanner::FixedBlockPlanner(const ProjectorDescription& projector, Index camera_pixels, int block, int batch)
    : projector_(projector), camera_pixels_(camera_pixels), block_(block), batch_(batch) {
  projector_.validate();
  require_single_view(projector_, "the fixed-block planner");
  if (block < 1 || batch < 1) throw InputError(concat("fixed-block planner: block ", block, " and batch ", batch, " must be >= 1"));
  bx_ = (projector_.width + block - 1) / block;
  by_ = (projector_.height + block - 1) / block;
  blocks_ = Index(bx_) * by_;
}

Pattern FixedBlockPlanner::block_pattern(Index b) const {
  Pattern p = Pattern::Zero(projector_.pixels());
  const int x0 = int(b % bx_) * block_, y0 = int(b / bx_) * block_;
  for (int y = y0; y < std::min(y0 + block_, projector_.height); ++y)
    for (int x = x0; x < std::min(x0 + block_, projector_.width); ++x) p(Index(y) * projector_.width + x) = 1;
  return p;
}

std::vector<Pattern> FixedBlockPlanner::next() {
  if (done()) return {};
  APTK_CHECK(pending_ == 0, "observe() the previous batch first");
  std::vector<Pattern> out;
  if (!started_) {
    out.push_back(Pattern::Zero(projector_.pixels()));
  } else {
    pending_first_ = next_block_;
    for (; next_block_ < blocks_ && Index(out.size()) < batch_; ++next_block_) out.push_back(block_pattern(next_block_));
  }
  pending_ = Index(out.size());
  stats_.patterns += out.size();
  return out;
}

void FixedBlockPlanner::observe(const std::vector<VectorXd>& r) {
  check_batch(r, pending_, camera_pixels_, "fixed-block planner");
  const double scale = 1.0 / (1.0 - projector_.black_level);
  if (!started_) {
    black_ = r.front();
    started_ = true;
  } else {
    for (Index k = 0; k < pending_; ++k) {
      const Pattern p = block_pattern(pending_first_ + k);
      const double area = p.sum();
      const VectorXd d = (r[std::size_t(k)] - black_) * (scale / area);
      for (Index c = 0; c < d.size(); ++c)
        if (d(c) > 0)
          for (Index j = 0; j < p.size(); ++j)
            if (p(j) > 0) entries_.emplace_back(c, j, d(c));
    }
  }
  pending_ = 0;
}

Eigen::SparseMatrix<double> FixedBlockPlanner::transport() const {
  return assemble(camera_pixels_, projector_.pixels(), entries_);
}

}  // namespace aptk::acquisition
