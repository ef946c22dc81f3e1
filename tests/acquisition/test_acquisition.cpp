#include <gtest/gtest.h>

#include <Eigen/SparseCore>
#include <cmath>

#include "../test_util.h"
#include "aptk/acquisition.h"
#include "aptk/core/error.h"

namespace aptk::acquisition {
namespace {

using Eigen::SparseMatrix;
using Eigen::VectorXd;

SparseMatrix<double> identity(Eigen::Index n, double v = 1.0) {
  SparseMatrix<double> T(n, n);
  T.setIdentity();
  return T * v;
}

std::pair<ProjectorDescription, CameraDescription> rig(int w, int h) {
  ProjectorDescription p;
  p.width = w;
  p.height = h;
  CameraDescription c;
  c.width = w;
  c.height = h;
  return {p, c};
}

TEST(SimulatedRig, FramesFollowTheSensorModel) {
  auto [p, c] = rig(16, 16);
  SensorModel s;
  s.read_noise = 5;
  SimulatedRig sim(identity(p.pixels(), 0.5), p, c, s);
  const int frames = 200;
  const std::vector<Frame> f = sim.capture(std::vector<Pattern>(frames, full_pattern(p)));
  EXPECT_EQ(sim.frames_captured(), std::uint64_t(frames));
  EXPECT_EQ(f.back().sequence, std::uint64_t(frames - 1));
  // Electrons: mean 0.5 x 2000 = 1000, variance 1000 (shot) + 25 (read); DN = 64 + e.
  double sum = 0, sum2 = 0;
  for (const Frame& fr : f) {
    const VectorXd r = linearize(fr, c);
    sum += r.sum();
    sum2 += r.squaredNorm();
  }
  const double n = double(frames) * double(p.pixels()), mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.5, 4 * std::sqrt(1025.0) / 2000 / std::sqrt(n) + 0.5 / 2000);  // + rounding
  const double expected_var = (1000 + 25 + 1.0 / 12) / (2000.0 * 2000.0);
  EXPECT_NEAR(var / expected_var, 1.0, 0.05);
  // Reproducible from the seed.
  SimulatedRig again(identity(p.pixels(), 0.5), p, c, s);
  EXPECT_EQ((again.capture({full_pattern(p)})[0].dn - f[0].dn).norm(), 0.0);
}

TEST(SimulatedRig, BlackLevelGammaAndSaturation) {
  auto [p, c] = rig(8, 8);
  p.black_level = 0.02;
  p.gamma = 2.2;
  SensorModel s;
  s.shot_noise = false;
  s.read_noise = 0;
  SimulatedRig sim(identity(p.pixels()), p, c, s);
  EXPECT_NEAR(sim.expected_radiance(full_pattern(p, 0.0))(0), 0.02, 1e-12);
  EXPECT_NEAR(sim.expected_radiance(full_pattern(p, 0.5))(0), 0.02 + 0.98 * std::pow(0.5, 2.2), 1e-12);
  c.exposure = 10;  // 1 x 2000 x 10 electrons: far above 4095 DN
  SimulatedRig bright(identity(p.pixels()), p, c, s);
  std::vector<char> saturated;
  linearize(bright.capture({full_pattern(p)})[0], c, &saturated);
  EXPECT_EQ(std::count(saturated.begin(), saturated.end(), 1), p.pixels());
  EXPECT_THROW(sim.capture({Pattern::Zero(5)}), InputError);
  EXPECT_THROW(sim.capture({full_pattern(p, 0.5) * 3}), InputError);
  EXPECT_THROW(SimulatedRig(identity(10), p, c, s), InputError);
  Frame wrong;
  wrong.dn = VectorXd::Zero(3);
  EXPECT_THROW(linearize(wrong, c), DeviceError);
}

TEST(Patterns, StripesDecodeADisplacedCorrespondence) {
  // A refractive-looking permutation: camera pixel i sees projector pixel perm(i), non-power-of-2 sizes.
  auto [p, c] = rig(20, 12);
  const Eigen::Index n = p.pixels();
  SparseMatrix<double> T(n, n);
  std::vector<Eigen::Triplet<double>> t;
  std::vector<int> px(static_cast<std::size_t>(n)), py(static_cast<std::size_t>(n));
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width; ++x) {
      const int sx = (x * 7 + 3) % p.width, sy = (y * 5 + 1) % p.height;
      const Eigen::Index cam = Eigen::Index(y) * p.width + x;
      px[std::size_t(cam)] = sx;
      py[std::size_t(cam)] = sy;
      t.emplace_back(cam, Eigen::Index(sy) * p.width + sx, 0.6);
    }
  T.setFromTriplets(t.begin(), t.end());
  for (bool gray : {true, false}) {
    SimulatedRig sim(T, p, c, SensorModel{});
    std::vector<VectorXd> r;
    for (const Frame& f : sim.capture(stripe_patterns(p, gray, true))) r.push_back(linearize(f, c));
    const StripeDecoding d = decode_stripes(r, p, gray, 0.1);
    for (Eigen::Index i = 0; i < n; ++i) {
      ASSERT_TRUE(d.valid[std::size_t(i)]) << i;
      ASSERT_EQ(d.x[std::size_t(i)], px[std::size_t(i)]) << i;
      ASSERT_EQ(d.y[std::size_t(i)], py[std::size_t(i)]) << i;
    }
  }
  EXPECT_THROW(decode_stripes({VectorXd::Zero(3)}, p), InputError);
}

TEST(Patterns, HadamardMultiplexingBeatsSingleSourcesUnderReadNoise) {
  for (int n : {1, 3, 7, 15, 31}) {
    const Eigen::MatrixXd S = hadamard_s_matrix(n);
    const Eigen::MatrixXd Sinv = (2.0 / (n + 1)) * (2 * S.transpose().array() - 1.0).matrix();
    EXPECT_LT((S * Sinv - Eigen::MatrixXd::Identity(n, n)).norm(), 1e-12) << n;
    EXPECT_EQ(S.row(0).sum(), (n + 1) / 2);
  }
  EXPECT_THROW(hadamard_s_matrix(6), InputError);
  // 15 sources (single projector pixels) onto a camera; read noise only.
  auto [p, c] = rig(15, 1);
  c.width = 40;
  SparseMatrix<double> T(40, 15);
  std::vector<Eigen::Triplet<double>> t;
  for (int cam = 0; cam < 40; ++cam) t.emplace_back(cam, cam % 15, 0.05 + 0.01 * (cam % 7));
  T.setFromTriplets(t.begin(), t.end());
  SensorModel s;
  s.shot_noise = false;
  s.read_noise = 40;
  std::vector<std::vector<Eigen::Index>> sources;
  for (Eigen::Index j = 0; j < 15; ++j) sources.push_back({j});
  double e_single = 0, e_mux = 0;
  for (int trial = 0; trial < 20; ++trial) {
    s.seed = std::uint64_t(trial);
    SimulatedRig sim(T, p, c, s);
    std::vector<VectorXd> mux;
    for (const Frame& f : sim.capture(hadamard_patterns(p, sources))) mux.push_back(linearize(f, c));
    const std::vector<VectorXd> demuxed = hadamard_demultiplex(mux, 15);
    for (Eigen::Index j = 0; j < 15; ++j) {
      Pattern single = Pattern::Zero(15);
      single(j) = 1;
      const VectorXd truth = T.col(j);
      e_single += (linearize(sim.capture({single})[0], c) - truth).squaredNorm();
      e_mux += (demuxed[std::size_t(j)] - truth).squaredNorm();
    }
  }
  // The multiplex advantage for n = 15 is (n + 1) / (2 sqrt(n)) = 2.07 in noise amplitude.
  EXPECT_GT(std::sqrt(e_single / e_mux), 1.7);
  EXPECT_LT(std::sqrt(e_single / e_mux), 2.5);
}

TEST(Patterns, DirectGlobalSeparationOfAKnownTransport) {
  // Direct: 1 on the diagonal; global: 0.3 spread evenly over every projector pixel.
  auto [p, c] = rig(32, 32);
  p.black_level = 0.01;
  const Eigen::Index n = p.pixels();
  Eigen::MatrixXd dense = Eigen::MatrixXd::Constant(n, n, 0.3 / double(n));
  dense.diagonal().array() += 1.0;
  SparseMatrix<double> T = dense.sparseView();
  SensorModel s;
  s.shot_noise = false;
  s.read_noise = 0;
  SimulatedRig sim(T, p, c, s);
  std::vector<VectorXd> r;
  for (const Frame& f : sim.capture(checkerboard_patterns(p, 4, 2))) r.push_back(linearize(f, c));
  const DirectGlobal dg = separate_direct_global(r, p.black_level);
  EXPECT_NEAR(dg.direct.mean(), 1.0, 0.01);
  EXPECT_NEAR(dg.global.mean(), 0.3, 0.01);
  EXPECT_THROW(checkerboard_patterns(p, 4, 3), InputError);
}

TEST(Transport, RelightingAndTheDualImageAreAdjoint) {
  const Eigen::MatrixXd D = test::uniform(30, 20, 3).cwiseMax(0.7).array() - 0.7;
  const SparseMatrix<double> T = D.sparseView();
  const VectorXd pattern = test::uniform(20, 1, 4), light = test::uniform(30, 1, 5);
  EXPECT_LT((relight(T, pattern) - D * pattern).norm(), 1e-12);
  // Helmholtz reciprocity: <c, T p> = <T^T c, p>.
  EXPECT_NEAR(light.dot(relight(T, pattern)), dual_image(T, light).dot(pattern), 1e-12);
  EXPECT_THROW(relight(T, VectorXd::Zero(3)), InputError);
  EXPECT_THROW(dual_image(T, VectorXd::Zero(3)), InputError);
}

}  // namespace
}  // namespace aptk::acquisition
