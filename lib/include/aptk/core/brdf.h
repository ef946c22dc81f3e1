// The BRDF interface: f_r(w_i, w_o) in 1/sr, per RGB channel.
//
// Directions are local unit vectors (normal = +z, see frame.h). A BRDF
// evaluated with either direction below the horizon returns zero. Every
// implementation is safe to call from several threads at once.
#pragma once

#include <memory>
#include <string>

#include "aptk/core/eigen.h"

namespace aptk {

class Brdf {
 public:
  virtual ~Brdf() = default;

  virtual std::string name() const = 0;
  virtual Eigen::Vector3d eval(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const = 0;
  /// Batch evaluation: wi and wo are 3 x N, the result is 3 x N (RGB per column).
  virtual Eigen::Matrix3Xd eval(const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo) const;
  /// Whether f(w_i, w_o) = f(w_o, w_i) holds for this model (Helmholtz reciprocity).
  virtual bool reciprocal() const = 0;
};

using BrdfPtr = std::shared_ptr<const Brdf>;

}  // namespace aptk
