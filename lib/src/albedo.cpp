#include "aptk/core/albedo.h"

#include <cmath>
#include <numbers>
#include <vector>

#include "aptk/core/error.h"

namespace aptk {

void gauss_legendre(int n, double a, double b, std::vector<double>& nodes, std::vector<double>& weights) {
  nodes.assign(std::size_t(n), 0.0);
  weights.assign(std::size_t(n), 0.0);
  for (int i = 0; i < n; ++i) {
    // Newton iteration on P_n from the Chebyshev-like initial guess.
    double x = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5)), dp = 0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1, p1 = x;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2.0 * k - 1) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      dp = n * (x * p1 - p0) / (x * x - 1);
      const double dx = p1 / dp;
      x -= dx;
      if (std::fabs(dx) < 1e-15) break;
    }
    nodes[std::size_t(i)] = 0.5 * (b - a) * (-x) + 0.5 * (a + b);
    weights[std::size_t(i)] = (b - a) / ((1 - x * x) * dp * dp);
  }
}

Eigen::Vector3d directional_albedo(const Brdf& brdf, const Eigen::Vector3d& wi, const AlbedoOptions& o) {
  if (o.theta_samples < 1 || o.phi_samples < 1)
    throw InputError("AlbedoOptions: theta_samples and phi_samples must be >= 1");
  std::vector<double> mu, w;
  gauss_legendre(o.theta_samples, 0.0, 1.0, mu, w);
  // dw_o = d(cos theta) d(phi): integral = sum_j w_j sum_k (2 pi / n_phi) f cos theta.
  std::vector<Eigen::Vector3d> rows(mu.size(), Eigen::Vector3d::Zero());
#pragma omp parallel for schedule(static)
  for (std::size_t j = 0; j < mu.size(); ++j) {
    const double c = mu[j], s = std::sqrt(std::max(0.0, 1 - c * c));
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    for (int k = 0; k < o.phi_samples; ++k) {
      const double phi = 2 * std::numbers::pi * (k + 0.5) / o.phi_samples;
      acc += brdf.eval(wi, Eigen::Vector3d(s * std::cos(phi), s * std::sin(phi), c));
    }
    rows[j] = acc * (w[j] * c * 2 * std::numbers::pi / o.phi_samples);
  }
  Eigen::Vector3d total = Eigen::Vector3d::Zero();
  for (const auto& r : rows) total += r;
  return total;
}

}  // namespace aptk
