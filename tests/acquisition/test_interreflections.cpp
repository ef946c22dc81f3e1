#include <gtest/gtest.h>

#include <Eigen/LU>

#include "../test_util.h"
#include "aptk/acquisition/interreflections.h"
#include "aptk/acquisition/journal.h"
#include "aptk/acquisition/planner.h"
#include "aptk/acquisition/simulated_rig.h"
#include "aptk/acquisition/symmetric_photography.h"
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

Scene scene(std::uint64_t seed = 1) {
  Scene s;
  s.points = unit_grid(20);
  const Eigen::Index n = s.points.cols();
  s.rho = (0.3 + 0.5 * test::uniform(n, 1, seed).array()).matrix();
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

// A colour rig: each channel has its own albedos (seeds 1, 2, 3), so its own first bounce. The
// colour transport stacks the channels' rows; the split must be each channel's on its own,
// whether T is dense, CSR or the H-matrix symmetric photography acquires.
TEST(Interreflections, ColourTransportsSplitChannelByChannel) {
  const Eigen::Index n = 400;
  MatrixXd T(3 * n, n);
  VectorXd rho(3 * n);
  for (int k = 0; k < 3; ++k) {
    const Scene s = scene(std::uint64_t(k + 1));
    T.middleRows(k * n, n) = s.T;
    rho.segment(k * n, n) = s.rho;
  }
  const VectorXd light = test::uniform(n, 1, 4);
  const VectorXd image = T * light;
  const VectorXd first_bounce = rho.cwiseProduct(light.replicate(3, 1));
  auto colour = [&](TransportFile t) {
    t.channels = 3;
    t.validate("test");
    return t;
  };
  const TransportFile dense = colour(file_of(std::make_shared<DenseOperator<double>>(MatrixXd(T)), TransportFormat::Dense));
  const TransportFile csr = colour(file_of(
      std::make_shared<const SparseOperator>(Eigen::SparseMatrix<double, Eigen::RowMajor>(T.sparseView())), TransportFormat::Csr));
  for (const TransportFile* t : {&dense, &csr}) {
    const InterreflectionSplit r = cancel_interreflections(*t, image);
    ASSERT_EQ(r.summary.status, Status::Success) << r.summary.message;
    ASSERT_EQ(r.direct.size(), 3 * n);
    EXPECT_LT((r.direct - first_bounce).norm() / first_bounce.norm(), 1e-10) << to_string(t->format);
    EXPECT_LT((r.direct_transport - rho).lpNorm<Eigen::Infinity>(), 1e-10);
    EXPECT_LT((r.direct + r.indirect - image).norm(), 1e-12 * image.norm());
  }
  // Acquired by symmetric photography with a noiseless three-channel camera: the H-matrix's
  // rows are one copy of the pixel tree per channel, which channel() slices out.
  CameraDescription cam;
  cam.width = cam.height = 20;
  cam.channels = 3;
  cam.bit_depth = 32;
  cam.sensitivity = 1e7;
  ProjectorDescription proj;
  proj.width = proj.height = 20;
  SensorModel exact;
  exact.shot_noise = false;
  exact.read_noise = 0;
  SimulatedRig rig(std::make_shared<const DenseOperator<double>>(MatrixXd(T)), proj, cam, exact, true);
  SymmetricPhotographyOptions so;
  so.eps = 1e-6;
  SymmetricPhotographyPlanner planner(rig, so);
  acquire(planner, rig, nullptr);
  ASSERT_TRUE(planner.done());
  TransportFile acquired = TransportFile::hmatrix(planner.hmatrix());
  acquired.projector_width = acquired.projector_height = acquired.camera_width = acquired.camera_height = 20;
  acquired.coaxial = true;
  const TransportFile h = colour(acquired);
  for (int k = 0; k < 3; ++k) {
    const TransportFile c = h.channel(k);
    ASSERT_EQ(c.rows(), n);
    EXPECT_LT((c.T->to_dense() - T.middleRows(k * n, n)).norm(), 1e-5 * T.middleRows(k * n, n).norm()) << "channel " << k;
  }
  // Within 10 eps of the first bounce in every channel (9e-7 measured at eps 1e-6).
  const InterreflectionSplit r = cancel_interreflections(h, image);
  ASSERT_EQ(r.summary.status, Status::Success) << r.summary.message;
  for (int k = 0; k < 3; ++k)
    EXPECT_LT((r.direct - first_bounce).segment(k * n, n).norm() / first_bounce.segment(k * n, n).norm(), 10 * so.eps)
        << "channel " << k;
  // An H-matrix whose row tree mixes the channels cannot be split, and says so.
  HMatrixOptions ho;
  ho.eps = 1e-6;
  MatrixXd rows_at(2, 3 * n);
  for (int k = 0; k < 3; ++k) rows_at.middleCols(k * n, n) = unit_grid(20);
  TransportFile mixed = TransportFile::hmatrix(HMatrix::from_dense(T, cluster_points(rows_at, 16), cluster_points(unit_grid(20), 16), ho));
  mixed.projector_width = mixed.projector_height = mixed.camera_width = mixed.camera_height = 20;
  EXPECT_THROW(colour(mixed).channel(1), InputError);
  EXPECT_THROW(h.channel(3), InputError);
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
