// Symmetric photography: coaxial rigs, the rank-1 hierarchical planner, the scenes.
#include <gtest/gtest.h>

#include <cmath>

#include "../test_util.h"
#include "aptk/acquisition.h"
#include "aptk/core/error.h"
#include "aptk/datasets/symmetric_scene.h"

namespace aptk::acquisition {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

/// A camera precise enough that quantization is far below the tolerances.
CameraDescription exact_camera(int w, int h, int views = 1) {
  CameraDescription c;
  c.width = w;
  c.height = h;
  c.views = views;
  c.bit_depth = 32;
  c.sensitivity = 1e7;
  return c;
}

ProjectorDescription projector(int w, int h, int views = 1) {
  ProjectorDescription p;
  p.width = w;
  p.height = h;
  p.views = views;
  return p;
}

SensorModel noiseless() {
  SensorModel s;
  s.shot_noise = false;
  s.read_noise = 0;
  return s;
}

/// Relative error of H against T over random binary patterns and the flood.
double relight_error(const HMatrix& H, const MatrixXd& T, int patterns = 8) {
  Rng rng(7);
  double worst = 0;
  for (int k = 0; k < patterns; ++k) {
    VectorXd p(T.cols());
    for (Index i = 0; i < p.size(); ++i) p(i) = k == 0 ? 1.0 : double(rng.uniform() < 0.5);
    const VectorXd truth = T * p;
    worst = std::max(worst, (H.apply(p) - truth).norm() / truth.norm());
  }
  return worst;
}

/// Quadrants of a 16 x 16 image: off-diagonal quadrant blocks rank 1, diagonal ones
/// diagonal plus rank 1 (so they must descend to pixels).
MatrixXd planted_transport(int side) {
  const Index n = Index(side) * side;
  auto quadrant = [side](Index i) { return int((i % side) >= side / 2) + 2 * int((i / side) >= side / 2); };
  Rng rng(3);
  std::vector<VectorXd> f(4, VectorXd(n)), g(4, VectorXd(n));
  for (auto& v : f) for (Index i = 0; i < n; ++i) v(i) = rng.uniform(0.2, 1.0);
  for (auto& v : g) for (Index i = 0; i < n; ++i) v(i) = rng.uniform(0.2, 1.0);
  MatrixXd T(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j) {
      const int a = quadrant(i), b = quadrant(j);
      // Block (a, b) for a < b is x y^T; (b, a) its transpose; same quadrant: w w^T.
      if (a == b) T(i, j) = 0.01 * g[std::size_t(a)](i) * g[std::size_t(a)](j);
      else if (a < b) T(i, j) = 0.002 * f[std::size_t(a)](i) * g[std::size_t(b)](j);
      else T(i, j) = 0.002 * f[std::size_t(b)](j) * g[std::size_t(a)](i);
    }
  for (Index i = 0; i < n; ++i) T(i, i) += 0.5 + 0.3 * rng.uniform();
  return T;
}

TEST(SymmetricPhotography, RecoversBlockRankOneTransportExactly) {
  const int side = 16;
  const MatrixXd T = planted_transport(side);
  ASSERT_LT((T - T.transpose()).norm(), 1e-12);
  SimulatedRig rig(TransportOperator::dense(T), projector(side, side), exact_camera(side, side), noiseless(), true);
  SymmetricPhotographyOptions o;
  o.eps = 1e-4;
  SymmetricPhotographyPlanner planner(rig, o);
  acquire(planner, rig, nullptr);
  ASSERT_TRUE(planner.done());
  const HMatrix H = planner.hmatrix();
  H.check_partition();
  EXPECT_LT(H.error_against(T).relative_frobenius, 1e-5);
  // The off-diagonal quadrants are accepted at level 2 (their children's sums fit); the
  // diagonal ones are then isolated, so the 4 (then 16) of them share the same 16 patterns:
  // 4 calibration frames, 4 for the root, 16 per later level, against 258 for brute force.
  const auto& s = planner.symmetric_stats();
  EXPECT_EQ(s.accepted_per_level.at(2), 6u);
  EXPECT_EQ(s.nodes_in_parallel.at(3), 4u);
  EXPECT_EQ(s.nodes_in_parallel.at(4), 16u);
  EXPECT_EQ(planner.stats().patterns, 4u + 4u + 3u * 16u);
}

}  // namespace
}  // namespace aptk::acquisition
namespace aptk::acquisition {
void print_stats(const SymmetricPhotographyPlanner& planner) {
  const auto& s = planner.stats();
  const auto& y = planner.symmetric_stats();
  for (std::size_t l = 0; l < s.patterns_per_level.size(); ++l)
    std::printf("level %zu: patterns %zu candidates %zu nodes||%zu accepted %zu zero %zu dense %zu mismatch %g\n", l,
                s.patterns_per_level[l], s.blocks_per_level[l], y.nodes_in_parallel[l],
                l < y.accepted_per_level.size() ? y.accepted_per_level[l] : 0, l < y.zero_per_level.size() ? y.zero_per_level[l] : 0,
                l < y.dense_per_level.size() ? y.dense_per_level[l] : 0, l < y.symmetry_mismatch.size() ? y.symmetry_mismatch[l] : 0);
  std::printf("%s\n", planner.hmatrix().stats().report().c_str());
}
TEST(SymmetricDebug, Corner) {
  for (const char* kind : {"corner", "subsurface"}) {
  datasets::SymmetricSceneOptions so;
  so.kind = datasets::parse_symmetric_scene(kind);
  so.width = so.height = std::getenv("SIDE") ? std::atoi(std::getenv("SIDE")) : 32;
  Stopwatch sw;
  datasets::SymmetricScene scene(so);
  std::printf("scene %s built in %g s\n", kind, sw.seconds());
  const MatrixXd T = so.width <= 64 ? scene.dense() : MatrixXd();
  std::printf("dense in %g s; symmetric err %g\n", sw.seconds(), T.size() ? (T - T.transpose()).norm() / T.norm() : -1.0);
  auto sc = std::make_shared<datasets::SymmetricScene>(std::move(scene));
  TransportOperator op{sc->pixels(), sc->pixels(), [sc](const VectorXd& x) -> VectorXd { return sc->apply(x); }};
  CameraDescription cam;
  cam.width = cam.height = so.width;
  cam.bit_depth = 16;
  cam.sensitivity = 20000;
  SimulatedRig rig(op, projector(so.width, so.width), cam, SensorModel{}, true);
  SymmetricPhotographyOptions o;
  o.eps = std::getenv("EPS") ? std::atof(std::getenv("EPS")) : 0.01;
  SymmetricPhotographyPlanner planner(rig, o);
  acquire(planner, rig, nullptr);
  print_stats(planner);
  const HMatrix H = planner.hmatrix();
  if (T.size()) std::printf("relight err %g frob %g\n", relight_error(H, T), H.error_against(T).relative_frobenius);
  std::printf("total %g s\n", sw.seconds());
  }
}
}
