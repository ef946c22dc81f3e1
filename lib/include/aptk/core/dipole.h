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

#include "aptk/core/eigen.h"

namespace aptk {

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
