// H-LU and H-Cholesky factorizations (Hackbusch 2015, ch. 7; Bebendorf 2008, ch. 3;
// Grasedyck and Hackbusch 2003), solves and log-determinants of square H-matrices.
//
// The factorization recurses over the block tree of the matrix: for a diagonal block
// split into [A11 A12; A21 A22],
//   A11 = L11 U11,   U12 = L11^-1 A12,   L21 = A21 U11^-1,   A22 - L21 U12 = L22 U22,
// with the triangular solves and the Schur complement update done in H-arithmetic: every
// product and sum is truncated back to the block structure at the relative tolerance eps
// (low-rank blocks by QR + SVD recompression), so a factorization costs O(n log^2 n) and
// stores about what the matrix does. Cholesky is the same recursion on the lower half
// (L21 = A21 L11^-T, A22 - L21 L21^T = L22 L22^T) for symmetric positive definite matrices.
//
// Diagonal leaves are factorized without pivoting, as in every H-LU (pivots would mix rows
// across blocks): LU suits matrices that need no pivoting (diagonally dominant, symmetric
// positive definite, kernel matrices plus a shift); a pivot below 1e-14 of the matrix scale
// ends the factorization with Status::NumericalIssue. A factorization at a loose eps (1e-2)
// is a strong preconditioner for GMRES (krylov.h); at a tight eps it is a direct solver.
//
// Both need the rows and columns to share one cluster tree and the blocks to be split with
// rows and columns together (what HMatrix::from_oracle builds); InputError otherwise.
#pragma once

#include <memory>

#include "aptk/algorithms/hmatrix/hmatrix.h"

namespace aptk {

namespace detail {
struct BlockNode;  // the block tree of the factors (internal)
}

enum class HFactorization { Lu, Cholesky };

struct HLuOptions {
  HFactorization kind = HFactorization::Lu;
  double eps = 1e-6;   ///< Relative truncation tolerance of every block update, 0 < eps < 1.
  double shift = 0.0;  ///< Factorize A + shift I (a regularized kernel matrix, a damped transport).
  int threads = 0;
  ProgressCallback progress;

  void validate() const;
  OptionValues describe() const;
};

class HLu {
 public:
  HLu();
  ~HLu();
  HLu(HLu&&) noexcept;
  HLu& operator=(HLu&&) noexcept;

  /// Factorizes A (+ shift I). Throws InputError for a matrix it cannot factorize by its
  /// structure; a numerical breakdown is the summary's status instead.
  static HLu factorize(const HMatrix& A, const HLuOptions& options = {});

  Eigen::Index size() const;
  /// x = (L U)^-1 b (or (L L^T)^-1 b), in original indices; one column per right-hand side.
  Eigen::MatrixXd solve(const Eigen::Ref<const Eigen::MatrixXd>& b) const;
  /// log |det(A + shift I)| and its sign (+1 or -1; always +1 for Cholesky), from the factors.
  double log_abs_determinant() const;
  int determinant_sign() const;
  /// Numbers stored by the factors (L and U together, or L alone).
  std::size_t storage() const;
  const Summary& summary() const noexcept { return summary_; }

 private:
  std::unique_ptr<detail::BlockNode> root_;
  std::vector<Eigen::Index> perm_;  // tree order -> original index
  HFactorization kind_ = HFactorization::Lu;
  Summary summary_;
};

}  // namespace aptk
