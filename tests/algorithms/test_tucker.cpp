#include <gtest/gtest.h>

#include <Eigen/SVD>

#include <algorithm>
#include <filesystem>
#include <limits>

#include "../test_util.h"
#include "aptk/algorithms/clustered_pca.h"
#include "aptk/algorithms/multilinear.h"
#include "aptk/algorithms/tucker.h"
#include "aptk/algorithms/tucker_out_of_core.h"
#include "aptk/core/error.h"
#include "aptk/datasets/tensor.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;

Tensor<double> planted(Shape shape, std::vector<int> ranks, double noise, unsigned seed = 3) {
  datasets::PlantedTuckerOptions o;
  o.shape = shape;
  o.ranks = ranks;
  o.noise = noise;
  o.seed = seed;
  return datasets::planted_tucker(o);
}

double rel_diff(const Tensor<double>& a, const Tensor<double>& b) {
  double d = 0, n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    d += (a[i] - b[i]) * (a[i] - b[i]);
    n += b[i] * b[i];
  }
  return std::sqrt(d / n);
}

TEST(Multilinear, ModeProductAndGramMatchTheUnfoldings) {
  Tensor<double> T({4, 5, 6, 3});
  for (std::size_t i = 0; i < T.size(); ++i) T[i] = std::sin(0.37 * double(i)) + 0.1 * double(i % 7);
  for (std::size_t n = 0; n < 4; ++n) {
    const MatrixXd M = test::gaussian(7, Eigen::Index(T.dim(n)), unsigned(n + 1));
    const Tensor<double> Y = mode_product(T, M, n);
    EXPECT_LT((Y.unfold(n) - M * T.unfold(n)).norm(), 1e-12) << n;
    const MatrixXd U = T.unfold(n);
    EXPECT_LT((unfolding_gram(T, n) - U * U.transpose()).norm(), 1e-10) << n;
    EXPECT_LT((mode_product_transposed(T, M.transpose(), n).unfold(n) - M * U).norm(), 1e-12);
  }
}

TEST(Multilinear, UnfoldingOperatorIsTheUnfolding) {
  // Every mode of a 4-way tensor: the first and last through the dense views, the middle two
  // slice by slice; one and two threads give the same bits.
  Tensor<double> T({7, 5, 6, 4});
  for (std::size_t i = 0; i < T.size(); ++i) T[i] = std::cos(0.29 * double(i)) + 0.05 * double(i % 11);
  for (std::size_t n = 0; n < 4; ++n) {
    const UnfoldingOperator<double> A(T, n);
    const MatrixXd U = T.unfold(n);
    ASSERT_EQ(A.rows(), U.rows());
    ASSERT_EQ(A.cols(), U.cols());
    const MatrixXd X = test::gaussian(U.cols(), 3, unsigned(n + 5)), Q = test::gaussian(U.rows(), 4, unsigned(n + 9));
    EXPECT_LT((A.times(X) - U * X).norm(), 1e-12 * (U * X).norm()) << n;
    EXPECT_LT((A.transpose_times(Q) - U.transpose() * Q).norm(), 1e-12 * (U.transpose() * Q).norm()) << n;
    EXPECT_NEAR(*A.squared_norm(), U.squaredNorm(), 1e-12 * U.squaredNorm());
    MatrixXd one, two;
    {
      ThreadScope t(1);
      A.apply(X, one);
    }
    {
      ThreadScope t(2);
      A.apply(X, two);
    }
    EXPECT_EQ(one, two) << n;
    // float32 storage, thin (skinny kernels) and wide (widened blocks) products: the double
    // operator's results for the same values.
    const Tensor<float> T32 = T.cast<float>();
    const Tensor<double> T64 = T32.cast<double>();
    const UnfoldingOperator<float> F(T32, n);
    const UnfoldingOperator<double> D(T64, n);
    for (Eigen::Index width : {3, 40}) {
      const MatrixXd Xw = test::gaussian(U.cols(), width, unsigned(n + 20)), Qw = test::gaussian(U.rows(), width, unsigned(n + 30));
      EXPECT_LT((F.times(Xw) - D.times(Xw)).norm(), 1e-12 * D.times(Xw).norm()) << n << " " << width;
      EXPECT_LT((F.transpose_times(Qw) - D.transpose_times(Qw)).norm(), 1e-12 * D.transpose_times(Qw).norm())
          << n << " " << width;
    }
  }
}

TEST(Multilinear, ShortSidePassesAreTheUnfoldingsProducts) {
  // The randomized HOSVD's passes: T_(n) T_(n)^T X and (T_(n)^T X)^T (T_(n)^T X). The shape
  // splits every mode's columns into several blocks of 256 (mode 0: 9 blocks; mode 1: 600
  // slices in 16 chunks; mode 2, the last: 8 blocks of rows).
  Tensor<double> T({600, 3, 700});
  for (std::size_t i = 0; i < T.size(); ++i) T[i] = std::cos(0.013 * double(i)) + 0.02 * double(i % 13);
  const Tensor<float> T32 = T.cast<float>();
  const Tensor<double> T64 = T32.cast<double>();
  for (std::size_t n = 0; n < 3; ++n) {
    const UnfoldingOperator<double> A(T, n);
    const MatrixXd U = T.unfold(n);
    const MatrixXd X = test::gaussian(U.rows(), 5, unsigned(n + 3));
    const MatrixXd G = U * (U.transpose() * X), Z = U.transpose() * X;
    EXPECT_LT((A.gram_times(X) - G).norm(), 1e-12 * G.norm()) << n;
    EXPECT_LT((A.projected_gram(X) - Z.transpose() * Z).norm(), 1e-12 * (Z.transpose() * Z).norm()) << n;
    MatrixXd one, two;
    {
      ThreadScope t(1);
      one = A.gram_times(X);
    }
    {
      ThreadScope t(2);
      two = A.gram_times(X);
    }
    EXPECT_EQ(one, two) << n;
    const UnfoldingOperator<float> F(T32, n);
    const UnfoldingOperator<double> D(T64, n);
    EXPECT_LT((F.gram_times(X) - D.gram_times(X)).norm(), 1e-13 * D.gram_times(X).norm()) << n;
    EXPECT_LT((F.projected_gram(X) - D.projected_gram(X)).norm(), 1e-13 * D.projected_gram(X).norm()) << n;
  }
}

TEST(Tucker, RandomizedModeSvdsGiveTheExactHosvd) {
  // A planted Tucker tensor with 1% noise: the truncated SVDs of the unfoldings (block Krylov and
  // Halko, one power step each) find the exact HOSVD's subspaces, so the error, the factors'
  // spans and the leading singular values agree with the Gram matrices' to round-off levels.
  // Mode 0 (240 rows, rank 2) takes the truncated SVD; modes 1 and 2, whose Gram matrices cost
  // less than its passes, take the Gram matrix, and the message says so.
  const Tensor<double> T = planted({240, 30, 36}, {2, 4, 6}, 0.01);
  for (TuckerMethod method : {TuckerMethod::Hosvd, TuckerMethod::StHosvd}) {
    TuckerOptions exact;
    exact.method = method;
    exact.ranks = {2, 4, 6};
    const TuckerResult e = tucker(T, exact);
    for (SvdMethod svd : {SvdMethod::BlockKrylov, SvdMethod::Randomized}) {
      TuckerOptions o = exact;
      o.mode_svd.method = svd;
      const TuckerResult r = tucker(T, o);
      const std::string what = std::string(to_string(method)) + " " + std::string(to_string(svd));
      EXPECT_NEAR(r.relative_error, e.relative_error, 1e-9 * e.relative_error) << what;
      for (std::size_t n = 0; n < 3; ++n) {
        const MatrixXd& U = r.model.factors[n];
        EXPECT_LT((U.transpose() * U - MatrixXd::Identity(U.cols(), U.cols())).norm(), 1e-12) << what;
        // Equal spans: the cosines of the principal angles are all 1.
        const Eigen::VectorXd cosines = (e.model.factors[n].transpose() * U).jacobiSvd().singularValues();
        EXPECT_GT(cosines.minCoeff(), 1 - 1e-10) << what << " mode " << n;
        // The truncated SVD finds the leading ranks[n] values, a Gram matrix all I_n.
        ASSERT_EQ(r.singular_values[n].size(), n == 0 ? o.ranks[n] : Eigen::Index(T.dim(n))) << what;
        EXPECT_LT((r.singular_values[n].head(o.ranks[n]) - e.singular_values[n].head(o.ranks[n])).norm(),
                  1e-10 * e.singular_values[n](0)) << what;
      }
      EXPECT_TRUE(std::any_of(r.summary.options.begin(), r.summary.options.end(),
                              [&](const auto& v) { return v.first == "mode_svd" && v.second == to_string(svd); }));
      EXPECT_NE(r.summary.message.find("exact Gram matrices for modes 1, 2"), std::string::npos) << r.summary.message;
      EXPECT_EQ(e.summary.message.find("Gram"), std::string::npos) << e.summary.message;
    }
  }
}

TEST(Tucker, BlockKrylovModeSvdsKeepASteepSpectrumsSmallDirections) {
  // The peers' smooth tensor, 1 / (0.001 + x_i + y_j + z_k) on [0, 1] grids: mode 0's singular
  // values fall to 3.2e-6 of the first by the ninth. The short-side Krylov's products carry
  // sigma^2 (1e-11 there): a deflation floor far above round-off (1e-10) dropped that direction
  // and the error was 11% above the exact HOSVD's.
  const std::size_t I = 200, J = 40;
  Tensor<double> T({I, J, J});
  for (std::size_t i = 0; i < I; ++i)
    for (std::size_t j = 0; j < J; ++j)
      for (std::size_t k = 0; k < J; ++k)
        T[(i * J + j) * J + k] = 1.0 / (1e-3 + double(i) / double(I - 1) + double(j) / double(J - 1) + double(k) / double(J - 1));
  TuckerOptions o;
  o.method = TuckerMethod::Hosvd;
  o.ranks = {9, 9, 9};
  const TuckerResult exact = tucker(T, o);
  o.mode_svd.method = SvdMethod::BlockKrylov;
  const TuckerResult krylov = tucker(T, o);
  ASSERT_NE(krylov.summary.message.find("exact Gram matrices for modes 1, 2"), std::string::npos) << krylov.summary.message;
  EXPECT_LT(krylov.relative_error, 1.01 * exact.relative_error) << exact.relative_error << " " << krylov.relative_error;
}

TEST(Tucker, Float32TensorsGiveTheDoubleResult) {
  // float32 data are read as stored and widened in blocks; every sum is double (but the float
  // sketches', below), so the result equals the double decomposition of the same
  // (float-rounded) values up to the order of sums.
  // 4 modes cover first, middle and last unfoldings; the 3-mode shapes, first and last
  // unfoldings widened in more than one block of 4096 rows.
  // {200, 12, 10}: mode 0 takes the truncated mode SVDs.
  for (auto [shape, ranks] : {std::pair<Shape, std::vector<int>>{{14, 9, 11, 6}, {3, 2, 4, 2}},
                              {{5, 90, 60}, {2, 3, 3}}, {{60, 90, 5}, {3, 3, 2}}, {{200, 12, 10}, {2, 3, 2}}}) {
    const Tensor<double> T64 = planted(shape, ranks, 0.05).cast<float>().cast<double>();
    const Tensor<float> T32 = T64.cast<float>();
    struct Case {
      TuckerMethod method;
      SvdMethod mode_svd;
    };
    for (Case c : {Case{TuckerMethod::Hosvd, SvdMethod::Exact}, Case{TuckerMethod::StHosvd, SvdMethod::Exact},
                   Case{TuckerMethod::Hooi, SvdMethod::Exact}, Case{TuckerMethod::Nonnegative, SvdMethod::Exact},
                   Case{TuckerMethod::Hosvd, SvdMethod::BlockKrylov}, Case{TuckerMethod::StHosvd, SvdMethod::Randomized}})
      // float_sketches (the default): the truncated mode SVDs' range finders sum float32 data
      // in float chunks, an error of the order of the data's rounding (2^-24 relative), so the
      // float32 result is the double one's to about 1e-6; false: the order of sums alone.
      for (bool sketch : {false, true}) {
        TuckerOptions o;
        o.method = c.method;
        o.mode_svd.method = c.mode_svd;
        o.mode_svd.float_sketches = sketch;
        o.ranks = ranks;
        o.stop.max_iterations = 5;
        Tensor<double> nonneg = T64;
        for (auto& v : nonneg.storage()) v = std::fabs(v);
        const bool nn = c.method == TuckerMethod::Nonnegative;
        const TuckerResult d = tucker(nn ? nonneg : T64, o);
        const TuckerResult f = tucker(nn ? nonneg.cast<float>() : T32, o);
        const std::string what = std::string(to_string(c.method)) + " " + std::string(to_string(c.mode_svd)) +
                                 (sketch ? ", float sketches" : "");
        const bool rounded = sketch && c.mode_svd != SvdMethod::Exact;
        EXPECT_NEAR(f.relative_error, d.relative_error, (rounded ? 1e-8 : 1e-10) * d.relative_error) << what;
        EXPECT_EQ(f.summary.iterations, d.summary.iterations) << what;
        for (std::size_t n = 0; n < shape.size(); ++n)
          EXPECT_LT((f.model.factors[n] - d.model.factors[n]).norm(), (rounded ? 1e-5 : 1e-9) * d.model.factors[n].norm())
              << what << " " << n;
        EXPECT_LT(rel_diff(f.model.core, d.model.core), rounded ? 1e-5 : 1e-9) << what;
      }
  }
  Tensor<float> bad = planted({14, 9, 11, 6}, {3, 2, 4, 2}, 0.05).cast<float>();
  bad[17] = std::numeric_limits<float>::quiet_NaN();
  TuckerOptions o;
  o.ranks = {3, 2, 4, 2};
  EXPECT_THROW(tucker(bad, o), InputError);
}

TEST(Tucker, RandomizedModeSvdsNeedTheRanks) {
  const Tensor<double> T = planted({12, 10, 8}, {2, 2, 2}, 0.0);
  TuckerOptions o;
  o.tolerance = 0.1;
  o.mode_svd.method = SvdMethod::BlockKrylov;
  try {
    tucker(T, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("give the ranks"), std::string::npos) << e.what();
  }
  o.tolerance = 0;
  o.ranks = {2, 2, 2};
  o.mode_svd.power_iterations = -1;
  o.mode_svd.method = SvdMethod::Randomized;
  EXPECT_THROW(tucker(T, o), InputError);
  // ST-HOSVD's last step sees a 2000 x 4 unfolding: rank 10 takes the Gram matrix there (the
  // truncated SVD cannot), though the full shape (2000 x 16) allows it and the passes would pay.
  const Tensor<double> U = planted({2000, 4, 4}, {4, 2, 2}, 0.01);
  TuckerOptions late;
  late.ranks = {10, 2, 2};
  late.mode_order = {1, 2, 0};
  const TuckerResult exact = tucker(U, late);
  late.mode_svd.method = SvdMethod::BlockKrylov;
  const TuckerResult r = tucker(U, late);
  EXPECT_NEAR(r.relative_error, exact.relative_error, 1e-12);
  EXPECT_NE(r.summary.message.find("modes 1, 2, 0"), std::string::npos) << r.summary.message;
}

TEST(Multilinear, AnExactTruncatedSvdOfAWideUnfoldingEstimatesItsResidual) {
  // Rank 3 of a rank-3 tensor: ||A||^2 - sum sigma^2 cancels, and explicit residual blocks of a
  // 6400-column operator would cost 25 products; 16 Gaussian probes take one.
  const Tensor<double> T = planted({8, 80, 80}, {3, 3, 3}, 0.0);
  SvdOptions o;
  o.rank = 3;
  o.method = SvdMethod::BlockKrylov;
  const Factorization f = truncated_svd(UnfoldingOperator<double>(T, 0), o);
  EXPECT_LT(f.history.back().relative_error, 1e-10);
  EXPECT_NE(f.summary.message.find("estimated with 16 Gaussian probes"), std::string::npos) << f.summary.message;
}

class TuckerMethods : public ::testing::TestWithParam<TuckerMethod> {};

TEST_P(TuckerMethods, RecoverPlantedTuckerTensorsExactly) {
  const Tensor<double> T = planted({20, 16, 12}, {4, 3, 5}, 0.0);
  TuckerOptions o;
  o.method = GetParam();
  o.ranks = {4, 3, 5};
  const TuckerResult r = tucker(T, o);
  EXPECT_LT(r.relative_error, 1e-12);
  EXPECT_LT(rel_diff(r.model.reconstruct(), T), 1e-12);
  for (const auto& U : r.model.factors)
    EXPECT_LT((U.transpose() * U - MatrixXd::Identity(U.cols(), U.cols())).norm(), 1e-12);
}

INSTANTIATE_TEST_SUITE_P(Orthogonal, TuckerMethods,
                         ::testing::Values(TuckerMethod::Hosvd, TuckerMethod::StHosvd, TuckerMethod::Hooi),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(Tucker, HooiIsNeverWorseThanHosvd) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const Tensor<double> T = planted({18, 15, 14}, {6, 6, 6}, 0.5, seed);
    TuckerOptions o;
    o.ranks = {4, 3, 5};
    o.method = TuckerMethod::Hosvd;
    const double hosvd = tucker(T, o).relative_error;
    o.method = TuckerMethod::Hooi;
    const TuckerResult h = tucker(T, o);
    EXPECT_LE(h.relative_error, hosvd * (1 + 1e-12)) << seed;
    for (std::size_t i = 1; i < h.history.size(); ++i)
      EXPECT_LE(h.history[i].relative_error, h.history[i - 1].relative_error * (1 + 1e-12));
  }
}

TEST(Tucker, ToleranceIsMet) {
  const Tensor<double> T = planted({24, 20, 16}, {8, 8, 8}, 0.05);
  for (TuckerMethod m : {TuckerMethod::Hosvd, TuckerMethod::StHosvd})
    for (double tol : {0.3, 0.1, 0.03}) {
      TuckerOptions o;
      o.method = m;
      o.tolerance = tol;
      const TuckerResult r = tucker(T, o);
      EXPECT_LE(r.relative_error, tol) << to_string(m) << " tol " << tol;
      // And the ranks are not wasteful: each rank minus one would break the per-mode budget.
      EXPECT_LT(r.model.storage(), T.size());
    }
}

TEST(Tucker, SlicesAndEntriesMatchTheFullReconstruction) {
  Tensor<double> T = planted({6, 5, 4, 3}, {2, 2, 2, 2}, 0.1);
  T.set_axes({"y", "x", "light", "channel"});
  TuckerOptions o;
  o.ranks = {3, 3, 2, 2};
  const TuckerResult r = tucker(T, o);
  const Tensor<double> full = r.model.reconstruct();
  const Tensor<double> slice = r.model.reconstruct_slice({-1, -1, 2, -1});
  ASSERT_EQ(slice.shape(), (Shape{6, 5, 3}));
  EXPECT_EQ(slice.axes(), (std::vector<std::string>{"y", "x", "channel"}));
  for (std::size_t y = 0; y < 6; ++y)
    for (std::size_t c = 0; c < 3; ++c) EXPECT_NEAR(slice.at({y, 1, c}), full.at({y, 1, 2, c}), 1e-13);
  EXPECT_NEAR(r.model.entry({5, 4, 3, 2}), full.at({5, 4, 3, 2}), 1e-13);
}

TEST(Tucker, NonnegativeTuckerKeepsSignsAndDescends) {
  Tensor<double> T = planted({12, 10, 8}, {3, 3, 3}, 0.0);
  for (auto& v : T.storage()) v = std::fabs(v);
  TuckerOptions o;
  o.method = TuckerMethod::Nonnegative;
  o.ranks = {3, 3, 3};
  o.stop.max_iterations = 60;
  o.stop.tolerance = 0;
  const TuckerResult r = tucker(T, o);
  for (const auto& U : r.model.factors) EXPECT_GE(U.minCoeff(), 0.0);
  for (double v : r.model.core.values()) EXPECT_GE(v, 0.0);
  for (std::size_t i = 1; i < r.history.size(); ++i)
    EXPECT_LE(r.history[i].objective, r.history[i - 1].objective * (1 + 1e-10)) << i;
  Tensor<double> neg = T;
  neg[3] = -1;
  EXPECT_THROW(tucker(neg, o), InputError);
}

TEST(Tucker, BadInputs) {
  const Tensor<double> T = planted({6, 5, 4}, {2, 2, 2}, 0.0);
  TuckerOptions o;
  o.ranks = {2, 2};
  EXPECT_THROW(tucker(T, o), InputError);  // too short
  o.ranks = {2, 2, 2, 2};
  EXPECT_THROW(tucker(T, o), InputError);  // too long
  o.ranks = {2, 7, 2};
  try {
    tucker(T, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rank 7 for mode 1 is outside 1..5"), std::string::npos) << e.what();
  }
  o.ranks.clear();
  EXPECT_THROW(tucker(T, o), InputError);  // neither ranks nor tolerance
}

class OutOfCore : public ::testing::TestWithParam<TuckerMethod> {};

TEST_P(OutOfCore, EqualsInCoreStreamedInManyBlocks) {
  test::TempDir dir;
  const std::string path = dir.file("t.h5");
  const Tensor<double> T = planted({40, 12, 10}, {5, 4, 3}, 0.2);
  {
    h5::File f = h5::File::create(path);
    h5::WriteOptions wo;
    wo.compress_above_bytes = 0;  // chunked like large data
    wo.chunk_bytes = 4096;
    f.write("/T", T, wo);
  }
  TuckerOptions o;
  o.method = GetParam();
  o.ranks = {5, 4, 3};
  o.mode_order = {1, 2, 0};  // the out-of-core default order
  o.stop.max_iterations = 5;
  o.stop.tolerance = 0;
  const TuckerResult in = tucker(T, o);
  OutOfCoreOptions ooc;
  ooc.memory_bytes = 4 * 12 * 10 * 8 * 3;  // three rows per block: 14 blocks
  const h5::File f = h5::File::open(path);
  const TuckerResult out = tucker_out_of_core(f, "/T", o, ooc);
  EXPECT_LT(rel_diff(out.model.reconstruct(), in.model.reconstruct()), 1e-10);
  EXPECT_NEAR(out.relative_error, in.relative_error, 1e-10);
  ooc.memory_bytes = 100;
  try {
    tucker_out_of_core(f, "/T", o, ooc);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("too small for one row block"), std::string::npos) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, OutOfCore,
                         ::testing::Values(TuckerMethod::Hosvd, TuckerMethod::StHosvd, TuckerMethod::Hooi),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(OutOfCore, SpillsIntermediatesThatDoNotFit) {
  test::TempDir dir;
  const std::string path = dir.file("t.h5");
  const Tensor<double> T = planted({60, 20, 16}, {3, 18, 3}, 0.1);
  {
    h5::File f = h5::File::create(path);
    f.write("/T", T);
  }
  TuckerOptions o;
  o.method = TuckerMethod::StHosvd;
  o.ranks = {3, 18, 3};
  o.mode_order = {1, 2, 0};
  OutOfCoreOptions ooc;
  ooc.memory_bytes = 60 * 18 * 16 * 8;  // the first intermediate (60 x 18 x 16) needs twice this
  ooc.scratch_dir = dir.path().string();
  const TuckerResult out = tucker_out_of_core(h5::File::open(path), "/T", o, ooc);
  const TuckerResult in = tucker(T, o);
  EXPECT_LT(rel_diff(out.model.reconstruct(), in.model.reconstruct()), 1e-10);
  std::size_t left = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) left += e.path() != path;
  EXPECT_EQ(left, 0u) << "scratch files were not removed";
}

TEST(ClusteredPca, PlantedClustersAreReconstructedExactly) {
  // Three clusters, each in its own rank-2 affine subspace, far apart.
  const int per = 60, n = 30;
  MatrixXd X(3 * per, n);
  for (int c = 0; c < 3; ++c) {
    const MatrixXd basis = test::gaussian(2, n, unsigned(10 + c));
    const MatrixXd coeff = test::gaussian(per, 2, unsigned(20 + c));
    const Eigen::RowVectorXd mean = 50.0 * test::gaussian(1, n, unsigned(30 + c));
    X.middleRows(c * per, per) = (coeff * basis).rowwise() + mean;
  }
  ClusteredPcaOptions o;
  o.clusters = 3;
  o.rank = 2;
  o.kmeans.restarts = 3;
  const ClusteredPcaResult r = clustered_pca(X, o);
  EXPECT_LT(r.relative_error, 1e-10);
  EXPECT_LT((r.reconstruct() - X).norm() / X.norm(), 1e-10);
  EXPECT_EQ(r.storage, std::size_t(3 * per * 3 + 3 * 3 * n));
  o.rank = 1;
  EXPECT_GT(clustered_pca(X, o).relative_error, 1e-3);
}

TEST(OutOfCore, ByteSizes) {
  EXPECT_EQ(parse_byte_size("2GiB"), std::size_t(2) << 30);
  EXPECT_EQ(parse_byte_size("512M"), std::size_t(512) << 20);
  EXPECT_EQ(parse_byte_size("1000"), 1000u);
  EXPECT_THROW(parse_byte_size("lots"), InputError);
  EXPECT_THROW(parse_byte_size("3 parsecs"), InputError);
}

}  // namespace
}  // namespace aptk
