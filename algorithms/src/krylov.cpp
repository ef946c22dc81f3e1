#include "aptk/algorithms/krylov.h"

#include <cmath>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void GmresOptions::validate() const {
  if (restart < 1) throw InputError(concat("GmresOptions::restart = ", restart, ": must be >= 1"));
  if (max_iterations < 1) throw InputError(concat("GmresOptions::max_iterations = ", max_iterations, ": must be >= 1"));
  if (!(tolerance > 0 && tolerance < 1)) throw InputError(concat("GmresOptions::tolerance = ", tolerance, ": must be in (0, 1)"));
}

OptionValues GmresOptions::describe() const {
  return {{"restart", std::to_string(restart)},
          {"max_iterations", std::to_string(max_iterations)},
          {"tolerance", concat(tolerance)},
          {"threads", std::to_string(threads)}};
}

ShiftedOperator::ShiftedOperator(const LinearOperator& A, double shift) : A_(A), shift_(shift) {
  if (A.rows() != A.cols()) throw InputError(concat("A + shift I: A is ", A.rows(), " x ", A.cols(), ", not square"));
  if (!std::isfinite(shift)) throw InputError(concat("shift = ", shift, ": must be finite"));
}

void ShiftedOperator::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  A_.apply(X, Y);
  if (shift_ != 0) Y += shift_ * X;
}

void ShiftedOperator::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  A_.apply_transpose(X, Y);
  if (shift_ != 0) Y += shift_ * X;
}

std::string ShiftedOperator::describe() const { return concat(A_.describe(), " + ", shift_, " I"); }

GmresResult gmres(const LinearOperator& A, const VectorXd& b, const GmresOptions& o, const Preconditioner& M,
                  const std::optional<VectorXd>& x0) {
  o.validate();
  const Index n = A.rows();
  if (A.cols() != n) throw InputError(concat("GMRES: the operator is ", A.rows(), " x ", A.cols(), "; expected a square one"));
  if (b.size() != n) throw InputError(concat("GMRES: right-hand side of ", b.size(), " entries for ", n, " rows"));
  if (!b.allFinite()) throw InputError("GMRES: the right-hand side has non-finite entries");
  if (x0 && x0->size() != n) throw InputError(concat("GMRES: start of ", x0->size(), " entries for ", n, " unknowns"));
  ThreadScope threads(o.threads);
  Stopwatch clock;
  GmresResult res;
  Summary& s = res.summary;
  s.method = M ? "gmres-preconditioned" : "gmres";
  s.options = o.describe();
  s.threads_requested = o.threads;
  s.threads_used = ThreadScope::current();
  auto apply_m = [&](const VectorXd& v) { return M ? M(v) : v; };
  VectorXd x = x0 ? *x0 : VectorXd::Zero(n);
  const double bnorm = b.norm();
  if (bnorm == 0) {
    res.x = VectorXd::Zero(n);
    s.message = "b = 0: x = 0";
    return res;
  }
  ProgressReporter progress(o.progress, s.method, std::size_t(o.max_iterations));
  const int m = std::min<int>(o.restart, int(n));
  int products = 0;
  s.status = Status::NoConvergence;
  s.message = concat("stopped after ", o.max_iterations, " iterations");
  VectorXd r = b - A.times(x).col(0);
  double beta = r.norm();
  while (products < o.max_iterations) {
    if (beta <= o.tolerance * bnorm) {
      s.status = Status::Success;
      break;
    }
    // One cycle: Arnoldi on A M^-1 from r (modified Gram-Schmidt, reorthogonalized once),
    // the least-squares problem kept triangular by Givens rotations.
    MatrixXd V(n, m + 1), H = MatrixXd::Zero(m + 1, m);
    VectorXd cs = VectorXd::Zero(m), sn = VectorXd::Zero(m), g = VectorXd::Zero(m + 1);
    V.col(0) = r / beta;
    g(0) = beta;
    int j = 0;
    for (; j < m && products < o.max_iterations; ++j) {
      VectorXd w = A.times(apply_m(V.col(j))).col(0);
      ++products;
      for (int pass = 0; pass < 2; ++pass)
        for (int i = 0; i <= j; ++i) {
          const double h = V.col(i).dot(w);
          H(i, j) += h;
          w -= h * V.col(i);
        }
      H(j + 1, j) = w.norm();
      if (H(j + 1, j) > 0) V.col(j + 1) = w / H(j + 1, j);
      for (int i = 0; i < j; ++i) {  // earlier rotations on the new column
        const double t = cs(i) * H(i, j) + sn(i) * H(i + 1, j);
        H(i + 1, j) = -sn(i) * H(i, j) + cs(i) * H(i + 1, j);
        H(i, j) = t;
      }
      const double rho = std::hypot(H(j, j), H(j + 1, j));
      cs(j) = rho > 0 ? H(j, j) / rho : 1.0;
      sn(j) = rho > 0 ? H(j + 1, j) / rho : 0.0;
      H(j, j) = rho;
      H(j + 1, j) = 0;
      g(j + 1) = -sn(j) * g(j);
      g(j) = cs(j) * g(j);
      const double rel = std::fabs(g(j + 1)) / bnorm;
      res.residuals.push_back(rel);
      if (!progress.update(std::size_t(products), concat("relative residual ", rel))) {
        s.status = Status::Cancelled;
        s.message = concat("cancelled after ", products, " iterations");
        ++j;
        break;
      }
      if (rel <= o.tolerance || H(j, j) == 0) {
        ++j;
        break;
      }
    }
    // x += M^-1 V y, y from the triangular system.
    // A zero last pivot (the new direction was already in the space): leave that column out.
    const int used = j > 0 && H(j - 1, j - 1) == 0 ? j - 1 : j;
    if (used > 0) {
      const VectorXd y = H.topLeftCorner(used, used).triangularView<Eigen::Upper>().solve(g.head(used));
      x += apply_m(V.leftCols(used) * y);
    }
    r = b - A.times(x).col(0);
    beta = r.norm();
    if (!std::isfinite(beta)) {
      s.status = Status::NumericalIssue;
      s.message = concat("the residual became ", beta, " after ", products, " iterations");
      break;
    }
    if (s.status == Status::Cancelled) break;
  }
  if (beta <= o.tolerance * bnorm && s.status != Status::Cancelled && s.status != Status::NumericalIssue) {
    s.status = Status::Success;
    s.message = concat("relative residual ", beta / bnorm, " <= ", o.tolerance, " after ", products, " iterations");
  }
  s.iterations = products;
  s.total_seconds = clock.seconds();
  res.x = std::move(x);
  res.relative_residual = beta / bnorm;
  return res;
}

}  // namespace aptk
