// Non-negative least squares: min ||A x - b||^2 subject to x >= 0, by the
// active-set method of Lawson and Hanson (1974, chapter 23), on the normal
// equations Q = A^T A, q = A^T b (the form ACLS and the per-texel projections
// use when A is tall: Q is small even when A has thousands of rows).
//
// At the solution the KKT conditions hold: x >= 0, the gradient g = Q x - q is
// >= -tol where x = 0 and |g| <= tol where x > 0, with tol relative to the
// problem's scale.
#pragma once

#include <vector>

#include "aptk/core/eigen.h"

#include "aptk/core/summary.h"

namespace aptk {

struct NnlsResult {
  Eigen::VectorXd x;
  /// summary.iterations: outer (active-set) iterations; summary.status: Success, or
  /// NoConvergence when the iteration cap was reached (x is then feasible but not optimal).
  Summary summary;
};

/// Minimizes 1/2 x^T Q x - q^T x over x >= 0 (Q symmetric positive semi-definite).
/// `max_iterations` <= 0 means 3 n. `warm_start` (>= 0, n entries) seeds the active set
/// with its support: the same solution, usually in far fewer iterations when a
/// previous solve of a nearby problem is at hand.
NnlsResult nnls_normal(const Eigen::MatrixXd& Q, const Eigen::VectorXd& q, int max_iterations = 0,
                       const Eigen::VectorXd* warm_start = nullptr);
/// Minimizes ||A x - b|| over x >= 0.
NnlsResult nnls(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, int max_iterations = 0);

/// nnls_normal with its buffers kept between calls, for many small problems (one solver per
/// thread): once it has seen the largest size, a solve touches no heap. The same results.
class NnlsSolver {
 public:
  /// As nnls_normal; the solution stays valid until the next call.
  const Eigen::VectorXd& solve(const Eigen::MatrixXd& Q, const Eigen::VectorXd& q, int max_iterations = 0,
                               const Eigen::VectorXd* warm_start = nullptr);
  /// Of the last solve: active-set iterations, and whether they ended before the cap.
  int iterations() const { return iterations_; }
  bool converged() const { return converged_; }

 private:
  void solve_passive(const Eigen::MatrixXd& Q, const Eigen::VectorXd& q, double ridge);
  void settle(const Eigen::MatrixXd& Q, const Eigen::VectorXd& q, double scale, double tol);

  Eigen::VectorXd x_, z_, w_, product_;
  std::vector<Eigen::Index> passive_set_;
  std::vector<char> passive_;
  int iterations_ = 0;
  bool converged_ = true;
};

}  // namespace aptk
