// H-matrix products y = A x and y = A^T x (see hmatrix.h for the two phases).
#include <algorithm>

#include "aptk/algorithms/hmatrix/hmatrix.h"
#include "aptk/core/error.h"
#include "product_kernels.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;

using detail::add_columns;
using detail::tree_cut;

HMatrix::ProductPlan HMatrix::make_plan(bool transpose) const {
  const ClusterTree& out_tree = transpose ? cols_ : rows_;
  ProductPlan plan;
  plan.t_offset.assign(blocks_.size(), 0);
  for (std::size_t b = 0; b < blocks_.size(); ++b)
    if (blocks_[b].low_rank) {
      plan.t_offset[b] = plan.t_rows;
      plan.t_rows += blocks_[b].lr.rank();
    }
  if (out_tree.nodes().empty()) return plan;
  plan.ranges = tree_cut(out_tree);
  plan.pieces.resize(plan.ranges.size());
  std::vector<Index> begins;
  for (const auto& r : plan.ranges) begins.push_back(r.first);
  for (std::size_t b = 0; b < blocks_.size(); ++b) {
    const HBlock& blk = blocks_[b];
    if (blk.low_rank && blk.lr.rank() == 0) continue;  // a zero block adds nothing
    const ClusterNode& out = out_tree.node(transpose ? blk.col_node : blk.row_node);
    // Ranges nest with tree nodes: a block lies inside one range or covers several whole ones.
    auto it = std::upper_bound(begins.begin(), begins.end(), out.begin);
    std::size_t k = std::size_t(it - begins.begin()) - 1;
    for (; k < plan.ranges.size() && plan.ranges[k].first < out.end; ++k) {
      const Index lo = std::max(out.begin, plan.ranges[k].first), hi = std::min(out.end, plan.ranges[k].second);
      plan.pieces[k].push_back({int(b), lo - out.begin, hi - lo});
    }
  }
  return plan;
}

Eigen::VectorXd HMatrix::multiply_vector(const Eigen::VectorXd& xp, bool transpose) const {
  // The one-vector case of multiply (relighting, Krylov solves): dot products and column
  // combinations, so each block costs its arithmetic and no BLAS dispatch.
  using Eigen::VectorXd;
  const ClusterTree& out_tree = transpose ? cols_ : rows_;
  const ProductPlan& plan = transpose ? col_plan_ : row_plan_;
  VectorXd t(plan.t_rows);
#pragma omp parallel for schedule(dynamic, 16)
  for (std::size_t b = 0; b < blocks_.size(); ++b) {
    const HBlock& blk = blocks_[b];
    if (!blk.low_rank || blk.lr.rank() == 0) continue;
    const ClusterNode& in = transpose ? rows_.node(blk.row_node) : cols_.node(blk.col_node);
    const MatrixXd& F = transpose ? blk.lr.U : blk.lr.V;
    const auto x = xp.segment(in.begin, in.size());
    for (Index l = 0; l < F.cols(); ++l) t(plan.t_offset[b] + l) = F.col(l).dot(x);
  }
  VectorXd yp = VectorXd::Zero(out_tree.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (std::size_t k = 0; k < plan.pieces.size(); ++k) {
    for (const ProductPlan::Piece& piece : plan.pieces[k]) {
      const HBlock& blk = blocks_[std::size_t(piece.block)];
      const ClusterNode& out = transpose ? cols_.node(blk.col_node) : rows_.node(blk.row_node);
      const ClusterNode& in = transpose ? rows_.node(blk.row_node) : cols_.node(blk.col_node);
      auto y = yp.segment(out.begin + piece.offset, piece.length);
      if (blk.low_rank) {
        const MatrixXd& F = transpose ? blk.lr.V : blk.lr.U;
        add_columns(y, F.middleRows(piece.offset, piece.length), t.segment(plan.t_offset[std::size_t(piece.block)], F.cols()));
      } else if (transpose) {
        const auto x = xp.segment(in.begin, in.size());
        for (Index j = 0; j < piece.length; ++j) y(j) += blk.dense.col(piece.offset + j).dot(x);
      } else {
        add_columns(y, blk.dense.middleRows(piece.offset, piece.length), xp.segment(in.begin, in.size()));
      }
    }
  }
  VectorXd out(out_tree.size());
  for (Index i = 0; i < out.size(); ++i) out(out_tree.perm()[std::size_t(i)]) = yp(i);
  return out;
}

MatrixXd HMatrix::multiply(const Eigen::Ref<const MatrixXd>& X, bool transpose) const {
  const ClusterTree& in_tree = transpose ? rows_ : cols_;
  const ClusterTree& out_tree = transpose ? cols_ : rows_;
  const ProductPlan& plan = transpose ? col_plan_ : row_plan_;
  if (X.rows() != in_tree.size())
    throw InputError(concat("H-matrix product: ", X.rows(), " input rows, expected ", in_tree.size()));
  const Index p = X.cols();
  const MatrixXd Xp = detail::to_tree_order(X, in_tree);
  if (p == 1) return multiply_vector(Xp.col(0), transpose);
  // Phase 1: t = F^T x of every low-rank block, each into its rows of one buffer.
  MatrixXd T(plan.t_rows, p);
#pragma omp parallel for schedule(dynamic, 16)
  for (std::size_t b = 0; b < blocks_.size(); ++b) {
    const HBlock& blk = blocks_[b];
    if (!blk.low_rank || blk.lr.rank() == 0) continue;
    const ClusterNode& in = transpose ? rows_.node(blk.row_node) : cols_.node(blk.col_node);
    const MatrixXd& F = transpose ? blk.lr.U : blk.lr.V;
    T.middleRows(plan.t_offset[b], F.cols()).noalias() = F.transpose() * Xp.middleRows(in.begin, in.size());
  }
  // Phase 2: each output range sums its pieces in plan order.
  MatrixXd Yp = MatrixXd::Zero(out_tree.size(), p);
#pragma omp parallel for schedule(dynamic, 1)
  for (std::size_t k = 0; k < plan.pieces.size(); ++k) {
    for (const ProductPlan::Piece& piece : plan.pieces[k]) {
      const HBlock& blk = blocks_[std::size_t(piece.block)];
      const ClusterNode& out = transpose ? cols_.node(blk.col_node) : rows_.node(blk.row_node);
      const ClusterNode& in = transpose ? rows_.node(blk.row_node) : cols_.node(blk.col_node);
      auto y = Yp.middleRows(out.begin + piece.offset, piece.length);
      if (blk.low_rank) {
        const MatrixXd& F = transpose ? blk.lr.V : blk.lr.U;
        y.noalias() += F.middleRows(piece.offset, piece.length) * T.middleRows(plan.t_offset[std::size_t(piece.block)], F.cols());
      } else if (transpose) {
        y.noalias() += blk.dense.middleCols(piece.offset, piece.length).transpose() * Xp.middleRows(in.begin, in.size());
      } else {
        y.noalias() += blk.dense.middleRows(piece.offset, piece.length) * Xp.middleRows(in.begin, in.size());
      }
    }
  }
  return detail::from_tree_order(Yp, out_tree);
}

}  // namespace aptk
