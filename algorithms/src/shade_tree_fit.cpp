#include "shade_tree_fit.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include "aptk/algorithms/nnls.h"
#include "aptk/core/half_difference.h"

namespace aptk::detail {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

CurveNodes curve_nodes(double u, Index n) {
  CurveNodes c;
  if (n <= 1) return c;
  u = std::clamp(u, 0.0, double(n - 1));
  const Index i = std::min<Index>(Index(u), n - 2);
  const double t = u - double(i);
  c.index[0] = i;
  c.index[1] = i + 1;
  c.weight[0] = 1 - t;
  c.weight[1] = t;
  return c;
}

double interp(const VectorXd& v, double u) {
  const CurveNodes c = curve_nodes(u, v.size());
  return c.weight[0] * v(c.index[0]) + (c.weight[1] != 0 ? c.weight[1] * v(c.index[1]) : 0.0);
}

TreeCoordinates tree_coordinates(const TreeShape& s, const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) {
  const HalfDiff hd = reduce_isotropic(to_half_diff(wi, wo));
  const double half_pi = std::numbers::pi / 2;
  return {std::sqrt(std::clamp(hd.theta_h / half_pi, 0.0, 1.0)) * s.theta_h_bins - 0.5,
          std::clamp(hd.theta_d / half_pi, 0.0, 1.0) * s.theta_d_bins - 0.5,
          std::clamp(hd.phi_d / std::numbers::pi, 0.0, 1.0) * s.phi_d_bins - 0.5};
}

void fill_unobserved(VectorXd& v, const std::vector<char>& observed) {
  std::vector<Index> seen;
  for (Index i = 0; i < v.size(); ++i)
    if (observed[std::size_t(i)]) seen.push_back(i);
  if (seen.empty()) return;
  for (Index i = 0; i < v.size(); ++i) {
    if (observed[std::size_t(i)]) continue;
    auto it = std::lower_bound(seen.begin(), seen.end(), i);
    if (it == seen.begin()) v(i) = v(seen.front());
    else if (it == seen.end()) v(i) = v(seen.back());
    else {
      const Index b = *it, a = *(it - 1);
      const double t = double(i - a) / double(b - a);
      v(i) = (1 - t) * v(a) + t * v(b);
    }
  }
}

namespace {

/// Adds ridge x (mean diagonal) to the diagonal: values few samples determine stay bounded.
void add_ridge(MatrixXd& N, double ridge) {
  const double mean = N.diagonal().mean();
  if (mean > 0) N.diagonal().array() += std::max(ridge, 1e-13) * mean;
}

}  // namespace

Level2Fit fit_level2(const std::vector<TreeCoordinates>& coords, const MatrixXd& y, const TreeShape& s) {
  const Index nh = s.theta_h_bins, D = s.theta_d_bins, P = s.phi_d_bins, DP = D * P, J = s.terms;
  const Index S = Index(coords.size());
  Level2Fit out;
  out.seen_h.assign(std::size_t(nh), 0);
  out.seen_d.assign(std::size_t(D), 0);
  out.seen_p.assign(std::size_t(P), 0);
  // Interpolation nodes of every sample: 2 along theta_h, 2 x 2 over (theta_d, phi_d).
  std::vector<CurveNodes> hn(static_cast<std::size_t>(S));
  std::vector<std::array<std::pair<Index, double>, 4>> cn(static_cast<std::size_t>(S));
  for (Index j = 0; j < S; ++j) {
    const TreeCoordinates& c = coords[std::size_t(j)];
    hn[std::size_t(j)] = curve_nodes(c.h, nh);
    const CurveNodes dn = curve_nodes(c.d, D), pn = curve_nodes(c.p, P);
    for (int a = 0; a < 2; ++a) {
      if (hn[std::size_t(j)].weight[a] > 0) out.seen_h[std::size_t(hn[std::size_t(j)].index[a])] = 1;
      if (dn.weight[a] > 0) out.seen_d[std::size_t(dn.index[a])] = 1;
      if (pn.weight[a] > 0) out.seen_p[std::size_t(pn.index[a])] = 1;
      for (int b = 0; b < 2; ++b)
        cn[std::size_t(j)][std::size_t(2 * a + b)] = {dn.index[a] * P + pn.index[b], dn.weight[a] * pn.weight[b]};
    }
  }
  MatrixXd& F = out.F;
  MatrixXd& G = out.G;
  F.resize(nh, J);
  for (Index i = 0; i < nh; ++i)
    for (Index j = 0; j < J; ++j) F(i, j) = j == 0 ? 1.0 : std::pow(1.0 - double(i) / double(nh), 2.0 * double(j));
  G = MatrixXd::Zero(J, DP * 3);

  auto model = [&](Index j, int ch) {
    double v = 0;
    for (Index t = 0; t < J; ++t) {
      double f = 0, g = 0;
      for (int a = 0; a < 2; ++a) f += hn[std::size_t(j)].weight[a] * F(hn[std::size_t(j)].index[a], t);
      for (const auto& [c, w] : cn[std::size_t(j)]) g += w * G(t, c * 3 + ch);
      v += f * g;
    }
    return v;
  };
  const double total = y.squaredNorm();
  double prev = std::numeric_limits<double>::infinity();
  VectorXd phi(J), psi(J);
  // Each step's previous solution warm-starts its NNLS (the support barely moves).
  std::array<VectorXd, 3> g_prev;
  VectorXd f_prev;
  for (int it = 0; it < s.iterations; ++it) {
    // G-step, per channel: one NNLS over all (node, term) unknowns (index c J + t).
    for (int ch = 0; ch < 3; ++ch) {
      MatrixXd N = MatrixXd::Zero(DP * J, DP * J);
      VectorXd b = VectorXd::Zero(DP * J);
      for (Index j = 0; j < S; ++j) {
        phi.setZero();
        for (int a = 0; a < 2; ++a) phi += hn[std::size_t(j)].weight[a] * F.row(hn[std::size_t(j)].index[a]).transpose();
        for (const auto& [c1, w1] : cn[std::size_t(j)]) {
          if (w1 == 0) continue;
          b.segment(c1 * J, J) += w1 * y(j, ch) * phi;
          for (const auto& [c2, w2] : cn[std::size_t(j)])
            if (w2 != 0) N.block(c1 * J, c2 * J, J, J) += (w1 * w2) * phi * phi.transpose();
        }
      }
      add_ridge(N, s.curve_ridge);
      const VectorXd x = nnls_normal(N, b, 0, it > 0 ? &g_prev[std::size_t(ch)] : nullptr).x;
      g_prev[std::size_t(ch)] = x;
      for (Index c = 0; c < DP; ++c)
        for (Index t = 0; t < J; ++t) G(t, c * 3 + ch) = x(c * J + t);
    }
    // F-step: one NNLS over all (theta_h node, term) unknowns (index i J + t).
    MatrixXd N = MatrixXd::Zero(nh * J, nh * J);
    VectorXd b = VectorXd::Zero(nh * J);
    for (Index j = 0; j < S; ++j)
      for (int ch = 0; ch < 3; ++ch) {
        psi.setZero();
        for (const auto& [c, w] : cn[std::size_t(j)])
          if (w != 0) psi += w * G.col(c * 3 + ch);
        const CurveNodes& h = hn[std::size_t(j)];
        for (int a = 0; a < 2; ++a) {
          if (h.weight[a] == 0) continue;
          b.segment(h.index[a] * J, J) += h.weight[a] * y(j, ch) * psi;
          for (int a2 = 0; a2 < 2; ++a2)
            if (h.weight[a2] != 0)
              N.block(h.index[a] * J, h.index[a2] * J, J, J) += (h.weight[a] * h.weight[a2]) * psi * psi.transpose();
        }
      }
    if (s.monotone_theta_h) {
      // F = D Delta, F(i) = sum_{t >= i} Delta(t), Delta >= 0: non-increasing and non-negative.
      // Normal equations in Delta: D^T N D and D^T b, prefix sums over blocks of J.
      for (Index t = 1; t < nh; ++t) {
        N.middleRows(t * J, J) += N.middleRows((t - 1) * J, J);
        b.segment(t * J, J) += b.segment((t - 1) * J, J).eval();
      }
      for (Index t = 1; t < nh; ++t) N.middleCols(t * J, J) += N.middleCols((t - 1) * J, J);
      add_ridge(N, s.curve_ridge);
      const VectorXd delta = nnls_normal(N, b, 0, it > 0 ? &f_prev : nullptr).x;
      f_prev = delta;
      VectorXd f = VectorXd::Zero(J);
      for (Index i = nh - 1; i >= 0; --i) {
        f += delta.segment(i * J, J);
        F.row(i) = f.transpose();
      }
    } else {
      add_ridge(N, s.curve_ridge);
      const VectorXd x = nnls_normal(N, b, 0, it > 0 ? &f_prev : nullptr).x;
      f_prev = x;
      for (Index i = 0; i < nh; ++i) F.row(i) = x.segment(i * J, J).transpose();
    }
    // Scale: unit maximum in F's columns.
    for (Index t = 0; t < J; ++t) {
      const double m = F.col(t).maxCoeff();
      if (m > 0) {
        F.col(t) /= m;
        G.row(t) *= m;
      }
    }
    double err = 0;
    for (Index j = 0; j < S; ++j)
      for (int ch = 0; ch < 3; ++ch) err += std::pow(y(j, ch) - model(j, ch), 2);
    out.relative_error = total > 0 ? std::sqrt(err / total) : 0.0;
    if (std::isfinite(prev) && prev - err <= 1e-10 * prev) break;
    prev = err;
  }
  return out;
}

}  // namespace aptk::detail
