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

namespace {

// Passive sets up to this size are factored in fixed-capacity storage, off the heap.
constexpr int kSmall = 24;
using SmallMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kSmall, kSmall>;
using SmallVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kSmall, 1>;

/// z = 0 but on `set`, where it solves Q(set, set) z = q(set) (plus the ridge on the diagonal).
template <class M, class V>
void solve_on(const MatrixXd& Q, const VectorXd& q, const std::vector<Index>& set, double ridge, VectorXd& z) {
  const Index p = Index(set.size());
  M Qp(p, p);
  V qp(p);
  for (Index a = 0; a < p; ++a) {
    qp(a) = q(set[std::size_t(a)]);
    for (Index b = 0; b < p; ++b) Qp(a, b) = Q(set[std::size_t(a)], set[std::size_t(b)]);
  }
  Qp.diagonal().array() += ridge;
  const V zp = Qp.ldlt().solve(qp);
  z.setZero();
  for (Index a = 0; a < p; ++a) z(set[std::size_t(a)]) = zp(a);
}

}  // namespace

void NnlsSolver::solve_passive(const MatrixXd& Q, const VectorXd& q, double ridge) {
  passive_set_.clear();
  for (Index j = 0; j < q.size(); ++j)
    if (passive_[std::size_t(j)]) passive_set_.push_back(j);
  if (passive_set_.size() <= std::size_t(kSmall)) solve_on<SmallMatrix, SmallVector>(Q, q, passive_set_, ridge, z_);
  else solve_on<MatrixXd, VectorXd>(Q, q, passive_set_, ridge, z_);
}

// The inner loop: from a feasible x, move to the passive set's unconstrained minimizer,
// dropping variables that would turn negative on the way.
void NnlsSolver::settle(const MatrixXd& Q, const VectorXd& q, double scale, double tol) {
  const Index n = q.size();
  for (int inner = 0; inner < 3 * n + 10; ++inner) {
    // A tiny ridge keeps rank-deficient passive sets solvable.
    solve_passive(Q, q, 1e-14 * scale);
    bool feasible = true;
    for (Index j = 0; j < n; ++j)
      if (passive_[std::size_t(j)] && z_(j) <= 0) feasible = false;
    if (feasible) {
      x_ = z_;
      return;
    }
    // Step from x toward z until the first passive variable hits zero.
    double alpha = 1.0;
    for (Index j = 0; j < n; ++j)
      if (passive_[std::size_t(j)] && z_(j) <= 0) alpha = std::min(alpha, x_(j) / (x_(j) - z_(j)));
    x_ += alpha * (z_ - x_);
    for (Index j = 0; j < n; ++j)
      if (passive_[std::size_t(j)] && x_(j) <= tol / scale * std::max(1.0, x_.cwiseAbs().maxCoeff())) {
        passive_[std::size_t(j)] = 0;
        x_(j) = 0;
      }
  }
}

const VectorXd& NnlsSolver::solve(const MatrixXd& Q, const VectorXd& q, int max_iterations,
                                  const VectorXd* warm_start) {
  const Index n = q.size();
  APTK_CHECK(Q.rows() == n && Q.cols() == n, "Q is ", Q.rows(), "x", Q.cols(), ", q has ", n);
  APTK_CHECK(!warm_start || warm_start->size() == n, "warm start has ", warm_start ? warm_start->size() : 0,
             " entries, q has ", n);
  if (max_iterations <= 0) max_iterations = int(3 * n) + 10;
  iterations_ = 0;
  converged_ = true;
  x_.setZero(n);
  if (n == 0) return x_;
  z_.resize(n);
  w_.resize(n);
  product_.resize(n);
  passive_.assign(std::size_t(n), 0);
  passive_set_.reserve(std::size_t(n));
  const double scale = std::max({Q.cwiseAbs().maxCoeff(), q.cwiseAbs().maxCoeff(), 1e-300});
  const double tol = 1e3 * std::numeric_limits<double>::epsilon() * scale * double(n);
  if (warm_start) {
    // Start from the support of a previous solution: in alternating schemes it
    // barely changes, so a few outer iterations replace up to n.
    x_ = warm_start->cwiseMax(0.0);
    bool any = false;
    for (Index j = 0; j < n; ++j) any |= (passive_[std::size_t(j)] = x_(j) > 0) != 0;
    if (any) settle(Q, q, scale, tol);
  }
  auto negative_gradient = [&] {
    product_.noalias() = Q * x_;
    w_ = q - product_;
  };
  negative_gradient();
  while (iterations_ < max_iterations) {
    Index best = -1;
    double wmax = tol;
    for (Index j = 0; j < n; ++j)
      if (!passive_[std::size_t(j)] && w_(j) > wmax) {
        wmax = w_(j);
        best = j;
      }
    if (best < 0) return x_;  // KKT satisfied
    ++iterations_;
    passive_[std::size_t(best)] = 1;
    settle(Q, q, scale, tol);
    negative_gradient();
  }
  converged_ = false;
  return x_;
}

NnlsResult nnls_normal(const MatrixXd& Q, const VectorXd& q, int max_iterations, const VectorXd* warm_start) {
  NnlsSolver solver;
  NnlsResult r;
  r.x = solver.solve(Q, q, max_iterations, warm_start);
  r.summary.iterations = solver.iterations();
  if (!solver.converged()) {
    r.summary.status = Status::NoConvergence;
    r.summary.message = detail::concat("reached ", r.summary.iterations, " active-set iterations");
  }
  return r;
}

NnlsResult nnls(const MatrixXd& A, const VectorXd& b, int max_iterations) {
  APTK_CHECK(A.rows() == b.size(), "A has ", A.rows(), " rows, b has ", b.size());
  return nnls_normal(A.transpose() * A, A.transpose() * b, max_iterations);
}

}  // namespace aptk
