#include <gtest/gtest.h>

#include "../test_util.h"
#include "aptk/algorithms/nmf.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;

/// Exactly non-negative rank-k data with sparse factors (a unique NMF exists).
MatrixXd planted_nonnegative(Eigen::Index m, Eigen::Index n, int k, unsigned seed) {
  MatrixXd W = test::uniform(m, k, seed), H = test::uniform(k, n, seed + 1);
  for (Eigen::Index i = 0; i < m; ++i) W(i, i % k) += 1.0;  // each row dominated by one part
  W = (W.array() < 0.5).select(0.0, W);
  H = (H.array() < 0.3).select(0.0, H);
  return W * H;
}

TEST(Nmf, HalsRecoversExactlyNonnegativeData) {
  const unsigned seed = test::test_seed();
  const MatrixXd X = planted_nonnegative(120, 80, 4, seed);
  NmfOptions o;
  o.rank = 4;
  o.stop.max_iterations = 3000;
  o.stop.tolerance = 0;
  const Factorization f = nmf(X, o);
  EXPECT_LT(f.relative_error(X), 1e-5) << "seed " << seed;
  EXPECT_GE(f.W.minCoeff(), 0.0);
  EXPECT_GE(f.H.minCoeff(), 0.0);
}

TEST(Nmf, MultiplicativeUpdateNeverIncreasesTheObjective) {
  const unsigned seed = test::test_seed();
  const MatrixXd X = planted_nonnegative(90, 60, 5, seed) + 0.05 * test::uniform(90, 60, seed + 5);
  for (NmfInit init : {NmfInit::Random, NmfInit::Nndsvda}) {
    NmfOptions o;
    o.rank = 5;
    o.solver = NmfSolver::MultiplicativeUpdate;
    o.init = init;
    o.stop.max_iterations = 300;
    o.stop.tolerance = 0;
    o.l2_h = 0.01;
    const Factorization f = nmf(X, o);
    ASSERT_EQ(f.history.size(), 300u);
    for (std::size_t i = 1; i < f.history.size(); ++i)
      ASSERT_LE(f.history[i].objective, f.history[i - 1].objective * (1 + 1e-12)) << "iteration " << i;
  }
}

TEST(Nmf, HalsObjectiveNeverIncreasesWithPenalties) {
  const MatrixXd X = test::uniform(70, 50, 4);
  NmfOptions o;
  o.rank = 6;
  o.l1_w = 0.1;
  o.l2_h = 0.2;
  o.stop.max_iterations = 100;
  o.stop.tolerance = 0;
  const Factorization f = nmf(X, o);
  for (std::size_t i = 1; i < f.history.size(); ++i)
    ASSERT_LE(f.history[i].objective, f.history[i - 1].objective * (1 + 1e-12)) << "iteration " << i;
}

TEST(Nmf, L1PenaltySparsifies) {
  const MatrixXd X = planted_nonnegative(100, 60, 4, 11) + 0.02 * test::uniform(100, 60, 12);
  NmfOptions o;
  o.rank = 4;
  o.stop.max_iterations = 300;
  const Factorization plain = nmf(X, o);
  o.l1_w = 0.5;
  const Factorization sparse = nmf(X, o);
  const auto zeros = [](const MatrixXd& M) { return (M.array() == 0.0).count(); };
  EXPECT_GT(zeros(sparse.W), zeros(plain.W));
}

TEST(Nmf, ResultsDoNotDependOnTheThreadCount) {
  const MatrixXd X = test::uniform(3000, 40, 21);  // several row blocks
  NmfOptions o;
  o.rank = 5;
  o.stop.max_iterations = 20;
  o.threads = 1;
  const Factorization one = nmf(X, o);
  o.threads = 2;
  const Factorization two = nmf(X, o);
  EXPECT_EQ((one.W - two.W).norm(), 0.0);
  EXPECT_EQ((one.H - two.H).norm(), 0.0);
}

TEST(Nmf, CustomInitAndNndsvdAreNonnegative) {
  const MatrixXd X = test::uniform(40, 30, 3);
  for (NmfInit init : {NmfInit::Nndsvd, NmfInit::Nndsvda, NmfInit::Random}) {
    const auto [W, H] = nmf_initialize(X, 4, init, 0);
    EXPECT_GE(W.minCoeff(), 0.0) << to_string(init);
    EXPECT_GE(H.minCoeff(), 0.0) << to_string(init);
  }
  NmfOptions o;
  o.rank = 4;
  o.init = NmfInit::Custom;
  o.initial_w = MatrixXd::Constant(40, 4, 0.5);
  o.initial_h = MatrixXd::Constant(3, 30, 0.5);  // wrong shape
  EXPECT_THROW(nmf(X, o), InputError);
}

TEST(Nmf, BadInputs) {
  MatrixXd X = test::uniform(20, 10, 1);
  NmfOptions o;
  o.rank = 11;
  EXPECT_THROW(nmf(X, o), InputError);
  o.rank = 3;
  X(4, 5) = -0.1;
  try {
    nmf(X, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("(4, 5)"), std::string::npos) << e.what();
  }
  X(4, 5) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(nmf(X, o), InputError);
  X(4, 5) = 0.1;
  o.l1_w = -1;
  EXPECT_THROW(nmf(X, o), InputError);
  o.l1_w = 0;
  o.stop.max_iterations = 0;
  EXPECT_THROW(nmf(X, o), InputError);
}

TEST(Nmf, CancellationKeepsTheLastIterate) {
  const MatrixXd X = test::uniform(50, 40, 2);
  NmfOptions o;
  o.rank = 3;
  int calls = 0;
  o.progress = [&](const ProgressEvent&) { return ++calls < 5; };
  const Factorization f = nmf(X, o);
  EXPECT_EQ(f.summary.status, Status::Cancelled);
  EXPECT_EQ(f.summary.iterations, 5);
  EXPECT_EQ(f.W.rows(), 50);
}

}  // namespace
}  // namespace aptk
