// Thin wrappers over the LAPACK routines aptk relies on (OpenBLAS ships them).
//
// Why not Eigen's BDCSVD: Eigen 3.4.0's divide-and-conquer SVD returns wrong
// factors for some well-conditioned matrices (a 64 x 64 Cauchy-kernel block
// reconstructed to only 8e-4 relative, against 3e-14 by Jacobi and LAPACK).
#pragma once

#include <Eigen/Core>

namespace aptk::detail {

/// Thin SVD A = U diag(S) V^T by LAPACK's dgesdd (divide and conquer, robust);
/// S decreasing. Throws NumericalError if LAPACK reports failure.
void thin_svd(const Eigen::MatrixXd& A, Eigen::MatrixXd& U, Eigen::VectorXd& S, Eigen::MatrixXd& V);
/// In-place Householder QR A = Q R by LAPACK's dgeqrf (blocked, BLAS 3 on the trailing
/// columns): R above the diagonal, the reflectors below it, their scalars in tau.
void householder_qr(Eigen::Ref<Eigen::MatrixXd> A, Eigen::VectorXd& tau);
/// C = Q C for the Q of householder_qr (dormqr); C has QR's rows.
void apply_householder_q(const Eigen::Ref<const Eigen::MatrixXd>& QR, const Eigen::VectorXd& tau,
                         Eigen::Ref<Eigen::MatrixXd> C);
/// Singular values only.
Eigen::VectorXd singular_values(const Eigen::MatrixXd& A);

}  // namespace aptk::detail
