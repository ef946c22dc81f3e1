#include "aptk/algorithms/nnls.h"

#include <Eigen/Cholesky>

#include <cmath>
#include <limits>
#include <vector>

#include "aptk/core/error.h"

namespace aptk {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

NnlsResult nnls_normal(const MatrixXd& Q, const VectorXd& q, int max_iterations, const VectorXd* warm_start) {
  const Index n = q.size();
  APTK_CHECK(Q.rows() == n && Q.cols() == n, "Q is ", Q.rows(), "x", Q.cols(), ", q has ", n);
  APTK_CHECK(!warm_start || warm_start->size() == n, "warm start has ", warm_start ? warm_start->size() : 0,
             " entries, q has ", n);
  if (max_iterations <= 0) max_iterations = int(3 * n) + 10;
  NnlsResult r;
  r.x = VectorXd::Zero(n);
  if (n == 0) return r;
  const double scale = std::max({Q.cwiseAbs().maxCoeff(), q.cwiseAbs().maxCoeff(), 1e-300});
  const double tol = 1e3 * std::numeric_limits<double>::epsilon() * scale * double(n);
  std::vector<char> passive(std::size_t(n), 0);
  auto solve_passive = [&](VectorXd& z) {
    std::vector<Index> idx;
    for (Index j = 0; j < n; ++j)
      if (passive[std::size_t(j)]) idx.push_back(j);
    const Index p = Index(idx.size());
    MatrixXd Qp(p, p);
    VectorXd qp(p);
    for (Index a = 0; a < p; ++a) {
      qp(a) = q(idx[std::size_t(a)]);
      for (Index b = 0; b < p; ++b) Qp(a, b) = Q(idx[std::size_t(a)], idx[std::size_t(b)]);
    }
    // A tiny ridge keeps rank-deficient passive sets solvable.
    Qp.diagonal().array() += 1e-14 * scale;
    const VectorXd zp = Qp.ldlt().solve(qp);
    z.setZero(n);
    for (Index a = 0; a < p; ++a) z(idx[std::size_t(a)]) = zp(a);
  };
  // The inner loop: from a feasible x, move to the passive set's unconstrained
  // minimizer, dropping variables that would turn negative on the way.
  VectorXd z;
  auto settle = [&] {
    for (int inner = 0; inner < 3 * n + 10; ++inner) {
      solve_passive(z);
      bool feasible = true;
      for (Index j = 0; j < n; ++j)
        if (passive[std::size_t(j)] && z(j) <= 0) feasible = false;
      if (feasible) {
        r.x = z;
        return;
      }
      // Step from x toward z until the first passive variable hits zero.
      double alpha = 1.0;
      for (Index j = 0; j < n; ++j)
        if (passive[std::size_t(j)] && z(j) <= 0) alpha = std::min(alpha, r.x(j) / (r.x(j) - z(j)));
      r.x += alpha * (z - r.x);
      for (Index j = 0; j < n; ++j)
        if (passive[std::size_t(j)] && r.x(j) <= tol / scale * std::max(1.0, r.x.cwiseAbs().maxCoeff())) {
          passive[std::size_t(j)] = 0;
          r.x(j) = 0;
        }
    }
  };
  if (warm_start) {
    // Start from the support of a previous solution: in alternating schemes it
    // barely changes, so a few outer iterations replace up to n.
    r.x = warm_start->cwiseMax(0.0);
    bool any = false;
    for (Index j = 0; j < n; ++j) any |= (passive[std::size_t(j)] = r.x(j) > 0) != 0;
    if (any) settle();
  }
  VectorXd w = q - Q * r.x;  // the negative gradient
  while (r.summary.iterations < max_iterations) {
    Index best = -1;
    double wmax = tol;
    for (Index j = 0; j < n; ++j)
      if (!passive[std::size_t(j)] && w(j) > wmax) {
        wmax = w(j);
        best = j;
      }
    if (best < 0) return r;  // KKT satisfied
    ++r.summary.iterations;
    passive[std::size_t(best)] = 1;
    settle();
    w = q - Q * r.x;
  }
  r.summary.status = Status::NoConvergence;
  r.summary.message = detail::concat("reached ", max_iterations, " active-set iterations");
  return r;
}

NnlsResult nnls(const MatrixXd& A, const VectorXd& b, int max_iterations) {
  APTK_CHECK(A.rows() == b.size(), "A has ", A.rows(), " rows, b has ", b.size());
  return nnls_normal(A.transpose() * A, A.transpose() * b, max_iterations);
}

}  // namespace aptk
