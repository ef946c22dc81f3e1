#include "aptk/acquisition/transport.h"

#include <algorithm>

#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

VectorXd relight(const LinearOperator& T, const VectorXd& pattern) {
  if (pattern.size() != T.cols())
    throw InputError(concat("relight: the pattern has ", pattern.size(), " pixels, the transport's projectors ", T.cols()));
  return T.times(pattern);
}

VectorXd dual_image(const LinearOperator& T, const VectorXd& camera_light) {
  if (camera_light.size() != T.rows())
    throw InputError(concat("dual image: the camera light has ", camera_light.size(), " pixels, the transport's cameras ",
                            T.rows()));
  return T.transpose_times(camera_light);
}

TransportErrors compare_transports(const LinearOperator& A, const LinearOperator& T, std::uint64_t seed) {
  if (A.rows() != T.rows() || A.cols() != T.cols())
    throw InputError(concat("comparing transports: the measured one is ", A.rows(), " x ", A.cols(), ", the true one ",
                            T.rows(), " x ", T.cols()));
  const Index n = T.cols();
  Rng rng(seed);
  MatrixXd P(n, 6), G(n, 8);
  for (Index i = 0; i < n; ++i) {
    P(i, 0) = 1;
    for (Index k = 1; k < P.cols(); ++k) P(i, k) = double(rng.uniform() < 0.5);
    for (Index k = 0; k < G.cols(); ++k) G(i, k) = rng.normal();
  }
  const MatrixXd TP = T.times(P), TG = T.times(G), AP = A.times(P), AG = A.times(G);
  auto relative = [](const VectorXd& a, const VectorXd& t) { return (a - t).norm() / std::max(t.norm(), 1e-300); };
  TransportErrors e;
  for (Index k = 0; k < P.cols(); ++k) e.relighting = std::max(e.relighting, relative(AP.col(k), TP.col(k)));
  e.primal = relative(AP.col(0), TP.col(0));
  e.frobenius = (AG - TG).norm() / std::max(TG.norm(), 1e-300);
  const VectorXd ones = VectorXd::Ones(T.rows());
  e.dual = relative(A.transpose_times(ones), T.transpose_times(ones));
  return e;
}

}  // namespace aptk::acquisition
