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

double DipoleMaterial::fresnel_diffuse_reflectance() const {
  return -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta;
}

double DipoleMaterial::diffuse_reflectance(double r) const {
  const double st = sigma_a + sigma_s_prime, alpha = sigma_s_prime / st;
  const double str = std::sqrt(3 * sigma_a * st);
  const double fdr = fresnel_diffuse_reflectance(), A = (1 + fdr) / (1 - fdr);
  const double zr = 1 / st, zv = zr * (1 + 4 * A / 3);
  const double dr = std::sqrt(r * r + zr * zr), dv = std::sqrt(r * r + zv * zv);
  return alpha / (4 * std::numbers::pi) *
         (zr * (str * dr + 1) * std::exp(-str * dr) / (dr * dr * dr) +
          zv * (str * dv + 1) * std::exp(-str * dv) / (dv * dv * dv));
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
