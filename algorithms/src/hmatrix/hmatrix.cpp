#include "aptk/algorithms/hmatrix/hmatrix.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include <Eigen/SVD>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"
#include "aptk/core/parallel.h"
#include "aptk/core/plot.h"
#include "aptk/core/rng.h"
#include "block_picture.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string_view to_string(Admissibility a) noexcept { return a == Admissibility::Weak ? "weak" : "standard"; }

std::string_view to_string(LowRankMethod m) noexcept {
  switch (m) {
    case LowRankMethod::AcaPlus: return "aca+";
    case LowRankMethod::Aca: return "aca";
    case LowRankMethod::Svd: return "svd";
    case LowRankMethod::Randomized: return "randomized";
  }
  return "?";
}

Admissibility parse_admissibility(std::string_view s) {
  if (s == "standard") return Admissibility::Standard;
  if (s == "weak") return Admissibility::Weak;
  throw InputError(concat("admissibility '", s, "' is unknown; expected standard or weak"));
}

LowRankMethod parse_low_rank_method(std::string_view s) {
  for (LowRankMethod m : {LowRankMethod::AcaPlus, LowRankMethod::Aca, LowRankMethod::Svd, LowRankMethod::Randomized})
    if (to_string(m) == s) return m;
  throw InputError(concat("low-rank method '", s, "' is unknown; expected aca+, aca, svd or randomized"));
}

void HMatrixOptions::validate() const {
  if (!(eps > 0 && eps < 1)) throw InputError(concat("HMatrixOptions::eps = ", eps, ": must be in (0, 1)"));
  if (!(eta > 0) || !std::isfinite(eta)) throw InputError(concat("HMatrixOptions::eta = ", eta, ": must be a finite number > 0"));
  if (max_rank < 0) throw InputError(concat("HMatrixOptions::max_rank = ", max_rank, ": must be >= 0"));
}

OptionValues HMatrixOptions::describe() const {
  return {{"eps", concat(eps)},
          {"eta", concat(eta)},
          {"admissibility", std::string(to_string(admissibility))},
          {"method", std::string(to_string(method))},
          {"max_rank", std::to_string(max_rank)},
          {"coarsen", coarsen ? "true" : "false"},
          {"seed", std::to_string(seed)},
          {"threads", std::to_string(threads)}};
}

void EntryOracle::row(Index i, const std::vector<Index>& cols, VectorXd& out) const {
  out.resize(Index(cols.size()));
  for (std::size_t k = 0; k < cols.size(); ++k) out(Index(k)) = entry_(i, cols[k]);
}

void EntryOracle::column(Index j, const std::vector<Index>& rows, VectorXd& out) const {
  out.resize(Index(rows.size()));
  for (std::size_t k = 0; k < rows.size(); ++k) out(Index(k)) = entry_(rows[k], j);
}

ClusterTree cluster_points(const MatrixXd& points, int leaf_size) {
  ClusterTreeOptions o;
  o.leaf_size = leaf_size;
  return ClusterTree(points, o);
}

HMatrix::HMatrix(ClusterTree rows, ClusterTree cols, HMatrixOptions recorded)
    : options_(std::move(recorded)), rows_(std::move(rows)), cols_(std::move(cols)) {
  options_.progress = nullptr;
  summary_.method = "hmatrix";
  summary_.options = options_.describe();
  index_blocks();
}

void HMatrix::set_leaf(int row_node, int col_node, LowRank block) {
  const Index m = rows_.node(row_node).size(), n = cols_.node(col_node).size();
  if (block.U.rows() != m || block.V.rows() != n || block.U.cols() != block.V.cols())
    throw InputError(concat("low-rank leaf of ", block.U.rows(), "x", block.U.cols(), " and ", block.V.rows(), "x",
                            block.V.cols(), " factors for a ", m, "x", n, " block"));
  HBlock b;
  b.row_node = row_node;
  b.col_node = col_node;
  b.low_rank = true;
  b.lr = std::move(block);
  blocks_.push_back(std::move(b));
  index_blocks();
}

void HMatrix::set_leaf(int row_node, int col_node, MatrixXd dense) {
  const Index m = rows_.node(row_node).size(), n = cols_.node(col_node).size();
  if (dense.rows() != m || dense.cols() != n)
    throw InputError(concat("dense leaf of ", dense.rows(), "x", dense.cols(), " for a ", m, "x", n, " block"));
  HBlock b;
  b.row_node = row_node;
  b.col_node = col_node;
  b.dense = std::move(dense);
  blocks_.push_back(std::move(b));
  index_blocks();
}

void HMatrix::set_leaves(std::vector<HBlock> leaves) {
  for (const HBlock& b : leaves) {
    if (b.row_node < 0 || b.row_node >= int(rows_.nodes().size()) || b.col_node < 0 ||
        b.col_node >= int(cols_.nodes().size()))
      throw InputError(concat("H-matrix leaf at nodes (", b.row_node, ", ", b.col_node, ") outside the trees"));
    const Index m = rows_.node(b.row_node).size(), n = cols_.node(b.col_node).size();
    const bool ok = b.low_rank ? b.lr.U.rows() == m && b.lr.V.rows() == n && b.lr.U.cols() == b.lr.V.cols()
                               : b.dense.rows() == m && b.dense.cols() == n;
    if (!ok) throw InputError(concat("H-matrix leaf with data of the wrong size for a ", m, "x", n, " block"));
  }
  blocks_.reserve(blocks_.size() + leaves.size());
  for (HBlock& b : leaves) blocks_.push_back(std::move(b));
  index_blocks();
}

HMatrix HMatrix::row_slice(int row_node) const {
  std::vector<int> new_id;
  HMatrix S(rows_.subtree(row_node, &new_id), cols_, options_);
  const ClusterNode& top = rows_.node(row_node);
  std::vector<HBlock> leaves;
  for (const HBlock& b : blocks_) {
    const ClusterNode& r = rows_.node(b.row_node);
    if (r.end <= top.begin || r.begin >= top.end) continue;  // rows outside the slice
    if (new_id[std::size_t(b.row_node)] < 0)
      throw InputError(concat("H-matrix row slice: the leaf at nodes (", b.row_node, ", ", b.col_node, ") spans rows [", r.begin,
                              ", ", r.end, ") beyond node ", row_node, "'s [", top.begin, ", ", top.end, ")"));
    HBlock c = b;
    c.row_node = new_id[std::size_t(b.row_node)];
    leaves.push_back(std::move(c));
  }
  S.set_leaves(std::move(leaves));
  S.summary_ = summary_;
  return S;
}

void HMatrix::index_blocks() {
  auto build = [&](const ClusterTree& t, bool by_rows) {
    std::vector<std::vector<int>> lists(t.leaves().size());
    std::vector<Index> begins;
    for (int leaf : t.leaves()) begins.push_back(t.node(leaf).begin);
    for (std::size_t b = 0; b < blocks_.size(); ++b) {
      const ClusterNode& nd = t.node(by_rows ? blocks_[b].row_node : blocks_[b].col_node);
      auto it = std::lower_bound(begins.begin(), begins.end(), nd.begin);
      for (std::size_t k = std::size_t(it - begins.begin()); k < begins.size() && begins[k] < nd.end; ++k)
        lists[k].push_back(int(b));
    }
    return lists;
  };
  row_leaf_blocks_ = build(rows_, true);
  col_leaf_blocks_ = build(cols_, false);
  row_plan_ = make_plan(false);
  col_plan_ = make_plan(true);
}

void HMatrix::check_partition() const {
  // Every row leaf's blocks must cover the columns exactly once.
  for (std::size_t k = 0; k < row_leaf_blocks_.size(); ++k) {
    std::vector<std::pair<Index, Index>> ranges;
    for (int b : row_leaf_blocks_[k]) {
      const ClusterNode& c = cols_.node(blocks_[std::size_t(b)].col_node);
      ranges.push_back({c.begin, c.end});
    }
    std::sort(ranges.begin(), ranges.end());
    Index at = 0;
    for (const auto& [b, e] : ranges) {
      if (b != at)
        throw InputError(concat("H-matrix: the leaves over rows [", rows_.node(rows_.leaves()[k]).begin, ", ",
                                rows_.node(rows_.leaves()[k]).end, ") ", b < at ? "overlap" : "leave a gap",
                                " at column ", std::min(b, at)));
      at = e;
    }
    if (at != cols())
      throw InputError(concat("H-matrix: the leaves over a row cluster stop at column ", at, " of ", cols()));
  }
}

VectorXd HMatrix::apply(const VectorXd& x) const { return multiply(x, false); }
MatrixXd HMatrix::apply(const MatrixXd& X) const { return multiply(X, false); }
VectorXd HMatrix::apply_transpose(const VectorXd& x) const { return multiply(x, true); }
MatrixXd HMatrix::apply_transpose(const MatrixXd& X) const { return multiply(X, true); }
void HMatrix::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const { Y = multiply(X, false); }
void HMatrix::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const { Y = multiply(X, true); }

std::optional<double> HMatrix::squared_norm() const {
  const double f = frobenius_norm();
  return f * f;
}

std::string HMatrix::describe() const {
  return concat("H-matrix ", rows(), " x ", cols(), ", ", blocks_.size(), " blocks, ", storage(), " numbers stored");
}

double HMatrix::entry(Index i, Index j) const {
  if (i < 0 || i >= rows() || j < 0 || j >= cols())
    throw InputError(concat("entry (", i, ", ", j, ") outside the ", rows(), "x", cols(), " H-matrix"));
  const Index pi = rows_.iperm()[std::size_t(i)], pj = cols_.iperm()[std::size_t(j)];
  const auto& leaves = rows_.leaves();
  const auto it = std::upper_bound(leaves.begin(), leaves.end(), pi,
                                   [&](Index v, int leaf) { return v < rows_.node(leaf).begin; });
  const std::size_t k = std::size_t(it - leaves.begin()) - 1;
  for (int bi : row_leaf_blocks_[k]) {
    const HBlock& b = blocks_[std::size_t(bi)];
    const ClusterNode& c = cols_.node(b.col_node);
    if (pj < c.begin || pj >= c.end) continue;
    const Index ri = pi - rows_.node(b.row_node).begin, ci = pj - c.begin;
    return b.low_rank ? b.lr.U.row(ri).dot(b.lr.V.row(ci)) : b.dense(ri, ci);
  }
  return 0.0;  // not covered by any leaf (an incomplete matrix)
}

VectorXd HMatrix::row(Index i) const {
  VectorXd e = VectorXd::Zero(rows());
  e(i) = 1;
  return apply_transpose(e);
}

VectorXd HMatrix::column(Index j) const {
  VectorXd e = VectorXd::Zero(cols());
  e(j) = 1;
  return apply(e);
}

MatrixXd HMatrix::to_dense() const {
  MatrixXd A = MatrixXd::Zero(rows(), cols());
  for (const HBlock& b : blocks_) {
    const ClusterNode& r = rows_.node(b.row_node);
    const ClusterNode& c = cols_.node(b.col_node);
    const MatrixXd D = b.low_rank ? b.lr.dense() : b.dense;
    for (Index i = 0; i < r.size(); ++i)
      for (Index j = 0; j < c.size(); ++j)
        A(rows_.perm()[std::size_t(r.begin + i)], cols_.perm()[std::size_t(c.begin + j)]) = D(i, j);
  }
  return A;
}

double HMatrix::frobenius_norm() const {
  double s = 0;
  for (const HBlock& b : blocks_)
    s += b.low_rank ? ((b.lr.U.transpose() * b.lr.U).array() * (b.lr.V.transpose() * b.lr.V).array()).sum()
                    : b.dense.squaredNorm();
  return std::sqrt(std::max(0.0, s));
}

void HMatrix::add_low_rank(const MatrixXd& U, const MatrixXd& V, double eps) {
  if (U.rows() != rows() || V.rows() != cols() || U.cols() != V.cols())
    throw InputError(concat("low-rank update of ", U.rows(), "x", U.cols(), " and ", V.rows(), "x", V.cols(),
                            " factors for a ", rows(), "x", cols(), " H-matrix"));
  FirstError errors;
#pragma omp parallel for schedule(dynamic)
  for (std::size_t k = 0; k < blocks_.size(); ++k) errors.run([&] {
    HBlock& b = blocks_[k];
    const ClusterNode& r = rows_.node(b.row_node);
    const ClusterNode& c = cols_.node(b.col_node);
    MatrixXd Ub(r.size(), U.cols()), Vb(c.size(), V.cols());
    for (Index i = 0; i < r.size(); ++i) Ub.row(i) = U.row(rows_.perm()[std::size_t(r.begin + i)]);
    for (Index j = 0; j < c.size(); ++j) Vb.row(j) = V.row(cols_.perm()[std::size_t(c.begin + j)]);
    if (!b.low_rank) {
      b.dense.noalias() += Ub * Vb.transpose();
      return;
    }
    LowRank joint{MatrixXd(r.size(), b.lr.rank() + U.cols()), MatrixXd(c.size(), b.lr.rank() + V.cols())};
    joint.U << b.lr.U, Ub;
    joint.V << b.lr.V, Vb;
    b.lr = recompress(std::move(joint), eps);
    if (b.lr.rank() * (r.size() + c.size()) >= r.size() * c.size()) {
      b.dense = b.lr.dense();
      b.low_rank = false;
      b.lr = {};
    }
  });
  errors.rethrow();
  index_blocks();  // ranks changed: the product plans' buffer offsets with them
}

ErrorEstimate HMatrix::error_against(const MatrixXd& A) const {
  if (A.rows() != rows() || A.cols() != cols())
    throw InputError(concat("reference of ", A.rows(), "x", A.cols(), " for a ", rows(), "x", cols(), " H-matrix"));
  const MatrixXd D = to_dense();
  ErrorEstimate e;
  e.samples = std::size_t(A.size());
  e.relative_frobenius = (D - A).norm() / std::max(1e-300, A.norm());
  e.max_abs = (D - A).cwiseAbs().maxCoeff();
  return e;
}

ErrorEstimate HMatrix::error_against(const EntryOracle& A, std::size_t samples, std::uint64_t seed) const {
  Rng rng(seed);
  double d2 = 0, a2 = 0;
  ErrorEstimate e;
  for (std::size_t s = 0; s < samples; ++s) {
    const Index i = Index(rng.index(std::uint64_t(rows()))), j = Index(rng.index(std::uint64_t(cols())));
    const double a = A.entry(i, j), h = entry(i, j);
    d2 += (a - h) * (a - h);
    a2 += a * a;
    e.max_abs = std::max(e.max_abs, std::fabs(a - h));
  }
  e.samples = samples;
  e.relative_frobenius = a2 > 0 ? std::sqrt(d2 / a2) : std::sqrt(d2);
  return e;
}

std::size_t HMatrix::storage() const {
  std::size_t s = 0;
  for (const HBlock& b : blocks_) s += b.storage();
  return s;
}

HMatrixStats HMatrix::stats() const {
  HMatrixStats s;
  s.rows = rows();
  s.cols = cols();
  s.storage = storage();
  s.compression = s.storage ? double(rows()) * double(cols()) / double(s.storage) : 0;
  double ranks = 0;
  for (const HBlock& b : blocks_) {
    const int level = rows_.node(b.row_node).level;
    if (std::size_t(level) >= s.blocks_per_level.size()) s.blocks_per_level.resize(std::size_t(level) + 1, 0);
    ++s.blocks_per_level[std::size_t(level)];
    if (b.low_rank) {
      ++s.low_rank_blocks;
      const Index k = b.lr.rank();
      s.max_rank = std::max(s.max_rank, k);
      ranks += double(k);
      if (std::size_t(k) >= s.rank_histogram.size()) s.rank_histogram.resize(std::size_t(k) + 1, 0);
      ++s.rank_histogram[std::size_t(k)];
    } else {
      ++s.dense_blocks;
    }
  }
  s.mean_rank = s.low_rank_blocks ? ranks / double(s.low_rank_blocks) : 0;
  return s;
}

std::string HMatrixStats::report() const {
  std::ostringstream os;
  os << rows << " x " << cols << " H-matrix: " << low_rank_blocks << " low-rank and " << dense_blocks
     << " dense blocks, " << storage << " numbers (" << double(storage) * 8 / (1 << 20) << " MiB), compression "
     << compression << "x, rank mean " << mean_rank << ", max " << max_rank << "\n  blocks per level:";
  for (std::size_t l = 0; l < blocks_per_level.size(); ++l) os << " " << l << ":" << blocks_per_level[l];
  os << "\n  rank histogram:";
  for (std::size_t k = 0; k < rank_histogram.size(); ++k)
    if (rank_histogram[k]) os << " " << k << ":" << rank_histogram[k];
  return os.str();
}

Image HMatrix::picture(int size) const {
  std::vector<detail::PictureBlock> blocks;
  blocks.reserve(blocks_.size());
  for (const HBlock& b : blocks_)
    blocks.push_back({b.row_node, b.col_node, b.low_rank, double(b.low_rank ? b.lr.rank() : 0),
                      b.low_rank ? std::to_string(b.lr.rank()) : std::string()});
  return detail::block_picture(rows_, cols_, blocks, size);
}

}  // namespace aptk
