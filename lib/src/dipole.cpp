#include "aptk/core/dipole.h"

#include <cmath>
#include <numbers>

#include "aptk/core/brdf_model.h"
#include "aptk/core/error.h"

namespace aptk {

void DipoleMaterial::validate() const {
  if (!(sigma_a > 0) || !(sigma_s_prime > 0) || !(eta > 0))
    throw InputError(detail::concat("dipole: sigma_a = ", sigma_a, ", sigma_s' = ", sigma_s_prime, ", eta = ", eta,
                                    "; all must be > 0"));
}

double DipoleMaterial::fresnel_diffuse_reflectance() const { return dipole_kernels::fresnel_diffuse_reflectance(eta); }

double DipoleMaterial::diffuse_reflectance(double r) const {
  return dipole_kernels::diffuse_reflectance(sigma_a, sigma_s_prime, eta, r);
}

double dipole_kernels::reduced_albedo_from_total_reflectance(double total, double eta) {
  const double top = DipoleMaterial{1e-300, 1, eta}.total_diffuse_reflectance();
  if (!(total > 0 && total < top))
    throw InputError(detail::concat("dipole: total diffuse reflectance ", total, " must be in (0, ", top,
                                    ") for eta = ", eta));
  double lo = 0, hi = 1;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (DipoleMaterial{1 - mid, mid, eta}.total_diffuse_reflectance() < total ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double DipoleMaterial::total_diffuse_reflectance() const {
  const double alpha = sigma_s_prime / (sigma_a + sigma_s_prime);
  const double fdr = fresnel_diffuse_reflectance(), A = (1 + fdr) / (1 - fdr);
  const double s = std::sqrt(3 * (1 - alpha));
  return alpha / 2 * (1 + std::exp(-4.0 / 3.0 * A * s)) * std::exp(-s);
}

double DipoleMaterial::bssrdf(double cos_i, double cos_o, double r) const {
  const double ti = 1 - brdf_kernels::fresnel_dielectric(std::clamp(cos_i, 1e-9, 1.0), eta);
  const double to = 1 - brdf_kernels::fresnel_dielectric(std::clamp(cos_o, 1e-9, 1.0), eta);
  return ti * diffuse_reflectance(r) * to / std::numbers::pi;
}

}  // namespace aptk
