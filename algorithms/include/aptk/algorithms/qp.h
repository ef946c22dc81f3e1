// Small dense convex quadratic programs, the sub-problems of ACLS:
//   minimize 1/2 x^T Q x - q^T x
//   subject to E x = f,  A x <= b,  lower <= x <= upper
// by the dual active-set method of Goldfarb and Idnani (1983): it starts from
// the unconstrained minimum, needs no feasible starting point, and reports
// infeasibility by naming the constraint that cannot be met. Equalities are
// eliminated first (null-space method). Q must be positive semi-definite; a
// ridge of 1e-12 times its mean diagonal makes it definite (a change far below
// the data's precision). Sized for tens of unknowns: factorizations are
// recomputed at each active-set change rather than updated.
#pragma once

#include <string>
#include <vector>

#include "aptk/core/eigen.h"

#include "aptk/core/summary.h"

namespace aptk {

struct QpConstraints {
  Eigen::MatrixXd E;  ///< equality rows (p x n)
  Eigen::VectorXd f;
  Eigen::MatrixXd A;  ///< inequality rows (r x n): A x <= b
  Eigen::VectorXd b;
  Eigen::VectorXd lower;  ///< empty: -inf
  Eigen::VectorXd upper;  ///< empty: +inf
  std::vector<std::string> names;  ///< Optional names of the rows of A (for messages).

  /// Rows of all inequalities in the form G x <= h (A, then -x <= -lower, then x <= upper).
  void stacked(Eigen::Index n, Eigen::MatrixXd& G, Eigen::VectorXd& h, std::vector<std::string>& labels) const;
};

struct QpResult {
  Eigen::VectorXd x;
  Eigen::VectorXd multipliers;  ///< of the stacked inequalities (>= 0), zero where inactive
  Eigen::VectorXd equality_multipliers;
  /// status: Success; Infeasible with `message` naming the constraint that cannot be met;
  /// NumericalIssue when Q is not positive semi-definite. summary.iterations: active-set changes.
  Summary summary;
};

QpResult solve_qp(const Eigen::MatrixXd& Q, const Eigen::VectorXd& q, const QpConstraints& c);

/// max violation of the KKT conditions at a result (for tests): stationarity,
/// primal feasibility, dual feasibility and complementarity, scaled by the problem.
double kkt_residual(const Eigen::MatrixXd& Q, const Eigen::VectorXd& q, const QpConstraints& c, const QpResult& r);

}  // namespace aptk
