// Truncated SVDs from the short side: the randomized methods' spaces built in R^d, d = min(m, n),
// with every product of the long side streamed and none kept.
//
// The published range finders keep m-long blocks (Halko's sketch, Musco and Musco's Krylov
// basis K and A^T K): 200000 x 80 doubles, 128 MB, for a rank-16 block Krylov SVD of a
// 200000 x 500 matrix with q = 4. Their right spaces are A^T times those bases, i.e.
// [G Omega, G^2 Omega, ...] for G = A^T A and a Gaussian d x b Omega; built there, every basis
// has d rows, each step is one product of G (one read of A where the operator fuses it:
// LinearOperator::apply_gram), and Rayleigh-Ritz on that side, V from the eigenvectors of
// K^T G K, is at least as accurate as the left-side one: K spans A^T Q for the published left
// basis Q, and A P_K is the best approximation of A with rows in that span, which Q Q^T A also
// has (so ||A - A P_K|| <= ||A - Q Q^T A||). The long factor is one product, U = A V / sigma.
// A tensor unfolding (Tucker's mode SVDs) is served the same way from its row side.
#pragma once

#include <functional>

#include "aptk/algorithms/svd.h"

namespace aptk::detail {

/// What the short-side iteration needs of the matrix.
struct GramProducts {
  Eigen::Index dim = 0;  ///< d: rows of every basis
  Eigen::Index cap = 0;  ///< min(m, n): the space stops before it passes this many columns
  std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)> gram;            ///< G X (d x p)
  std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)> projected_gram;  ///< K^T G K = (A K)^T (A K)
  std::function<bool(int)> keep_going;  ///< after step i (from 1): false cancels (may be empty)
};

struct ShortSideResult {
  Eigen::MatrixXd V;      ///< d x r, orthonormal: the leading eigenvectors of G in the space
  Eigen::VectorXd sigma;  ///< r, decreasing: the square roots of their Ritz values
  int iterations = 0;     ///< Krylov blocks or power steps run after the first product
  bool invariant = false; ///< Krylov: a block added nothing (the space is exact)
  bool cancelled = false;
};

/// U-free leading singular vectors for `o.method`, with Omega Gaussian from o.seed:
/// - BlockKrylov: Musco and Musco (2015), Algorithm 2, with the space [G Omega, ...,
///   G^(q+1) Omega] (b = r + krylov_oversampling, q = krylov_iterations) and Rayleigh-Ritz on
///   this side. G K is kept from the iteration but for the last block, whose part is
///   projected_gram: q + 1 products of G and one projection.
/// - Randomized: Halko, Martinsson and Tropp (2011), Algorithm 4.4 (subspace iteration,
///   re-orthonormalized at every step; b = r + oversampling, q = power_iterations): the basis of
///   G^(q+1) Omega, then the same Rayleigh-Ritz step.
ShortSideResult short_side_svd(const GramProducts& products, int r, const SvdOptions& o);

/// How many steps short_side_svd takes after its first product (for a progress bar's total):
/// Krylov blocks, capped where the space would pass `cap` columns, or power iterations.
Eigen::Index short_side_steps(const SvdOptions& o, int r, Eigen::Index cap);

}  // namespace aptk::detail
