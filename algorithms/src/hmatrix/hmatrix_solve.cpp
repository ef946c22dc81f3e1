#include "aptk/algorithms/hmatrix/hmatrix_solve.h"

#include <cmath>
#include <limits>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string_view to_string(HSolveMethod m) noexcept {
  switch (m) {
    case HSolveMethod::Gmres: return "gmres";
    case HSolveMethod::Lu: return "lu";
    case HSolveMethod::Cholesky: return "cholesky";
  }
  return "?";
}

HSolveMethod parse_hsolve_method(std::string_view s) {
  for (HSolveMethod m : {HSolveMethod::Gmres, HSolveMethod::Lu, HSolveMethod::Cholesky})
    if (to_string(m) == s) return m;
  throw InputError(concat("solve method '", s, "' is unknown; expected gmres, lu or cholesky"));
}

void HSolveOptions::validate() const {
  if (!std::isfinite(shift)) throw InputError(concat("HSolveOptions::shift = ", shift, ": must be finite"));
  if (!(lu_eps > 0 && lu_eps < 1)) throw InputError(concat("HSolveOptions::lu_eps = ", lu_eps, ": must be in (0, 1)"));
  if (!(precondition_eps >= 0 && precondition_eps < 1))
    throw InputError(concat("HSolveOptions::precondition_eps = ", precondition_eps, ": must be in [0, 1) (0: none)"));
  gmres.validate();
}

OptionValues HSolveOptions::describe() const {
  OptionValues v{{"method", std::string(to_string(method))},
                 {"shift", concat(shift)},
                 {"lu_eps", concat(lu_eps)},
                 {"precondition_eps", concat(precondition_eps)},
                 {"threads", std::to_string(threads)}};
  for (auto& kv : gmres.describe())
    if (kv.first != "threads") v.push_back({"gmres." + kv.first, kv.second});
  return v;
}

HSolveResult hmatrix_solve(const HMatrix& H, const MatrixXd& B, const HSolveOptions& o) {
  o.validate();
  if (B.rows() != H.rows())
    throw InputError(concat("right-hand side of ", B.rows(), " rows for a ", H.rows(), " x ", H.cols(), " H-matrix"));
  if (!B.allFinite()) throw InputError("the right-hand side has non-finite values");
  ThreadScope threads(o.threads);
  Stopwatch clock;
  HSolveResult r;
  Summary& s = r.summary;
  s.method = "hmatrix-solve-" + std::string(to_string(o.method));
  s.options = o.describe();
  s.threads_requested = o.threads;
  s.threads_used = ThreadScope::current();
  const bool direct = o.method != HSolveMethod::Gmres;
  std::optional<HLu> lu;
  if (direct || o.precondition_eps > 0) {
    HLuOptions lo;
    lo.kind = o.method == HSolveMethod::Cholesky ? HFactorization::Cholesky : HFactorization::Lu;
    lo.eps = direct ? o.lu_eps : o.precondition_eps;
    lo.shift = o.shift;
    lo.threads = o.threads;
    lo.progress = o.progress;
    lu = HLu::factorize(H, lo);
    if (!lu->summary().usable()) {
      r.X = MatrixXd::Zero(B.rows(), B.cols());
      r.relative_residual = std::numeric_limits<double>::quiet_NaN();
      s.status = lu->summary().status;
      s.message = lu->summary().method + ": " + lu->summary().message;
      s.total_seconds = clock.seconds();
      return r;
    }
    r.log_abs_determinant = lu->log_abs_determinant();
    r.determinant_sign = lu->determinant_sign();
    r.factor_storage = lu->storage();
    r.factor_seconds = lu->summary().total_seconds;
  }
  const ShiftedOperator A(H, o.shift);
  if (direct) {
    r.X = lu->solve(B);
    s.status = Status::Success;
  } else {
    r.X = MatrixXd::Zero(B.rows(), B.cols());  // columns GMRES did not reach stay 0
    GmresOptions go = o.gmres;
    go.progress = o.progress;
    go.threads = o.threads;
    const Preconditioner M =
        lu ? Preconditioner([&](const VectorXd& v) { return VectorXd(lu->solve(v).col(0)); }) : Preconditioner();
    s.status = Status::Success;
    for (Eigen::Index j = 0; j < B.cols(); ++j) {
      const GmresResult g = gmres(A, B.col(j), go, M);
      r.X.col(j) = g.x;
      r.iterations += g.summary.iterations;
      if (g.summary.status != Status::Success) {  // the worst column's status and reason
        s.status = g.summary.status;
        s.message = concat("column ", j, ": ", g.summary.message);
        if (!usable(s.status) || s.status == Status::Cancelled) break;
      }
    }
    s.iterations = r.iterations;
  }
  r.relative_residual = (A.times(r.X) - B).norm() / std::max(1e-300, B.norm());
  if (s.message.empty())
    s.message = concat("relative residual ", r.relative_residual, direct ? "" : concat(" after ", r.iterations, " GMRES iterations"));
  s.total_seconds = clock.seconds();
  return r;
}

}  // namespace aptk
