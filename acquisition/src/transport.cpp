#include "aptk/acquisition/transport.h"

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;

Eigen::VectorXd relight(const Eigen::SparseMatrix<double>& T, const Eigen::VectorXd& pattern) {
  if (pattern.size() != T.cols())
    throw InputError(concat("relight: the pattern has ", pattern.size(), " pixels, the transport's projector ", T.cols()));
  return T * pattern;
}

Eigen::VectorXd dual_image(const Eigen::SparseMatrix<double>& T, const Eigen::VectorXd& camera_light) {
  if (camera_light.size() != T.rows())
    throw InputError(concat("dual image: the camera light has ", camera_light.size(), " pixels, the transport's camera ",
                            T.rows()));
  return T.transpose() * camera_light;
}

}  // namespace aptk::acquisition
