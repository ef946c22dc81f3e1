// Symmetric photography: coaxial rigs, the rank-1 hierarchical planner, the scenes.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>

#include "../test_util.h"
#include "failing_device.h"
#include "aptk/acquisition.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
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
  SimulatedRig rig(std::make_shared<const DenseOperator<double>>(Eigen::MatrixXd(T)), projector(side, side), exact_camera(side, side), noiseless(), true);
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
  // the calibration frames (black ones and two floods), 4 for the root, 16 per later level,
  // against 258 for brute force.
  const auto& s = planner.symmetric_stats();
  EXPECT_EQ(s.accepted_per_level.at(2), 6u);
  EXPECT_EQ(s.nodes_in_parallel.at(3), 4u);
  EXPECT_EQ(s.nodes_in_parallel.at(4), 16u);
  EXPECT_EQ(planner.stats().patterns, std::size_t(SymmetricPhotographyOptions{}.black_frames) + 2u + 4u + 3u * 16u);
}

TEST(SymmetricPhotography, AcceptedBlocksKeepTheirChildrensSums) {
  // Couplings between quadrants that are rank 1 only child by child: x x^T scaled by a factor
  // per pair of 4 x 4 children (0.7 to 1.3). At eps 5% the flood-share allowance accepts each
  // quadrant pair at its own level, and its rank-1 model then misses its children's sums by
  // about a tenth. Those sums were measured to test it: with refine_leaves the children are
  // stored as their own rank-1 models, which are exact here; as published, the block's model
  // (0.13 measured).
  const int side = 16;
  const Index n = Index(side) * side;
  auto quadrant = [side](Index i) { return int((i % side) >= side / 2) + 2 * int((i / side) >= side / 2); };
  auto child = [side](Index i) { return int((i % side) / 4) + 4 * int((i / side) / 4); };  // 4 x 4 node
  Rng rng(5);
  VectorXd x(n);
  for (Index i = 0; i < n; ++i) x(i) = rng.uniform(0.2, 1.0);
  MatrixXd w(16, 16);
  for (Index a = 0; a < 16; ++a)
    for (Index b = a; b < 16; ++b) w(a, b) = w(b, a) = rng.uniform(0.7, 1.3);
  MatrixXd T = MatrixXd::Zero(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j)
      if (quadrant(i) != quadrant(j)) T(i, j) = 0.004 * w(child(i), child(j)) * x(i) * x(j);
  for (Index i = 0; i < n; ++i) T(i, i) = 0.5 + 0.3 * rng.uniform();
  ASSERT_LT((T - T.transpose()).norm(), 1e-12);
  auto coupling_error = [&](bool refine, std::size_t& refined, std::size_t& patterns) {
    SimulatedRig rig(std::make_shared<const DenseOperator<double>>(T), projector(side, side), exact_camera(side, side),
                     noiseless(), true);
    SymmetricPhotographyOptions o;
    o.eps = 0.05;
    o.refine_leaves = refine;
    SymmetricPhotographyPlanner planner(rig, o);
    acquire(planner, rig, nullptr);
    const MatrixXd A = planner.hmatrix().to_dense();
    double e = 0, t = 0;
    for (Index i = 0; i < n; ++i)
      for (Index j = 0; j < n; ++j)
        if (quadrant(i) != quadrant(j)) e += std::pow(A(i, j) - T(i, j), 2), t += T(i, j) * T(i, j);
    refined = 0;
    for (std::size_t r : planner.symmetric_stats().refined_per_level) refined += r;
    patterns = planner.stats().patterns;
    return std::sqrt(e / t);
  };
  std::size_t refined = 0, refined_off = 0, patterns = 0, patterns_off = 0;
  const double as_published = coupling_error(false, refined_off, patterns_off);
  const double refined_error = coupling_error(true, refined, patterns);
  EXPECT_EQ(refined_off, 0u);
  EXPECT_GE(refined, 1u);
  EXPECT_GT(as_published, 0.05) << "the quadrant pairs were not accepted at their own level";
  // Exact up to the 32-bit camera's quantization (1e-7 of a unit of light per reading, against
  // couplings of 1e-3): 1.6e-6 measured.
  EXPECT_LT(refined_error, 1e-5) << "as published: " << as_published;
  EXPECT_LE(patterns, patterns_off);
}

TEST(SymmetricPhotography, ConcentratedBlocksDescendRatherThanSmearTheirLight) {
  // Direct light between two views in miniature: pixel-to-pixel couplings between two 2 x 2
  // patches far apart (a permutation), nothing else off the diagonal. Every block around the
  // pair holds its light in one child, where a rank-1 model passes its children's sums exactly
  // and smears the permutation; such blocks must descend until the pixels are stored.
  const int side = 16;
  const Index n = Index(side) * side;
  MatrixXd T = MatrixXd::Zero(n, n);
  Rng rng(11);
  for (Index i = 0; i < n; ++i) T(i, i) = rng.uniform(0.5, 0.8);
  const Index a[4] = {0, 1, side, side + 1};                                   // top-left patch
  const Index b[4] = {13 * side + 12, 12 * side + 13, 13 * side + 13, 12 * side + 12};  // bottom-right, permuted
  for (int k = 0; k < 4; ++k) T(a[k], b[k]) = T(b[k], a[k]) = 0.2 + 0.05 * k;
  SimulatedRig rig(std::make_shared<const DenseOperator<double>>(T), projector(side, side), exact_camera(side, side),
                   noiseless(), true);
  SymmetricPhotographyOptions o;
  o.eps = 1e-3;
  SymmetricPhotographyPlanner planner(rig, o);
  acquire(planner, rig, nullptr);
  const MatrixXd A = planner.hmatrix().to_dense();
  MatrixXd coupling(4, 4), measured(4, 4);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      coupling(i, j) = T(a[i], b[j]);
      measured(i, j) = A(a[i], b[j]);
    }
  EXPECT_LT((measured - coupling).norm(), 1e-6 * coupling.norm()) << "measured\n" << measured;
  EXPECT_LT((A - T).norm(), 1e-6 * T.norm());
  std::size_t concentrated = 0;
  for (std::size_t c : planner.symmetric_stats().concentrated_per_level) concentrated += c;
  EXPECT_GE(concentrated, 2u);  // the quadrant pair, then the 4 x 4 patches' pair
}

std::shared_ptr<datasets::SymmetricScene> scene(datasets::SymmetricSceneKind kind, int side, int views = 1) {
  datasets::SymmetricSceneOptions o;
  o.kind = kind;
  o.width = o.height = side;
  o.views = views;
  return std::make_shared<datasets::SymmetricScene>(o);
}

/// The scene is its own operator: the rig renders from it directly.
std::shared_ptr<const LinearOperator> as_operator(const std::shared_ptr<datasets::SymmetricScene>& s) { return s; }

/// The CLI's default camera: 16 bits, 20000 e- per unit of light (shot and read noise on).
CameraDescription hdr_camera(int side, int views = 1, double exposure = 1) {
  CameraDescription c;
  c.width = c.height = side;
  c.views = views;
  c.bit_depth = 16;
  c.sensitivity = 20000;
  c.exposure = exposure;
  return c;
}

TEST(SymmetricPhotography, LowRankVariantStopsRankTwoBlocksWithoutDescending) {
  // Off-diagonal quadrant blocks of rank 2: rank-1 leaves must descend; the low-rank variant
  // keeps each as one rank-2 leaf, validated by its grandchildren's sums.
  const int side = 16;
  const Index n = Index(side) * side;
  MatrixXd T = planted_transport(side);
  Rng rng(9);
  VectorXd x(n), y(n);
  for (Index i = 0; i < n; ++i) {
    x(i) = rng.uniform(0.0, 1.0) * ((i % side) < side / 2 ? 1 : 0);  // left half
    y(i) = rng.uniform(0.0, 1.0) * ((i % side) >= side / 2 ? 1 : 0);  // right half
  }
  const MatrixXd extra = 0.003 * (x * y.transpose() + y * x.transpose());
  T += extra;  // rank 2 between the halves, symmetric
  SimulatedRig rig(std::make_shared<const DenseOperator<double>>(Eigen::MatrixXd(T)), projector(side, side), exact_camera(side, side), noiseless(), true);
  SymmetricPhotographyOptions rank1, rankk;
  rank1.eps = rankk.eps = 1e-4;
  rankk.max_rank = 4;
  SymmetricPhotographyPlanner p1(rig, rank1);
  acquire(p1, rig, nullptr);
  SymmetricPhotographyPlanner pk(rig, rankk);
  acquire(pk, rig, nullptr);
  const HMatrix H1 = p1.hmatrix(), Hk = pk.hmatrix();
  EXPECT_LT(H1.error_against(T).relative_frobenius, 1e-5);
  EXPECT_LT(Hk.error_against(T).relative_frobenius, 1e-5);
  std::size_t accepted = 0;
  for (std::size_t v : pk.symmetric_stats().low_rank_per_level) accepted += v;
  EXPECT_GE(accepted, 2u);
  EXPECT_GE(Hk.stats().max_rank, 2);
  EXPECT_LT(Hk.stats().low_rank_blocks + Hk.stats().dense_blocks, H1.stats().low_rank_blocks + H1.stats().dense_blocks);
}

TEST(SymmetricScenes, AreSymmetricNonNegativeAndDense) {
  for (auto kind : {datasets::SymmetricSceneKind::Corner, datasets::SymmetricSceneKind::Subsurface}) {
    const auto s = scene(kind, 16, 4);
    const MatrixXd T = s->dense();
    EXPECT_LT((T - T.transpose()).norm(), 1e-9 * T.norm());
    EXPECT_GE(T.minCoeff(), -1e-9 * T.maxCoeff());
    // Dense: every pixel of view 0 reaches most others (interreflection or subsurface).
    const Index n = 256;
    EXPECT_GT((T.topLeftCorner(n, n).array() > 1e-9 * T.maxCoeff()).count(), n * n / 3);
    // apply() is the same operator.
    const VectorXd x = VectorXd::LinSpaced(T.cols(), 0, 1);
    EXPECT_LT((s->apply(x) - T * x).norm(), 1e-12 * (T * x).norm());
  }
  datasets::SymmetricSceneOptions bad;
  bad.views = 10;
  EXPECT_THROW(datasets::SymmetricScene{bad}, InputError);
}

TEST(SymmetricPhotography, CornerSceneMatchesTheTruthToEps) {
  const auto s = scene(datasets::SymmetricSceneKind::Corner, 32);
  const MatrixXd T = s->dense();
  SimulatedRig rig(as_operator(s), projector(32, 32), hdr_camera(32), SensorModel{}, true);
  SymmetricPhotographyOptions o;
  o.eps = 0.02;
  SymmetricPhotographyPlanner planner(rig, o);
  const AcquireReport r = acquire(planner, rig, nullptr);
  const HMatrix H = planner.hmatrix();
  H.check_partition();
  // Relighting with the flood and random binary patterns: within 1.5 eps of T p (noise included).
  EXPECT_LT(relight_error(H, T), 1.5 * o.eps);
  EXPECT_LT(r.patterns, 1026u * 35 / 100);  // brute force: 1024 + 2
  const HMatrixStats hs = H.stats();
  EXPECT_GT(hs.low_rank_blocks, 100u);
  EXPECT_LE(hs.max_rank, 1);
  // Isolated nodes really share patterns: hundreds lit in one pattern at the finest level.
  EXPECT_GT(planner.symmetric_stats().nodes_in_parallel.back(), 100u);
  EXPECT_GT(planner.stats().max_blocks_in_parallel, 100u);
  // Dual image equals T^T c (the transpose) to the same error.
  const VectorXd c = VectorXd::Ones(T.rows());
  EXPECT_LT((H.apply_transpose(c) - T.transpose() * c).norm() / (T.transpose() * c).norm(), 1.5 * o.eps);
}

/// A colour coaxial transport from a grey one: channel k is D_k S D_k (symmetric), D_k a
/// per-pixel tint (k = 0: none; 1: a ramp across; 2: a ramp down), planes stacked as rows.
MatrixXd tinted(const MatrixXd& S, int side) {
  const Index n = S.rows();
  MatrixXd T(3 * n, n);
  for (int k = 0; k < 3; ++k) {
    VectorXd d(n);
    for (Index i = 0; i < n; ++i) {
      const double x = double(i % side) / (side - 1), y = double(i / side) / (side - 1);
      d(i) = k == 0 ? 1.0 : k == 1 ? 0.5 + 0.5 * x : 1.0 - 0.5 * y;
    }
    T.middleRows(k * n, n) = d.asDiagonal() * S * d.asDiagonal();
  }
  return T;
}

/// Relative error of each channel's relit images (flood and binary patterns) and dual images.
std::vector<double> channel_errors(const HMatrix& H, const MatrixXd& T, int channels) {
  const Index n = T.cols();
  std::vector<double> worst(std::size_t(channels), 0.0);
  Rng rng(7);
  for (int p = 0; p < 6; ++p) {
    VectorXd x(n);
    for (Index i = 0; i < n; ++i) x(i) = p == 0 ? 1.0 : double(rng.uniform() < 0.5);
    const VectorXd y = H.apply(x), truth = T * x;
    VectorXd c = VectorXd::Zero(T.rows());
    for (int k = 0; k < channels; ++k) {
      auto& w = worst[std::size_t(k)];
      w = std::max(w, (y.segment(k * n, n) - truth.segment(k * n, n)).norm() / truth.segment(k * n, n).norm());
      c.setZero();
      c.segment(k * n, n) = x;  // a dual image of channel k alone
      const VectorXd d = H.apply_transpose(c), dt = T.transpose() * c;
      w = std::max(w, (d - dt).norm() / dt.norm());
    }
  }
  return worst;
}

TEST(SymmetricPhotography, ColourChannelsShareThePatternsOfOne) {
  // Each channel of a tinted planted transport is as block rank 1 as the grey one: three
  // channels are measured with the grey one's patterns, each exactly (noiseless, 32 bits).
  const int side = 16;
  const Index n = Index(side) * side;
  const MatrixXd S = planted_transport(side), T = tinted(S, side);
  auto run = [&](const MatrixXd& truth, int channels) {
    CameraDescription cam = exact_camera(side, side);
    cam.channels = channels;
    SimulatedRig rig(std::make_shared<const DenseOperator<double>>(truth), projector(side, side), cam, noiseless(), true);
    SymmetricPhotographyOptions o;
    o.eps = 1e-4;
    auto planner = std::make_unique<SymmetricPhotographyPlanner>(rig, o);
    acquire(*planner, rig, nullptr);
    EXPECT_TRUE(planner->done());
    return planner;
  };
  const auto grey = run(S, 1), colour = run(T, 3);
  EXPECT_EQ(colour->stats().patterns, grey->stats().patterns);
  EXPECT_EQ(colour->stats().patterns, std::size_t(SymmetricPhotographyOptions{}.black_frames) + 2u + 4u + 3u * 16u);
  const HMatrix H = colour->hmatrix();
  H.check_partition();
  ASSERT_EQ(H.rows(), 3 * n);
  ASSERT_EQ(H.cols(), n);
  const MatrixXd A = H.to_dense();
  for (int k = 0; k < 3; ++k)
    EXPECT_LT((A.middleRows(k * n, n) - T.middleRows(k * n, n)).norm(), 1e-5 * T.middleRows(k * n, n).norm()) << "channel " << k;
  // The low-rank variant stays one channel, and says so.
  CameraDescription cam = exact_camera(side, side);
  cam.channels = 3;
  SimulatedRig rig(std::make_shared<const DenseOperator<double>>(T), projector(side, side), cam, noiseless(), true);
  SymmetricPhotographyOptions low_rank;
  low_rank.max_rank = 2;
  EXPECT_THROW(SymmetricPhotographyPlanner(rig, low_rank), InputError);
}

// The calibration batch is the black frames, then the flood twice; fewer than two black frames
// leave no read-noise estimate and are refused.
TEST(SymmetricPhotography, CalibrationTakesTheRequestedBlackFrames) {
  const int side = 8;
  const MatrixXd T = MatrixXd::Identity(side * side, side * side);
  SimulatedRig rig(std::make_shared<const DenseOperator<double>>(T), projector(side, side), exact_camera(side, side),
                   noiseless(), true);
  for (int k : {2, 5}) {
    SymmetricPhotographyOptions o;
    o.black_frames = k;
    SymmetricPhotographyPlanner planner(rig, o);
    const std::vector<Pattern> first = planner.next();
    ASSERT_EQ(first.size(), std::size_t(k + 2));
    for (int i = 0; i < k; ++i) EXPECT_EQ(first[std::size_t(i)].sum(), 0.0) << i;
    EXPECT_EQ(first[std::size_t(k)].sum(), double(side * side));
    EXPECT_EQ(first[std::size_t(k + 1)].sum(), double(side * side));
  }
  SymmetricPhotographyOptions one;
  one.black_frames = 1;
  EXPECT_THROW(SymmetricPhotographyPlanner(rig, one), InputError);
}

TEST(SymmetricPhotography, ColourCornerMatchesEveryChannelAtTheDefaults) {
  // The corner's interreflection tinted across and down, through the CLI's camera (shot and
  // read noise) with three channels: each channel relit and dualized within 1.5 eps (0.92%,
  // 1.22% and 1.17% measured, with 188 patterns).
  const auto s = scene(datasets::SymmetricSceneKind::Corner, 32);
  const MatrixXd T = tinted(s->dense(), 32);
  CameraDescription cam = hdr_camera(32);
  cam.channels = 3;
  SimulatedRig rig(std::make_shared<const DenseOperator<double>>(T), projector(32, 32), cam, SensorModel{}, true);
  SymmetricPhotographyPlanner planner(rig);
  const AcquireReport r = acquire(planner, rig, nullptr);
  const std::vector<double> e = channel_errors(planner.hmatrix(), T, 3);
  for (int k = 0; k < 3; ++k) EXPECT_LT(e[std::size_t(k)], 0.015) << "channel " << k;
  EXPECT_LT(r.patterns, 1026u * 35 / 100);
}

/// A one-view scene of side x side pixels measured at the planner's defaults through the
/// simulated rig: the truth, and the planner with what it measured.
struct Measured {
  MatrixXd T;
  std::unique_ptr<SimulatedRig> rig;
  std::unique_ptr<SymmetricPhotographyPlanner> planner;
};
Measured measure(datasets::SymmetricSceneKind kind, int side) {
  const auto s = scene(kind, side);
  Measured m{s->dense(), std::make_unique<SimulatedRig>(as_operator(s), projector(side, side), hdr_camera(side),
                                                        SensorModel{}, true),
             nullptr};
  m.planner = std::make_unique<SymmetricPhotographyPlanner>(*m.rig);
  acquire(*m.planner, *m.rig, nullptr);
  return m;
}

TEST(SymmetricPhotography, SubsurfaceSceneMatchesTheTruth) {
  const Measured m = measure(datasets::SymmetricSceneKind::Subsurface, 32);
  EXPECT_LT(relight_error(m.planner->hmatrix(), m.T), 0.02);
  EXPECT_LT(m.planner->stats().patterns, 1026u / 2);
}

TEST(SymmetricPhotography, RelightsAnyProjectorSeenFromAnyCamera) {
  const int side = 16, views = 4;
  const auto s = scene(datasets::SymmetricSceneKind::Corner, side, views);
  const MatrixXd T = s->dense();
  // An exposure that keeps the four floodlit projectors below saturation.
  SimulatedRig rig(as_operator(s), projector(side, side, views), hdr_camera(side, views, 0.25), SensorModel{}, true);
  SymmetricPhotographyPlanner planner(rig);
  acquire(planner, rig, nullptr);
  const HMatrix H = planner.hmatrix();
  const Index n = Index(side) * side;
  Rng rng(5);
  for (int from = 0; from < views; ++from) {
    VectorXd p = VectorXd::Zero(T.cols());
    for (Index i = 0; i < n; ++i) p(from * n + i) = double(rng.uniform() < 0.5);
    const VectorXd truth = T * p, got = H.apply(p);
    for (int to = 0; to < views; ++to)
      EXPECT_LT((got.segment(to * n, n) - truth.segment(to * n, n)).norm() / truth.segment(to * n, n).norm(), 0.05)
          << "projector " << from << ", camera " << to;
  }
}

TEST(SymmetricPhotography, QuietBlocksKeepTheirLight) {
  // Far from the diagonal the corner's interreflection is spread over blocks each below the
  // noise of one frame; together they hold a visible part of the light, which the transport
  // must keep: its total light within 0.3% of the truth (0.05% measured with the noise; dropping
  // them lost 1.3%, with the siblings of concentrated blocks' dominant children among them).
  const Measured m = measure(datasets::SymmetricSceneKind::Corner, 32);
  std::size_t quiet = 0;
  for (std::size_t q : m.planner->symmetric_stats().quiet_per_level) quiet += q;
  EXPECT_GT(quiet, 100u);
  const VectorXd ones = VectorXd::Ones(m.T.cols());
  const double truth = ones.dot(m.T * ones), measured = ones.dot(m.planner->hmatrix().apply(ones));
  EXPECT_LT(std::fabs(measured - truth), 0.003 * truth) << "measured " << measured << ", truth " << truth;
  // Relit at the default eps (1%) within 1.5 eps (0.9% measured; 2.2% with those blocks dropped).
  EXPECT_LT(relight_error(m.planner->hmatrix(), m.T), 0.015);
}

/// A rig whose exposure cannot be changed (set_exposure refuses), over another device.
class FixedExposureRig final : public Device {
 public:
  explicit FixedExposureRig(Device& inner) : inner_(inner) {}
  const ProjectorDescription& projector() const override { return inner_.projector(); }
  const CameraDescription& camera() const override { return inner_.camera(); }
  std::vector<Frame> capture(const std::vector<Pattern>& patterns) override { return inner_.capture(patterns); }
  std::uint64_t frames_captured() const override { return inner_.frames_captured(); }
  bool coaxial() const override { return inner_.coaxial(); }

 private:
  Device& inner_;
};

TEST(SymmetricPhotography, PerLevelHdrLengthensDimFramesWithoutSaturating) {
  // Four views: a lit node's light is split over four cameras, so the fine levels are dim
  // against the floodlit rig, whose brightest pixel sets the base exposure.
  const int side = 16, views = 4;
  const auto s = scene(datasets::SymmetricSceneKind::Corner, side, views);
  const MatrixXd T = s->dense();
  SimulatedRig rig(as_operator(s), projector(side, side, views), hdr_camera(side, views, 0.25), SensorModel{}, true);
  SymmetricPhotographyPlanner planner(rig);
  PerLevelExposure e;
  const AcquireReport r = acquire(planner, rig, nullptr, {}, 0, &e);
  // Frames were lengthened, none saturated (the predictions bound the direct light), the
  // device is back at its base exposure, and the levels record what they used.
  EXPECT_GT(r.lengthened, 0u);
  EXPECT_EQ(r.recaptured, 0u);
  EXPECT_GE(r.longest_relative_exposure, 2.0);
  EXPECT_LE(r.longest_relative_exposure, e.max_scale);
  EXPECT_EQ(rig.camera().exposure, 0.25);
  const auto& longest = planner.symmetric_stats().longest_exposure;
  EXPECT_EQ(longest.front(), 1.0);  // calibration at the base exposure
  EXPECT_EQ(*std::max_element(longest.begin(), longest.end()), r.longest_relative_exposure);
  // The transport is as good as at one exposure (the tolerance of RelightsAnyProjectorSeenFromAnyCamera).
  EXPECT_LT(relight_error(planner.hmatrix(), T), 0.05);
  // Interrupted and resumed from its journal: the replayed frames keep their exposures and
  // numbers, the rest continue after them, and the result equals the uninterrupted run's.
  test::TempDir dir;
  SimulatedRig rig1(as_operator(s), projector(side, side, views), hdr_camera(side, views, 0.25), SensorModel{}, true);
  test::FailingDevice crashing(rig1, r.patterns / 2);
  {
    const Journal journal(dir.file("journal"), false, "corner 4 views");
    SymmetricPhotographyPlanner first(crashing);
    EXPECT_THROW(acquire(first, crashing, &journal, {}, 0, &e), DeviceError);
    EXPECT_EQ(rig1.camera().exposure, 0.25);  // set back after the crash, lengthened or not
  }
  const Journal journal(dir.file("journal"), true, "corner 4 views");
  SimulatedRig rig2(as_operator(s), projector(side, side, views), hdr_camera(side, views, 0.25), SensorModel{}, true);
  SymmetricPhotographyPlanner second(rig2);
  const AcquireReport resumed = acquire(second, rig2, &journal, {}, 0, &e);
  EXPECT_GT(resumed.replayed, 0u);
  EXPECT_EQ(resumed.patterns, r.patterns);
  EXPECT_EQ(rig2.frames_captured() + resumed.replayed, r.patterns);
  const VectorXd probe = VectorXd::LinSpaced(T.cols(), 0, 1);
  EXPECT_LT((second.hmatrix().apply(probe) - planner.hmatrix().apply(probe)).norm(),
            1e-9 * planner.hmatrix().apply(probe).norm());
  // A device whose exposure is fixed gets every frame at its own exposure.
  FixedExposureRig fixed(rig);
  SymmetricPhotographyPlanner again(fixed);
  const AcquireReport f = acquire(again, fixed, nullptr, {}, 0, &e);
  EXPECT_EQ(f.lengthened, 0u);
  EXPECT_EQ(f.recaptured, 0u);
}

TEST(SymmetricPhotography, RefusesRigsThatAreNotCoaxial) {
  const MatrixXd T = planted_transport(8);
  SimulatedRig plain(std::make_shared<const DenseOperator<double>>(Eigen::MatrixXd(T)), projector(8, 8), exact_camera(8, 8), noiseless());
  try {
    SymmetricPhotographyPlanner planner(plain);
    FAIL() << "a non-coaxial rig was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("coaxial"), std::string::npos) << e.what();
  }
  // Coaxial views must pair up pixel for pixel.
  EXPECT_THROW(SimulatedRig(std::make_shared<const DenseOperator<double>>(MatrixXd(MatrixXd::Identity(64, 64))), projector(8, 8),
                            exact_camera(4, 16), noiseless(), true),
               InputError);
}

TEST(SymmetricPhotography, ReportsARigThatIsNotSymmetric) {
  const int side = 16, views = 4;
  const auto s = scene(datasets::SymmetricSceneKind::Corner, side, views);
  SensorModel miscalibrated;
  miscalibrated.view_gain_mismatch = 0.25;
  SimulatedRig bad(as_operator(s), projector(side, side, views), hdr_camera(side, views, 0.2), miscalibrated, true);
  SymmetricPhotographyPlanner planner(bad);
  try {
    acquire(planner, bad, nullptr);
    FAIL() << "a 25% gain mismatch went unnoticed";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not symmetric"), std::string::npos) << e.what();
  }
  // The same rig calibrated: the two totals agree to noise.
  SimulatedRig good(as_operator(s), projector(side, side, views), hdr_camera(side, views, 0.2), SensorModel{}, true);
  SymmetricPhotographyPlanner ok(good);
  acquire(ok, good, nullptr);
  for (double m : ok.symmetric_stats().symmetry_mismatch) EXPECT_LT(m, 0.02);
}

TEST(SymmetricPhotography, ResumesFromTheJournalWithoutCapturingTwice) {
  test::TempDir dir;
  const auto s = scene(datasets::SymmetricSceneKind::Corner, 16);
  SimulatedRig whole_rig(as_operator(s), projector(16, 16), hdr_camera(16), SensorModel{}, true);
  SymmetricPhotographyPlanner whole(whole_rig);
  const AcquireReport all = acquire(whole, whole_rig, nullptr);
  SimulatedRig rig1(as_operator(s), projector(16, 16), hdr_camera(16), SensorModel{}, true);
  test::FailingDevice crashing(rig1, all.patterns / 2);
  {
    const Journal journal(dir.file("journal"), false, "corner 16");
    SymmetricPhotographyPlanner first(crashing);
    EXPECT_THROW(acquire(first, crashing, &journal), DeviceError);
  }
  const Journal journal(dir.file("journal"), true, "corner 16");
  SimulatedRig rig2(as_operator(s), projector(16, 16), hdr_camera(16), SensorModel{}, true);
  SymmetricPhotographyPlanner second(rig2);
  const AcquireReport r = acquire(second, rig2, &journal);
  EXPECT_EQ(r.patterns, all.patterns);
  EXPECT_EQ(r.replayed, std::size_t(rig1.frames_captured()));
  EXPECT_EQ(rig2.frames_captured(), r.captured);
  // The resumed run's transport is as good as the uninterrupted one's (the frames after the
  // crash carry other noise).
  const MatrixXd T = s->dense();
  EXPECT_LT(relight_error(whole.hmatrix(), T), 0.015);
  EXPECT_LT(relight_error(second.hmatrix(), T), 0.015);
}

TEST(FolderDevice, ExchangesOneFilePerViewOfAMultiViewRig) {
  test::TempDir dir;
  const ProjectorDescription p = projector(8, 4, 2);
  CameraDescription c = hdr_camera(8, 2);
  c.height = 4;
  // The rig's software has already dropped frame 0 for both cameras.
  for (int v = 0; v < 2; ++v) {
    Image img(8, 4, 1);
    for (std::size_t k = 0; k < img.pixels.size(); ++k) img.pixels[k] = float((v + 1) * 1000 + k) / 65535.0f;
    std::filesystem::create_directories(dir.path() / "frames");
    write_png((dir.path() / "frames" / ("frame-000000-v" + std::to_string(v) + ".png")).string(), img, PngOptions{16, false});
  }
  FolderDevice device(dir.path(), p, c, 2.0, "", true);
  EXPECT_TRUE(device.coaxial());
  VectorXd pattern = VectorXd::Zero(p.pixels());
  pattern.tail(32).setOnes();  // projector 1 white, projector 0 black
  const std::vector<Frame> frames = device.capture({pattern});
  ASSERT_EQ(frames.size(), 1u);
  ASSERT_EQ(frames[0].dn.size(), 64);
  EXPECT_NEAR(frames[0].dn(0), 1000, 0.5);
  EXPECT_NEAR(frames[0].dn(32 + 5), 2005, 0.5);
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "patterns" / "pattern-000000-v0.png"));
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "patterns" / "pattern-000000-v1.png"));
  int depth = 0;
  const Image shown = read_png((dir.path() / "patterns" / "pattern-000000-v1.png").string(), &depth);
  EXPECT_FLOAT_EQ(shown.pixels[0], 1.0f);
  // A frame with one view missing times out with a clear error.
  EXPECT_THROW(device.capture({pattern}), DeviceError);
}

}  // namespace
}  // namespace aptk::acquisition
