#include <gtest/gtest.h>

#include <Eigen/LU>

#include "../test_util.h"
#include "aptk/acquisition/interreflections.h"
#include "aptk/algorithms/hmatrix.h"
#include "aptk/core/error.h"

namespace aptk::acquisition {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

/// Seitz et al.'s setting on a 20 x 20 grid: device pixel i sees scene point i with albedo
/// rho_i (the direct transport A1 = diag(rho)), and points exchange light through form
/// factors F (zero diagonal): T = (I - diag(rho) F)^-1 diag(rho) = (diag(1/rho) - F)^-1.
struct Scene {
  MatrixXd points, T;
  VectorXd rho;
};

Scene scene() {
  Scene s;
  s.points = unit_grid(20);
  const Eigen::Index n = s.points.cols();
  s.rho = (0.3 + 0.5 * test::uniform(n, 1, 1).array()).matrix();
  MatrixXd F(n, n);
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = 0; i < n; ++i)
      F(i, j) = i == j ? 0.0 : std::exp(-(s.points.col(i) - s.points.col(j)).norm() / 0.2);
  F *= 0.9 / F.rowwise().sum().maxCoeff();  // at most 90% of the light leaving a point lands elsewhere
  MatrixXd M = -F;
  M.diagonal() += s.rho.cwiseInverse();
  s.T = M.inverse();
  return s;
}

TransportFile file_of(std::shared_ptr<const LinearOperator> T, TransportFormat format) {
  TransportFile t;
  t.T = std::move(T);
  t.format = format;
  t.projector_width = t.projector_height = t.camera_width = t.camera_height = 20;
  t.coaxial = true;
  return t;
}

TEST(Interreflections, DirectPartIsTheFirstBounce) {
  const Scene s = scene();
  const VectorXd light = test::uniform(s.T.cols(), 1, 2);
  const VectorXd image = s.T * light;
  const VectorXd first_bounce = s.rho.cwiseProduct(light);
  ASSERT_GT((image - first_bounce).norm(), 0.2 * image.norm()) << "the scene should interreflect strongly";
  // Dense transport.
  const TransportFile dense = file_of(std::make_shared<DenseOperator<double>>(MatrixXd(s.T)), TransportFormat::Dense);
  const InterreflectionSplit d = cancel_interreflections(dense, image);
  ASSERT_EQ(d.summary.status, Status::Success) << d.summary.message;
  EXPECT_LT((d.direct - first_bounce).norm() / first_bounce.norm(), 1e-10);
  EXPECT_LT((d.direct_transport - s.rho).lpNorm<Eigen::Infinity>(), 1e-10);
  EXPECT_LT((d.direct + d.indirect - image).norm(), 1e-12 * image.norm());
  EXPECT_EQ(d.negative_direct, 0);
  EXPECT_NEAR(d.indirect_fraction, (image - first_bounce).lpNorm<1>() / image.lpNorm<1>(), 1e-10);
  // The same transport as an H-matrix, through H-LU.
  HMatrixOptions ho;
  ho.eps = 1e-10;
  const ClusterTree tree = cluster_points(s.points, 16);
  const TransportFile h = TransportFile::hmatrix(HMatrix::from_dense(s.T, tree, tree, ho));
  TransportFile hf = h;
  hf.projector_width = hf.projector_height = hf.camera_width = hf.camera_height = 20;
  const InterreflectionSplit r = cancel_interreflections(hf, image);
  ASSERT_EQ(r.summary.status, Status::Success) << r.summary.message;
  EXPECT_LT((r.direct - first_bounce).norm() / first_bounce.norm(), 1e-6);
  EXPECT_LT((r.direct_transport - s.rho).lpNorm<Eigen::Infinity>(), 1e-6);
}

TEST(Interreflections, RefusesWhatItCannotInvert) {
  TransportFile rect;
  rect.T = std::make_shared<DenseOperator<double>>(MatrixXd(test::uniform(12, 8, 3)));
  rect.format = TransportFormat::Dense;
  EXPECT_THROW(cancel_interreflections(rect, VectorXd::Ones(12)), InputError);
  const Scene s = scene();
  const TransportFile dense = file_of(std::make_shared<DenseOperator<double>>(MatrixXd(s.T)), TransportFormat::Dense);
  EXPECT_THROW(cancel_interreflections(dense, VectorXd::Ones(7)), InputError);
  InterreflectionOptions o;
  o.batch = 0;
  EXPECT_THROW(cancel_interreflections(dense, VectorXd::Ones(400), o), InputError);
}

}  // namespace
}  // namespace aptk::acquisition
