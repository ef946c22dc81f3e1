// Bound-constrained linear least squares over any LinearOperator:
//
//   minimize 1/2 ||A x - b||^2 + lambda/2 ||x||^2   subject to  lower <= x <= upper,
//
// by gradient projection with conjugate gradients on the free face (GPCG, More and
// Toraldo 1991). Its gradient step is the spectral projected gradient (Birgin, Martinez
// and Raydan 2000, SPG2): the Barzilai-Borwein length, projected onto the box, accepted
// by a non-monotone Armijo search over the last few objective values (free: along a line
// the residual is A x + t A d). It picks which entries sit on their bounds; a few CG steps
// on the others then converge where gradient steps alone crawl. Only products with A and
// A^T are used, so it runs matrix-free on CSR, H-matrix, dense and procedural transports
// alike: projector compensation (aptk compensate) is its main use.
#pragma once

#include <optional>

#include "aptk/core/linear_operator.h"
#include "aptk/core/progress.h"
#include "aptk/core/summary.h"

namespace aptk {

struct BoundedLeastSquaresOptions {
  double lower = 0.0;            ///< Lower bound of every x_i (may be -inf).
  double upper = 1.0;            ///< Upper bound of every x_i (may be +inf), >= lower.
  double regularization = 0.0;   ///< lambda >= 0: Tikhonov weight, in units of ||A||_F^2 / cols.
  int max_iterations = 500;
  /// Stop when the projected gradient's largest entry falls below this fraction of its
  /// value at the start (the first-order optimality measure of SPG).
  double tolerance = 1e-6;
  int memory = 10;               ///< Objective values the non-monotone line search compares against.
  /// Conjugate-gradient steps on the free entries after each gradient step (GPCG's face
  /// phase); 0 gives plain SPG.
  int cg_iterations = 10;
  int threads = 0;
  ProgressCallback progress;

  void validate() const;
  OptionValues describe() const;
};

struct BoundedLeastSquaresResult {
  Eigen::VectorXd x;
  Eigen::VectorXd Ax;               ///< A x, the prediction.
  double residual_norm = 0;         ///< ||A x - b||.
  double relative_residual = 0;     ///< ||A x - b|| / ||b||.
  double projected_gradient = 0;    ///< Largest entry of P(x - g) - x at the end.
  Eigen::Index at_lower = 0, at_upper = 0;  ///< Entries on their bounds.
  std::vector<double> objective;    ///< Per iteration (for convergence plots).
  Summary summary;
};

/// x0: a start (projected onto the box); by default the middle of the box (or 0 when
/// unbounded). Throws InputError for sizes that do not match or non-finite input.
BoundedLeastSquaresResult bounded_least_squares(const LinearOperator& A, const Eigen::VectorXd& b,
                                                const BoundedLeastSquaresOptions& options = {},
                                                const std::optional<Eigen::VectorXd>& x0 = std::nullopt);

}  // namespace aptk
