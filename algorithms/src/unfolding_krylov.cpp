#include "unfolding_krylov.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"
#include "aptk/core/rng.h"
#include "subspace_basis.h"

namespace aptk::detail {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

/// b orthonormal columns spanning range(Y) (Householder: still b columns for Y of lower rank).
MatrixXd orthonormal_columns(const MatrixXd& Y) {
  Eigen::HouseholderQR<MatrixXd> qr(Y);
  return qr.householderQ() * MatrixXd::Identity(Y.rows(), Y.cols());
}

}  // namespace

template <class S>
void unfolding_left_singular_vectors(const UnfoldingOperator<S>& A, int r, const SvdOptions& o, MatrixXd& U,
                                     VectorXd& sigma) {
  const Index In = A.rows(), small = std::min(In, A.cols());
  APTK_CHECK(r >= 1 && r <= small, "rank ", r, " of ", A.describe());
  const bool krylov = o.method == SvdMethod::BlockKrylov;
  APTK_CHECK(krylov || o.method == SvdMethod::Randomized, "short-side mode SVD by ", to_string(o.method));
  const Index b = std::min<Index>(r + (krylov ? o.krylov_oversampling : o.oversampling), small);
  // Krylov: the space stops before it passes I_n columns (as the general block Krylov does).
  const Index steps = krylov ? std::min<Index>(o.krylov_iterations, small / b - 1) : o.power_iterations;

  // The start G Omega is the general block Krylov's first product mapped to this side: that
  // method sketches the wide T_(n) as its transpose, K' = [T_(n)^T Omega, ...], whose left
  // vectors lie in T_(n) K' = [G Omega, G^2 Omega, ...], the space built here.
  MatrixXd omega(In, b);
  Rng rng(o.seed);
  for (Index j = 0; j < b; ++j)
    for (Index i = 0; i < In; ++i) omega(i, j) = rng.normal();
  MatrixXd K = orthonormal_columns(A.gram_times(omega));
  MatrixXd GK(In, 0);  // G times K's blocks before the last (Krylov)
  Index last = 0, last_width = b;
  bool invariant = false;  // G K_last lies in span(K): GK holds G K whole
  for (Index i = 0; i < steps; ++i) {
    MatrixXd Y = A.gram_times(K.middleCols(last, last_width));
    if (!krylov) {  // subspace iteration: the new block replaces the old
      K = orthonormal_columns(Y);
      continue;
    }
    GK.conservativeResize(In, GK.cols() + last_width);
    GK.rightCols(last_width) = Y;
    const double norm = std::sqrt(Y.colwise().squaredNorm().maxCoeff());
    // G's products are on the squared scale: a direction of singular value sigma_j enters at
    // sigma_j^2 / sigma_1^2 of the block's norm, so only directions near round-off are dropped
    // (at 1e-10, a smooth 200^3 tensor's sigma_10 = 1e-5 sigma_1 was, and its error rose 16%).
    const MatrixXd next = deflated_complement(K, std::move(Y), 1e-13 * norm, serial_communicator());
    if (next.cols() == 0) {
      invariant = true;
      break;
    }
    last = K.cols();
    last_width = next.cols();
    K.conservativeResize(In, last + last_width);
    K.rightCols(last_width) = next;
  }

  // Rayleigh-Ritz: H = K^T G K from the products at hand; the last block's own part,
  // K_last^T G K_last, is the Gram matrix of T_(n)^T K_last (one more pass, one product).
  const Index w = K.cols(), known = GK.cols();
  MatrixXd H(w, w);
  H.leftCols(known) = K.transpose() * GK;
  if (!invariant) {
    H.topRightCorner(known, w - known) = GK.transpose() * K.rightCols(w - known);
    H.bottomRightCorner(w - known, w - known) = A.projected_gram(K.rightCols(w - known));
  }
  H = 0.5 * (H + H.transpose()).eval();
  const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(H);  // ascending
  sigma = eig.eigenvalues().tail(r).reverse().cwiseMax(0.0).cwiseSqrt();
  U = K * eig.eigenvectors().rightCols(r).rowwise().reverse();
}

template void unfolding_left_singular_vectors(const UnfoldingOperator<float>&, int, const SvdOptions&, MatrixXd&,
                                              VectorXd&);
template void unfolding_left_singular_vectors(const UnfoldingOperator<double>&, int, const SvdOptions&, MatrixXd&,
                                              VectorXd&);

}  // namespace aptk::detail
