#include "aptk/core/half_difference.h"

#include <cmath>
#include <numbers>

#include "aptk/core/error.h"
#include "aptk/core/frame.h"

namespace aptk {

namespace {
const Eigen::Vector3d kNormal = Eigen::Vector3d::UnitZ();
const Eigen::Vector3d kBinormal = Eigen::Vector3d::UnitY();
}  // namespace

HalfDiff to_half_diff(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) {
  Eigen::Vector3d h = wi + wo;
  const double len = h.norm();
  if (!(len > 1e-12))
    throw InputError("half vector undefined: the incident and outgoing directions are opposite");
  h /= len;
  const Spherical sh = to_spherical(h);
  const Eigen::Vector3d d = rotate(rotate(wi, kNormal, -sh.phi), kBinormal, -sh.theta);
  const Spherical sd = to_spherical(d);
  return {sh.theta, sh.phi, sd.theta, sd.phi};
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> from_half_diff(const HalfDiff& hd) {
  const Eigen::Vector3d h = from_spherical(hd.theta_h, hd.phi_h);
  const Eigen::Vector3d d = from_spherical(hd.theta_d, hd.phi_d);
  const Eigen::Vector3d wi = rotate(rotate(d, kBinormal, hd.theta_h), kNormal, hd.phi_h);
  const Eigen::Vector3d wo = 2.0 * wi.dot(h) * h - wi;
  return {wi, wo};
}

double wrap_two_pi(double phi) {
  constexpr double two_pi = 2 * std::numbers::pi;
  phi = std::fmod(phi, two_pi);
  if (phi < 0) phi += two_pi;
  if (phi >= two_pi) phi -= two_pi;
  return phi;
}

HalfDiff reduce_reciprocal(HalfDiff hd) {
  hd.phi_d = wrap_two_pi(hd.phi_d);
  if (hd.phi_d >= std::numbers::pi) hd.phi_d -= std::numbers::pi;
  return hd;
}

HalfDiff reduce_isotropic(HalfDiff hd) {
  hd = reduce_reciprocal(hd);
  hd.phi_h = 0;
  return hd;
}

}  // namespace aptk
