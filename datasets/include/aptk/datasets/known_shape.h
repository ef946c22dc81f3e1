// A known-shape object for reflectance sharing: a sphere seen orthographically
// from +z, with a spatially varying two-material SVBRDF, imaged under a few
// directional lights, and ground-truth images under other lights.
//
// Diffuse: a high-frequency pattern (stripes of two albedos) that only per-pixel
// fits can resolve. Specular: an isotropic Ward lobe (source-coloured, as the
// dichromatic model assumes) whose strength and roughness blend smoothly from
// one material to the other across the sphere: the part reflectance sharing
// interpolates.
#pragma once

#include "aptk/core/eigen.h"
#include <cstdint>
#include <string>
#include <vector>

#include "aptk/algorithms/reflectance_sharing.h"

namespace aptk::datasets {

struct KnownShapeOptions {
  int size = 64;            ///< Image width and height in pixels (the sphere fills the image).
  int lights = 5;           ///< Input images: lights on a ring at 35 degrees plus one near the view.
  int test_lights = 4;      ///< Ground-truth images under other lights (ring at 25 degrees, offset).
  double noise = 0.005;     ///< Multiplicative Gaussian noise on the input images.
  std::uint64_t seed = 0;

  void validate() const;
};

struct KnownShapeDataset {
  ShapeGeometry geometry;
  ShapeImages images;                   ///< the inputs (views all +z)
  ShapeImages test;                     ///< ground truth under test lights (noise-free)
  Eigen::MatrixX3d diffuse_albedo;      ///< P x 3
  Eigen::VectorXd specular_rho, specular_alpha;  ///< P, the Ward lobe per pixel
};

KnownShapeDataset make_known_shape(const KnownShapeOptions& options);

/// One file: /images, /lights, /views (the inputs), /geometry/..., and /truth/images,
/// /truth/lights, /truth/views (held-out lights), /truth/diffuse_albedo, /truth/specular_rho,
/// /truth/specular_alpha. Written to a temporary and renamed.
void write_known_shape(const KnownShapeDataset& d, const std::string& path, const std::string& command);

/// Radiance of the dataset's SVBRDF under one light (irradiance and colour of `like`).
Eigen::MatrixX3d render_known_shape(const KnownShapeDataset& d, const Eigen::Vector3d& light,
                                    const Eigen::Vector3d& view);

}  // namespace aptk::datasets
