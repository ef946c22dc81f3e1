#include <gtest/gtest.h>

#include <Eigen/QR>
#include <Eigen/SparseCore>
#include <cmath>

#include "../test_util.h"
#include "failing_device.h"
#include "aptk/acquisition.h"
#include "aptk/core/error.h"
#include "aptk/datasets/transport_scene.h"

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
  const SparseOperator T{SparseOperator::Csr(D.sparseView())};
  const VectorXd pattern = test::uniform(20, 1, 4), light = test::uniform(30, 1, 5);
  EXPECT_LT((relight(T, pattern) - D * pattern).norm(), 1e-12);
  // Helmholtz reciprocity: <c, T p> = <T^T c, p>.
  EXPECT_NEAR(light.dot(relight(T, pattern)), dual_image(T, light).dot(pattern), 1e-12);
  EXPECT_THROW(relight(T, VectorXd::Zero(3)), InputError);
  EXPECT_THROW(dual_image(T, VectorXd::Zero(3)), InputError);
}

/// Drives a planner against a rig to the end.
Eigen::SparseMatrix<double> run(SparsePlanner& planner, Device& device) {
  while (!planner.done()) {
    const std::vector<Pattern> patterns = planner.next();
    if (patterns.empty()) break;
    std::vector<VectorXd> r;
    for (const Frame& f : device.capture(patterns)) r.push_back(linearize(f, device.camera()));
    planner.observe(r);
  }
  return planner.transport();
}

double relight_error(const SparseMatrix<double>& A, const SparseMatrix<double>& T, unsigned seed) {
  const VectorXd p = test::uniform(T.cols(), 1, seed);
  return (A * p - T * p).norm() / (T * p).norm();
}

/// aptk's sparse scene of size x size pixels, through a 16-bit camera of 20000 photo-electrons
/// per unit of light (the tests of the dual photography planner).
struct SceneRig {
  SparseMatrix<double> T;
  ProjectorDescription p;
  CameraDescription c;
};
SceneRig sparse_scene_rig(int size) {
  datasets::TransportSceneOptions so;
  so.projector_width = so.projector_height = so.camera_width = so.camera_height = size;
  auto [p, c] = rig(size, size);
  c.bit_depth = 16;
  c.sensitivity = 20000;
  return {datasets::make_transport_scene(so), p, c};
}

TEST(DualPhotography, NextIntoReusesTheBatchAndPlansAsNext) {
  const auto [T, p, c] = sparse_scene_rig(32);
  SimulatedRig sim_a(T, p, c, SensorModel{}), sim_b(T, p, c, SensorModel{});
  DualPhotographyPlanner by_value(p, c.pixels()), in_place(p, c.pixels());
  std::vector<Pattern> batch;
  std::size_t reused = 0;
  while (!by_value.done()) {
    const std::vector<Pattern> expected = by_value.next();
    const double* first = batch.empty() ? nullptr : batch.front().data();
    in_place.next_into(batch);
    ASSERT_EQ(batch.size(), expected.size());
    if (expected.empty()) break;
    reused += first != nullptr && batch.front().data() == first;
    for (std::size_t k = 0; k < batch.size(); ++k) ASSERT_EQ(batch[k], expected[k]) << "pattern " << k;
    std::vector<VectorXd> ra, rb;
    for (const Frame& f : sim_a.capture(expected)) ra.push_back(linearize(f, c));
    for (const Frame& f : sim_b.capture(batch)) rb.push_back(linearize(f, c));
    by_value.observe(ra);
    in_place.observe(rb);
  }
  EXPECT_GT(reused, 3u);  // every level after the first rewrote the same storage
  EXPECT_EQ(SparseMatrix<double>(by_value.transport() - in_place.transport()).norm(), 0.0);
  EXPECT_GT(in_place.transport().nonZeros(), 0);
}

TEST(DualPhotography, AdaptiveTransportMatchesBruteForceWithinTheNoise) {
  for (auto scene : {datasets::TransportScene::Direct, datasets::TransportScene::Refractive}) {
    datasets::TransportSceneOptions so;
    so.scene = scene;
    so.projector_width = so.projector_height = so.camera_width = so.camera_height = 32;
    const SparseMatrix<double> T = datasets::make_transport_scene(so);
    auto [p, c] = rig(32, 32);
    p.black_level = 0.005;
    c.bit_depth = 16;  // an HDR-like capture: 20000 e- per unit of light
    c.sensitivity = 20000;
    SimulatedRig sim_a(T, p, c, SensorModel{}), sim_b(T, p, c, SensorModel{});
    DualPhotographyPlanner adaptive(p, c.pixels());
    BruteForcePlanner brute(p, c.pixels(), 128);
    const SparseMatrix<double> Ta = run(adaptive, sim_a), Tb = run(brute, sim_b);
    EXPECT_EQ(brute.stats().patterns, std::size_t(p.pixels() + 2));
    EXPECT_LT(adaptive.stats().patterns, std::size_t(p.pixels() / 4)) << "patterns";
    EXPECT_GT(adaptive.stats().max_blocks_in_parallel, 16u);
    // Relighting with random patterns: both within about 1% (shot noise at 2000 e- per unit).
    for (unsigned seed : {1u, 2u}) {
      EXPECT_LT(relight_error(Ta, T, seed), 0.02) << int(scene) << " pruned " << adaptive.stats().pruned_energy
                                                  << " recorded " << adaptive.stats().recorded_energy << " patterns "
                                                  << adaptive.stats().patterns << " truth " << T.sum() << " Ta " << Ta.sum()
                                                  << " nnz " << Ta.nonZeros() << " vs " << T.nonZeros();
      EXPECT_LT(relight_error(Tb, T, seed), 0.05) << int(scene);  // its fixed floor drops the faintest entries
      EXPECT_LT(relight_error(Ta, Tb, seed), 0.05) << int(scene);
    }
    // The dual image lit from the camera: column sums.
    const VectorXd ones = VectorXd::Ones(T.rows());
    const SparseOperator measured{SparseOperator::Csr(Ta)}, truth{SparseOperator::Csr(T)};
    EXPECT_LT((dual_image(measured, ones) - dual_image(truth, ones)).norm() / dual_image(truth, ones).norm(), 0.03);
    EXPECT_GT(adaptive.noise_a(), 0.0);
    EXPECT_GT(adaptive.noise_b(), 0.0);
  }
}

TEST(DualPhotography, CrosstalkOfRecordedBlocksIsNotCreditedTwice) {
  // Direct light plus a dim, uniform interreflection: every camera pixel also receives eps from
  // every projector pixel, so its readings of the blocks far from its direct light fall between
  // the noise floor and tau_s and are kept at block resolution, while those blocks' children are
  // still lit (for the pixels they light directly) in patterns shared with the blocks that
  // refine it. Without the correction that light is credited a second time.
  const auto [direct, p, c] = sparse_scene_rig(32);
  const Eigen::MatrixXd dense = Eigen::MatrixXd(direct).array() + 2e-4;
  const SparseMatrix<double> T = dense.sparseView();
  double bias[2] = {0, 0}, pruned[2] = {0, 0};
  std::size_t patterns[2] = {0, 0};
  for (bool subtract : {false, true}) {
    DualPhotographyOptions o;
    o.subtract_crosstalk = subtract;
    SimulatedRig sim(T, p, c, SensorModel{});
    DualPhotographyPlanner planner(p, c.pixels(), o);
    const SparseMatrix<double> A = run(planner, sim);
    bias[subtract] = A.sum() / T.sum() - 1;
    pruned[subtract] = planner.stats().pruned_energy / T.sum();
    patterns[subtract] = planner.stats().patterns;
  }
  // Measured here: +15% of the transport's light without the correction in 192 patterns; with
  // it -1.1% in 136 (the doubly credited light also made blocks look worth refining), where
  // the readings dropped below the noise floor, as published, held 1.6%: no excess is left,
  // and what is missing is at most what the floor drops.
  EXPECT_GT(bias[0], 0.05);
  EXPECT_LT(bias[1], 0.005);
  EXPECT_GT(bias[1], -pruned[1] - 0.005);
  EXPECT_LE(patterns[1], patterns[0]);
}

TEST(DualPhotography, TheRefitPlacesABlocksLightWhereItWasRead) {
  // Direct light plus a dim interreflection that varies across the projector in stripes two
  // pixels wide: far from its direct light a camera pixel keeps it at block resolution, and the
  // even split of the paper spreads it over the stripes. Summed over every camera pixel (the
  // dual image) that shows. The refit reads the same pixel's later frames, which lit the
  // block's children for other pixels, and puts the light back in its stripes.
  datasets::TransportSceneOptions so;
  so.projector_width = so.projector_height = 16;
  so.camera_width = so.camera_height = 32;
  const SparseMatrix<double> direct = datasets::make_transport_scene(so);
  Eigen::MatrixXd dense(direct);
  for (Eigen::Index q = 0; q < dense.cols(); ++q) dense.col(q).array() += (q % 16) % 4 < 2 ? 4e-4 : 0.5e-4;
  const SparseMatrix<double> T = dense.sparseView();
  auto [p, c] = rig(16, 16);
  c.width = c.height = 32;
  c.bit_depth = 16;
  c.sensitivity = 20000;
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(T.rows()), truth = T.transpose() * ones;
  // The transport measured through this projector, with or without the refit, and its stats.
  auto measure = [&](const ProjectorDescription& projector, bool refit, PlannerStats* stats = nullptr) {
    DualPhotographyOptions o;
    o.refit = refit;
    SimulatedRig sim(T, projector, c, SensorModel{});
    DualPhotographyPlanner planner(projector, c.pixels(), o);
    SparseMatrix<double> A = run(planner, sim);
    if (stats) *stats = planner.stats();
    return A;
  };
  auto dual_error_of = [&](const SparseMatrix<double>& A) { return (A.transpose() * ones - truth).norm() / truth.norm(); };
  double dual_error[2] = {0, 0};
  SparseMatrix<double> even;
  for (bool refit : {false, true}) {
    PlannerStats stats;
    const SparseMatrix<double> A = measure(p, refit, &stats);
    dual_error[refit] = dual_error_of(A);
    EXPECT_EQ(stats.refitted_rows > 0, refit);
    if (!refit) even = A;
    // Non-negative, and on the same support: the refit moves light within blocks only.
    if (refit) {
      EXPECT_GE(Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(A.valuePtr(), A.nonZeros())).minCoeff(), 0.0);
      EXPECT_EQ(A.nonZeros(), even.nonZeros());
    }
  }
  // Measured here: 5.5% with the even split, 1.1% refitted, in the same 68 patterns.
  EXPECT_GT(dual_error[0], 0.03);
  EXPECT_LT(dual_error[1], 0.4 * dual_error[0]);

  // A projector whose black is 10% of white: every reading holds (1 - 0.1) of the lit light,
  // and the refit divides it out as the even split does. Measured here: dual error 5.5%
  // refitted against 9.6% evenly split (60 patterns), totals 0.993 and 0.941 of the truth's.
  {
    ProjectorDescription dim = p;
    dim.black_level = 0.1;
    const SparseMatrix<double> refitted = measure(dim, true);
    EXPECT_LT(dual_error_of(refitted), 0.7 * dual_error_of(measure(dim, false)));
    EXPECT_NEAR(refitted.sum() / T.sum(), 1.0, 0.02);
  }

  // Past its memory the refit keeps nothing, says so, and leaves the even split exactly.
  DualPhotographyOptions small;
  small.refit_memory = 1000;
  SimulatedRig sim(T, p, c, SensorModel{});
  DualPhotographyPlanner planner(p, c.pixels(), small);
  const SparseMatrix<double> A = run(planner, sim);
  EXPECT_EQ(planner.stats().refitted_rows, 0u);
  EXPECT_GT(planner.stats().unrefitted_rows, 0u);
  EXPECT_NE(planner.stats().refit_note.find("refit_memory"), std::string::npos) << planner.stats().refit_note;
  EXPECT_EQ((A - even).norm(), 0.0);
}

TEST(DualPhotography, PredictedPeaksBoundEveryFrameAndHdrLengthensTheDimOnes) {
  // A child sends a camera pixel at most what its parent did, so the brightest refined reading
  // of the lit children's parents bounds each frame (up to the noise); per-level HDR then
  // takes dim frames longer, without saturating, and the planner weighs them by their noise.
  const auto [T, p, c] = sparse_scene_rig(32);
  {
    SimulatedRig sim(T, p, c, SensorModel{});
    DualPhotographyPlanner planner(p, c.pixels());
    std::size_t predicted = 0;
    while (!planner.done()) {
      const std::vector<Pattern> patterns = planner.next();
      if (patterns.empty()) break;
      const std::vector<double> peaks = planner.predicted_peaks();
      std::vector<VectorXd> r;
      for (const Frame& f : sim.capture(patterns)) r.push_back(linearize(f, c));
      if (!peaks.empty()) {
        ASSERT_EQ(peaks.size(), r.size());
        for (std::size_t k = 0; k < r.size(); ++k) {
          const double noise = 5 * std::sqrt(planner.noise_a() + planner.noise_b() * peaks[k]);
          EXPECT_LE(r[k].maxCoeff(), peaks[k] + noise) << "frame " << k << " of level " << planner.stats().level;
          ++predicted;
        }
      }
      planner.observe(r);
    }
    EXPECT_GT(predicted, 20u);  // every frame after the calibration
  }
  double error[2] = {0, 0};
  for (bool hdr : {false, true}) {
    SimulatedRig sim(T, p, c, SensorModel{});
    DualPhotographyPlanner planner(p, c.pixels());
    PerLevelExposure exposure;
    exposure.fill = 0.8;
    const AcquireReport r = acquire(planner, sim, nullptr, {}, 0, hdr ? &exposure : nullptr);
    error[hdr] = relight_error(planner.transport(), T, 1);
    if (hdr) {
      EXPECT_GT(r.lengthened, 10u);
      EXPECT_EQ(r.recaptured, 0u);  // the bound held: nothing saturated
      EXPECT_GT(r.longest_relative_exposure, 1.5);
    }
  }
  // Measured here: 0.70% at the base exposure (88 patterns), 0.43% with the frames taken up to
  // 4x longer (92 patterns).
  EXPECT_LT(error[1], 0.8 * error[0]);
}

TEST(DualPhotography, PatternsGrowLikeLogN) {
  std::vector<double> logn, patterns;
  for (int size : {32, 64, 128, 256}) {
    datasets::TransportSceneOptions so;
    so.projector_width = so.projector_height = so.camera_width = so.camera_height = size;
    auto [p, c] = rig(size, size);
    SimulatedRig sim(datasets::make_transport_scene(so), p, c, SensorModel{});
    DualPhotographyPlanner planner(p, c.pixels());
    run(planner, sim);
    logn.push_back(std::log2(double(p.pixels())));
    patterns.push_back(double(planner.stats().patterns));
  }
  // Least-squares fit patterns = a + b log2 n over 32^2 .. 256^2 (n grows 64x): like log n,
  // the residuals are small and b is a few patterns per doubling of n, far below linear growth.
  const Eigen::Index k = Eigen::Index(logn.size());
  Eigen::MatrixXd A(k, 2);
  Eigen::VectorXd y(k);
  for (Eigen::Index i = 0; i < k; ++i) {
    A.row(i) << 1.0, logn[std::size_t(i)];
    y(i) = patterns[std::size_t(i)];
  }
  const Eigen::VectorXd ab = A.colPivHouseholderQr().solve(y);
  EXPECT_GT(ab(1), 0.0);
  EXPECT_LT(ab(1), 20.0);
  EXPECT_LT((A * ab - y).cwiseAbs().maxCoeff(), 0.1 * y.maxCoeff());
  EXPECT_LT(patterns.back() / patterns.front(), 2.5);  // while n grew 64x
}

using test::FailingDevice;

TEST(Journal, ResumesAfterACrashWithoutCapturingAnyPatternTwice) {
  test::TempDir dir;
  auto [p, c] = rig(32, 32);
  c.bit_depth = 16;
  c.sensitivity = 20000;
  datasets::TransportSceneOptions so;
  so.projector_width = so.projector_height = so.camera_width = so.camera_height = 32;
  const SparseMatrix<double> T = datasets::make_transport_scene(so);
  // The uninterrupted run.
  SimulatedRig whole_rig(T, p, c, SensorModel{});
  DualPhotographyPlanner whole(p, c.pixels());
  const AcquireReport all = acquire(whole, whole_rig, nullptr);
  // Crash after 40 frames, then resume with a fresh planner and rig.
  SimulatedRig rig1(T, p, c, SensorModel{});
  FailingDevice failing(rig1, 40);
  {
    const Journal journal(dir.file("journal"), false, "direct 32");
    DualPhotographyPlanner first(p, c.pixels());
    EXPECT_THROW(acquire(first, failing, &journal), DeviceError);
  }
  EXPECT_THROW(Journal(dir.file("journal"), false, "direct 32"), InputError);  // it holds batches: --resume needed
  const Journal journal(dir.file("journal"), true, "direct 32");
  const std::size_t journaled = journal.batches();
  EXPECT_GT(journaled, 0u);
  SimulatedRig rig2(T, p, c, SensorModel{1});
  DualPhotographyPlanner second(p, c.pixels());
  const AcquireReport r = acquire(second, rig2, &journal);
  EXPECT_EQ(r.patterns, all.patterns);
  EXPECT_EQ(r.replayed + r.captured, all.patterns);
  EXPECT_EQ(r.replayed, std::size_t(rig1.frames_captured()));  // every frame before the crash is reused
  EXPECT_EQ(rig2.frames_captured(), r.captured);               // and none is captured again
  EXPECT_LT(relight_error(second.transport(), T, 3), 0.05);
  // A journal of another run is refused, not silently mixed in, in one line naming what differs.
  EXPECT_THROW(Journal(dir.file("journal"), true, "refractive 32"), InputError);
  try {
    Journal(dir.file("journal"), true, "direct 33");
    ADD_FAILURE() << "accepted another run";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("belongs to another run: direct is '32' in the journal, '33' here"),
              std::string::npos)
        << e.what();
  }
  // Resuming from a folder that holds no run (a mistyped path) is refused, and nothing is created.
  EXPECT_THROW(Journal(dir.file("journl"), true, "direct 32"), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir.file("journl")));
}

TEST(Planners, FixedBlockScanIsExactForBlockwiseTransportAndRejectsBadBatches) {
  auto [p, c] = rig(16, 16);
  datasets::TransportSceneOptions so;
  so.projector_width = so.projector_height = so.camera_width = so.camera_height = 16;
  const SparseMatrix<double> T = datasets::make_transport_scene(so);
  SensorModel quiet;
  quiet.shot_noise = false;
  quiet.read_noise = 0;
  SimulatedRig sim(T, p, c, quiet);
  FixedBlockPlanner fixed(p, c.pixels(), 4);
  const SparseMatrix<double> Tf = run(fixed, sim);
  EXPECT_EQ(fixed.stats().patterns, 16u + 1u);
  // Exact for patterns constant over each 4 x 4 block.
  Pattern blocky(p.pixels());
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) blocky(y * 16 + x) = 0.2 + 0.1 * ((x / 4 + 2 * (y / 4)) % 5);
  EXPECT_LT((Tf * blocky - T * blocky).norm() / (T * blocky).norm(), 2e-3);  // 12-bit quantization
  DualPhotographyPlanner dp(p, c.pixels());
  dp.next();
  EXPECT_THROW(dp.observe({VectorXd::Zero(c.pixels())}), InputError);
  DualPhotographyOptions bad;
  bad.refine = 1;
  EXPECT_THROW(DualPhotographyPlanner(p, c.pixels(), bad), InputError);
}

}  // namespace
}  // namespace aptk::acquisition

namespace aptk::acquisition {
namespace {

TEST(FramePipeline, HdrMergeCoversARangeNoSingleExposureDoes) {
  // Radiances over 4 decades: the short exposure saturates nothing, the long one resolves the dark end.
  const int n = 64;
  ProjectorDescription p;
  p.width = n;
  p.height = 1;
  CameraDescription c;
  c.width = n;
  c.height = 1;
  SparseMatrix<double> T(n, n);
  std::vector<Eigen::Triplet<double>> t;
  VectorXd truth(n);
  for (int i = 0; i < n; ++i) {
    truth(i) = 1e-3 * std::pow(10.0, 4.0 * i / (n - 1));  // 1e-3 .. 10
    t.emplace_back(i, i, truth(i));
  }
  t.emplace_back(0, 1, 0.0);
  T.setFromTriplets(t.begin(), t.end());
  std::vector<Frame> brackets;
  for (double exposure : {0.01, 0.1, 1.0, 10.0}) {
    c.exposure = exposure;
    SimulatedRig rig(T, p, c, SensorModel{});
    brackets.push_back(rig.capture({full_pattern(p)})[0]);
  }
  const HdrResult h = merge_hdr(brackets, c);
  for (int i = 0; i < n; ++i) {
    EXPECT_FALSE(h.saturated[std::size_t(i)]) << i;
    // Shot noise of the longest exposure that does not saturate (4 sigma), plus 2%.
    double electrons = 0;
    for (double e : {0.01, 0.1, 1.0, 10.0})
      if (truth(i) * 2000 * e + 64 < 0.98 * 4095) electrons = truth(i) * 2000 * e;
    EXPECT_NEAR(h.radiance(i) / truth(i), 1.0, 4 / std::sqrt(electrons) + 0.02) << i;
  }
  // One exposure alone: the bright end saturates and is flagged.
  const HdrResult single = merge_hdr({brackets[3]}, c);
  EXPECT_TRUE(single.saturated[std::size_t(n - 1)]);
  EXPECT_THROW(merge_hdr({}, c), InputError);
}

TEST(FramePipeline, ProjectorResponseIsRecoveredAndInverted) {
  auto [p, c] = rig(8, 8);
  p.gamma = 2.2;
  p.black_level = 0.01;
  c.bit_depth = 16;
  c.sensitivity = 20000;
  SimulatedRig sim(identity(p.pixels(), 0.8), p, c, SensorModel{});
  std::vector<double> levels = response_levels(17), measured;
  for (double v : levels) measured.push_back(linearize(sim.capture({full_pattern(p, v)})[0], c).mean());
  const ProjectorResponse r = fit_projector_response(levels, measured);
  EXPECT_NEAR(r.gamma, 2.2, 0.05);
  EXPECT_NEAR(r.black_level, 0.01, 0.002);
  EXPECT_LT(r.rms, 0.01);
  // Linear light through the inverse response: half the light above black is half the radiance step.
  const Pattern half = linear_light_pattern(VectorXd::Constant(p.pixels(), 0.5), r);
  const double mid = sim.expected_radiance(half).mean(), lo = measured.front(), hi = measured.back();
  EXPECT_NEAR((mid - lo) / (hi - lo), 0.5, 0.02);
  // Dark frames: subtracting one removes a fixed offset.
  Frame f = sim.capture({full_pattern(p)})[0], dark = sim.capture({full_pattern(p, 0)})[0];
  const Frame d = subtract_dark(f, dark, c);
  EXPECT_NEAR(linearize(d, c).mean(), hi - lo, 0.01 * hi);
  dark.exposure = 2;
  EXPECT_THROW(subtract_dark(f, dark, c), InputError);
  EXPECT_THROW(fit_projector_response({0.5, 0.7, 0.9}, {1, 2, 3}), InputError);
}

}  // namespace
}  // namespace aptk::acquisition

namespace aptk::acquisition {
namespace {

TEST(SimulatedRig, RendersDenseAndHMatrixTransportsLikeSparseOnes) {
  auto [p, c] = rig(16, 16);
  datasets::TransportSceneOptions so;
  so.projector_width = so.projector_height = so.camera_width = so.camera_height = 16;
  const SparseMatrix<double> T = datasets::make_transport_scene(so);
  // A dense transport with a smooth global component, as an H-matrix of its points' kernel would carry.
  Eigen::MatrixXd D = Eigen::MatrixXd(T);
  D.array() += 0.002;
  SimulatedRig dense(std::make_shared<const DenseOperator<double>>(Eigen::MatrixXd(D)), p, c, SensorModel{});
  const Pattern pat = test::uniform(p.pixels(), 1, 7);
  EXPECT_LT((dense.expected_radiance(pat) - (D * pat)).norm(), 1e-12 * (D * pat).norm());
  HMatrixOptions ho;
  ho.eps = 1e-8;
  Eigen::Matrix2Xd pts(2, p.pixels());
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) pts.col(y * 16 + x) << x, y;
  const auto H = std::make_shared<const HMatrix>(HMatrix::from_dense(D, cluster_points(pts, 8), cluster_points(pts, 8), ho));
  SimulatedRig compressed(H, p, c, SensorModel{});
  EXPECT_LT((compressed.expected_radiance(pat) - D * pat).norm(), 1e-6 * (D * pat).norm());
  Eigen::MatrixXd negative = D;
  negative(3, 4) = -1;
  EXPECT_THROW(SimulatedRig(std::make_shared<const DenseOperator<double>>(std::move(negative)), p, c, SensorModel{}),
               InputError);
}

}  // namespace
}  // namespace aptk::acquisition
