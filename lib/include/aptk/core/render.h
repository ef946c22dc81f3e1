// Lit-sphere pictures of BRDFs: a unit sphere seen orthographically along -z,
// lit by a distant light of unit irradiance at normal incidence scaled by pi
// (so a white Lambertian surface facing the light renders at 1), tone-mapped
// by an exposure factor.
#pragma once

#include "aptk/core/eigen.h"

#include "aptk/core/brdf.h"
#include "aptk/core/image.h"

namespace aptk {

struct SphereOptions {
  int size = 256;                                       ///< Pixels across.
  Eigen::Vector3d light = Eigen::Vector3d(1, 1, 1);     ///< Toward the light (world; normalized inside).
  Eigen::Vector3d view = Eigen::Vector3d::UnitZ();      ///< Toward the camera (orthographic).
  double exposure = 1.0;                                ///< Radiance scale before clamping.
  float background = 0.1f;
};

/// Linear radiance image (RGB); apply PngOptions::srgb when writing a PNG.
Image render_sphere(const Brdf& brdf, const SphereOptions& options = {});

}  // namespace aptk
