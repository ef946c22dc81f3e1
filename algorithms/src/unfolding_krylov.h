// The leading left singular vectors of a tensor unfolding T_(n) (I_n x J, J the product of the
// other modes) from its short side: the randomized HOSVD's mode SVDs.
//
// A truncated SVD of the unfolding as a general operator keeps J-long blocks (its Krylov basis
// or A^T Q): 160000 x 40 doubles, 51 MB, for a 400^3 tensor. A Tucker mode needs only U, so
// here every basis has I_n rows and each pass streams T once through
// UnfoldingOperator::gram_times, which applies a block of T_(n)'s columns twice while it is in
// cache.
#pragma once

#include "aptk/algorithms/multilinear.h"
#include "aptk/algorithms/svd.h"

namespace aptk::detail {

/// U (I_n x r, orthonormal) and sigma (r, decreasing), with G = T_(n) T_(n)^T and Omega an
/// I_n x b Gaussian matrix from o.seed:
/// - BlockKrylov: Musco and Musco (2015), Algorithm 2, on T_(n)^T (the wide unfolding sketched
///   on its short side, as truncated_svd does), with the Rayleigh-Ritz step on the left side:
///   an orthonormal basis K of [G Omega, G^2 Omega, ..., G^(q+1) Omega] (b = r +
///   krylov_oversampling, q = krylov_iterations), then the top eigenvectors of K^T G K. The
///   products G K are kept from the iteration, but for the last block, whose part is the Gram
///   matrix of T_(n)^T K_q: q + 2 passes over T, 2q + 3 products of b columns.
/// - Randomized: Halko, Martinsson and Tropp (2011), Algorithm 4.4 (subspace iteration,
///   re-orthonormalized at every step; b = r + oversampling, q = power_iterations) on
///   T_(n)^T: the basis of G^(q+1) Omega, then the same Rayleigh-Ritz step; q + 2 passes.
/// The spaces are the general methods' (T_(n) times their bases), and Rayleigh-Ritz on the
/// short side is at least as accurate: ||T_(n) - K K^T T_(n)|| <= ||T_(n) - T_(n) P|| for P the
/// projector on the long-side basis.
template <class S>
void unfolding_left_singular_vectors(const UnfoldingOperator<S>& A, int r, const SvdOptions& o, Eigen::MatrixXd& U,
                                     Eigen::VectorXd& sigma);

}  // namespace aptk::detail
