// Using a measured projector-to-camera transport T (camera pixels x projector
// pixels, in radiance per unit of projected light): relighting with any pattern,
// and the dual image of dual photography (Sen et al. 2005), which Helmholtz
// reciprocity makes the transpose: the scene seen from the projector, lit from
// the camera's position with the light c.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "aptk/acquisition/device.h"

namespace aptk::acquisition {

/// T p: the camera image under projector pattern p (p in projector pixels).
Eigen::VectorXd relight(const Eigen::SparseMatrix<double>& T, const Eigen::VectorXd& pattern);
/// T^T c: the dual image over projector pixels for camera-side light c (c in camera pixels;
/// a uniform c = 1 lights the scene from the camera as a point source would).
Eigen::VectorXd dual_image(const Eigen::SparseMatrix<double>& T, const Eigen::VectorXd& camera_light);

}  // namespace aptk::acquisition
