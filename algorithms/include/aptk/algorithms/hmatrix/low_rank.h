// Low-rank approximation of matrix blocks A ~ U V^T (U m x k, V n x k) to a
// relative Frobenius tolerance eps or a maximum rank.
//
//   svd_truncate     exact truncated SVD of a dense block
//   aca              adaptive cross approximation with partial pivoting (Bebendorf 2000): only
//                    O(k (m + n)) entries are evaluated; stops when ||u_k|| ||v_k|| <= eps ||S_k||_F
//   aca_plus         ACA+ (Grasedyck 2005, Construction 2.4): reference row and column guard
//                    against pivots that miss parts of the block
//   randomized       randomized range finder on the block's products (Halko et al. 2011)
//   aca_full_pivoting  ACA on an assembled block, pivots the largest residual entries
//   recompress       QR + SVD truncation of a given U V^T: the best rank-r approximation to eps
//   recompress_update  the same for a recompressed block plus an update, reusing its bases
// Every result is recompressed, so ranks are minimal for the tolerance.
#pragma once

#include <functional>

#include "aptk/core/eigen.h"

namespace aptk {

struct LowRank {
  Eigen::MatrixXd U;  ///< m x k
  Eigen::MatrixXd V;  ///< n x k
  /// False when a cross approximation reached its rank limit before the tolerance:
  /// the block should then be stored densely.
  bool converged = true;
  Eigen::Index rank() const { return U.cols(); }
  Eigen::Index rows() const { return U.rows(); }
  Eigen::Index cols() const { return V.rows(); }
  Eigen::MatrixXd dense() const { return U * V.transpose(); }
};

/// Access to a block's entries: rows and columns of the block (local indices).
struct BlockAccess {
  Eigen::Index rows = 0, cols = 0;
  std::function<void(Eigen::Index i, Eigen::VectorXd& row)> row;     ///< row i: cols values
  std::function<void(Eigen::Index j, Eigen::VectorXd& column)> column;  ///< column j: rows values
};

/// Relative tolerance: the discarded singular values satisfy
/// sqrt(sum_{i > r} sigma_i^2) <= eps sqrt(sum_i sigma_i^2); max_rank <= 0 means unlimited.
LowRank recompress(const LowRank& a, double eps, Eigen::Index max_rank = 0);
/// The same, reusing a's storage for its QR factorizations (no copies of the factors).
LowRank recompress(LowRank&& a, double eps, Eigen::Index max_rank = 0);
/// recompress of the sum a + alpha U2 V2^T: the joint factors [a.U, alpha U2] [a.V, V2]^T.
LowRank recompress_sum(const LowRank& a, const Eigen::Ref<const Eigen::MatrixXd>& U2,
                       const Eigen::Ref<const Eigen::MatrixXd>& V2, double alpha, double eps,
                       Eigen::Index max_rank = 0);
/// The same for an `a` as recompress returns it: U's columns
/// orthogonal, V's orthonormal (so is the result). Only the update's part outside a's bases
/// is factorized; the rest is projected onto them, which costs products instead of a
/// Householder QR of both joint factors (H-arithmetic's repeated updates of one block).
LowRank recompress_update(const LowRank& a, const Eigen::Ref<const Eigen::MatrixXd>& U2,
                          const Eigen::Ref<const Eigen::MatrixXd>& V2, double alpha, double eps,
                          Eigen::Index max_rank = 0);
/// Whether a is in recompress's form to `tol`: V^T V = I and U^T U diagonal with a positive
/// diagonal, entrywise within tol (relative to the diagonal for U).
bool in_recompressed_form(const LowRank& a, double tol);
LowRank svd_truncate(const Eigen::MatrixXd& block, double eps, Eigen::Index max_rank = 0);
/// The same result class for an assembled block at a fraction of an SVD's cost when its rank
/// is low: cross approximation with full pivoting on the exact residual (to eps / 2), then
/// recompression (to eps / 2), so the error is at most eps. Stops early, with converged =
/// false, once the rank passes `give_up_rank` (> 0): the caller then keeps the block as it is.
LowRank aca_full_pivoting(Eigen::MatrixXd block, double eps, Eigen::Index give_up_rank = 0);
LowRank aca(const BlockAccess& block, double eps, Eigen::Index max_rank = 0);
LowRank aca_plus(const BlockAccess& block, double eps, Eigen::Index max_rank = 0, std::uint64_t seed = 0);
/// Randomized range finder with a posteriori rank growth: block products by `times`
/// (A X) and `transpose_times` (A^T X).
LowRank randomized_low_rank(Eigen::Index rows, Eigen::Index cols,
                            const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& times,
                            const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& transpose_times,
                            double eps, Eigen::Index max_rank = 0, std::uint64_t seed = 0);

}  // namespace aptk
