#include "aptk/acquisition/symmetric_photography.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>
#include <tuple>

#include <Eigen/SVD>

#include "aptk/core/error.h"
#include "pixel_hierarchy.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void SymmetricPhotographyOptions::validate() const {
  if (!(eps > 0 && eps < 1)) throw InputError(concat("SymmetricPhotographyOptions::eps = ", eps, ": must be in (0, 1)"));
  if (!(noise_sigmas >= 0)) throw InputError(concat("SymmetricPhotographyOptions::noise_sigmas = ", noise_sigmas, ": must be >= 0"));
  if (!(symmetry_tolerance >= 0 && symmetry_tolerance < 1))
    throw InputError(concat("SymmetricPhotographyOptions::symmetry_tolerance = ", symmetry_tolerance, ": must be in [0, 1)"));
  if (max_level < -1) throw InputError(concat("SymmetricPhotographyOptions::max_level = ", max_level, ": must be >= -1"));
  if (!(flood_share >= 0)) throw InputError(concat("SymmetricPhotographyOptions::flood_share = ", flood_share, ": must be >= 0"));
  if (max_rank < 1 || max_rank > 4)
    throw InputError(concat("SymmetricPhotographyOptions::max_rank = ", max_rank, ": must be in 1..4"));
  if (!(crosstalk > 0 && crosstalk <= 1))
    throw InputError(concat("SymmetricPhotographyOptions::crosstalk = ", crosstalk, ": must be in (0, 1]"));
  if (black_frames < 2 || black_frames > 64)
    throw InputError(concat("SymmetricPhotographyOptions::black_frames = ", black_frames, ": must be in 2..64"));
}

SymmetricPhotographyPlanner::~SymmetricPhotographyPlanner() = default;

SymmetricPhotographyPlanner::SymmetricPhotographyPlanner(const Device& device, SymmetricPhotographyOptions options)
    : projector_(device.projector()), options_(options) {
  options_.validate();
  projector_.validate();
  const CameraDescription& cam = device.camera();
  if (!device.coaxial())
    throw InputError("symmetric photography needs a coaxial rig (each camera sharing its projector's rays, e.g. through "
                     "a beam splitter); this device is not coaxial");
  if (cam.width != projector_.width || cam.height != projector_.height || cam.views != projector_.views)
    throw InputError(concat("symmetric photography: coaxial views must match pixel for pixel; the projector is ",
                            projector_.views, " x ", projector_.width, " x ", projector_.height, ", the camera ",
                            cam.views, " x ", cam.width, " x ", cam.height));
  if (projector_.pixels() < 2) throw InputError("symmetric photography: the rig has a single pixel");
  channels_ = cam.channels;
  if (channels_ < 1) throw InputError(concat("symmetric photography: the camera has ", channels_, " channels"));
  if (channels_ > 1 && options_.max_rank > 1)
    throw InputError(concat("symmetric photography: the low-rank variant (max_rank ", options_.max_rank,
                            ") measures one channel; this camera has ", channels_, " (use max_rank 1)"));
  noise_a_ = noise_b_ = VectorXd::Zero(channels_);
  h_ = std::make_unique<internal::PixelHierarchy>(
      internal::build_pixel_hierarchy(projector_.width, projector_.height, projector_.views));
}

double SymmetricPhotographyPlanner::variance(double radiance, double relative, int channel) const {
  // A difference with the mean of K black frames: sigma^2(I) + sigma^2(0) / K, in units of
  // emitted light. In radiance, read noise falls with the square of the exposure, shot noise with it.
  const double scale = 1 - projector_.black_level;
  return (noise_a_(channel) * (1 / (relative * relative) + 1.0 / options_.black_frames) +
          noise_b_(channel) * std::max(0.0, radiance) / relative) /
         (scale * scale);
}

std::vector<Pattern> SymmetricPhotographyPlanner::next() {
  if (phase_ == 2) return {};
  APTK_CHECK(lit_.empty(), "observe() the previous batch first");
  const Index n = projector_.pixels();
  if (phase_ == 0) {  // K black frames, then the flood twice
    const int k = options_.black_frames;
    lit_.assign(std::size_t(k + 2), {});
    stats_.patterns += std::size_t(k + 2);
    std::vector<Pattern> calibration(std::size_t(k), Pattern::Zero(n));
    calibration.push_back(Pattern::Ones(n));
    calibration.push_back(Pattern::Ones(n));
    return calibration;
  }
  plan_level();
  if (phase_ == 2) return {};
  const auto& perm = h_->tree.perm();
  std::vector<Pattern> out;
  for (const auto& group : lit_) {
    Pattern p = Pattern::Zero(n);
    for (int q : group)
      for (Index k = h_->begin(q), e = k + h_->size(q); k < e; ++k) p(perm[std::size_t(k)]) = 1;
    out.push_back(std::move(p));
    stats_.max_blocks_in_parallel = std::max(stats_.max_blocks_in_parallel, group.size());
  }
  stats_.patterns += out.size();
  peaks_.reset();
  return out;
}

std::vector<double> SymmetricPhotographyPlanner::predicted_peaks() const {
  if (phase_ != 1 || lit_.empty()) return {};  // calibration frames: the base exposure
  if (!peaks_) peaks_ = predict_peaks();      // only when a capture loop asks (per-level HDR)
  return *peaks_;
}

std::vector<double> SymmetricPhotographyPlanner::predict_peaks() const {
  std::vector<double> peaks(lit_.size(), 0.0);
  const double scale = 1 - projector_.black_level;
#pragma omp parallel for schedule(dynamic, 1)
  for (std::size_t k = 0; k < lit_.size(); ++k) {
    MatrixXd y = known_response(lit_[k]);
    // The unresolved blocks lit: the part of each parent lit, seen where it is read, by the
    // block's rank-1 model; but a parent's own block holds the direct light, which falls on the
    // part itself, so there the whole parent's response (an upper bound, the light being
    // non-negative) is added instead.
    for (const auto& [parent, part] : lit_parent_[k])
      for (int q : partners_.at(parent)) {
        const auto [col, row] = sums(q, parent);
        const Eigen::RowVectorXd totals = model_totals(q, parent);
        for (int ch = 0; ch < channels_; ++ch) {
          const double total = totals(ch);
          if (!(total > 0)) continue;  // a channel within its noise: no prediction to speak of
          const double lit_share = row->col(ch).segment(h_->begin(part) - h_->begin(parent), h_->size(part)).sum() / total;
          auto seen = y.col(ch).segment(h_->begin(q), h_->size(q));
          const auto c = col->col(ch);
          if (q != parent) {
            seen += c * lit_share;
            continue;
          }
          const Index p0 = h_->begin(part) - h_->begin(q), pn = h_->size(part);
          seen.head(p0) += c.head(p0) * lit_share;
          seen.segment(p0, pn) += c.segment(p0, pn);
          seen.tail(seen.size() - p0 - pn) += c.tail(seen.size() - p0 - pn) * lit_share;
        }
      }
    peaks[k] = (black_ + scale * y).maxCoeff();
  }
  return peaks;
}

void SymmetricPhotographyPlanner::plan_level() {
  lit_.clear();
  lit_parent_.clear();
  reads_.clear();
  if (candidates_.empty()) {
    phase_ = 2;
    return;
  }
  ++stats_.level;
  // N(P): the nodes P shares an unresolved block with. Lighting part of P and part of P'
  // together corrupts a reading at Q only where (Q, P') is unresolved for Q in N(P), and
  // only matters when that coupling is not negligible against the reading.
  partners_.clear();
  candidate_at_.clear();
  for (std::size_t i = 0; i < candidates_.size(); ++i) {
    const Candidate& c = candidates_[i];
    candidate_at_[{c.r, c.c}] = i;
    partners_[c.r].push_back(c.c);
    if (c.r != c.c) partners_[c.c].push_back(c.r);
    for (int s : h_->parts(c.c)) reads_[s].push_back(c.r);
    for (int s : h_->parts(c.r)) reads_[s].push_back(c.c);
  }
  for (auto& [s, q] : reads_) {
    std::sort(q.begin(), q.end());
    q.erase(std::unique(q.begin(), q.end()), q.end());
  }
  std::vector<int> parents;
  std::map<int, std::size_t> index;
  for (auto& [p, around] : partners_) {
    std::sort(around.begin(), around.end());
    index[p] = parents.size();
    parents.push_back(p);
  }
  // A coupling's subtracted prediction is off by up to `crosstalk` of it: negligible when that
  // stays within eps of the reading (and never above a tenth of it, the most measured safe).
  const double ratio = std::min(0.1, options_.eps / std::max(options_.crosstalk, 1e-12));
  // Per (Q, P) block and channel: the signal a part of P lit gives at Q, and what that reading
  // may be off by: its noise, or ratio x its scale as the acceptance test counts it (its own
  // signal and its share of the flood light at Q, flood_share). Each channel is judged on its
  // own: a coupling negligible beside a bright channel may not be beside a dim one.
  auto reading_limits = [&](int q, int p, Eigen::Ref<VectorXd> sig, Eigen::Ref<VectorXd> lim) {
    const Candidate& c = candidates_[candidate_at_.at({std::min(q, p), std::max(q, p)})];
    const MatrixXd& col = q <= p ? c.col : c.row;
    const MatrixXd& var = q <= p ? c.col_var : c.row_var;
    const double parts = double(h_->parts(p).size());
    const double part = double(h_->size(p)) / parts / double(flood_.rows());
    for (int ch = 0; ch < channels_; ++ch) {
      const double own = col.col(ch).norm() / parts, noise = std::sqrt(var.col(ch).sum()) / parts;
      const double scale =
          std::sqrt(own * own + options_.flood_share * flood_.col(ch).segment(h_->begin(q), h_->size(q)).squaredNorm() * part);
      sig(ch) = own;
      lim(ch) = std::max(noise, ratio * scale);
    }
  };
  // Lighting part of `other` spoils p's reading at q when signal(q, other) exceeds both the
  // noise of that reading and ratio x its scale, in any channel; computed once per (q, p).
  std::vector<std::vector<std::size_t>> adj(parents.size());
  MatrixXd sig, lim;  // channels x couplings at q
  std::vector<std::size_t> at;
  for (const auto& [q, around] : partners_) {
    const std::size_t k = around.size();
    sig.resize(channels_, Index(k));
    lim.resize(channels_, Index(k));
    at.resize(k);
    for (std::size_t i = 0; i < k; ++i) {
      reading_limits(q, around[i], sig.col(Index(i)), lim.col(Index(i)));
      at[i] = index[around[i]];
    }
    for (std::size_t i = 0; i < k; ++i)
      for (std::size_t j = i + 1; j < k; ++j)
        if ((sig.col(Index(j)).array() > lim.col(Index(i)).array()).any() ||
            (sig.col(Index(i)).array() > lim.col(Index(j)).array()).any()) {
          adj[at[i]].push_back(at[j]);
          adj[at[j]].push_back(at[i]);
        }
  }
  for (auto& list : adj) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  // DSatur colouring (Brelaz 1979): the parent whose neighbours already use the most colours
  // next, ties to the larger degree; a colour's parents light their parts together.
  const std::size_t np = parents.size();
  std::vector<int> colour(np, -1);
  std::vector<std::set<int>> seen(np);  // colours among each parent's neighbours
  std::set<std::tuple<std::size_t, std::size_t, std::size_t>> queue;  // (saturation, degree, -index) max first
  auto key = [&](std::size_t a) { return std::tuple{seen[a].size(), adj[a].size(), np - a}; };
  for (std::size_t a = 0; a < np; ++a) queue.insert(key(a));
  int colours = 0;
  while (!queue.empty()) {
    const std::size_t a = np - std::get<2>(*queue.rbegin());
    queue.erase(std::prev(queue.end()));
    int c = 0;
    while (seen[a].count(c)) ++c;
    colour[a] = c;
    colours = std::max(colours, c + 1);
    for (std::size_t b : adj[a])
      if (colour[b] < 0 && !seen[b].count(c)) {
        queue.erase(key(b));
        seen[b].insert(c);
        queue.insert(key(b));
      }
  }
  std::vector<std::vector<std::size_t>> groups(static_cast<std::size_t>(colours));
  for (std::size_t a = 0; a < parents.size(); ++a) groups[std::size_t(colour[a])].push_back(a);
  std::size_t most_nodes = 0;
  for (const auto& g : groups) {
    std::size_t parts = 0;
    for (std::size_t a : g) parts = std::max(parts, h_->parts(parents[a]).size());
    const std::size_t first = lit_.size();
    lit_.resize(first + parts);
    lit_parent_.resize(first + parts);
    for (std::size_t a : g) {
      const auto ps = h_->parts(parents[a]);
      for (std::size_t k = 0; k < ps.size(); ++k) {
        lit_[first + k].push_back(ps[k]);
        lit_parent_[first + k][parents[a]] = ps[k];
      }
    }
    most_nodes = std::max(most_nodes, g.size());
  }
  stats_.patterns_per_level.push_back(lit_.size());
  stats_.blocks_per_level.push_back(candidates_.size());
  sym_.nodes_in_parallel.push_back(most_nodes);
}

void SymmetricPhotographyPlanner::add_leaf(Leaf l) {
  WholeSideSums w;
  if (l.dense || l.U.cols() > 0) {  // a zero block adds no response
    if (leaves_at_.empty()) leaves_at_.resize(h_->parent.size());
    const int id = int(leaves_.size());
    leaves_at_[std::size_t(l.r)].push_back(id);
    if (l.c != l.r) leaves_at_[std::size_t(l.c)].push_back(id);
    if (l.dense) {
      const Index m = h_->size(l.r), n = h_->size(l.c);
      w.c_lit.resize(m, channels_);
      w.r_lit.resize(n, channels_);
      // The products known_response would take with a pattern lighting the whole side.
      const VectorXd ones_c = VectorXd::Ones(n), ones_r = VectorXd::Ones(m);
      for (int ch = 0; ch < channels_; ++ch) {
        w.c_lit.col(ch).noalias() = l.M.middleCols(ch * n, n) * ones_c;
        w.r_lit.col(ch).noalias() = l.M.middleCols(ch * n, n).transpose() * ones_r;
      }
    }
  }
  leaves_.push_back(std::move(l));
  whole_sums_.push_back(std::move(w));
}

MatrixXd SymmetricPhotographyPlanner::known_response(const std::vector<int>& lit_nodes) const {
  const Index pixels = projector_.pixels();
  VectorXd x = VectorXd::Zero(pixels);
  for (int q : lit_nodes) x.segment(h_->begin(q), h_->size(q)).setOnes();
  MatrixXd y = MatrixXd::Zero(pixels, channels_);
  if (leaves_at_.empty()) return y;
  // A node's pixels meet the lit ones exactly when it is a lit node, above one or below one
  // (quadtree nodes nest or are apart): only those nodes' leaves can respond.
  // A node is collected once (its leaves taken) and expanded once (its subtree walked): an
  // ancestor collected on the way up from one lit node may itself be lit, or lie above another.
  std::vector<char> collected(leaves_at_.size(), 0), expanded(leaves_at_.size(), 0);
  std::vector<int> lit_leaves, stack;
  auto collect = [&](int q) {
    if (collected[std::size_t(q)]) return false;
    collected[std::size_t(q)] = 1;
    const auto& at = leaves_at_[std::size_t(q)];
    lit_leaves.insert(lit_leaves.end(), at.begin(), at.end());
    return true;
  };
  for (int q : lit_nodes) {
    // Above q: every ancestor of a collected node is collected already.
    for (int a = h_->parent[std::size_t(q)]; a >= 0 && collect(a);) a = h_->parent[std::size_t(a)];
    stack.assign(1, q);
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      collect(v);
      if (expanded[std::size_t(v)]) continue;
      expanded[std::size_t(v)] = 1;
      stack.insert(stack.end(), h_->children[std::size_t(v)].begin(), h_->children[std::size_t(v)].end());
    }
  }
  // In the leaves' order, each once: the sums come out as a walk over every leaf would give them.
  std::sort(lit_leaves.begin(), lit_leaves.end());
  lit_leaves.erase(std::unique(lit_leaves.begin(), lit_leaves.end()), lit_leaves.end());
  VectorXd prefix(pixels + 1);  // lit pixels before each position: whether a side is lit at all
  prefix(0) = 0;
  for (Index i = 0; i < pixels; ++i) prefix(i + 1) = prefix(i) + x(i);
  auto lit_pixels = [&](int q) { return prefix(h_->begin(q) + h_->size(q)) - prefix(h_->begin(q)); };
  for (int id : lit_leaves) {
    const Leaf& l = leaves_[std::size_t(id)];
    const WholeSideSums& w = whole_sums_[std::size_t(id)];
    const Index r0 = h_->begin(l.r), m = h_->size(l.r), c0 = h_->begin(l.c), n = h_->size(l.c);
    const Index k = l.U.cols() / channels_;
    // 0: unlit, 1: lit in part, 2: lit whole (the sums add_leaf keeps).
    const double in_c = lit_pixels(l.c), in_r = l.r != l.c ? lit_pixels(l.r) : 0;
    const int cols_lit = in_c == double(n) ? 2 : in_c > 0, rows_lit = in_r == double(m) ? 2 : in_r > 0;
    for (int ch = 0; ch < channels_; ++ch) {
      auto at_r = y.col(ch).segment(r0, m);
      auto at_c = y.col(ch).segment(c0, n);
      if (l.dense) {
        const auto M = l.M.middleCols(ch * n, n);
        if (cols_lit == 2) at_r += w.c_lit.col(ch);
        else if (cols_lit) at_r.noalias() += M * x.segment(c0, n);
        if (rows_lit == 2) at_c += w.r_lit.col(ch);
        else if (rows_lit) at_c.noalias() += M.transpose() * x.segment(r0, m);
      } else {
        const auto U = l.U.middleCols(ch * k, k), V = l.V.middleCols(ch * k, k);
        if (cols_lit) at_r.noalias() += U * (V.transpose() * x.segment(c0, n));
        if (rows_lit) at_c.noalias() += V * (U.transpose() * x.segment(r0, m));
      }
    }
  }
  return y;
}

Eigen::RowVectorXd SymmetricPhotographyPlanner::model_totals(int read, int lit) const {
  const auto it = candidate_at_.find({std::min(read, lit), std::max(read, lit)});
  APTK_CHECK(it != candidate_at_.end(), "an unresolved block");
  const Candidate& c = candidates_[it->second];
  return model_totals(c.col, c.col_var, c.row, c.row_var);
}

std::pair<const MatrixXd*, const MatrixXd*> SymmetricPhotographyPlanner::sums(int read, int lit) const {
  const auto it = candidate_at_.find({std::min(read, lit), std::max(read, lit)});
  APTK_CHECK(it != candidate_at_.end(), "an unresolved block");
  const Candidate& c = candidates_[it->second];
  return read <= lit ? std::pair{&c.col, &c.row} : std::pair{&c.row, &c.col};
}

const SymmetricPhotographyPlanner::Reading& SymmetricPhotographyPlanner::reading(int lit, int read) const {
  const auto it = readings_.find({lit, read});
  APTK_CHECK(it != readings_.end(), "every child sum was scheduled");
  return it->second;
}

void SymmetricPhotographyPlanner::observe(const std::vector<VectorXd>& r) {
  observe(r, std::vector<double>(r.size(), 1.0));
}

void SymmetricPhotographyPlanner::observe(const std::vector<VectorXd>& r, const std::vector<double>& relative) {
  if (relative.size() != r.size())
    throw InputError(concat("symmetric photography: ", relative.size(), " exposures for ", r.size(), " frames"));
  for (double e : relative)
    if (!(e > 0) || !std::isfinite(e))
      throw InputError(concat("symmetric photography: a frame's relative exposure is ", e, ", expected a finite number > 0"));
  peaks_.reset();
  if (r.size() != lit_.size())
    throw InputError(concat("symmetric photography: observed ", r.size(), " frames for a batch of ", lit_.size(), " patterns"));
  const Index n = projector_.pixels();
  for (std::size_t i = 0; i < r.size(); ++i)
    if (r[i].size() != n * channels_)
      throw InputError(concat("symmetric photography: frame ", i, " has ", r[i].size(), " values, the rig ", n,
                              channels_ > 1 ? concat(" pixels x ", channels_, " channels") : " pixels"));
  const auto& perm = h_->tree.perm();
  // Tree order, one column per channel (a frame holds the channels' planes in turn).
  auto tree_order = [&](const VectorXd& v) {
    MatrixXd t(n, channels_);
    for (int ch = 0; ch < channels_; ++ch)
      for (Index k = 0; k < n; ++k) t(k, ch) = v(ch * n + perm[std::size_t(k)]);
    return t;
  };
  auto variances = [&](const MatrixXd& radiance, double relative, double divisor) {
    MatrixXd var(radiance.rows(), radiance.cols());
    for (int ch = 0; ch < channels_; ++ch)
      for (Index k = 0; k < radiance.rows(); ++k) var(k, ch) = variance(radiance(k, ch), relative, ch) / divisor;
    return var;
  };
  const double scale = 1 - projector_.black_level;
  if (phase_ == 0) {
    // Noise model from the repeated frames (as dual photography), then the floodlit root.
    const int k = options_.black_frames;
    VectorXd mean = VectorXd::Zero(r[0].size());
    for (int i = 0; i < k; ++i) mean += r[std::size_t(i)];
    mean /= double(k);
    black_ = tree_order(mean);
    for (int ch = 0; ch < channels_; ++ch) {
      double spread = 0;  // the black frames' sample variance: read noise
      for (int i = 0; i < k; ++i) spread += (r[std::size_t(i)] - mean).segment(ch * n, n).squaredNorm();
      noise_a_(ch) = spread / (double(k - 1) * double(n));
      const auto f0 = r[std::size_t(k)].segment(ch * n, n), f1 = r[std::size_t(k + 1)].segment(ch * n, n);
      const VectorXd var = (f0 - f1).array().square() / 2.0;
      const VectorXd signal = (0.5 * (f0 + f1)).cwiseMax(0.0);
      noise_b_(ch) = signal.squaredNorm() > 0
                         ? std::max(0.0, (var.array() - noise_a_(ch)).matrix().dot(signal) / signal.squaredNorm())
                         : 0.0;
    }
    const MatrixXd full = tree_order(0.5 * (r[std::size_t(k)] + r[std::size_t(k + 1)]));
    Candidate root{h_->root(), h_->root(), (full - black_) / scale, {}, {}, {}};
    root.col_var = variances(full, 1, 2);
    root.row = root.col;
    flood_ = root.col;
    root.row_var = root.col_var;
    candidates_ = {std::move(root)};
    stats_.patterns_per_level.push_back(std::size_t(k + 2));
    stats_.blocks_per_level.push_back(1);
    sym_.nodes_in_parallel.push_back(1);
    for (auto* v : {&sym_.accepted_per_level, &sym_.quiet_per_level, &sym_.dense_per_level, &sym_.low_rank_per_level,
                 &sym_.concentrated_per_level, &sym_.refined_per_level})
      v->push_back(0);
    sym_.symmetry_mismatch.push_back(-1);
    sym_.longest_exposure.push_back(1);
    lit_.clear();
    phase_ = 1;
    return;
  }
  // Residual images: known blocks subtracted; then the readings every candidate needs.
  const std::size_t batch = 32;
  for (std::size_t first = 0; first < r.size(); first += batch) {
    const std::size_t count = std::min(batch, r.size() - first);
    std::vector<MatrixXd> residual(count), var(count);
#pragma omp parallel for schedule(dynamic, 1)
    for (std::size_t k = 0; k < count; ++k) {
      const MatrixXd y = tree_order(r[first + k]);
      residual[k] = (y - black_) / scale - known_response(lit_[first + k]);
      var[k] = variances(y, relative[first + k], 1);
    }
    for (std::size_t k = 0; k < count; ++k) {
      const auto& lit_parts = lit_parent_[first + k];
      for (const auto& [parent, s] : lit_parts)
        for (int q : reads_.at(s)) {
          Reading rd{residual[k].middleRows(h_->begin(q), h_->size(q)), var[k].middleRows(h_->begin(q), h_->size(q))};
          // Unresolved couplings lit with s (negligible by the schedule): their rank-1 predictions.
          for (int other : partners_.at(q)) {
            if (other == parent) continue;
            const auto lit_other = lit_parts.find(other);
            if (lit_other == lit_parts.end()) continue;
            const auto [col, row] = sums(q, other);
            const int part = lit_other->second;
            const Eigen::RowVectorXd totals = model_totals(q, other);
            for (int ch = 0; ch < channels_; ++ch) {
              const double total = totals(ch);  // 0 for a channel within its noise: nothing subtracted
              if (total > 0)
                rd.value.col(ch) -=
                    col->col(ch) * (row->col(ch).segment(h_->begin(part) - h_->begin(other), h_->size(part)).sum() / total);
            }
          }
          readings_[{s, q}] = std::move(rd);
        }
    }
  }
  for (auto* v : {&sym_.accepted_per_level, &sym_.quiet_per_level, &sym_.dense_per_level, &sym_.low_rank_per_level,
                 &sym_.concentrated_per_level, &sym_.refined_per_level})
    v->push_back(0);
  // Low-rank models waiting for this level: a model that predicts its grandchildren's sums
  // becomes the leaf, and its children (this level's candidates) are not evaluated.
  std::set<std::pair<int, int>> absorbed;
  for (const Pending& p : pending_) {
    Fit fit;
    for (const auto& key : p.children) add_fit(p.r, p.c, p.U, p.V, key.first, key.second, fit);
    if (!fit.passes(options_.eps, options_.noise_sigmas, options_.flood_share)) continue;
    add_leaf({p.r, p.c, false, p.U, p.V, {}});
    ++sym_.low_rank_per_level.back();
    absorbed.insert(p.children.begin(), p.children.end());
  }
  pending_.clear();
  std::vector<Candidate> next;
  std::vector<Totals> mismatch;
  for (const Candidate& c : candidates_)
    if (!absorbed.count({c.r, c.c})) evaluate(c, next, mismatch);
  candidates_ = std::move(next);
  readings_.clear();
  lit_.clear();
  lit_parent_.clear();
  // The share of these blocks' light on which the two directions disagree: a miscalibrated
  // gain moves every block, while a faint block's own noise (or a renderer's) weighs little.
  double differ = 0, light = 0;
  for (const Totals& t : mismatch) differ += std::fabs(t.col - t.row), light += 0.5 * (t.col + t.row);
  const double share = mismatch.empty() ? -1 : differ / light;
  sym_.symmetry_mismatch.push_back(share);
  sym_.longest_exposure.push_back(relative.empty() ? 1.0 : *std::max_element(relative.begin(), relative.end()));
  if (options_.symmetry_tolerance > 0 && !mismatch.empty() && share > options_.symmetry_tolerance)
    throw InputError(concat("symmetric photography: the rig is not symmetric: the column and row sums of ",
                            mismatch.size(), " blocks between the ", projector_.views > 1 ? "views" : "quadrants",
                            " give totals that differ by ",
                            100 * share, "% of their light (tolerance ", 100 * options_.symmetry_tolerance,
                            "%); calibrate each camera's gain to its projector's"));
  if (candidates_.empty()) phase_ = 2;
}

bool SymmetricPhotographyPlanner::own_sums_fit_better(double misfit, double measured, double predicted,
                                                      double dof) const {
  // E misfit = model error + measured + predicted: the model misses the true sums by the model
  // error + predicted, the sums themselves by `measured`; beyond chance (the test's allowance).
  return misfit > 2 * measured + (measured + predicted) * options_.noise_sigmas * std::sqrt(2.0 / dof);
}

Eigen::RowVectorXd SymmetricPhotographyPlanner::model_totals(const MatrixXd& col, const MatrixXd& col_var,
                                                             const MatrixXd& row, const MatrixXd& row_var) const {
  Eigen::RowVectorXd total(channels_);
  for (int ch = 0; ch < channels_; ++ch) {
    const double s = 0.5 * (col.col(ch).sum() + row.col(ch).sum());
    const double sigma = std::sqrt(std::max(col_var.col(ch).sum(), row_var.col(ch).sum()));
    total(ch) = s > options_.noise_sigmas * sigma && s > 0 ? s : 0;
  }
  return total;
}

/// a / s per channel, 0 where s is 0.
static Eigen::RowVectorXd share(const Eigen::RowVectorXd& a, const Eigen::RowVectorXd& s) {
  Eigen::RowVectorXd f(a.size());
  for (Index ch = 0; ch < a.size(); ++ch) f(ch) = s(ch) > 0 ? a(ch) / s(ch) : 0;
  return f;
}

SymmetricPhotographyPlanner::Leaf SymmetricPhotographyPlanner::rank_one(int r, int c, const MatrixXd& col,
                                                                        const MatrixXd& col_var, const MatrixXd& row,
                                                                        const MatrixXd& row_var) const {
  const Eigen::RowVectorXd s = model_totals(col, col_var, row, row_var);
  Leaf l{r, c, false, col, row, {}};
  for (int ch = 0; ch < channels_; ++ch) {
    if (s(ch) > 0) {
      l.V.col(ch) /= s(ch);
      continue;
    }
    // A channel whose total is within its noise (a colour block lit in one colour): the total,
    // spread as the sums spread it where they stand above their noise, else evenly.
    const double total = std::max(0.0, 0.5 * (col.col(ch).sum() + row.col(ch).sum()));
    l.U.col(ch) = total * shape(col.col(ch), col_var.col(ch));
    l.V.col(ch) = shape(row.col(ch), row_var.col(ch));
  }
  return l;
}

VectorXd SymmetricPhotographyPlanner::shape(const VectorXd& sums, const VectorXd& var) const {
  VectorXd v = sums.cwiseMax(0.0);
  const double sum = v.sum();
  if (!(sum > options_.noise_sigmas * std::sqrt(var.sum())) || !(sum > 0)) v.setConstant(1.0 / double(v.size()));
  else v /= sum;
  return v;
}

void SymmetricPhotographyPlanner::evaluate(const Candidate& cand, std::vector<Candidate>& next,
                                           std::vector<Totals>& mismatch) {
  const auto kr = h_->parts(cand.r), kc = h_->parts(cand.c);
  const Index r0 = h_->begin(cand.r), c0 = h_->begin(cand.c);
  // The block's rank-1 model, c r^T / s per channel (0 for a channel within its noise).
  const Eigen::RowVectorXd s = model_totals(cand.col, cand.col_var, cand.row, cand.row_var);
  // The children's measured sums against the rank-1 model's predictions, over every channel.
  double residual = 0, signal = 0, noise = 0, flood = 0, largest = 0;
  std::size_t dominant = 0;  // the child with the most light
  Index entries = 0;
  bool pixels = true;
  for (int q : kr) pixels &= h_->pixel(q);
  for (int q : kc) pixels &= h_->pixel(q);
  struct Sums {
    MatrixXd col, col_var, row, row_var;
    double misfit, measured, predicted;  // squared misfit of the model, noise of the sums, of the prediction
  };
  std::vector<Sums> sums(kr.size() * kc.size());
  for (std::size_t a = 0; a < kr.size(); ++a)
    for (std::size_t b = 0; b < kc.size(); ++b) {
      const Index ra = h_->begin(kr[a]) - r0, ma = h_->size(kr[a]), cb = h_->begin(kc[b]) - c0, nb = h_->size(kc[b]);
      const Reading& lc = reading(kc[b], cand.r);
      const Reading& lr = reading(kr[a], cand.c);
      Sums& t = sums[a * kc.size() + b];
      t.col = lc.value.middleRows(ra, ma);
      t.col_var = lc.var.middleRows(ra, ma);
      t.row = lr.value.middleRows(cb, nb);
      t.row_var = lr.var.middleRows(cb, nb);
      const Eigen::RowVectorXd fb = share(cand.row.middleRows(cb, nb).colwise().sum(), s),
                               fa = share(cand.col.middleRows(ra, ma).colwise().sum(), s);
      t.misfit = (t.col - cand.col.middleRows(ra, ma) * fb.asDiagonal()).squaredNorm() +
                 (t.row - cand.row.middleRows(cb, nb) * fa.asDiagonal()).squaredNorm();
      t.measured = t.col_var.sum() + t.row_var.sum();
      t.predicted = cand.col_var.middleRows(ra, ma).colwise().sum().dot(fb.cwiseAbs2()) +
                    cand.row_var.middleRows(cb, nb).colwise().sum().dot(fa.cwiseAbs2());
      residual += t.misfit;
      const double child = t.col.squaredNorm() + t.row.squaredNorm();
      signal += child;
      if (child > largest && (cand.r != cand.c || a <= b)) {
        largest = child;
        dominant = a * kc.size() + b;
      }
      flood += flood_.middleRows(h_->begin(kr[a]), ma).squaredNorm() * double(nb) +
               flood_.middleRows(h_->begin(kc[b]), nb).squaredNorm() * double(ma);
      noise += t.measured + t.predicted;
      entries += (ma + nb) * channels_;
    }
  const std::size_t level = std::size_t(stats_.level);
  const bool forced = options_.max_level >= 0 && stats_.level >= options_.max_level;
  const Fit fit{residual, signal, noise, flood / double(flood_.rows()), entries};
  // A block whose light lies in one child passes whatever that child holds (its predicted sums
  // are its measured ones): where the other children's light is within the allowance, the test
  // says nothing about the block, so the brightest child descends alone, and the others become
  // leaves of their measured totals.
  auto within = [&](double part) {
    return Fit{part, signal, noise, fit.flood, entries}.passes(options_.eps, options_.noise_sigmas, options_.flood_share);
  };
  // (Also a weak block, whose brightest child is itself within the allowance: its children's
  // measured totals then replace its rank-1 model, a finer one at no cost in patterns, and on
  // the 128 x 128 corner at eps 5% this took 316-340 patterns at 0.87% relighting error against
  // 340-360 at 1.1-1.2% when weak blocks were still accepted.)
  const bool vacuous = !pixels && within(signal - largest);
  if ((!vacuous && fit.passes(options_.eps, options_.noise_sigmas, options_.flood_share)) || forced) {
    ++sym_.accepted_per_level[level];
    const Leaf model = rank_one(cand.r, cand.c, cand.col, cand.col_var, cand.row, cand.row_var);
    // The children's sums were measured to test the model: where a child's sums differ from the
    // model's prediction by more than their own noise, that child's rank-1 model of its own sums
    // is the better estimate (its error on them is their noise alone), at no cost in patterns.
    std::vector<bool> own(sums.size(), false);
    bool any = false;
    if (options_.refine_leaves && !pixels)
      for (std::size_t a = 0; a < kr.size(); ++a)
        for (std::size_t b = cand.r == cand.c ? a : 0; b < kc.size(); ++b) {
          const Sums& t = sums[a * kc.size() + b];
          const double total = 0.5 * (t.col.sum() + t.row.sum());
          const double dof = double((t.col.rows() + t.row.rows()) * channels_);
          own[a * kc.size() + b] = total > options_.noise_sigmas * std::sqrt(t.measured) &&
                                   own_sums_fit_better(t.misfit, t.measured, t.predicted, dof);
          any |= own[a * kc.size() + b];
        }
    if (!any) {
      add_leaf(model);
      return;
    }
    ++sym_.refined_per_level[level];
    for (std::size_t a = 0; a < kr.size(); ++a)
      for (std::size_t b = cand.r == cand.c ? a : 0; b < kc.size(); ++b) {
        const Sums& t = sums[a * kc.size() + b];
        const Index ra = h_->begin(kr[a]) - r0, ma = h_->size(kr[a]), cb = h_->begin(kc[b]) - c0, nb = h_->size(kc[b]);
        if (own[a * kc.size() + b]) add_leaf(rank_one(kr[a], kc[b], t.col, t.col_var, t.row, t.row_var));
        else add_leaf({kr[a], kc[b], false, model.U.middleRows(ra, ma), model.V.middleRows(cb, nb), {}});
      }
    return;
  }
  if (pixels) {
    // Children are single pixels: the block itself, each entry seen from both sides.
    const Index m = h_->size(cand.r), n = h_->size(cand.c);
    MatrixXd M(m, n * channels_);
    for (std::size_t a = 0; a < kr.size(); ++a)
      for (std::size_t b = 0; b < kc.size(); ++b) {
        const Sums& t = sums[a * kc.size() + b];
        for (int ch = 0; ch < channels_; ++ch)
          M(h_->begin(kr[a]) - r0, ch * n + h_->begin(kc[b]) - c0) = 0.5 * (t.col(0, ch) + t.row(0, ch));
      }
    add_leaf({cand.r, cand.c, true, {}, {}, std::move(M)});
    ++sym_.dense_per_level[level];
    return;
  }
  // The low-rank variant (one channel): the model the children's sums determine, tested at the next level.
  Pending pending{cand.r, cand.c, {}, {}, {}};
  if (options_.max_rank > 1 && cand.r != cand.c && !vacuous) {
    MatrixXd Y(h_->size(cand.r), Index(kc.size())), Z(h_->size(cand.c), Index(kr.size())),
        W(Index(kr.size()), Index(kc.size()));
    for (std::size_t a = 0; a < kr.size(); ++a)
      for (std::size_t b = 0; b < kc.size(); ++b) {
        const Sums& t = sums[a * kc.size() + b];
        Y.col(Index(b)).segment(h_->begin(kr[a]) - r0, t.col.rows()) = t.col.col(0);
        Z.col(Index(a)).segment(h_->begin(kc[b]) - c0, t.row.rows()) = t.row.col(0);
        W(Index(a), Index(b)) = 0.5 * (t.col.sum() + t.row.sum());
      }
    const Eigen::JacobiSVD<MatrixXd> svd(W, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const VectorXd& sv = svd.singularValues();
    Index k = 0;  // W^+ truncated where W is ill-conditioned: noise there would be amplified
    while (k < std::min<Index>(sv.size(), options_.max_rank) && sv(k) > 1e-3 * sv(0)) ++k;
    pending.U = Y * svd.matrixV().leftCols(k) * sv.head(k).cwiseInverse().asDiagonal();
    pending.V = Z * svd.matrixU().leftCols(k);
  }
  if (vacuous) ++sym_.concentrated_per_level[level];
  const std::size_t before = next.size();
  for (std::size_t a = 0; a < kr.size(); ++a)
    for (std::size_t b = cand.r == cand.c ? a : 0; b < kc.size(); ++b) {
      Sums& t = sums[a * kc.size() + b];
      const Index ra = h_->begin(kr[a]) - r0, cb = h_->begin(kc[b]) - c0;
      add_child(kr[a], kc[b], std::move(t.col), std::move(t.col_var), std::move(t.row), std::move(t.row_var),
                cand.col.middleRows(ra, h_->size(kr[a])), cand.col_var.middleRows(ra, h_->size(kr[a])),
                cand.row.middleRows(cb, h_->size(kc[b])), cand.row_var.middleRows(cb, h_->size(kc[b])),
                vacuous && a * kc.size() + b != dominant, next, mismatch);
    }
  // Only when every child is a candidate (none a leaf already), so the model can replace them.
  if (pending.U.cols() > 1 && next.size() - before == kr.size() * kc.size()) {
    for (std::size_t i = before; i < next.size(); ++i) pending.children.emplace_back(next[i].r, next[i].c);
    pending_.push_back(std::move(pending));
  }
}

bool SymmetricPhotographyPlanner::Fit::passes(double eps, double sigmas, double flood_share) const {
  // Misfit within eps of the signal (and of its share of the flood), beyond the noise's expected
  // part (chi-square with `entries` degrees of freedom: mean noise, deviation noise sqrt(2 / entries)).
  return residual <= eps * eps * (signal + flood_share * flood) +
                         noise * (1 + sigmas * std::sqrt(2.0 / double(std::max<Index>(entries, 1))));
}

void SymmetricPhotographyPlanner::add_fit(int r, int c, const MatrixXd& U, const MatrixXd& V, int r2, int c2,
                                          Fit& fit) const {
  // The low-rank variant measures one channel (checked in the constructor).
  const auto kr = h_->parts(r2), kc = h_->parts(c2);
  for (int a : kr)
    for (int b : kc) {
      const Index ra = h_->begin(a), ma = h_->size(a), cb = h_->begin(b), nb = h_->size(b);
      const Reading& lc = reading(b, r2);
      const Reading& lr = reading(a, c2);
      const auto col = lc.value.col(0).segment(ra - h_->begin(r2), ma), row = lr.value.col(0).segment(cb - h_->begin(c2), nb);
      const auto Ua = U.middleRows(ra - h_->begin(r), ma), Vb = V.middleRows(cb - h_->begin(c), nb);
      fit.residual += (col - Ua * Vb.colwise().sum().transpose()).squaredNorm() +
                      (row - Vb * Ua.colwise().sum().transpose()).squaredNorm();
      fit.signal += col.squaredNorm() + row.squaredNorm();
      fit.flood += (flood_.middleRows(ra, ma).squaredNorm() * double(nb) + flood_.middleRows(cb, nb).squaredNorm() * double(ma)) /
                   double(flood_.rows());
      // The model's own noise is about that of the sums it came from: count the measured noise twice.
      fit.noise += 2 * (lc.var.col(0).segment(ra - h_->begin(r2), ma).sum() + lr.var.col(0).segment(cb - h_->begin(c2), nb).sum());
      fit.entries += ma + nb;
    }
}

void SymmetricPhotographyPlanner::add_child(int r, int c, MatrixXd col, MatrixXd col_var, MatrixXd row, MatrixXd row_var,
                                            MatrixXd shape_col, MatrixXd shape_col_var, MatrixXd shape_row,
                                            MatrixXd shape_row_var, bool quiet,
                                            std::vector<Candidate>& next, std::vector<Totals>& mismatch) {
  if (r > c) {  // canonical orientation: the transpose swaps the roles of the sums
    std::swap(r, c);
    std::swap(col, row);
    std::swap(col_var, row_var);
    std::swap(shape_col, shape_row);
    std::swap(shape_col_var, shape_row_var);
  }
  const std::size_t level = std::size_t(stats_.level);
  // Over every channel: one decision for the block.
  const double sc = col.sum(), sr = row.sum(), sigma = std::sqrt(std::max(col_var.sum(), row_var.sum()));
  // The root's children (quadrants, or the views of a multi-view rig) come from images with
  // nothing subtracted: where their totals are far above the noise (100 sigma moves them by 1%),
  // the two totals' mismatch measures the calibration itself, channel by channel (a gain that
  // differs in one channel must not hide behind the others).
  if (level == 1 && r != c)
    for (int ch = 0; ch < channels_; ++ch) {
      const double c_total = col.col(ch).sum(), r_total = row.col(ch).sum(),
                   s = std::sqrt(std::max(col_var.col(ch).sum(), row_var.col(ch).sum()));
      if (c_total > 100 * s && r_total > 100 * s) mismatch.push_back({c_total, r_total});
    }
  if (h_->pixel(r) && h_->pixel(c)) {
    add_leaf({r, c, true, {}, {}, 0.5 * (col + row)});  // 1 x channels
    ++sym_.dense_per_level[level];
    return;
  }
  if (quiet || 0.5 * (sc + sr) <= options_.noise_sigmas * sigma) {
    // Below the noise: not zero (the light of many such blocks adds up), but the measured total
    // spread as the parent's model spreads it where its sums stand above their noise, else evenly.
    // The block's own sums where they differ from that spread by more than their noise: a quiet
    // block beside a concentrated one is quiet only next to its bright sibling, and the parent's
    // sums over its pixels hold that sibling's light.
    Leaf l{r, c, false, MatrixXd::Zero(h_->size(r), channels_), MatrixXd::Zero(h_->size(c), channels_), {}};
    bool lit = false;
    for (int ch = 0; ch < channels_; ++ch) {
      const double total = std::max(0.0, 0.5 * (col.col(ch).sum() + row.col(ch).sum()));
      if (!(total > 0)) continue;
      lit = true;
      auto spread = [&](const VectorXd& parent, const VectorXd& parent_var, const VectorXd& own, const VectorXd& own_var) {
        VectorXd v = shape(parent, parent_var);
        if (!options_.refine_leaves || !(total > options_.noise_sigmas * std::sqrt(own_var.sum()))) return v;
        const double noise = own_var.sum();
        if (own_sums_fit_better((own - total * v).squaredNorm(), noise, 0, double(own.size()))) v = shape(own, own_var);
        return v;
      };
      l.U.col(ch) = total * spread(shape_col.col(ch), shape_col_var.col(ch), col.col(ch), col_var.col(ch));
      l.V.col(ch) = spread(shape_row.col(ch), shape_row_var.col(ch), row.col(ch), row_var.col(ch));
    }
    if (!lit) l.U.resize(h_->size(r), 0), l.V.resize(h_->size(c), 0);  // a zero block
    add_leaf(std::move(l));
    ++sym_.quiet_per_level[level];
    return;
  }
  next.push_back({r, c, std::move(col), std::move(col_var), std::move(row), std::move(row_var)});
}

HMatrix SymmetricPhotographyPlanner::hmatrix() const {
  HMatrixOptions recorded;  // what the acquired matrix stands for: blocks to the planner's eps
  recorded.eps = options_.eps;
  recorded.max_rank = options_.max_rank;
  // A colour transport's rows are its channels' planes: the pixel tree once per channel.
  std::vector<int> plane_root;
  const ClusterTree rows = channels_ == 1 ? h_->tree : internal::stack_planes(h_->tree, channels_, plane_root);
  if (channels_ == 1) plane_root = {0};
  HMatrix H(rows, h_->tree, recorded);
  std::vector<HBlock> blocks;
  // Blocks below the tree's leaves are summed into the dense block of their tree-leaf ancestors.
  std::map<std::tuple<int, int, int>, MatrixXd> merged;  // (channel, row node, column node)
  auto add = [&](int ch, int r, int c, const MatrixXd* U, const MatrixXd* V, const MatrixXd* M) {
    const int tr = h_->in_tree(r), tc = h_->in_tree(c);
    if (tr == r && tc == c) {
      HBlock b;
      b.row_node = plane_root[std::size_t(ch)] + h_->tree_node[std::size_t(r)];
      b.col_node = h_->tree_node[std::size_t(c)];
      b.low_rank = M == nullptr;
      if (M) b.dense = *M;
      else b.lr = {*U, *V};
      blocks.push_back(std::move(b));
      return;
    }
    auto [it, fresh] = merged.try_emplace({ch, tr, tc});
    if (fresh) it->second = MatrixXd::Zero(h_->size(tr), h_->size(tc));
    auto target = it->second.block(h_->begin(r) - h_->begin(tr), h_->begin(c) - h_->begin(tc), h_->size(r), h_->size(c));
    if (M) target += *M;
    else if (U->cols() > 0) target.noalias() += *U * V->transpose();
  };
  auto both = [&](const Leaf& l) {
    const Index n = h_->size(l.c), k = l.U.cols() / channels_;
    for (int ch = 0; ch < channels_; ++ch) {
      if (l.dense) {
        const MatrixXd M = l.M.middleCols(ch * n, n);
        add(ch, l.r, l.c, nullptr, nullptr, &M);
        if (l.r != l.c) {
          const MatrixXd Mt = M.transpose();
          add(ch, l.c, l.r, nullptr, nullptr, &Mt);
        }
      } else {
        const MatrixXd U = l.U.middleCols(ch * k, k), V = l.V.middleCols(ch * k, k);
        add(ch, l.r, l.c, &U, &V, nullptr);
        if (l.r != l.c) add(ch, l.c, l.r, &V, &U, nullptr);
      }
    }
  };
  for (const Leaf& l : leaves_) both(l);
  // Blocks still unresolved (a run not yet done) enter with their rank-1 models.
  for (const Candidate& c : candidates_) both(rank_one(c.r, c.c, c.col, c.col_var, c.row, c.row_var));
  for (auto& [key, M] : merged) {
    HBlock b;
    b.row_node = plane_root[std::size_t(std::get<0>(key))] + h_->tree_node[std::size_t(std::get<1>(key))];
    b.col_node = h_->tree_node[std::size_t(std::get<2>(key))];
    b.dense = std::move(M);
    blocks.push_back(std::move(b));
  }
  H.set_leaves(std::move(blocks));
  return H;
}

}  // namespace aptk::acquisition
