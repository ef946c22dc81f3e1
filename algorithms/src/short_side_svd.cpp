#include "short_side_svd.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <vector>

#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk::detail {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

/// An orthonormal basis of the part of Y orthogonal to the orthonormal columns of K, without
/// the directions whose norm outside span(K) is below `floor` (round-off: a block the space
/// already holds adds nothing): two rounds of block Gram-Schmidt, each with an SVQB basis
/// (Stathopoulos and Wu 2002: Y V Lambda^-1/2 from the eigenpairs of Y^T Y), the first dropping
/// the small directions, the second restoring orthogonality. May have fewer columns than Y, or
/// none.
MatrixXd deflated_complement(const MatrixXd& K, MatrixXd Y, double floor) {
  for (int round = 0; round < 2; ++round) {
    Y -= K * (K.transpose() * Y);
    const MatrixXd G = Y.transpose() * Y;
    const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(G);
    // Past the first round Y is orthonormal to about 1e-6: anything far below 1 collapsed.
    const double keep_above = round == 0 ? floor * floor : 0.25;
    std::vector<Index> kept;
    for (Index j = 0; j < G.cols(); ++j)
      if (eig.eigenvalues()(j) > keep_above) kept.push_back(j);
    if (kept.empty()) return MatrixXd(Y.rows(), 0);
    MatrixXd T(G.cols(), Index(kept.size()));
    for (std::size_t j = 0; j < kept.size(); ++j)
      T.col(Index(j)) = eig.eigenvectors().col(kept[j]) / std::sqrt(eig.eigenvalues()(kept[j]));
    Y = Y * T;
  }
  return Y;
}

/// b orthonormal columns spanning range(Y) (Householder: still b columns for Y of lower rank).
MatrixXd orthonormal_columns(const MatrixXd& Y) {
  Eigen::HouseholderQR<MatrixXd> qr(Y);
  return qr.householderQ() * MatrixXd::Identity(Y.rows(), Y.cols());
}

/// The width b of the first block: the rank plus the method's oversampling.
Index block_width(const SvdOptions& o, int r, Index cap) {
  const bool krylov = o.method == SvdMethod::BlockKrylov;
  return std::min<Index>(r + (krylov ? o.krylov_oversampling : o.oversampling), cap);
}
}  // namespace

Index short_side_steps(const SvdOptions& o, int r, Index cap) {
  if (o.method != SvdMethod::BlockKrylov) return o.power_iterations;
  return std::max<Index>(0, std::min<Index>(o.krylov_iterations, cap / block_width(o, r, cap) - 1));
}

ShortSideResult short_side_svd(const GramProducts& p, int r, const SvdOptions& o) {
  const Index d = p.dim;
  APTK_CHECK(r >= 1 && r <= p.cap && p.cap <= d, "rank ", r, " from a short side of ", d);
  const bool krylov = o.method == SvdMethod::BlockKrylov;
  APTK_CHECK(krylov || o.method == SvdMethod::Randomized, "short-side SVD by ", to_string(o.method));
  const Index b = block_width(o, r, p.cap), steps = short_side_steps(o, r, p.cap);

  MatrixXd omega(d, b);
  Rng rng(o.seed);
  for (Index j = 0; j < b; ++j)
    for (Index i = 0; i < d; ++i) omega(i, j) = rng.normal();
  MatrixXd first = p.gram(omega);
  // The test matrix is finite: a NaN or an infinity here came from the data.
  if (!first.allFinite()) throw InputError("truncated SVD: the data hold a value that is not a finite number (NaN or infinity)");
  double g_norm = first.colwise().norm().cwiseQuotient(omega.colwise().norm()).maxCoeff();  // <= ||G||
  MatrixXd K = orthonormal_columns(first);
  MatrixXd GK(d, 0);  // G times K's blocks before the last (Krylov)
  Index last = 0, last_width = b;
  ShortSideResult res;
  for (Index i = 0; i < steps; ++i) {
    MatrixXd Y = p.gram(K.middleCols(last, last_width));
    if (!krylov) {  // subspace iteration: the new block replaces the old
      K = orthonormal_columns(Y);
    } else {
      GK.conservativeResize(d, GK.cols() + last_width);
      GK.rightCols(last_width) = Y;
      // Round-off in G's products is relative to ||G|| = sigma_1^2 (the largest column norm of
      // any product so far estimates it), and a direction of singular value sigma_j enters at
      // sigma_j^2: the floor is 1e-12 ||G||, directions below 1e-6 sigma_1. (At 1e-10 of each
      // block's norm, a smooth 200^3 tensor lost its sigma_10 = 1e-5 sigma_1, and its error
      // rose 16%; relative to a block of small directions, round-off passed for new ones.)
      g_norm = std::max(g_norm, std::sqrt(Y.colwise().squaredNorm().maxCoeff()));
      const MatrixXd next = deflated_complement(K, std::move(Y), 1e-12 * g_norm);
      if (next.cols() == 0) {
        res.invariant = true;
        break;
      }
      last = K.cols();
      last_width = next.cols();
      K.conservativeResize(d, last + last_width);
      K.rightCols(last_width) = next;
    }
    ++res.iterations;
    if (p.keep_going && !p.keep_going(int(i + 1))) {
      res.cancelled = true;
      break;
    }
  }

  // Rayleigh-Ritz: H = K^T G K from the products at hand; the last block's own part,
  // K_last^T G K_last, is projected_gram (one product of A).
  const Index w = K.cols(), known = GK.cols();
  MatrixXd H(w, w);
  H.leftCols(known) = K.transpose() * GK;
  if (!res.invariant) {
    H.topRightCorner(known, w - known) = GK.transpose() * K.rightCols(w - known);
    H.bottomRightCorner(w - known, w - known) = p.projected_gram(K.rightCols(w - known));
  }
  H = 0.5 * (H + H.transpose()).eval();
  const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(H);  // ascending
  res.sigma = eig.eigenvalues().tail(r).reverse().cwiseMax(0.0).cwiseSqrt();
  res.V = K * eig.eigenvectors().rightCols(r).rowwise().reverse();
  return res;
}

}  // namespace aptk::detail
