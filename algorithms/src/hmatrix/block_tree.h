// H-arithmetic on an H-matrix's block tree (internal). The blocks as a quad tree of dense,
// low-rank and split nodes, and the truncated operations that H-LU (hmatrix_lu.cpp) and the
// sums and products of H-matrices (hmatrix_arithmetic.cpp) share (Hackbusch 2015, ch. 7;
// Grasedyck and Hackbusch 2003): every sum into a low-rank block is recompressed to eps,
// relative to the block.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "aptk/algorithms/hmatrix/hmatrix.h"

namespace aptk::detail {

/// A block: dense, low-rank or split into four (00, 01, 10, 11), rows and columns in the
/// cluster trees' order.
struct BlockNode {
  enum class Kind { Dense, LowRank, Split } kind = Kind::Dense;
  Eigen::Index rows = 0, cols = 0;
  Eigen::Index r1 = 0, c1 = 0;  ///< Split: rows of the first row half, columns of the first column half.
  Eigen::MatrixXd D;
  LowRank L;
  /// L is as recompress returns it (U's columns orthogonal, V's orthonormal), so an update
  /// may reuse its bases (recompress_update). Anything else that sets or changes L clears it.
  bool L_recompressed = false;
  std::array<std::unique_ptr<BlockNode>, 4> kid;

  BlockNode& at(int i, int j) const { return *kid[std::size_t(2 * i + j)]; }
  Eigen::Index row_off(int i) const { return i ? r1 : 0; }
  Eigen::Index col_off(int j) const { return j ? c1 : 0; }
  Eigen::Index row_len(int i) const { return i ? rows - r1 : r1; }
  Eigen::Index col_len(int j) const { return j ? cols - c1 : c1; }
};

/// A's blocks as a tree (copies), with shift added to the diagonal blocks (a square A on one
/// tree). A `target` takes updates: its low-rank blocks are checked for recompress's form.
/// InputError, naming `who`, where a leaf is missing or the blocks do not split rows and
/// columns together.
std::unique_ptr<BlockNode> block_tree(const HMatrix& A, double shift, const char* who, bool target);
/// The tree's leaves as blocks of an H-matrix on the trees it was built from.
std::vector<HBlock> tree_leaves(const BlockNode& root, const ClusterTree& rows, const ClusterTree& cols);

Eigen::MatrixXd to_dense(const BlockNode& a);
std::size_t storage(const BlockNode& a);
/// Y += alpha op(A) X, op = transpose or not.
void mul(const BlockNode& a, bool trans, double alpha, const Eigen::Ref<const Eigen::MatrixXd>& X,
         Eigen::Ref<Eigen::MatrixXd> Y);
Eigen::MatrixXd times(const BlockNode& a, bool trans, const Eigen::Ref<const Eigen::MatrixXd>& X);
/// C += alpha U V^T, truncated to eps.
void add_low_rank(BlockNode& c, const Eigen::Ref<const Eigen::MatrixXd>& U, const Eigen::Ref<const Eigen::MatrixXd>& V,
                  double alpha, double eps);
/// C += alpha M (M dense, C's size), truncated to eps.
void add_dense(BlockNode& c, const Eigen::Ref<const Eigen::MatrixXd>& M, double alpha, double eps);
/// C += alpha A op(B), in H-arithmetic (truncated to eps).
void addmul(BlockNode& c, double alpha, const BlockNode& a, const BlockNode& b, bool tb, double eps);
/// C += alpha A, A of C's size, truncated to eps in C's block structure.
void add_tree(BlockNode& c, double alpha, const BlockNode& a, double eps);

}  // namespace aptk::detail
