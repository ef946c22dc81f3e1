// H²-matrices from H-matrices by algebraic compression, and their products (see h2matrix.h).
#include "aptk/algorithms/hmatrix/h2matrix.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include "../lapack.h"
#include "aptk/core/error.h"
#include "block_picture.h"
#include "aptk/algorithms/factorization.h"
#include "aptk/core/parallel.h"
#include "aptk/core/progress.h"
#include "aptk/core/rng.h"
#include "product_kernels.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void H2Options::validate() const {
  if (!(eps >= 1e-7 && eps < 1))
    throw InputError(concat("H2Options::eps = ", eps, ": must be in [1e-7, 1) (the bases come from Gram matrices, whose "
                            "rounding would exceed a smaller budget)"));
}

OptionValues H2Options::describe() const { return {{"eps", concat(eps)}, {"threads", std::to_string(threads)}}; }

std::size_t ClusterBasis::storage() const {
  std::size_t s = 0;
  for (const MatrixXd& q : leaf) s += std::size_t(q.size());
  for (const MatrixXd& e : transfer) s += std::size_t(e.size());
  return s;
}

MatrixXd ClusterBasis::expanded(const ClusterTree& tree, int node) const {
  const ClusterNode& nd = tree.node(node);
  if (nd.leaf()) return leaf[std::size_t(node)];
  MatrixXd Q(nd.size(), rank[std::size_t(node)]);
  if (Q.cols() == 0) return Q;
  for (int c : {nd.left, nd.right}) {
    const ClusterNode& cn = tree.node(c);
    Q.middleRows(cn.begin - nd.begin, cn.size()) = expanded(tree, c) * transfer[std::size_t(c)];
  }
  return Q;
}

namespace {

/// A tree's nodes from its structure alone (files do not promise children after parents or
/// consistent levels): preorder, and each node's depth below the root.
struct TreeOrder {
  std::vector<int> preorder, depth;
  int levels = 0;  ///< deepest depth + 1
};

TreeOrder tree_order(const ClusterTree& tree) {
  TreeOrder o;
  o.depth.assign(tree.nodes().size(), 0);
  std::vector<int> stack{tree.root()};
  while (!stack.empty()) {
    const int t = stack.back();
    stack.pop_back();
    o.preorder.push_back(t);
    o.levels = std::max(o.levels, o.depth[std::size_t(t)] + 1);
    const ClusterNode& nd = tree.node(t);
    if (nd.leaf()) continue;
    for (int c : {nd.right, nd.left}) {
      o.depth[std::size_t(c)] = o.depth[std::size_t(t)] + 1;
      stack.push_back(c);
    }
  }
  return o;
}

/// R^T of a QR factorization F = Q R (k x min(k, rows)): U R_V^T has the Gram matrix of the
/// block U V^T, so it weights U's columns by what the block carries without a copy of U.
MatrixXd triangular_weight(const MatrixXd& F) {
  const Index k = F.cols(), r = std::min(k, F.rows());
  if (k == 0) return MatrixXd(0, 0);
  MatrixXd copy = F;
  const Eigen::HouseholderQR<Eigen::Ref<MatrixXd>> qr(copy);
  return MatrixXd(qr.matrixQR().topRows(r).triangularView<Eigen::Upper>()).transpose();
}

/// The nested basis of one tree, built bottom up: for rows, each low-rank block U V^T enters
/// as U weighted by R_V^T; for columns, as V weighted by R_U^T.
class BasisBuilder {
 public:
  BasisBuilder(const ClusterTree& tree, const std::vector<int>& block_node, const std::vector<const MatrixXd*>& factor,
               const std::vector<const MatrixXd*>& weight, double budget)
      : tree_(tree), order_(tree_order(tree)), node_(block_node), factor_(factor), weight_(weight),
        budget_(budget_per_index(budget)) {
    const std::size_t N = tree.nodes().size();
    own_.resize(N);
    for (std::size_t b = 0; b < block_node.size(); ++b)
      if (factor[b]->cols() > 0) own_[std::size_t(block_node[b])].push_back(int(b));
    basis_.rank.assign(N, 0);
    basis_.leaf.resize(N);
    basis_.transfer.resize(N);
    basis_.parent = tree.parents();
    projected_.resize(block_node.size());
    spectrum_.resize(N);
    dropped_.assign(N, 0.0);
  }

  /// Builds every basis; then projected(b) = Q_t^T F_b for each block b of node t. With a
  /// threshold < 0 each node discards at most its share of the budget; with one >= 0, every
  /// eigenvalue up to it.
  void run(double threshold) {
    threshold_ = threshold;
    std::vector<int> path;
#pragma omp parallel
#pragma omp single
    build(tree_.root(), path);
  }
  /// The threshold whose discarded eigenvalues, in the spectra of the last run, sum to at most `total`.
  double threshold_for(double total) const {
    std::vector<double> all;
    for (const VectorXd& v : spectrum_) all.insert(all.end(), v.data(), v.data() + v.size());
    std::sort(all.begin(), all.end());
    double sum = 0, theta = 0;
    for (double l : all) {
      if (sum + l > total) break;
      sum += l;
      theta = l;
    }
    return theta;
  }
  double dropped() const { return std::accumulate(dropped_.begin(), dropped_.end(), 0.0); }
  ClusterBasis& basis() { return basis_; }
  const MatrixXd& projected(std::size_t b) const { return projected_[b]; }

 private:
  /// Builds the basis of t (whose ancestors' blocks are `path`) and returns, for each block of
  /// `path`, its factor restricted to t in t's basis: C_b = Q_t^T X_b|_t.
  std::vector<MatrixXd> build(int t, std::vector<int> path) {
    const ClusterNode& nd = tree_.node(t);
    const std::size_t inherited = path.size();
    for (int b : own_[std::size_t(t)]) path.push_back(b);
    Index width = 0;
    for (int b : path) width += weight_[std::size_t(b)]->cols();
    // The total matrix of t, each block's columns weighted by its singular values, in the
    // coordinates the children's bases give (at a leaf: t's own rows).
    MatrixXd M;
    std::vector<MatrixXd> stacked;  // non-leaf: each block's [C_left; C_right], unweighted
    Index children_rank = 0, k1 = 0;
    if (nd.leaf()) {
      M.resize(nd.size(), width);
      Index c = 0;
      for (int b : path) {
        const MatrixXd& X = *factor_[std::size_t(b)];
        const Index off = nd.begin - tree_.node(node_[std::size_t(b)]).begin;
        const MatrixXd& w = *weight_[std::size_t(b)];
        M.middleCols(c, w.cols()).noalias() = X.middleRows(off, nd.size()) * w;
        c += w.cols();
      }
    } else {
      std::vector<MatrixXd> left, right;
      const bool spawn = order_.depth[std::size_t(t)] < 6;  // tasks for the top of the tree only
#pragma omp task shared(left, path) if (spawn)
      left = build(nd.left, path);
#pragma omp task shared(right, path) if (spawn)
      right = build(nd.right, path);
#pragma omp taskwait
      k1 = basis_.rank[std::size_t(nd.left)];
      children_rank = k1 + basis_.rank[std::size_t(nd.right)];
      stacked.resize(path.size());
      M.resize(children_rank, width);
      Index c = 0;
      for (std::size_t i = 0; i < path.size(); ++i) {
        const Index kb = factor_[std::size_t(path[i])]->cols();
        stacked[i].resize(children_rank, kb);
        stacked[i] << left[i], right[i];
        const MatrixXd& w = *weight_[std::size_t(path[i])];
        M.middleCols(c, w.cols()).noalias() = stacked[i] * w;
        c += w.cols();
      }
    }
    // Leading eigenvectors of M M^T, discarding at most t's share of the budget.
    const Index rows = M.rows();
    spectrum_[std::size_t(t)].resize(0);  // a cluster with nothing to keep discards nothing
    dropped_[std::size_t(t)] = 0;
    MatrixXd Q(rows, 0);
    if (rows > 0 && width > 0) {
      MatrixXd G = MatrixXd::Zero(rows, rows);
      G.selfadjointView<Eigen::Lower>().rankUpdate(M);
      const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(G.selfadjointView<Eigen::Lower>());
      const VectorXd& lambda = eig.eigenvalues();  // increasing
      const double allowed = budget_ * double(nd.size());
      double dropped = 0;
      Index drop = 0;
      if (threshold_ >= 0) {
        while (drop < rows && std::max(0.0, lambda(drop)) <= threshold_) dropped += std::max(0.0, lambda(drop++));
      } else {
        while (drop < rows && dropped + std::max(0.0, lambda(drop)) <= allowed) dropped += std::max(0.0, lambda(drop++));
      }
      spectrum_[std::size_t(t)] = lambda.cwiseMax(0.0);
      dropped_[std::size_t(t)] = dropped;
      Q = eig.eigenvectors().rightCols(rows - drop).rowwise().reverse();
    }
    const Index k = Q.cols();
    basis_.rank[std::size_t(t)] = k;
    std::vector<MatrixXd> C(path.size());
    if (nd.leaf()) {
      basis_.leaf[std::size_t(t)] = Q;
      for (std::size_t i = 0; i < path.size(); ++i) {
        const MatrixXd& X = *factor_[std::size_t(path[i])];
        const Index off = nd.begin - tree_.node(node_[std::size_t(path[i])]).begin;
        C[i].noalias() = Q.transpose() * X.middleRows(off, nd.size());
      }
    } else {
      // (A block of an empty Q would offset a null pointer: rank 0 gets empty transfers directly.)
      basis_.transfer[std::size_t(nd.left)] = k > 0 ? MatrixXd(Q.topRows(k1)) : MatrixXd(k1, 0);
      basis_.transfer[std::size_t(nd.right)] = k > 0 ? MatrixXd(Q.bottomRows(children_rank - k1)) : MatrixXd(children_rank - k1, 0);
      for (std::size_t i = 0; i < path.size(); ++i) C[i].noalias() = Q.transpose() * stacked[i];
    }
    for (std::size_t i = inherited; i < path.size(); ++i) projected_[std::size_t(path[i])] = std::move(C[i]);
    C.resize(inherited);
    return C;
  }

  /// Each cluster's share of the budget per index, |t| / (n levels): levels above every block's
  /// node have empty total matrices and discard nothing, so only the levels from the shallowest
  /// block down share it.
  double budget_per_index(double budget) const {
    int top = order_.levels - 1;
    for (int t : node_) top = std::min(top, order_.depth[std::size_t(t)]);
    return budget / (double(tree_.size()) * double(order_.levels - top));
  }

  const ClusterTree& tree_;
  const TreeOrder order_;
  const std::vector<int>& node_;
  const std::vector<const MatrixXd*>& factor_;
  const std::vector<const MatrixXd*>& weight_;
  const double budget_;
  double threshold_ = -1;           // >= 0: drop every eigenvalue up to it (else the shares)
  std::vector<VectorXd> spectrum_;  // per node: the eigenvalues of its total matrix
  std::vector<double> dropped_;     // per node: what it discarded
  std::vector<std::vector<int>> own_;
  ClusterBasis basis_;
  std::vector<MatrixXd> projected_;
};

}  // namespace

namespace {

/// Where each node's coefficients start in one vector of all of a basis's.
void set_offsets(ClusterBasis& basis) {
  basis.offset.resize(basis.rank.size());
  basis.total_rank = 0;
  for (std::size_t t = 0; t < basis.rank.size(); ++t) {
    basis.offset[t] = basis.total_rank;
    basis.total_rank += basis.rank[t];
  }
}

/// InputError naming the first entry of M that is not finite.
void require_finite_part(const MatrixXd& M, const std::string& what) {
  if (M.allFinite()) return;
  for (Index j = 0; j < M.cols(); ++j)
    for (Index i = 0; i < M.rows(); ++i)
      if (!std::isfinite(M(i, j)))
        throw InputError(concat("H²-matrix: ", what, " has ", M(i, j), " at (", i, ", ", j, "), expected finite values"));
}

/// The largest rank node t's basis can have: its size at a leaf, its children's ranks together
/// above (a nested basis spans no more than its children's). This also bounds a file's ranks,
/// and so every coefficient vector, by the values it stores.
Index max_rank(const ClusterTree& tree, const std::vector<Index>& rank, int t) {
  const ClusterNode& nd = tree.node(t);
  return nd.leaf() ? nd.size() : rank[std::size_t(nd.left)] + rank[std::size_t(nd.right)];
}

/// Checks a basis read from a file against its tree, and derives its parents.
void check_basis(const char* side, const ClusterTree& tree, ClusterBasis& basis) {
  const std::size_t N = tree.nodes().size();
  if (basis.rank.size() != N || basis.leaf.size() != N || basis.transfer.size() != N)
    throw InputError(concat("H²-matrix: the ", side, " basis has ", basis.rank.size(), " ranks, ", basis.leaf.size(),
                            " leaf bases and ", basis.transfer.size(), " transfers, expected one per node of its tree (",
                            N, ")"));
  basis.parent = tree.parents();
  for (std::size_t t = 0; t < N; ++t) {
    const ClusterNode& nd = tree.node(int(t));
    const Index k = basis.rank[t];
    const Index most = max_rank(tree, basis.rank, int(t));
    if (k < 0 || k > most)
      throw InputError(concat("H²-matrix: node ", t, " of the ", side, " basis has rank ", k, ", expected 0..", most,
                              nd.leaf() ? " (the leaf's size)" : " (its children's ranks together)"));
    const MatrixXd& Q = basis.leaf[t];
    const Index want_rows = nd.leaf() ? nd.size() : 0, want_cols = nd.leaf() ? k : 0;
    if (Q.rows() != want_rows || Q.cols() != want_cols)
      throw InputError(concat("H²-matrix: node ", t, " of the ", side, " basis has a ", Q.rows(), " x ", Q.cols(),
                              " leaf basis, expected ", want_rows, " x ", want_cols,
                              nd.leaf() ? " (the leaf's size x its rank)" : " (not a leaf)"));
    const int p = basis.parent[t];
    const MatrixXd& E = basis.transfer[t];
    const Index parent_rank = p < 0 ? 0 : basis.rank[std::size_t(p)];
    if (E.rows() != (p < 0 ? 0 : k) || E.cols() != parent_rank)
      throw InputError(concat("H²-matrix: node ", t, " of the ", side, " basis has a ", E.rows(), " x ", E.cols(),
                              " transfer, expected ", p < 0 ? 0 : k, " x ", parent_rank,
                              p < 0 ? " (the root has none)" : " (its rank x its parent's)"));
    require_finite_part(Q, concat("node ", t, " of the ", side, " basis: its leaf basis"));
    require_finite_part(E, concat("node ", t, " of the ", side, " basis: its transfer"));
  }
  set_offsets(basis);
}

}  // namespace

H2Matrix H2Matrix::from_parts(ClusterTree rows, ClusterTree cols, ClusterBasis row_basis, ClusterBasis col_basis,
                              std::vector<H2Block> blocks, double eps) {
  H2Matrix A;
  A.rows_ = std::move(rows);
  A.cols_ = std::move(cols);
  check_basis("row", A.rows_, row_basis);
  check_basis("column", A.cols_, col_basis);
  const int nr = int(A.rows_.nodes().size()), nc = int(A.cols_.nodes().size());
  // The partition is checked as an H-matrix's: a skeleton of rank-0 blocks in the same places.
  std::vector<HBlock> skeleton(blocks.size());
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const H2Block& blk = blocks[b];
    if (blk.row_node < 0 || blk.row_node >= nr || blk.col_node < 0 || blk.col_node >= nc)
      throw InputError(concat("H²-matrix: block ", b, " names the nodes (", blk.row_node, ", ", blk.col_node,
                              "), outside the trees (", nr, " and ", nc, " nodes)"));
    const Index m = A.rows_.node(blk.row_node).size(), n = A.cols_.node(blk.col_node).size();
    const Index want_rows = blk.coupling ? row_basis.rank[std::size_t(blk.row_node)] : m;
    const Index want_cols = blk.coupling ? col_basis.rank[std::size_t(blk.col_node)] : n;
    if (blk.matrix.rows() != want_rows || blk.matrix.cols() != want_cols)
      throw InputError(concat("H²-matrix: block ", b, " is ", blk.matrix.rows(), " x ", blk.matrix.cols(), ", expected ",
                              want_rows, " x ", want_cols,
                              blk.coupling ? " (a coupling: the row and column bases' ranks)" : " (a dense block: its clusters' sizes)"));
    require_finite_part(blk.matrix, concat("block ", b, blk.coupling ? " (a coupling)" : " (dense)"));
    skeleton[b].row_node = blk.row_node;
    skeleton[b].col_node = blk.col_node;
    skeleton[b].low_rank = true;
    skeleton[b].lr = {MatrixXd(m, 0), MatrixXd(n, 0)};
  }
  // The blocks' areas must add up to the matrix's before the partition is indexed (which costs
  // each block's leaves, so that many blocks over the root are refused first, cheaply).
  long double area = 0;
  for (const HBlock& h : skeleton) area += (long double)(h.lr.U.rows()) * (long double)(h.lr.V.rows());
  const long double whole = (long double)(A.rows_.size()) * (long double)(A.cols_.size());
  if (area != whole)
    throw InputError(concat("H²-matrix: the blocks cover ", double(area), " entries, expected ", double(whole),
                            " (rows x cols, each entry once)"));
  HMatrix shape(A.rows_, A.cols_);
  shape.set_leaves(std::move(skeleton));
  try {
    shape.check_partition();
  } catch (const InputError& e) {
    std::string what = e.what();
    const std::string prefix = "H-matrix: ";
    if (what.rfind(prefix, 0) == 0) what.erase(0, prefix.size());
    throw InputError("H²-matrix: " + what);
  }
  A.row_basis_ = std::move(row_basis);
  A.col_basis_ = std::move(col_basis);
  A.blocks_ = std::move(blocks);
  A.eps_ = eps;
  A.index();
  A.summary_.method = "h2matrix-read";
  A.summary_.message = concat("storage ", A.storage(), " numbers");
  return A;
}

H2Matrix H2Matrix::from_hmatrix(const HMatrix& H, const H2Options& o) {
  o.validate();
  ThreadScope threads(o.threads);
  Stopwatch clock;
  H2Matrix A;
  A.rows_ = H.row_tree();
  A.cols_ = H.col_tree();
  const std::vector<HBlock>& hb = H.blocks();
  std::vector<std::size_t> low_rank;  // H's index of each low-rank block
  for (std::size_t b = 0; b < hb.size(); ++b)
    if (hb[b].low_rank) low_rank.push_back(b);
  const std::size_t L = low_rank.size();
  std::vector<int> row_node(L), col_node(L);
  std::vector<const MatrixXd*> U(L), V(L), U_weight(L), V_weight(L);
  std::vector<MatrixXd> weights(2 * L);
#pragma omp parallel for schedule(dynamic, 8)
  for (std::size_t i = 0; i < L; ++i) {
    const HBlock& blk = hb[low_rank[i]];
    row_node[i] = blk.row_node;
    col_node[i] = blk.col_node;
    U[i] = &blk.lr.U;
    V[i] = &blk.lr.V;
    weights[2 * i] = triangular_weight(blk.lr.V);  // rows: U R_V^T
    weights[2 * i + 1] = triangular_weight(blk.lr.U);  // columns: V R_U^T
    U_weight[i] = &weights[2 * i];
    V_weight[i] = &weights[2 * i + 1];
  }
  // Each tree's clusters share its half of the squared budget by their sizes, level by level.
  const double norm = H.frobenius_norm();
  const double half = 0.5 * o.eps * o.eps * norm * norm;
  BasisBuilder rows(A.rows_, row_node, U, U_weight, half);
  BasisBuilder cols(A.cols_, col_node, V, V_weight, half);
  // Two passes per tree: the shares (which guarantee the bound) give every cluster's spectrum;
  // then one threshold for all clusters, the largest whose discarded eigenvalues in those spectra
  // fit the budget, discards where it costs least. The second pass's spectra move a little with
  // the bases below them, so its discarded total is checked, and the shares are kept if it is over.
  std::string passes;
  for (BasisBuilder* b : {&rows, &cols}) {
    b->run(-1);
    // Discarding more below moves the spectra above down, so a threshold can overshoot: then it
    // is lowered by what it went over, in the newest spectra, a few times before the shares win.
    double target = half;
    bool within = false;
    for (int attempt = 0; attempt < 4 && !within; ++attempt) {
      b->run(b->threshold_for(target));
      within = b->dropped() <= half;
      if (!within) target *= 0.98 * half / b->dropped();
    }
    if (!within) b->run(-1);
    passes += std::string(passes.empty() ? "rows " : ", columns ") + (within ? "by one threshold" : "by the clusters' shares");
  }
  A.eps_ = o.eps;
  A.row_basis_ = std::move(rows.basis());
  A.col_basis_ = std::move(cols.basis());
  set_offsets(A.row_basis_);
  set_offsets(A.col_basis_);
  A.blocks_.resize(hb.size());
  for (std::size_t b = 0; b < hb.size(); ++b) {
    A.blocks_[b].row_node = hb[b].row_node;
    A.blocks_[b].col_node = hb[b].col_node;
    if (!hb[b].low_rank) A.blocks_[b].matrix = hb[b].dense;
  }
#pragma omp parallel for schedule(dynamic, 8)
  for (std::size_t i = 0; i < low_rank.size(); ++i) {
    H2Block& blk = A.blocks_[low_rank[i]];
    blk.coupling = true;
    blk.matrix.noalias() = rows.projected(i) * cols.projected(i).transpose();
    if (blk.matrix.size() == 0)
      blk.matrix.setZero(A.row_basis_.rank[std::size_t(blk.row_node)], A.col_basis_.rank[std::size_t(blk.col_node)]);
  }
  A.index();
  Summary& sm = A.summary_;
  sm.method = "h2matrix-compression";
  sm.options = o.describe();
  sm.threads_requested = o.threads;
  sm.threads_used = ThreadScope::current();
  sm.total_seconds = clock.seconds();
  const H2Stats st = A.stats();
  sm.message = concat("storage ", st.storage, " numbers (the H-matrix's ", H.storage(), "), bases of rank up to ",
                      st.max_rank, ", mean leaf rank ", st.mean_leaf_rank, "; budget spent: ", passes);
  return A;
}

void H2Matrix::index() {
  preorder_[0] = tree_order(rows_).preorder;
  preorder_[1] = tree_order(cols_).preorder;
  blocks_by_row_.assign(rows_.nodes().size(), {});
  blocks_by_col_.assign(cols_.nodes().size(), {});
  for (int side = 0; side < 2; ++side) {
    const ClusterTree& out = side ? cols_ : rows_;
    ranges_[side].clear();
    if (!out.nodes().empty()) ranges_[side] = detail::tree_cut(out);
    dense_by_range_[side].assign(ranges_[side].size(), {});
  }
  for (std::size_t b = 0; b < blocks_.size(); ++b) {
    const H2Block& blk = blocks_[b];
    if (blk.coupling) {
      blocks_by_row_[std::size_t(blk.row_node)].push_back(int(b));
      blocks_by_col_[std::size_t(blk.col_node)].push_back(int(b));
      continue;
    }
    for (int side = 0; side < 2; ++side) {
      const ClusterNode& out = side ? cols_.node(blk.col_node) : rows_.node(blk.row_node);
      for (std::size_t k = 0; k < ranges_[side].size(); ++k)
        if (ranges_[side][k].first < out.end && out.begin < ranges_[side][k].second) dense_by_range_[side][k].push_back(int(b));
    }
  }
}

namespace {
/// y += A x or y += A^T x, for one column without a BLAS call (tiny operands), else by GEMM.
template <class Y, class A, class X>
void multiply_add(Y&& y, const A& a, const X& x, bool transpose) {
  if (x.cols() == 1) {
    if (transpose)
      detail::add_dots(y.col(0), a, x.col(0));
    else
      detail::add_columns(y.col(0), a, x.col(0));
  } else if (transpose) {
    y.noalias() += a.transpose() * x;
  } else {
    y.noalias() += a * x;
  }
}
}  // namespace

MatrixXd H2Matrix::multiply(const Eigen::Ref<const MatrixXd>& X, bool transpose) const {
  const ClusterTree& in_tree = transpose ? rows_ : cols_;
  const ClusterTree& out_tree = transpose ? cols_ : rows_;
  const ClusterBasis& in_basis = transpose ? row_basis_ : col_basis_;
  const ClusterBasis& out_basis = transpose ? col_basis_ : row_basis_;
  const auto& by_out = transpose ? blocks_by_col_ : blocks_by_row_;
  if (X.rows() != in_tree.size())
    throw InputError(concat("H²-matrix product: ", X.rows(), " input rows, expected ", in_tree.size()));
  const Index p = X.cols();
  const MatrixXd Xp = detail::to_tree_order(X, in_tree);
  // Forward: x_s = Q_s^T x, leaves first, then up the tree (reverse preorder).
  const std::size_t Nout = out_tree.nodes().size();
  // Every node's coefficients in one buffer per side (no allocation per node).
  MatrixXd xs = MatrixXd::Zero(in_basis.total_rank, p), ys = MatrixXd::Zero(out_basis.total_rank, p);
  auto in_part = [&](std::size_t t) { return xs.middleRows(in_basis.offset[t], in_basis.rank[t]); };
  auto out_part = [&](std::size_t t) { return ys.middleRows(out_basis.offset[t], out_basis.rank[t]); };
  const std::vector<int>& in_leaves = in_tree.leaves();
#pragma omp parallel for schedule(static)
  for (std::size_t l = 0; l < in_leaves.size(); ++l) {
    const std::size_t t = std::size_t(in_leaves[l]);
    const ClusterNode& nd = in_tree.node(int(t));
    multiply_add(in_part(t), in_basis.leaf[t], Xp.middleRows(nd.begin, nd.size()), true);
  }
  const std::vector<int>& in_order = preorder_[transpose ? 0 : 1];
  for (auto it = in_order.rbegin(); it != in_order.rend(); ++it) {
    const std::size_t t = std::size_t(*it);
    const ClusterNode& nd = in_tree.node(int(t));
    if (nd.leaf()) continue;
    for (int c : {nd.left, nd.right}) multiply_add(in_part(t), in_basis.transfer[std::size_t(c)], in_part(std::size_t(c)), true);
  }
  // Couplings: y_t = sum S_b x_s, each output node summing its own blocks.
#pragma omp parallel for schedule(dynamic, 16)
  for (std::size_t t = 0; t < Nout; ++t) {
    for (int b : by_out[t]) {
      const H2Block& blk = blocks_[std::size_t(b)];
      multiply_add(out_part(t), blk.matrix, in_part(std::size_t(transpose ? blk.row_node : blk.col_node)), transpose);
    }
  }
  // Backward: down the tree (preorder), then Q_t y_t at the leaves.
  for (int node : preorder_[transpose ? 1 : 0]) {
    const std::size_t t = std::size_t(node);
    const int parent = out_basis.parent[t];
    if (parent >= 0) multiply_add(out_part(t), out_basis.transfer[t], out_part(std::size_t(parent)), false);
  }
  MatrixXd Yp = MatrixXd::Zero(out_tree.size(), p);
  const std::vector<int>& out_leaves = out_tree.leaves();
#pragma omp parallel for schedule(static)
  for (std::size_t l = 0; l < out_leaves.size(); ++l) {
    const std::size_t t = std::size_t(out_leaves[l]);
    const ClusterNode& nd = out_tree.node(int(t));
    multiply_add(Yp.middleRows(nd.begin, nd.size()), out_basis.leaf[t], out_part(t), false);
  }
  // Dense blocks, each output range summing its pieces in a fixed order.
  const int side = transpose ? 1 : 0;
#pragma omp parallel for schedule(dynamic, 1)
  for (std::size_t k = 0; k < ranges_[side].size(); ++k) {
    const auto [lo, hi] = ranges_[side][k];
    for (int b : dense_by_range_[side][k]) {
      const H2Block& blk = blocks_[std::size_t(b)];
      const ClusterNode& out = transpose ? cols_.node(blk.col_node) : rows_.node(blk.row_node);
      const ClusterNode& in = transpose ? rows_.node(blk.row_node) : cols_.node(blk.col_node);
      const Index first = std::max(lo, out.begin), last = std::min(hi, out.end);
      auto y = Yp.middleRows(first, last - first);
      const auto x = Xp.middleRows(in.begin, in.size());
      if (transpose)
        multiply_add(y, blk.matrix.middleCols(first - out.begin, last - first), x, true);
      else
        multiply_add(y, blk.matrix.middleRows(first - out.begin, last - first), x, false);
    }
  }
  return detail::from_tree_order(Yp, out_tree);
}

void H2Matrix::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const { Y = multiply(X, false); }
void H2Matrix::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const { Y = multiply(X, true); }
VectorXd H2Matrix::apply(const VectorXd& x) const { return multiply(x, false).col(0); }
VectorXd H2Matrix::apply_transpose(const VectorXd& x) const { return multiply(x, true).col(0); }
MatrixXd H2Matrix::apply(const MatrixXd& X) const { return multiply(X, false); }
MatrixXd H2Matrix::apply_transpose(const MatrixXd& X) const { return multiply(X, true); }

MatrixXd H2Matrix::to_dense() const {
  MatrixXd D = MatrixXd::Zero(rows(), cols());
  for (const H2Block& blk : blocks_) {
    const ClusterNode& r = rows_.node(blk.row_node);
    const ClusterNode& c = cols_.node(blk.col_node);
    const MatrixXd B = blk.coupling ? MatrixXd(row_basis_.expanded(rows_, blk.row_node) * blk.matrix *
                                              col_basis_.expanded(cols_, blk.col_node).transpose())
                                    : blk.matrix;
    for (Index j = 0; j < c.size(); ++j)
      for (Index i = 0; i < r.size(); ++i)
        D(rows_.perm()[std::size_t(r.begin + i)], cols_.perm()[std::size_t(c.begin + j)]) = B(i, j);
  }
  return D;
}

std::size_t H2Matrix::storage() const { return stats().storage; }

double H2Matrix::relative_difference(const LinearOperator& B, int probes, std::uint64_t seed) const {
  if (B.rows() != rows() || B.cols() != cols())
    throw InputError(concat("relative_difference: ", B.rows(), " x ", B.cols(), " operator against a ", rows(), " x ",
                            cols(), " H²-matrix"));
  Rng rng(seed);
  MatrixXd X(cols(), std::max(1, probes));
  for (Index j = 0; j < X.cols(); ++j)
    for (Index i = 0; i < X.rows(); ++i) X(i, j) = rng.normal();
  MatrixXd Y;
  B.apply(X, Y);
  const double norm = Y.norm();
  return norm > 0 ? (multiply(X, false) - Y).norm() / norm : 0.0;
}

H2Stats H2Matrix::stats() const {
  H2Stats s;
  s.basis_storage = row_basis_.storage() + col_basis_.storage();
  for (const H2Block& b : blocks_) {
    (b.coupling ? s.coupling_storage : s.near_storage) += std::size_t(b.matrix.size());
    ++(b.coupling ? s.coupling_blocks : s.dense_blocks);
  }
  s.storage = s.basis_storage + s.coupling_storage + s.near_storage;
  double leaf_ranks = 0;
  std::size_t leaves = 0;
  for (const auto* pair : {&row_basis_, &col_basis_}) {
    for (Index k : pair->rank) s.max_rank = std::max(s.max_rank, k);
    for (std::size_t t = 0; t < pair->leaf.size(); ++t)
      if ((pair == &row_basis_ ? rows_ : cols_).node(int(t)).leaf()) {
        leaf_ranks += double(pair->rank[t]);
        ++leaves;
      }
  }
  s.mean_leaf_rank = leaves ? leaf_ranks / double(leaves) : 0;
  return s;
}

std::string H2Stats::report() const {
  std::ostringstream os;
  os << "H² matrix: " << coupling_blocks << " coupling and " << dense_blocks << " dense blocks, " << storage
     << " numbers stored (bases " << basis_storage << ", couplings " << coupling_storage << ", dense " << near_storage
     << "), basis ranks up to " << max_rank << ", mean " << mean_leaf_rank << " at the leaves";
  return os.str();
}

std::string H2Matrix::describe() const { return concat("H²-matrix ", rows(), " x ", cols(), ", ", storage(), " numbers"); }

Image H2Matrix::picture(int size) const {
  std::vector<detail::PictureBlock> shown;
  shown.reserve(blocks_.size());
  for (const H2Block& b : blocks_) {
    const Index kt = b.coupling ? row_basis_.rank[std::size_t(b.row_node)] : 0;
    const Index ks = b.coupling ? col_basis_.rank[std::size_t(b.col_node)] : 0;
    shown.push_back({b.row_node, b.col_node, b.coupling, std::sqrt(double(kt) * double(ks)),
                     b.coupling ? concat(kt, "x", ks) : std::string()});
  }
  return detail::block_picture(rows_, cols_, shown, size);
}

}  // namespace aptk
