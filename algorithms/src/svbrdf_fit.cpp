// Per-texel fits over a registered SVBRDF (fit_svbrdf): the batched solver, and the
// per-texel Ceres problems it replaces by default.
//
// The batched solver exploits what a registered SVBRDF gives: every texel is sampled at the
// same direction pairs. The model is a sum of colour x shape terms, so
//   - the shapes' geometry is computed once (BrdfShapes);
//   - a coarse grid of shape parameters is evaluated once; for each texel, one matrix product
//     gives every grid point's colour solve (a bounded least squares of T unknowns per channel),
//     and the texel starts from the best local minima of that grid, which replaces random
//     restarts by a search that cannot miss a broad basin;
//   - each start is refined by a bounded Levenberg-Marquardt whose normal equations are built
//     from the per-channel Gram matrix of [shapes, shape derivatives] (T + K columns), never
//     from the 3S x P Jacobian.
// Costs are those of the Ceres path (1/2 sum of robustified squared residuals, in the fit's
// space; robust losses by iteratively reweighted Gauss-Newton, which has the same minima).
#include "aptk/algorithms/brdf_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <string>

#include <Eigen/Cholesky>

#include "aptk/core/error.h"
#include "aptk/core/parallel.h"
#include "aptk/core/progress.h"
#include "aptk/core/rng.h"
#include "brdf_fit_common.h"
#include "brdf_shapes.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

void svbrdf_sample_directions(const Eigen::Matrix3Xd& lights, const Eigen::Matrix3Xd& views, Eigen::Matrix3Xd& wi,
                              Eigen::Matrix3Xd& wo) {
  wi.resize(3, lights.cols() * views.cols());
  wo.resize(3, lights.cols() * views.cols());
  for (Index l = 0; l < lights.cols(); ++l)
    for (Index v = 0; v < views.cols(); ++v) {
      wi.col(l * views.cols() + v) = lights.col(l);
      wo.col(l * views.cols() + v) = views.col(v);
    }
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// rho(s) and rho'(s) of a squared residual norm s, as Ceres' loss functions define them.
void robust_loss(FitLoss loss, double a, double s, double& rho, double& drho) {
  const double a2 = a * a;
  switch (loss) {
    case FitLoss::Squared: rho = s; drho = 1; return;
    case FitLoss::Huber:
      if (s <= a2) {
        rho = s;
        drho = 1;
      } else {
        const double r = std::sqrt(s);
        rho = 2 * a * r - a2;
        drho = a / r;
      }
      return;
    case FitLoss::Cauchy: rho = a2 * std::log1p(s / a2); drho = 1 / (1 + s / a2); return;
    case FitLoss::SoftLOne: {
      const double t = std::sqrt(1 + s / a2);
      rho = 2 * a2 * (t - 1);
      drho = 1 / t;
      return;
    }
  }
}

/// min over lo <= x <= hi of 1/2 x^T A x - b^T x (A: n x n column-major, symmetric positive
/// semi-definite), returned with its minimizer in x. Exact for n <= 3, by trying every face
/// of the box (each unknown free or on a bound; the minimum is a feasible stationary point of
/// one face); projected Gauss-Seidel beyond.
double box_quadratic(const double* A, const double* b, const double* lo, const double* hi, int n, double* x) {
  auto objective = [&](const double* y) {
    double f = 0;
    for (int i = 0; i < n; ++i) {
      double Ay = 0;
      for (int j = 0; j < n; ++j) Ay += A[i + n * j] * y[j];
      f += y[i] * (0.5 * Ay - b[i]);
    }
    return f;
  };
  double ridge = 0;
  for (int i = 0; i < n; ++i) ridge += A[i + n * i];
  ridge = 1e-13 * ridge + 1e-300;
  if (n > 3) {
    for (int i = 0; i < n; ++i) x[i] = std::clamp(0.0, lo[i], hi[i]);
    for (int sweep = 0; sweep < 200; ++sweep) {
      double change = 0;
      for (int i = 0; i < n; ++i) {
        double r = b[i];
        for (int j = 0; j < n; ++j)
          if (j != i) r -= A[i + n * j] * x[j];
        const double xi = std::clamp(r / (A[i + n * i] + ridge), lo[i], hi[i]);
        change = std::max(change, std::fabs(xi - x[i]));
        x[i] = xi;
      }
      double scale = 1;
      for (int i = 0; i < n; ++i) scale = std::max(scale, std::fabs(x[i]));
      if (change <= 1e-13 * scale) break;
    }
    return objective(x);
  }
  int combos = 1;
  for (int i = 0; i < n; ++i) combos *= 3;
  double best = kInf;
  double y[3], best_x[3] = {0, 0, 0};
  for (int combo = 0; combo < combos; ++combo) {
    int state[3], free_idx[3], nf = 0, code = combo;
    bool valid = true;
    for (int i = 0; i < n; ++i) {
      state[i] = code % 3;  // 0 free, 1 at lower, 2 at upper
      code /= 3;
      if (state[i] == 1) y[i] = lo[i];
      if (state[i] == 2) y[i] = hi[i];
      if (state[i] != 0 && !std::isfinite(y[i])) valid = false;
      if (state[i] == 0) free_idx[nf++] = i;
    }
    if (!valid) continue;
    // Solve A_FF y_F = b_F - A_FB y_B by Gaussian elimination (at most 3 x 3).
    double M[3][4];
    for (int r = 0; r < nf; ++r) {
      const int i = free_idx[r];
      double rhs = b[i];
      for (int j = 0; j < n; ++j)
        if (state[j] != 0) rhs -= A[i + n * j] * y[j];
      for (int c = 0; c < nf; ++c) M[r][c] = A[i + n * free_idx[c]] + (r == c ? ridge : 0.0);
      M[r][nf] = rhs;
    }
    bool singular = false;
    for (int c = 0; c < nf && !singular; ++c) {
      int p = c;
      for (int r = c + 1; r < nf; ++r)
        if (std::fabs(M[r][c]) > std::fabs(M[p][c])) p = r;
      if (!(std::fabs(M[p][c]) > 0)) {
        singular = true;
        break;
      }
      if (p != c)
        for (int k = 0; k <= nf; ++k) std::swap(M[p][k], M[c][k]);
      for (int r = c + 1; r < nf; ++r) {
        const double f = M[r][c] / M[c][c];
        for (int k = c; k <= nf; ++k) M[r][k] -= f * M[c][k];
      }
    }
    if (singular) continue;
    for (int r = nf - 1; r >= 0; --r) {
      double v = M[r][nf];
      for (int k = r + 1; k < nf; ++k) v -= M[r][k] * y[free_idx[k]];
      y[free_idx[r]] = v / M[r][r];
    }
    bool feasible = true;
    for (int r = 0; r < nf; ++r) {
      const int i = free_idx[r];
      const double tol = 1e-12 * (1 + std::fabs(y[i]));
      if (!(y[i] >= lo[i] - tol && y[i] <= hi[i] + tol)) feasible = false;
      y[i] = std::clamp(y[i], lo[i], hi[i]);
    }
    if (!feasible) continue;
    const double f = objective(y);
    if (f < best) {
      best = f;
      std::copy(y, y + n, best_x);
    }
  }
  if (!std::isfinite(best))  // unreachable with finite lower bounds (the all-at-lower face is feasible)
    for (int i = 0; i < n; ++i) best_x[i] = std::clamp(0.0, lo[i], hi[i]);
  std::copy(best_x, best_x + n, x);
  return objective(x);
}

/// The coarse start grid, computed once for all texels, with every term's shape on every
/// sample direction and its Gram matrix. Each shape parameter spans its range in internal
/// coordinates (a wide linear range: its typical value +-4). With few shape parameters the
/// grid is every combination of cell centres, at most `budget` points; when that would leave
/// fewer than 3 values per parameter (6 or more shape parameters at the default budget), it is
/// `budget` points of a Latin hypercube instead (the typical shape first), which keeps
/// repeated lobes apart.
struct StartGrid {
  std::vector<int> dims;       ///< values per shape parameter (lattice only)
  bool lattice = true;
  Eigen::MatrixXd q;           ///< K x points
  Eigen::MatrixXd shapes;      ///< samples x (points * T)
  std::vector<double> gram;    ///< points x (T x T)
  /// With `weighted`: products g_t g_u (u >= t) of every point's shapes, samples x (points * T(T+1)/2),
  /// from which one product per block of texels gives every point's weighted Gram matrices.
  Eigen::MatrixXd products;
  Index points = 1;

  StartGrid(const detail::BrdfShapes& sh, const detail::FitTransform& tr, int budget, bool weighted,
            std::uint64_t seed) {
    const int K = sh.shape_parameters(), T = sh.terms();
    const int per = K == 0 ? 1 : std::max(1, int(std::floor(std::pow(double(budget), 1.0 / K) + 1e-9)));
    lattice = K == 0 || per >= 3 || budget < 3;
    std::vector<double> lo(static_cast<std::size_t>(K)), hi(lo), typical(lo);
    for (int k = 0; k < K; ++k) {
      const std::size_t i = std::size_t(sh.shape_index(k)), kk = std::size_t(k);
      const ParameterInfo& pi = tr.info[i];
      lo[kk] = tr.lower(i);
      hi[kk] = tr.upper(i);
      typical[kk] = pi.log_scale ? std::log(pi.typical) : pi.typical;
      if (!pi.log_scale && !(hi[kk] - lo[kk] <= 10)) {  // a wide linear range: the neighbourhood of its typical value
        lo[kk] = std::max(lo[kk], typical[kk] - 4);
        hi[kk] = std::min(hi[kk], typical[kk] + 4);
      }
    }
    if (lattice) {
      for (int k = 0; k < K; ++k) {
        dims.push_back(per);
        points *= per;
      }
      q.resize(K, points);
      for (Index p = 0; p < points; ++p) {
        Index code = p;
        for (int k = 0; k < K; ++k) {
          const std::size_t kk = std::size_t(k);
          const Index j = code % per;
          code /= per;
          q(k, p) = per == 1 ? typical[kk] : lo[kk] + (double(j) + 0.5) / per * (hi[kk] - lo[kk]);
        }
      }
    } else {
      points = budget;
      q.resize(K, points);
      Rng rng(seed, 0x5eed);
      std::vector<Index> order(static_cast<std::size_t>(points));
      for (int k = 0; k < K; ++k) {
        const std::size_t kk = std::size_t(k);
        std::iota(order.begin(), order.end(), Index(0));
        for (Index p = points - 1; p > 0; --p) std::swap(order[std::size_t(p)], order[std::size_t(rng.index(std::uint64_t(p + 1)))]);
        q(k, 0) = typical[kk];
        for (Index p = 1; p < points; ++p)
          q(k, p) = lo[kk] + (double(order[std::size_t(p)]) + rng.uniform()) / double(points) * (hi[kk] - lo[kk]);
      }
    }
    shapes.resize(sh.samples(), points * T);
    gram.resize(std::size_t(points * T * T));
    Eigen::MatrixXd M;
    for (Index p = 0; p < points; ++p) {
      sh.evaluate(q.col(p).data(), M, false);
      shapes.middleCols(p * T, T) = M;
      Eigen::Map<Eigen::MatrixXd>(gram.data() + p * T * T, T, T) = M.transpose() * M;
    }
    if (weighted) {
      const Index pairs = T * (T + 1) / 2;
      products.resize(sh.samples(), points * pairs);
      for (Index p = 0; p < points; ++p)
        for (int t = 0, k = 0; t < T; ++t)
          for (int u = t; u < T; ++u, ++k)
            products.col(p * pairs + k) = shapes.col(p * T + t).cwiseProduct(shapes.col(p * T + u));
    }
  }

  /// Whether point p's cost is no larger than any of its neighbours' along each axis (every
  /// point of a Latin hypercube counts: it has no neighbours).
  bool local_minimum(Index p, const std::vector<double>& cost) const {
    if (!lattice) return true;
    Index stride = 1;
    for (int d : dims) {
      const Index j = (p / stride) % d;
      if (j > 0 && cost[std::size_t(p - stride)] < cost[std::size_t(p)]) return false;
      if (j + 1 < d && cost[std::size_t(p + stride)] < cost[std::size_t(p)]) return false;
      stride *= d;
    }
    return true;
  }
};

/// One texel's bounded Levenberg-Marquardt, with its workspaces (one per thread).
class TexelSolver {
 public:
  TexelSolver(const detail::BrdfShapes& shapes, const detail::FitTransform& tr, const BrdfFitOptions& o)
      : sh_(shapes), o_(o), P_(o.model.parameter_count()), T_(shapes.terms()), K_(shapes.shape_parameters()),
        S_(shapes.samples()), lo_(std::size_t(P_)), hi_(std::size_t(P_)), v_(3 * S_), logv_(3 * S_),
        H_(P_, P_), Hn_(P_, P_), g_(P_), gn_(P_), q_(std::size_t(K_)), x_(P_), xn_(P_) {
    for (std::size_t i = 0; i < std::size_t(P_); ++i) {
      lo_[i] = tr.lower(i);
      hi_[i] = tr.upper(i);
    }
    for (int c = 0; c < 3; ++c)
      for (int t = 0; t < T_; ++t) {
        colour_lo_[std::size_t(c)].push_back(lo_[std::size_t(sh_.colour_index(t) + c)]);
        colour_hi_[std::size_t(c)].push_back(hi_[std::size_t(sh_.colour_index(t) + c)]);
      }
    colour_b_.resize(std::size_t(T_));
    colour_x_.resize(std::size_t(T_));
    const std::size_t C = std::size_t(T_ + K_);
    gram_.resize(3 * C * C);
    moment_.resize(3 * C);
    row_.resize(C);
  }

  /// The texel's 3S values, RGB fastest.
  void set_values(const double* v) {
    for (Index i = 0; i < 3 * S_; ++i) v_(i) = v[i];
    if (o_.space == FitSpace::Log)
      for (Index s = 0; s < S_; ++s)
        for (int c = 0; c < 3; ++c)
          logv_(3 * s + c) = std::log1p(sh_.cos_incident()(s) * std::max(0.0, v_(3 * s + c)));
  }

  /// Colours by bounded linear least squares, into x: channel c's normal equations are
  /// gram[c] (T x T) and Mtv(c, t) = M_t^T W_c v_c (3 x T, column-major); v2[c] = v_c^T W_c v_c.
  /// Returns the (weighted) linear squared cost 1/2 |f - v|_W^2.
  double fit_colours(const double* const gram[3], const double* Mtv, const double* v2, Eigen::VectorXd& x) {
    double cost = 0;
    for (int c = 0; c < 3; ++c) {
      for (int t = 0; t < T_; ++t) colour_b_[std::size_t(t)] = Mtv[3 * t + c];
      cost += 0.5 * v2[c] + box_quadratic(gram[c], colour_b_.data(), colour_lo_[std::size_t(c)].data(),
                                          colour_hi_[std::size_t(c)].data(), T_, colour_x_.data());
      for (int t = 0; t < T_; ++t) x(sh_.colour_index(t) + c) = colour_x_[std::size_t(t)];
    }
    return cost;
  }

  int terms() const { return T_; }
  const Eigen::VectorXd& values() const { return v_; }

  struct Result {
    Eigen::VectorXd x;  ///< internal coordinates
    double cost = kInf;
    int iterations = 0;
    Status status = Status::NumericalIssue;
  };

  Result solve(const Eigen::VectorXd& start) {
    for (Index i = 0; i < P_; ++i) x_(i) = std::clamp(start(i), lo_[std::size_t(i)], hi_[std::size_t(i)]);
    Result r;
    double cost = evaluate(x_, H_, g_);
    if (!std::isfinite(cost)) {
      r.x = x_;
      return r;
    }
    double lambda = 1e-4, nu = 2;
    Status status = Status::NoConvergence;
    int it = 0;
    std::vector<int> free;
    Eigen::MatrixXd A;
    Eigen::VectorXd rhs, step(P_);
    for (; it < o_.max_iterations; ++it) {
      // Converged when the projected gradient vanishes (Ceres' gradient tolerance).
      double projected = 0;
      free.clear();
      for (Index i = 0; i < P_; ++i) {
        const double lo = lo_[std::size_t(i)], hi = hi_[std::size_t(i)];
        projected = std::max(projected, std::fabs(x_(i) - std::clamp(x_(i) - g_(i), lo, hi)));
        const bool held = (x_(i) <= lo && g_(i) > 0) || (x_(i) >= hi && g_(i) < 0);
        if (!held) free.push_back(int(i));
      }
      if (projected <= o_.gradient_tolerance) {
        status = Status::Success;
        break;
      }
      const int F = int(free.size());
      double dmax = 0;
      for (int i : free) dmax = std::max(dmax, H_(i, i));
      A.resize(F, F);
      rhs.resize(F);
      for (int a = 0; a < F; ++a) {
        for (int b = 0; b < F; ++b) A(a, b) = H_(free[std::size_t(a)], free[std::size_t(b)]);
        A(a, a) += lambda * std::max(H_(free[std::size_t(a)], free[std::size_t(a)]), 1e-12 * dmax + 1e-300);
        rhs(a) = -g_(free[std::size_t(a)]);
      }
      const Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
      const Eigen::VectorXd d = ldlt.solve(rhs);
      if (ldlt.info() != Eigen::Success || !d.allFinite()) {
        lambda *= 10;
        if (!(lambda < 1e30)) break;  // NoConvergence: no usable step at any damping
        continue;
      }
      xn_ = x_;
      for (int a = 0; a < F; ++a) {
        const int i = free[std::size_t(a)];
        xn_(i) = std::clamp(x_(i) + d(a), lo_[std::size_t(i)], hi_[std::size_t(i)]);
      }
      step = xn_ - x_;
      if (step.norm() <= o_.parameter_tolerance * (x_.norm() + o_.parameter_tolerance)) {
        status = Status::Success;
        break;
      }
      const double predicted = -(g_.dot(step) + 0.5 * step.dot(H_ * step));
      const double cn = evaluate(xn_, Hn_, gn_);
      if (std::isfinite(cn) && cn < cost) {
        const double ratio = predicted > 0 ? (cost - cn) / predicted : 0.0;
        const bool small = cost - cn <= o_.function_tolerance * cost;
        x_.swap(xn_);
        H_.swap(Hn_);
        g_.swap(gn_);
        cost = cn;
        lambda *= std::max(1.0 / 3, 1 - std::pow(2 * ratio - 1, 3));
        lambda = std::max(lambda, 1e-15);
        nu = 2;
        if (small) {
          ++it;
          status = Status::Success;
          break;
        }
      } else {
        lambda *= nu;
        nu *= 2;
        if (!(lambda < 1e30)) {  // no step lowers the cost: the minimum to working precision
          status = Status::Success;
          break;
        }
      }
    }
    r.x = x_;
    r.cost = cost;
    r.iterations = it;
    r.status = status;
    return r;
  }

  /// The cost at x (internal coordinates), its gradient g and Gauss-Newton matrix H.
  double evaluate(const Eigen::VectorXd& x, Eigen::MatrixXd& H, Eigen::VectorXd& g) {
    for (int k = 0; k < K_; ++k) q_[std::size_t(k)] = x(sh_.shape_index(k));
    sh_.evaluate(q_.data(), M_, true);
    const int C = T_ + K_;
    const bool uniform = o_.space == FitSpace::Linear && o_.loss == FitLoss::Squared;
    std::fill(gram_.begin(), gram_.end(), 0.0);
    std::fill(moment_.begin(), moment_.end(), 0.0);
    double* const G[3] = {gram_.data(), gram_.data() + C * C, gram_.data() + 2 * C * C};
    double* const b[3] = {moment_.data(), moment_.data() + C, moment_.data() + 2 * C};
    double* const m = row_.data();
    double cost = 0;
    const Eigen::VectorXd& ci = sh_.cos_incident();
    for (Index s = 0; s < S_; ++s) {
      for (int j = 0; j < C; ++j) m[j] = M_(s, j);
      double r[3], d[3], n2 = 0;
      for (int c = 0; c < 3; ++c) {
        double f = 0;
        for (int t = 0; t < T_; ++t) f += x(sh_.colour_index(t) + c) * m[t];
        if (o_.space == FitSpace::Log) {
          const double cf = ci(s) * f;
          r[c] = std::log1p(cf) - logv_(3 * s + c);
          d[c] = ci(s) / (1 + cf);
        } else {
          r[c] = f - v_(3 * s + c);
          d[c] = 1;
        }
        n2 += r[c] * r[c];
      }
      double rho, w;
      robust_loss(o_.loss, o_.loss_scale, n2, rho, w);
      cost += 0.5 * rho;
      for (int c = 0; c < 3; ++c) {
        const double e = w * d[c] * r[c];
        for (int j = 0; j < C; ++j) b[c][j] += e * m[j];
        if (uniform && c > 0) continue;
        const double om = w * d[c] * d[c];
        for (int i = 0; i < C; ++i) {
          const double mi = om * m[i];
          for (int j = 0; j <= i; ++j) G[c][i * C + j] += mi * m[j];
        }
      }
    }
    if (uniform) std::copy(G[0], G[0] + C * C, G[1]), std::copy(G[0], G[0] + C * C, G[2]);
    auto gram = [&](int c, int i, int j) { return i >= j ? G[c][i * C + j] : G[c][j * C + i]; };
    H.setZero();
    g.setZero();
    for (int c = 0; c < 3; ++c) {
      for (int t = 0; t < T_; ++t) {
        const int it = sh_.colour_index(t) + c;
        g(it) += b[c][t];
        for (int u = 0; u < T_; ++u) H(it, sh_.colour_index(u) + c) += gram(c, t, u);
        for (int k = 0; k < K_; ++k) {
          const double v = x(sh_.colour_index(sh_.shape_term(k)) + c) * gram(c, t, T_ + k);
          H(it, sh_.shape_index(k)) += v;
          H(sh_.shape_index(k), it) += v;
        }
      }
      for (int k = 0; k < K_; ++k) {
        const double rk = x(sh_.colour_index(sh_.shape_term(k)) + c);
        g(sh_.shape_index(k)) += rk * b[c][T_ + k];
        for (int l = 0; l < K_; ++l)
          H(sh_.shape_index(k), sh_.shape_index(l)) += rk * x(sh_.colour_index(sh_.shape_term(l)) + c) * gram(c, T_ + k, T_ + l);
      }
    }
    return cost;
  }

  /// sqrt(mean squared linear residual) at x.
  double linear_rms(const Eigen::VectorXd& x) {
    for (int k = 0; k < K_; ++k) q_[std::size_t(k)] = x(sh_.shape_index(k));
    sh_.evaluate(q_.data(), M_, false);
    double s2 = 0;
    for (Index s = 0; s < S_; ++s)
      for (int c = 0; c < 3; ++c) {
        double f = 0;
        for (int t = 0; t < T_; ++t) f += x(sh_.colour_index(t) + c) * M_(s, t);
        s2 += (f - v_(3 * s + c)) * (f - v_(3 * s + c));
      }
    return std::sqrt(s2 / (3.0 * double(S_)));
  }

  /// Colours for the shapes at the shape coordinates of x (bounded linear least squares).
  void refit_colours(Eigen::VectorXd& x) {
    for (int k = 0; k < K_; ++k) q_[std::size_t(k)] = x(sh_.shape_index(k));
    sh_.evaluate(q_.data(), M_, false);
    const Eigen::MatrixXd gram = M_.transpose() * M_;
    const Eigen::Map<const Eigen::Matrix<double, 3, Eigen::Dynamic>> V(v_.data(), 3, S_);
    const Eigen::MatrixXd Mtv = (V * M_).eval();  // 3 x T: column t is channel-wise M_t^T v
    const Eigen::Vector3d v2 = V.rowwise().squaredNorm();
    const double* const grams[3] = {gram.data(), gram.data(), gram.data()};
    fit_colours(grams, Mtv.data(), v2.data(), x);
  }

 private:
  const detail::BrdfShapes& sh_;
  const BrdfFitOptions& o_;
  const int P_, T_, K_;
  const Index S_;
  std::vector<double> lo_, hi_;
  std::vector<double> colour_lo_[3], colour_hi_[3], colour_b_, colour_x_;  // colour solves
  std::vector<double> gram_, moment_, row_;  // evaluate(): per-channel Gram and M^T e, one row of M
  Eigen::VectorXd v_, logv_;
  Eigen::MatrixXd M_, H_, Hn_;
  Eigen::VectorXd g_, gn_;
  std::vector<double> q_;
  Eigen::VectorXd x_, xn_;
};

void check_finite(const Eigen::MatrixXd& values) {
  for (Index j = 0; j < values.cols(); ++j)
    for (Index t = 0; t < values.rows(); ++t)
      if (!std::isfinite(values(t, j)))
        throw InputError(concat("SVBRDF values: texel ", t, ", sample ", j / 3, ", channel ", j % 3, " is ",
                                values(t, j), "; expected finite BRDF values (1/sr)"));
}

/// The batched solver over texels [first, first + count) (one thread's block).
///
/// Grid costs are linear least squares, in log space with the weights of its first-order
/// expansion about the data, (cos_i / (1 + cos_i v))^2, so that the grid ranks starts as the
/// fit will (a 1000 1/sr highlight does not outweigh the rest).
void fit_block(const detail::BrdfShapes& sh, const StartGrid& grid, const detail::FitTransform& tr,
               const BrdfFitOptions& o, TexelSolver& solver, const Eigen::MatrixXd& values, Index first, Index count,
               SvbrdfFit& out) {
  const int T = sh.terms(), K = sh.shape_parameters(), P = o.model.parameter_count();
  const Index S = sh.samples(), points = grid.points, pairs = T * (T + 1) / 2;
  const bool weighted = grid.products.size() > 0;
  // Every grid point's M^T W v (and weighted Gram) for every texel of the block: one product each.
  Eigen::MatrixXd V(S, 3 * count), W;
  for (Index j = 0; j < count; ++j)
    for (Index s = 0; s < S; ++s)
      for (int c = 0; c < 3; ++c) V(s, 3 * j + c) = values(first + j, 3 * s + c);
  Eigen::MatrixXd B, A;
  if (weighted) {
    const Eigen::VectorXd& ci = sh.cos_incident();
    W.resize(S, 3 * count);
    for (Index j = 0; j < 3 * count; ++j)
      for (Index s = 0; s < S; ++s) W(s, j) = std::pow(std::max(0.0, ci(s)) / (1 + ci(s) * std::max(0.0, V(s, j))), 2);
    V = V.cwiseMax(0.0);  // negative values (noise) count as 0 in log space, as in the fit
    B.noalias() = grid.shapes.transpose() * W.cwiseProduct(V);  // (points T) x (3 count)
    A.noalias() = grid.products.transpose() * W;               // (points pairs) x (3 count)
  } else {
    B.noalias() = grid.shapes.transpose() * V;
  }
  std::vector<double> cost(static_cast<std::size_t>(points)), row(static_cast<std::size_t>(3 * S));
  std::vector<double> Mtv(std::size_t(3 * T)), grams(std::size_t(3 * T * T));
  std::vector<Index> minima;
  std::vector<Eigen::VectorXd> starts;
  Eigen::VectorXd x(P);
  for (Index j = 0; j < count; ++j) {
    const Index t = first + j;
    for (Index k = 0; k < 3 * S; ++k) row[std::size_t(k)] = values(t, k);
    solver.set_values(row.data());
    double v2[3];
    for (int c = 0; c < 3; ++c)
      v2[c] = weighted ? W.col(3 * j + c).dot(V.col(3 * j + c).cwiseAbs2()) : V.col(3 * j + c).squaredNorm();
    // Point p's colour solve, returning its grid cost.
    auto solve_point = [&](Index p) {
      for (int u = 0; u < T; ++u)
        for (int c = 0; c < 3; ++c) Mtv[std::size_t(3 * u + c)] = B(p * T + u, 3 * j + c);
      const double* g[3];
      for (int c = 0; c < 3; ++c) {
        if (!weighted) {
          g[c] = grid.gram.data() + p * T * T;
          continue;
        }
        double* G = grams.data() + c * T * T;
        for (int u = 0, k = 0; u < T; ++u)
          for (int w = u; w < T; ++w, ++k) G[u + T * w] = G[w + T * u] = A(p * pairs + k, 3 * j + c);
        g[c] = G;
      }
      return solver.fit_colours(g, Mtv.data(), v2, x);
    };
    for (Index p = 0; p < points; ++p) cost[std::size_t(p)] = solve_point(p);
    minima.clear();
    for (Index p = 0; p < points; ++p)
      if (grid.local_minimum(p, cost)) minima.push_back(p);
    std::sort(minima.begin(), minima.end(),
              [&](Index a, Index b) { return cost[std::size_t(a)] < cost[std::size_t(b)]; });
    starts.clear();
    if (!o.initial.empty()) {  // the given shape, with this texel's colours
      const std::vector<double> q0 = tr.to_internal(o.initial);
      starts.emplace_back(Eigen::Map<const Eigen::VectorXd>(q0.data(), P));
      solver.refit_colours(starts.back());
    }
    for (Index p : minima) {
      if (int(starts.size()) >= o.starts) break;
      solve_point(p);
      for (int k = 0; k < K; ++k) x(sh.shape_index(k)) = grid.q(k, p);
      starts.push_back(x);
    }
    TexelSolver::Result best;
    for (const Eigen::VectorXd& s : starts) {
      TexelSolver::Result r = solver.solve(s);
      if (r.cost < best.cost || best.x.size() == 0) best = std::move(r);
    }
    std::vector<double> internal(best.x.data(), best.x.data() + P);
    const std::vector<double> params = tr.to_model(internal);
    for (int i = 0; i < P; ++i) out.params(t, i) = params[std::size_t(i)];
    out.rms(t) = solver.linear_rms(best.x);
    out.cost(t) = best.cost;
    Status status = best.status;
    if (status == Status::Success && !detail::bound_limited(tr.info, params).empty()) status = Status::NoConvergence;
    out.status[std::size_t(t)] = status;
  }
}

/// One Ceres problem per texel, started as fit_brdf starts.
void fit_texel_ceres(const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, const Eigen::MatrixXd& values,
                     const BrdfFitOptions& o, Index t, SvbrdfFit& out) {
  const Index S = wi.cols();
  BrdfSamples s{wi, wo, Eigen::Matrix3Xd(3, S), {}};
  for (Index k = 0; k < S; ++k)
    for (int c = 0; c < 3; ++c) s.values(c, k) = values(t, 3 * k + c);
  BrdfFitOptions ot = o;
  ot.seed = o.seed + std::uint64_t(t);
  std::vector<double> first = o.initial.empty() ? o.model.typical_parameters() : o.initial;
  fit_colours(o.model, first, s);
  ot.initial = first;
  const BrdfFit f = fit_brdf(s, ot);
  for (std::size_t i = 0; i < f.params.size(); ++i) out.params(t, Index(i)) = f.params[i];
  out.rms(t) = f.rms;
  out.cost(t) = f.cost;
  out.status[std::size_t(t)] = f.summary.status;
}

}  // namespace

SvbrdfFit fit_svbrdf(const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, const Eigen::MatrixXd& values,
                     const BrdfFitOptions& o) {
  const Index S = wi.cols(), texels = values.rows();
  if (values.cols() != 3 * S)
    throw InputError(concat("SVBRDF values have ", values.cols(), " columns, expected 3 x ", S, " samples"));
  BrdfSamples probe{wi, wo, Eigen::Matrix3Xd::Zero(3, S), {}};
  probe.validate("SVBRDF sample directions");
  o.validate(probe);
  check_finite(values);
  const int threads = o.threads;
  ThreadScope scope(threads);
  Stopwatch clock;
  ProgressReporter report(o.progress, "per-texel fit", std::size_t(texels));
  SvbrdfFit out;
  out.params.setConstant(texels, o.model.parameter_count(), std::numeric_limits<double>::quiet_NaN());
  out.rms.setConstant(texels, std::numeric_limits<double>::quiet_NaN());
  out.cost.setConstant(texels, std::numeric_limits<double>::quiet_NaN());
  out.status.assign(std::size_t(texels), Status::Cancelled);  // until fitted

  const bool batched = o.solver == FitSolver::Batched;
  const detail::FitTransform tr{o.model.parameters()};
  std::optional<detail::BrdfShapes> shapes;
  std::optional<StartGrid> grid;
  if (batched) {
    shapes.emplace(o.model, wi, wo);
    grid.emplace(*shapes, tr, o.grid, o.space == FitSpace::Log, o.seed);
  }
  // Progress after each chunk; texels in parallel within it, in blocks that share one product.
  const Index chunk = batched ? 4096 : 256, block = 16;
  bool cancelled = false;
  Index done = 0;
  FirstError errors;  // exceptions (an allocation that fails) must not leave the parallel regions
  for (Index c0 = 0; c0 < texels && !cancelled; c0 += chunk) {
    const Index c1 = std::min(texels, c0 + chunk);
    if (batched) {
#pragma omp parallel
      {
        std::optional<TexelSolver> solver;
        errors.run([&] { solver.emplace(*shapes, tr, o); });
#pragma omp for schedule(dynamic)
        for (Index b0 = c0; b0 < c1; b0 += block)
          if (solver) errors.run([&] { fit_block(*shapes, *grid, tr, o, *solver, values, b0, std::min(block, c1 - b0), out); });
      }
    } else {
#pragma omp parallel for schedule(dynamic)
      for (Index t = c0; t < c1; ++t) errors.run([&] { fit_texel_ceres(wi, wo, values, o, t, out); });
    }
    errors.rethrow();
    done = c1;
    cancelled = !report.update(std::size_t(c1), concat("mean rms ", out.rms.head(c1).mean()));
  }
  out.model = o.model;
  out.summary.method = "fit-" + o.model.spec();
  out.summary.status = cancelled ? Status::Cancelled : Status::Success;
  out.summary.iterations = 1;
  out.summary.total_seconds = clock.seconds();
  out.summary.threads_requested = threads;
  out.summary.threads_used = ThreadScope::current();
  out.summary.options = o.describe();
  out.summary.options.emplace_back("solver", std::string(to_string(o.solver)));
  if (batched) {
    out.summary.options.emplace_back("grid", std::to_string(o.grid));
    out.summary.options_used.emplace_back("grid", concat(grid->points, " points"));
  }
  const auto unconverged = std::count_if(out.status.begin(), out.status.begin() + done,
                                         [](Status st) { return st != Status::Success; });
  out.summary.message = concat(done, " of ", texels, " texels fitted, mean rms ", done ? out.rms.head(done).mean() : 0.0,
                               " 1/sr", unconverged ? concat("; ", unconverged, " did not converge or are bound-limited") : std::string());
  return out;
}

}  // namespace aptk
