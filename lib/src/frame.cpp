#include "aptk/core/frame.h"

#include <Eigen/Geometry>

#include <cmath>

#include "aptk/core/error.h"

namespace aptk {

Frame Frame::from_normal(const Eigen::Vector3d& n) {
  // Duff, Burgess, Christensen, Hery, Kensler, Liani, Villemin (2017), JCGT 6(1).
  const double sign = std::copysign(1.0, n.z());
  const double a = -1.0 / (sign + n.z());
  const double b = n.x() * n.y() * a;
  Frame f;
  f.n = n;
  f.t = Eigen::Vector3d(1.0 + sign * n.x() * n.x() * a, sign * b, -sign * n.x());
  f.b = Eigen::Vector3d(b, sign + n.y() * n.y() * a, -n.y());
  return f;
}

Frame Frame::from_normal_tangent(const Eigen::Vector3d& n, const Eigen::Vector3d& tangent) {
  Eigen::Vector3d t = tangent - n * n.dot(tangent);
  const double len = t.norm();
  if (!(len > 1e-12)) return from_normal(n);
  Frame f;
  f.n = n;
  f.t = t / len;
  f.b = n.cross(f.t);
  return f;
}

Spherical to_spherical(const Eigen::Vector3d& v) {
  const double r = v.norm();
  return {std::acos(std::clamp(v.z() / r, -1.0, 1.0)), std::atan2(v.y(), v.x())};
}

Eigen::Vector3d from_spherical(double theta, double phi) {
  const double s = std::sin(theta);
  return {s * std::cos(phi), s * std::sin(phi), std::cos(theta)};
}

Eigen::Vector3d rotate(const Eigen::Vector3d& v, const Eigen::Vector3d& axis, double angle) {
  // Rodrigues' formula.
  const double c = std::cos(angle), s = std::sin(angle);
  return v * c + axis.cross(v) * s + axis * axis.dot(v) * (1 - c);
}

void require_unit(const Eigen::Vector3d& v, std::string_view what, double tolerance) {
  const double len = v.norm();
  if (!std::isfinite(len) || std::fabs(len - 1.0) > tolerance)
    throw InputError(detail::concat(what, ": direction (", v.x(), ", ", v.y(), ", ", v.z(), ") has length ", len,
                                    ", expected a unit vector"));
}

void require_upper_hemisphere(const Eigen::Vector3d& local, std::string_view what, double tolerance) {
  if (!(local.z() >= -tolerance))
    throw InputError(detail::concat(what, ": direction (", local.x(), ", ", local.y(), ", ", local.z(),
                                    ") is below the horizon (z < 0), expected z >= 0 in the local frame"));
}

}  // namespace aptk
