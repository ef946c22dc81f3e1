// Local shading frames and directions.
//
// Conventions used throughout aptk: directions are unit vectors pointing away
// from the surface (w_i toward the light, w_o toward the viewer); in the local
// frame the normal is +z, the tangent +x and the bitangent +y. Spherical
// angles: theta from +z in [0, pi], phi from +x toward +y in (-pi, pi].
#pragma once

#include <string_view>

#include "aptk/core/eigen.h"
#include <Eigen/Geometry>

namespace aptk {

struct Frame {
  Eigen::Vector3d t = Eigen::Vector3d::UnitX();
  Eigen::Vector3d b = Eigen::Vector3d::UnitY();
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();

  /// Any right-handed frame with this normal (Duff et al. 2017 construction,
  /// continuous except on a measure-zero set). `n` must be unit length.
  static Frame from_normal(const Eigen::Vector3d& n);
  /// Frame with this normal and the tangent's projection onto the tangent plane.
  static Frame from_normal_tangent(const Eigen::Vector3d& n, const Eigen::Vector3d& tangent);

  Eigen::Vector3d to_local(const Eigen::Vector3d& world) const { return {world.dot(t), world.dot(b), world.dot(n)}; }
  Eigen::Vector3d to_world(const Eigen::Vector3d& local) const { return local.x() * t + local.y() * b + local.z() * n; }
};

struct Spherical {
  double theta = 0;
  double phi = 0;
};

/// Angles of a (not necessarily unit) nonzero vector.
Spherical to_spherical(const Eigen::Vector3d& v);
Eigen::Vector3d from_spherical(double theta, double phi);
inline Eigen::Vector3d from_spherical(const Spherical& s) { return from_spherical(s.theta, s.phi); }

/// Rotation of v about a unit axis by angle (right-hand rule).
Eigen::Vector3d rotate(const Eigen::Vector3d& v, const Eigen::Vector3d& axis, double angle);

/// Throws InputError "<what>: direction (x, y, z) has length L, expected a unit vector"
/// when | |v| - 1 | > tolerance.
void require_unit(const Eigen::Vector3d& v, std::string_view what, double tolerance = 1e-6);
/// Throws InputError when the local direction is below the horizon (z < -tolerance).
void require_upper_hemisphere(const Eigen::Vector3d& local, std::string_view what, double tolerance = 1e-12);

}  // namespace aptk
