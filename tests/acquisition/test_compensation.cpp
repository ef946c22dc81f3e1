#include <gtest/gtest.h>

#include "../test_util.h"
#include "aptk/acquisition/compensation.h"
#include "aptk/core/error.h"
#include "aptk/datasets/transport_scene.h"

namespace aptk::acquisition {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

TransportFile scene(int size) {
  datasets::TransportSceneOptions o;
  o.projector_width = o.projector_height = size;
  o.camera_width = o.camera_height = size;
  o.blur = 1.2;  // wide footprints: neighbouring projector pixels mix, so per-pixel division fails
  TransportFile t = TransportFile::csr(Eigen::SparseMatrix<double, Eigen::RowMajor>(datasets::make_transport_scene(o)));
  t.projector_width = t.projector_height = t.camera_width = t.camera_height = size;
  return t;
}

TEST(Compensation, FindsAPlantedPatternsImage) {
  const TransportFile t = scene(24);
  // A target the projector can show: the image of a planted pattern inside the range.
  const VectorXd planted = (0.1 + 0.8 * test::uniform(t.projector_pixels(), 1, 1).array()).matrix();
  const VectorXd target = t.relight(planted);
  // T is singular (blur; min singular value ~1e-34), so the residual falls sublinearly in its
  // weak directions: 1e-3 at the default 500 iterations (5e-5 after 3000).
  const Compensation c = compensate(t, target);
  ASSERT_TRUE(c.summary.usable()) << c.summary.message;
  EXPECT_LT(c.relative_error, 1e-3) << c.summary.message << " after " << c.summary.iterations;
  EXPECT_LT((c.predicted - target).norm() / target.norm(), 1e-3);
  EXPECT_LT((t.relight(c.pattern) - c.predicted).norm(), 1e-12 * target.norm());
  EXPECT_TRUE((c.pattern.array() >= 0).all() && (c.pattern.array() <= 1).all());
  // Against the best single grey level, compensation is far better.
  EXPECT_GT(c.uniform_relative_error, 20 * c.relative_error);
  EXPECT_EQ(c.unreachable_pixels, 0);
}

TEST(Compensation, ClampsToTheProjectorsRangeAndCountsWhatItCannotReach) {
  const TransportFile t = scene(16);
  const VectorXd white = t.relight(VectorXd::Ones(t.projector_pixels()));
  const VectorXd target = 2.0 * white;  // twice what a white pattern gives
  const Compensation c = compensate(t, target);
  ASSERT_TRUE(c.summary.usable()) << c.summary.message;
  EXPECT_EQ(c.unreachable_pixels, (white.array() > 0).count());
  // The best it can do is white wherever the projector reaches the camera.
  EXPECT_GT(c.at_white, t.projector_pixels() / 2);
  EXPECT_NEAR(c.relative_error, 0.5, 0.02);
}

TEST(Compensation, ViewBlocksAreTheTransportsRelightAndDual) {
  // Two projectors and two cameras of 3 x 2 pixels each: T is 12 x 12.
  TransportFile t;
  t.T = std::make_shared<DenseOperator<double>>(MatrixXd(test::uniform(12, 12, 3)));
  t.format = TransportFormat::Dense;
  t.projector_width = t.camera_width = 3;
  t.projector_height = t.camera_height = 2;
  t.projector_views = t.camera_views = 2;
  const TransportViewOperator A(t, 1, 0);
  const VectorXd p = test::uniform(6, 1, 4), c = test::uniform(6, 1, 5);
  EXPECT_LT((A.times(p).col(0) - t.relight_view(p, 1, 0)).norm(), 1e-14);
  EXPECT_LT((A.transpose_times(c).col(0) - t.dual_view(c, 0, 1)).norm(), 1e-14);
  EXPECT_THROW(TransportViewOperator(t, 2, 0), InputError);
}

TEST(Compensation, RejectsBadTargetsAndRanges) {
  const TransportFile t = scene(8);
  EXPECT_THROW(compensate(t, VectorXd::Ones(5)), InputError);
  EXPECT_THROW(compensate(t, VectorXd::Zero(t.camera_pixels())), InputError);
  CompensationOptions o;
  o.black = 1;
  o.white = 0.5;
  EXPECT_THROW(compensate(t, VectorXd::Ones(t.camera_pixels()), o), InputError);
}

}  // namespace
}  // namespace aptk::acquisition
