#include <gtest/gtest.h>

#include <Eigen/QR>

#include <Eigen/SVD>

#include "../test_util.h"
#include "aptk/algorithms/svd.h"
#include "aptk/core/error.h"
#include "aptk/core/linear_operator.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;

/// A rank-k matrix with singular values 10, 5, 2.5, ... (well separated).
MatrixXd planted(Eigen::Index m, Eigen::Index n, int k, unsigned seed, Eigen::VectorXd* s = nullptr) {
  Eigen::HouseholderQR<MatrixXd> qu(test::gaussian(m, k, seed)), qv(test::gaussian(n, k, seed + 1));
  const MatrixXd U = qu.householderQ() * MatrixXd::Identity(m, k);
  const MatrixXd V = qv.householderQ() * MatrixXd::Identity(n, k);
  Eigen::VectorXd sv(k);
  for (int i = 0; i < k; ++i) sv(i) = 10.0 * std::pow(0.5, i);
  if (s) *s = sv;
  return U * sv.asDiagonal() * V.transpose();
}

class SvdPaths : public ::testing::TestWithParam<SvdMethod> {};

TEST_P(SvdPaths, RecoverPlantedLowRankExactly) {
  const unsigned seed = test::test_seed();
  for (auto [m, n] : {std::pair<Eigen::Index, Eigen::Index>{300, 80}, {60, 250}}) {
    Eigen::VectorXd s;
    const MatrixXd X = planted(m, n, 6, seed, &s);
    SvdOptions o;
    o.rank = 6;
    o.method = GetParam();
    const Factorization f = truncated_svd(X, o);
    EXPECT_LT(f.relative_error(X), 1e-10) << "seed " << seed << " size " << m << "x" << n;
    EXPECT_LT((f.singular_values - s).cwiseAbs().maxCoeff() / s(0), 1e-10);
    // H = V^T has orthonormal rows; W = U S has orthogonal columns of norm sigma.
    EXPECT_LT((f.H * f.H.transpose() - MatrixXd::Identity(6, 6)).norm(), 1e-10);
    const MatrixXd G = f.W.transpose() * f.W;
    EXPECT_LT((G - MatrixXd(s.array().square().matrix().asDiagonal())).norm() / (s(0) * s(0)), 1e-10);
    EXPECT_EQ(f.history.size(), 1u);
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, SvdPaths,
                         ::testing::Values(SvdMethod::Exact, SvdMethod::Lanczos, SvdMethod::Randomized,
                                           SvdMethod::BlockKrylov),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(Svd, PathsAgreeOnANoisySpectrum) {
  const unsigned seed = test::test_seed();
  MatrixXd X = planted(400, 120, 10, seed) + 1e-3 * test::gaussian(400, 120, seed + 7);
  Eigen::JacobiSVD<MatrixXd> ref(X, Eigen::ComputeThinV);
  const Eigen::VectorXd truth = ref.singularValues().head(5);
  const MatrixXd V5 = ref.matrixV().leftCols(5);
  for (SvdMethod method : {SvdMethod::Exact, SvdMethod::Lanczos, SvdMethod::Randomized, SvdMethod::BlockKrylov}) {
    SvdOptions o;
    o.rank = 5;
    o.method = method;
    o.power_iterations = 6;
    const Factorization f = truncated_svd(X, o);
    EXPECT_LT((f.singular_values - truth).cwiseAbs().maxCoeff() / truth(0), 1e-9) << to_string(method);
    // Same subspace: the projectors onto the top right singular vectors agree.
    const MatrixXd P = f.H.transpose() * f.H;
    EXPECT_LT((P - V5 * V5.transpose()).norm(), 1e-6) << to_string(method);
  }
}

TEST(Svd, WideMatricesAreSketchedAsTheirTranspose) {
  // A wide matrix runs as its transpose (test matrix and bases on the short side): the same
  // sketch as the tall transpose's, so the same triplets up to the order of sums.
  const unsigned seed = test::test_seed();
  const MatrixXd X = planted(90, 500, 8, seed) + 1e-2 * test::gaussian(90, 500, seed + 3);
  for (SvdMethod method : {SvdMethod::Randomized, SvdMethod::BlockKrylov}) {
    SvdOptions o;
    o.rank = 6;
    o.method = method;
    o.power_iterations = 1;
    o.krylov_iterations = 1;
    const Factorization wide = truncated_svd(X, o);
    const Factorization tall = truncated_svd(MatrixXd(X.transpose()), o);
    EXPECT_LT((wide.singular_values - tall.singular_values).norm(), 1e-12 * tall.singular_values(0)) << to_string(method);
    const MatrixXd A = wide.W * wide.H, B = tall.W * tall.H;
    EXPECT_LT((A - B.transpose()).norm(), 1e-11 * B.norm()) << to_string(method);
    EXPECT_LT((wide.H * wide.H.transpose() - MatrixXd::Identity(6, 6)).norm(), 1e-12) << to_string(method);
  }
}

TEST(Svd, WideFloatMatricesSketchInFloatThroughTheirTransposedView) {
  // A wide dense matrix is sketched through its transposed view (the other layout over the
  // same entries), one read per Gram step: a row-major float32 matrix is then exactly the tall
  // column-major one over the same memory, so the singular values are the same bits; and its
  // sketches sum in float, which the two-product wrapper (double sums) did not.
  const MatrixXd P = planted(120, 3000, 8, 41) + 1e-3 * test::gaussian(120, 3000, 42);
  const Eigen::Matrix<float, -1, -1, Eigen::RowMajor> wide = P.cast<float>();
  const Eigen::MatrixXf tall = wide.transpose();
  for (SvdMethod method : {SvdMethod::Randomized, SvdMethod::BlockKrylov}) {
    SvdOptions o;
    o.rank = 8;
    o.method = method;
    const std::string what(to_string(method));
    const Factorization w = truncated_svd(RowMajorOperator<float>(wide), o);
    const Factorization t = truncated_svd(DenseOperator<float>(tall), o);
    EXPECT_EQ(w.singular_values, t.singular_values) << what;
    EXPECT_LT((w.W * w.H - (t.W * t.H).transpose()).norm(), 1e-12 * (t.W * t.H).norm()) << what;
    o.float_sketches = false;
    const Factorization doubled = truncated_svd(DenseOperator<double>(MatrixXd(wide.cast<double>())), o);
    EXPECT_LT((w.singular_values - doubled.singular_values).cwiseAbs().maxCoeff(), 6e-8 * doubled.singular_values(0)) << what;
#if defined(__AVX2__) && defined(__FMA__)
    EXPECT_GT((w.singular_values - doubled.singular_values).cwiseAbs().maxCoeff(), 0.0) << what << ": no float sums ran";
#endif
  }
}

TEST(Svd, BlockKrylovBeatsPowerIterationsOnASlowSpectrum) {
  // s_i = 1/i (no gap): the excess error over the optimal rank-k error, ||A - A_k|| / opt - 1.
  // Block Krylov at its defaults (q = 4, blocks of k: 10 products of 16 columns) against Halko's
  // q = 4 with k + 10 (10 products of 26 columns): a far smaller excess with narrower products.
  const Eigen::Index m = 1200, n = 300;
  const int k = 16;
  Eigen::HouseholderQR<MatrixXd> qu(test::gaussian(m, n, 41)), qv(test::gaussian(n, n, 42));
  const MatrixXd U = qu.householderQ() * MatrixXd::Identity(m, n);
  const MatrixXd V = qv.householderQ() * MatrixXd::Identity(n, n);
  Eigen::VectorXd s(n);
  for (Eigen::Index i = 0; i < n; ++i) s(i) = 1.0 / double(i + 1);
  const MatrixXd A = U * s.asDiagonal() * V.transpose();
  const double opt = s.tail(n - k).norm() / A.norm();
  SvdOptions o;
  o.rank = k;
  o.method = SvdMethod::Randomized;
  const double halko = truncated_svd(A, o).relative_error(A) / opt - 1;
  o.method = SvdMethod::BlockKrylov;
  const Factorization f = truncated_svd(A, o);
  const double krylov = f.relative_error(A) / opt - 1;
  EXPECT_GE(krylov, -1e-12);  // no better than optimal
  EXPECT_LT(krylov, 0.01 * halko) << "block Krylov " << krylov << ", Halko " << halko;
  EXPECT_EQ(f.summary.method, "svd-krylov");
  EXPECT_LT((f.H * f.H.transpose() - MatrixXd::Identity(k, k)).norm(), 1e-10);
  o.krylov_iterations = 0;
  EXPECT_THROW(truncated_svd(A, o), InputError);
}

TEST(Svd, BlockKrylovStopsWhereTheSpaceIsExhausted) {
  // 20 nonzero rows of 3000: the space of 5 blocks of 6 would need 30 directions, and a block's
  // round-off lies in the 20 rows' span. Blocks keep what is new (2 of 6 in the fourth), the
  // fifth adds nothing and the iteration stops, with exact triplets of the invariant space.
  MatrixXd A = MatrixXd::Zero(3000, 1000), rows = test::gaussian(20, 1000, 51);
  for (Eigen::Index i = 0; i < 20; ++i) {
    rows.row(i) *= std::pow(0.7, double(i));
    A.row(i * 150 + 7) = rows.row(i);
  }
  const Eigen::VectorXd truth = Eigen::JacobiSVD<MatrixXd>(rows).singularValues().head(6);
  for (bool centered : {false, true}) {
    SvdOptions o;
    o.rank = 6;
    o.method = SvdMethod::BlockKrylov;
    const Factorization f = centered ? pca(A, o) : truncated_svd(A, o);
    const MatrixXd G = f.W.transpose() * f.W;  // U S: orthogonal columns of norm sigma
    EXPECT_LT((G - MatrixXd(f.singular_values.array().square().matrix().asDiagonal())).norm() / G.norm(), 1e-10);
    EXPECT_LT((f.H * f.H.transpose() - MatrixXd::Identity(6, 6)).norm(), 1e-10);
    if (!centered) {
      EXPECT_LT((f.singular_values - truth).cwiseAbs().maxCoeff() / truth(0), 1e-10) << f.summary.message;
      EXPECT_LT(f.summary.iterations, 4) << f.summary.message;
      EXPECT_NE(f.summary.message.find("the space is invariant"), std::string::npos) << f.summary.message;
    }
  }
}

TEST(Pca, CentersAndExplainsVariance) {
  const unsigned seed = test::test_seed();
  MatrixXd X = planted(200, 50, 3, seed);
  Eigen::RowVectorXd offset = test::uniform(1, 50, seed + 3) * 5.0;
  X.rowwise() += offset;
  SvdOptions o;
  o.rank = 3;
  const Factorization p = pca(X, o);
  ASSERT_EQ(p.mean.size(), 50);
  EXPECT_LT((p.mean - X.colwise().mean()).norm(), 1e-12);
  EXPECT_LT(p.relative_error(X), 1e-10);
  // The scores of centered data have zero mean.
  EXPECT_LT(p.W.colwise().mean().norm(), 1e-10);
  EXPECT_NEAR(p.explained_variance_ratio.sum(), 1.0, 1e-10);
  for (int i = 1; i < 3; ++i) EXPECT_GE(p.explained_variance_ratio(i - 1), p.explained_variance_ratio(i));
}

TEST(Svd, FloatSketchesKeepTheDataPrecision) {
  // float32 data: the range finder's products sum in float chunks by default (float_sketches),
  // the final projection in double. Against the same values as float64, with the same test
  // matrix, the singular values move by less than the data's own precision (2^-24 = 6e-8 of
  // sigma_1; measured: 3e-11 randomized, where only the subspace sees the float sums, 3e-9
  // block Krylov, whose Rayleigh-Ritz matrix reuses the iteration's products). With
  // float_sketches off, a float32 matrix gives its float64 copy's result bit for bit.
  const MatrixXd P = planted(3000, 120, 8, 31) + 1e-3 * test::gaussian(3000, 120, 32);
  const Eigen::MatrixXf F = P.cast<float>();
  const MatrixXd D = F.cast<double>();
  for (SvdMethod method : {SvdMethod::Randomized, SvdMethod::BlockKrylov}) {
    SvdOptions o;
    o.rank = 8;
    o.method = method;
    const Factorization sketched = truncated_svd(DenseOperator<float>(F), o);
    o.float_sketches = false;
    const Factorization f32 = truncated_svd(DenseOperator<float>(F), o);
    const Factorization f64 = truncated_svd(DenseOperator<double>(D), o);
    const std::string what(to_string(method));
    EXPECT_EQ(f32.singular_values, f64.singular_values) << what;
    EXPECT_EQ(f32.W, f64.W) << what;
    const double s1 = f64.singular_values(0);
    EXPECT_LT((sketched.singular_values - f64.singular_values).cwiseAbs().maxCoeff(), 6e-8 * s1) << what;
    EXPECT_NEAR(sketched.relative_error(D), f64.relative_error(D), 1e-8 * f64.relative_error(D)) << what;
#if defined(__AVX2__) && defined(__FMA__)
    EXPECT_GT((sketched.singular_values - f64.singular_values).cwiseAbs().maxCoeff(), 0.0) << what << ": no float sums ran";
#endif
  }
}

TEST(Svd, BadInputs) {
  const MatrixXd X = test::gaussian(10, 6, 1);
  SvdOptions o;
  o.rank = 0;
  EXPECT_THROW(truncated_svd(X, o), InputError);
  o.rank = 7;
  try {
    truncated_svd(X, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("must be in 1..6"), std::string::npos) << e.what();
  }
  o.rank = 2;
  MatrixXd bad = X;
  bad(3, 2) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(truncated_svd(bad, o), InputError);
  o.power_iterations = -1;
  EXPECT_THROW(truncated_svd(X, o), InputError);
}

TEST(Svd, AutoTakesBlockKrylovForALargeMatrix) {
  // 2000 x 1300 (2.6 million entries, past auto's exact limit) of planted rank 8 with known
  // singular values 1, 0.6, 0.36, ...: auto resolves to block Krylov, which finds them.
  const Eigen::HouseholderQR<MatrixXd> qu(test::gaussian(2000, 8, 21)), qv(test::gaussian(1300, 8, 22));
  const MatrixXd U = qu.householderQ() * MatrixXd::Identity(2000, 8), V = qv.householderQ() * MatrixXd::Identity(1300, 8);
  Eigen::VectorXd s(8);
  for (Eigen::Index i = 0; i < 8; ++i) s(i) = std::pow(0.6, double(i));
  const MatrixXd X = U * s.asDiagonal() * V.transpose();
  SvdOptions o;
  o.rank = 5;
  const Factorization f = truncated_svd(X, o);
  EXPECT_EQ(f.summary.method, "svd-krylov");
  EXPECT_LT((f.singular_values - s.head(5)).cwiseAbs().maxCoeff(), 1e-12);
  const MatrixXd P = f.H.transpose() * f.H;  // the top-5 right space
  EXPECT_LT((P - V.leftCols(5) * V.leftCols(5).transpose()).norm(), 1e-10);
}

TEST(Svd, RandomizedIsDeterministicForASeed) {
  const MatrixXd X = test::gaussian(300, 200, 3);
  SvdOptions o;
  o.rank = 4;
  o.method = SvdMethod::Randomized;
  o.seed = 9;
  const Factorization a = truncated_svd(X, o), b = truncated_svd(X, o);
  EXPECT_EQ((a.W - b.W).norm(), 0.0);
}

}  // namespace
}  // namespace aptk
