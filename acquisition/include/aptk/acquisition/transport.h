// Using a measured projector-to-camera transport T (camera pixels x projector
// pixels, in radiance per unit of projected light): relighting with any pattern,
// and the dual image of dual photography (Sen et al. 2005), which Helmholtz
// reciprocity makes the transpose: the scene seen from the projector, lit from
// the camera's position with the light c. T is any LinearOperator: CSR, dense,
// an H-matrix, a procedural scene.
#pragma once

#include <cstdint>

#include "aptk/core/eigen.h"

#include "aptk/core/linear_operator.h"

namespace aptk::acquisition {

/// T p: the camera image under projector pattern p (p in projector pixels).
Eigen::VectorXd relight(const LinearOperator& T, const Eigen::VectorXd& pattern);
/// T^T c: the dual image over projector pixels for camera-side light c (c in camera pixels;
/// a uniform c = 1 lights the scene from the camera as a point source would).
Eigen::VectorXd dual_image(const LinearOperator& T, const Eigen::VectorXd& camera_light);

/// How well a measured transport A matches a true one T (same shape).
struct TransportErrors {
  double primal = 0;      ///< ||A 1 - T 1|| / ||T 1||: the floodlit image.
  double dual = 0;        ///< ||A^T 1 - T^T 1|| / ||T^T 1||: the dual image under uniform camera light.
  double relighting = 0;  ///< Worst relative error of A p over the flood and 5 random binary patterns.
  double frobenius = 0;   ///< ||A - T||_F / ||T||_F, estimated with 8 Gaussian probes.
};
/// Throws InputError when the shapes differ. The patterns come from `seed` (11: the
/// figures of docs/performance.md).
TransportErrors compare_transports(const LinearOperator& measured, const LinearOperator& truth,
                                   std::uint64_t seed = 11);

}  // namespace aptk::acquisition
