// Directional albedo rho(w_i) = integral over the hemisphere of f(w_i, w_o) cos(theta_o) dw_o
// (the monograph's eq. 1.7: a BRDF conserves energy when rho(w_i) <= 1 for every w_i).
#pragma once

#include "aptk/core/brdf.h"

namespace aptk {

struct AlbedoOptions {
  int theta_samples = 256;  ///< Gauss-Legendre nodes in cos(theta_o) on [0, 1].
  int phi_samples = 512;    ///< Uniform nodes in phi_o (the trapezoid rule, exact for trigonometric polynomials).
};

/// Per-channel albedo for a local incident direction. Exact for Lambertian;
/// for lobes narrower than the grid resolution raise the sample counts.
Eigen::Vector3d directional_albedo(const Brdf& brdf, const Eigen::Vector3d& wi, const AlbedoOptions& options = {});

/// Gauss-Legendre nodes and weights on [a, b].
void gauss_legendre(int n, double a, double b, std::vector<double>& nodes, std::vector<double>& weights);

}  // namespace aptk
