// The dipole diffusion approximation of Jensen, Marschner, Levoy and Hanrahan
// (2001): diffuse reflectance R_d(r) of a homogeneous semi-infinite medium and
// the BSSRDF S = 1/pi F_t(eta, theta_i) R_d(|x_i - x_o|) F_t(eta, theta_o)
// (the monograph's eq. 1.21).
//
//   sigma_t' = sigma_a + sigma_s',  alpha' = sigma_s' / sigma_t',  sigma_tr = sqrt(3 sigma_a sigma_t')
//   z_r = 1 / sigma_t',  z_v = z_r (1 + 4 A / 3),  A = (1 + F_dr) / (1 - F_dr)
//   F_dr = -1.440 / eta^2 + 0.710 / eta + 0.668 + 0.0636 eta
//   R_d(r) = alpha' / (4 pi) [ z_r (sigma_tr d_r + 1) e^{-sigma_tr d_r} / d_r^3
//                            + z_v (sigma_tr d_v + 1) e^{-sigma_tr d_v} / d_v^3 ]
//   with d_r = sqrt(r^2 + z_r^2), d_v = sqrt(r^2 + z_v^2).
// Units: coefficients in 1/mm give R_d in 1/mm^2 for r in mm.
#pragma once

#include <cmath>
#include <numbers>

#include "aptk/core/eigen.h"

namespace aptk {

namespace dipole_kernels {

inline double fresnel_diffuse_reflectance(double eta) { return -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta; }

/// R_d(r) above, for any scalar type (double, or Ceres' Jet for the fits' derivatives).
template <class T>
T diffuse_reflectance(const T& sigma_a, const T& sigma_s_prime, double eta, double r) {
  using std::exp;
  using std::sqrt;
  const T st = sigma_a + sigma_s_prime, alpha = sigma_s_prime / st;
  const T str = sqrt(3.0 * sigma_a * st);
  const double fdr = fresnel_diffuse_reflectance(eta), A = (1 + fdr) / (1 - fdr);
  const T zr = 1.0 / st, zv = zr * (1 + 4 * A / 3);
  const T dr = sqrt(r * r + zr * zr), dv = sqrt(r * r + zv * zv);
  return alpha / (4 * std::numbers::pi) *
         (zr * (str * dr + 1.0) * exp(-str * dr) / (dr * dr * dr) + zv * (str * dv + 1.0) * exp(-str * dv) / (dv * dv * dv));
}

/// The reduced albedo alpha' whose total diffuse reflectance (the closed form below) is
/// `total` (in (0, the largest an albedo of 1 gives)), by bisection: it rises with alpha'.
/// Jensen et al. 2001 and Weyrich et al. 2006 invert it to set a material from its albedo.
double reduced_albedo_from_total_reflectance(double total, double eta);

}  // namespace dipole_kernels

struct DipoleMaterial {
  double sigma_a = 0.0011;       ///< Absorption coefficient (1/length); default: skim milk, green channel
  double sigma_s_prime = 2.55;   ///< Reduced scattering coefficient (1/length)
  double eta = 1.3;              ///< Relative index of refraction

  void validate() const;
  /// R_d(r) in 1/length^2.
  double diffuse_reflectance(double r) const;
  /// Total diffuse reflectance: integral of R_d(r) over the plane, in closed form
  /// alpha'/2 (1 + e^{-4/3 A sqrt(3 (1 - alpha'))}) e^{-sqrt(3 (1 - alpha'))}.
  double total_diffuse_reflectance() const;
  double fresnel_diffuse_reflectance() const;  ///< F_dr
  /// BSSRDF of eq. 1.21 for cosines of the incident/exitant angles and the distance.
  double bssrdf(double cos_theta_i, double cos_theta_o, double r) const;
};

}  // namespace aptk
