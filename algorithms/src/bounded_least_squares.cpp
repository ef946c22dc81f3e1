#include "aptk/algorithms/bounded_least_squares.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::VectorXd;

void BoundedLeastSquaresOptions::validate() const {
  if (std::isnan(lower) || std::isnan(upper) || !(lower <= upper) || lower == std::numeric_limits<double>::infinity() ||
      upper == -std::numeric_limits<double>::infinity())
    throw InputError(concat("bounds [", lower, ", ", upper, "]: expected lower <= upper, each finite or infinite outward"));
  if (!(regularization >= 0) || !std::isfinite(regularization))
    throw InputError(concat("BoundedLeastSquaresOptions::regularization = ", regularization, ": must be a finite number >= 0"));
  if (max_iterations < 1) throw InputError(concat("BoundedLeastSquaresOptions::max_iterations = ", max_iterations, ": must be >= 1"));
  if (!(tolerance > 0 && tolerance < 1)) throw InputError(concat("BoundedLeastSquaresOptions::tolerance = ", tolerance, ": must be in (0, 1)"));
  if (memory < 1) throw InputError(concat("BoundedLeastSquaresOptions::memory = ", memory, ": must be >= 1"));
  if (cg_iterations < 0) throw InputError(concat("BoundedLeastSquaresOptions::cg_iterations = ", cg_iterations, ": must be >= 0"));
}

OptionValues BoundedLeastSquaresOptions::describe() const {
  return {{"lower", concat(lower)},
          {"upper", concat(upper)},
          {"regularization", concat(regularization)},
          {"max_iterations", std::to_string(max_iterations)},
          {"tolerance", concat(tolerance)},
          {"memory", std::to_string(memory)},
          {"cg_iterations", std::to_string(cg_iterations)},
          {"threads", std::to_string(threads)}};
}

BoundedLeastSquaresResult bounded_least_squares(const LinearOperator& A, const VectorXd& b,
                                                const BoundedLeastSquaresOptions& o, const std::optional<VectorXd>& x0) {
  o.validate();
  if (b.size() != A.rows())
    throw InputError(concat("bounded least squares: right-hand side of ", b.size(), " entries for ", A.rows(), " rows"));
  if (!b.allFinite()) throw InputError("bounded least squares: the right-hand side has non-finite entries");
  if (x0 && x0->size() != A.cols())
    throw InputError(concat("bounded least squares: start of ", x0->size(), " entries for ", A.cols(), " columns"));
  ThreadScope threads(o.threads);
  Stopwatch clock;
  const Index n = A.cols();
  auto project = [&](VectorXd v) {
    v = v.cwiseMax(o.lower).cwiseMin(o.upper);
    return v;
  };
  // lambda is relative to the mean squared column norm, so one value suits any scale of A.
  // (A procedural operator's ||A||_F^2 is estimated from random sign probes: E ||A z||^2 = ||A||_F^2.)
  double lambda = 0;
  if (o.regularization > 0) {
    std::optional<double> norm2 = A.squared_norm();
    if (!norm2) {
      Rng rng(1);
      Eigen::MatrixXd Z(n, 4);
      for (Index j = 0; j < Z.cols(); ++j)
        for (Index i = 0; i < n; ++i) Z(i, j) = rng.uniform() < 0.5 ? -1.0 : 1.0;
      norm2 = A.times(Z).squaredNorm() / double(Z.cols());
    }
    lambda = o.regularization * *norm2 / double(std::max<Index>(1, n));
  }

  BoundedLeastSquaresResult res;
  Summary& s = res.summary;
  s.method = o.cg_iterations > 0 ? "bounded-least-squares-gpcg" : "bounded-least-squares-spg";
  s.options = o.describe();
  s.threads_requested = o.threads;
  s.threads_used = ThreadScope::current();

  const double mid = std::isfinite(o.lower) && std::isfinite(o.upper) ? 0.5 * (o.lower + o.upper)
                     : std::isfinite(o.lower)                        ? std::max(o.lower, 0.0)
                     : std::isfinite(o.upper)                        ? std::min(o.upper, 0.0)
                                                                     : 0.0;
  VectorXd x = project(x0 ? *x0 : VectorXd::Constant(n, mid));
  VectorXd Ax = A.times(x), r = Ax - b;
  auto objective = [&](const VectorXd& rr, const VectorXd& xx) { return 0.5 * rr.squaredNorm() + 0.5 * lambda * xx.squaredNorm(); };
  double f = objective(r, x);
  VectorXd g = A.transpose_times(r) + lambda * x;
  auto pg_norm = [&](const VectorXd& xx, const VectorXd& gg) { return (project(xx - gg) - xx).lpNorm<Eigen::Infinity>(); };
  const double pg0 = pg_norm(x, g);
  double pg = pg0;
  // First step length: a gradient step that would not overshoot a quadratic along g.
  double alpha = 1.0;
  {
    const VectorXd Ag = A.times(g);
    const double gAg = Ag.squaredNorm() + lambda * g.squaredNorm();
    if (gAg > 0) alpha = g.squaredNorm() / gAg;
  }
  // The face phase of GPCG (More and Toraldo 1991): conjugate gradients on the quadratic
  // restricted to the free entries (inside the box, or on a bound with the gradient pointing
  // inward), then a projected search back into the box. It converges where gradient steps
  // alone crawl (blurry, ill-conditioned transports); the gradient step picks the face.
  auto face_cg = [&](VectorXd& xx, VectorXd& rr, VectorXd& gg, double& ff) {
    const Eigen::ArrayXd free = ((xx.array() > o.lower || gg.array() < 0) && (xx.array() < o.upper || gg.array() > 0)).cast<double>();
    VectorXd res_cg = -(gg.array() * free).matrix();
    const double res0 = res_cg.norm();
    if (res0 == 0) return;
    VectorXd z = VectorXd::Zero(n), p = res_cg, Az = VectorXd::Zero(A.rows());
    double rho = res_cg.squaredNorm();
    for (int k = 0; k < o.cg_iterations; ++k) {
      const VectorXd Ap = A.times(p);
      const VectorXd Hp = (A.transpose_times(Ap).array() * free).matrix() + lambda * p;
      const double pHp = p.dot(Hp);
      if (!(pHp > 0)) break;
      const double a = rho / pHp;
      z += a * p;
      Az += a * Ap;
      res_cg -= a * Hp;
      const double rho_new = res_cg.squaredNorm();
      if (std::sqrt(rho_new) <= 1e-3 * res0) break;
      p = res_cg + (rho_new / rho) * p;
      rho = rho_new;
    }
    // Projected search along the CG step: the whole step if it stays inside, else shorter.
    for (double t = 1.0; t > 1e-3; t *= 0.25) {
      VectorXd xc = project(xx + t * z);
      const bool inside = (xc - (xx + t * z)).lpNorm<Eigen::Infinity>() == 0;
      VectorXd rc = inside ? VectorXd(rr + t * Az) : VectorXd(A.times(xc) - b);
      const double fc = objective(rc, xc);
      if (fc < ff + 1e-4 * gg.dot(xc - xx)) {
        xx = std::move(xc);
        rr = std::move(rc);
        gg = A.transpose_times(rr) + lambda * xx;
        ff = fc;
        return;
      }
    }
  };
  std::deque<double> recent{f};
  res.objective.push_back(f);
  ProgressReporter progress(o.progress, "bounded least squares", std::size_t(o.max_iterations));
  s.status = Status::NoConvergence;
  s.message = concat("stopped after ", o.max_iterations, " iterations");
  const double f_tiny = 1e-300;
  for (int it = 1; it <= o.max_iterations; ++it) {
    if (pg <= o.tolerance * pg0 || pg == 0) {
      s.status = Status::Success;
      s.message = concat("projected gradient ", pg, " <= ", o.tolerance, " of its start ", pg0);
      s.iterations = it - 1;
      break;
    }
    const VectorXd d = project(x - alpha * g) - x;  // the spectral projected gradient direction
    const double gd = g.dot(d);
    const VectorXd Ad = A.times(d);
    const double fmax = *std::max_element(recent.begin(), recent.end());
    // Non-monotone Armijo search along d with safeguarded quadratic backtracking; along a
    // line the objective is an exact quadratic, so its minimizer is known in closed form.
    const double dAd = Ad.squaredNorm() + lambda * d.squaredNorm();
    double step = 1.0;
    VectorXd x_new, r_new;
    double f_new = 0;
    bool accepted = false;
    for (int ls = 0; ls < 40 && !accepted; ++ls) {
      x_new = x + step * d;
      r_new = r + step * Ad;
      f_new = objective(r_new, x_new);
      accepted = f_new <= fmax + 1e-4 * step * gd;
      if (accepted) break;
      const double q = dAd > 0 ? -gd / dAd : 0.5 * step;  // the quadratic's minimizer along d
      step = std::clamp(q, 0.1 * step, 0.5 * step);
    }
    if (!accepted) {  // no step along d decreases the objective: rounding level, keep x
      s.status = pg <= std::sqrt(o.tolerance) * pg0 ? Status::Success : Status::NumericalIssue;
      s.message = concat("the line search found no decrease at iteration ", it, " (projected gradient ", pg, ", ",
                         pg / pg0, " of its start)");
      s.iterations = it;
      break;
    }
    VectorXd g_new = A.transpose_times(r_new) + lambda * x_new;
    const VectorXd sx = x_new - x, sy = g_new - g;
    const double sty = sx.dot(sy);
    alpha = sty > 0 ? std::clamp(sx.squaredNorm() / sty, 1e-30, 1e30) : 1e30;
    x = std::move(x_new);
    r = std::move(r_new);
    g = std::move(g_new);
    f = f_new;
    if (o.cg_iterations > 0) face_cg(x, r, g, f);
    recent.push_back(f);
    if (int(recent.size()) > o.memory) recent.pop_front();
    res.objective.push_back(f);
    pg = pg_norm(x, g);
    s.iterations = it;
    if (!std::isfinite(f)) {
      s.status = Status::NumericalIssue;
      s.message = concat("the objective became ", f, " at iteration ", it);
      break;
    }
    if (!progress.update(std::size_t(it), concat("relative residual ", std::sqrt(2 * std::max(0.0, f - 0.5 * lambda * x.squaredNorm())) / std::max(f_tiny, b.norm())))) {
      s.status = Status::Cancelled;
      s.message = concat("cancelled after ", it, " iterations");
      break;
    }
  }
  if (s.status == Status::NoConvergence && pg <= o.tolerance * pg0) {
    s.status = Status::Success;
    s.message = concat("projected gradient ", pg, " <= ", o.tolerance, " of its start ", pg0);
  }
  res.x = std::move(x);
  res.Ax = A.times(res.x);  // afresh: r was updated along the steps
  res.residual_norm = (res.Ax - b).norm();
  res.relative_residual = res.residual_norm / std::max(f_tiny, b.norm());
  res.projected_gradient = pg;
  res.at_lower = (res.x.array() <= o.lower).count();
  res.at_upper = (res.x.array() >= o.upper).count();
  s.total_seconds = clock.seconds();
  return res;
}

}  // namespace aptk
