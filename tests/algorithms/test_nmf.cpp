#include <gtest/gtest.h>

#include "../test_util.h"
#include "aptk/algorithms/nmf.h"
#include "aptk/core/error.h"
#include "aptk/core/h5_matrix_operator.h"
#include "aptk/core/h5file.h"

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

TEST(Nmf, Float32DataGiveTheDoubleResult) {
  // float entries are exact in double and every sum is double: NMF of a float matrix is
  // NMF of its double copy, to the last bit.
  const Eigen::MatrixXf F = (planted_nonnegative(300, 60, 4, 3) + 0.01 * test::uniform(300, 60, 4)).cast<float>();
  const MatrixXd D = F.cast<double>();
  NmfOptions o;
  o.rank = 4;
  o.stop.max_iterations = 30;
  const Factorization a = nmf(DenseOperator<float>(F), o), b = nmf(D, o);
  EXPECT_EQ(a.W, b.W);
  EXPECT_EQ(a.H, b.H);
  EXPECT_EQ(a.summary.iterations, b.summary.iterations);
  // Past 2.5e6 entries the NNDSVDa start's SVD is block Krylov, whose float sketches would
  // round float32 data differently from their double copy: the start sums in double.
  const Eigen::MatrixXf big = (planted_nonnegative(5000, 520, 4, 7) + 0.01 * test::uniform(5000, 520, 8)).cast<float>();
  o.init = NmfInit::Nndsvda;
  o.stop.max_iterations = 2;
  const Factorization c = nmf(DenseOperator<float>(big), o), d = nmf(MatrixXd(big.cast<double>()), o);
  EXPECT_EQ(c.W, d.W);
  EXPECT_EQ(c.H, d.H);
}

TEST(Nmf, StreamedFromHdf5EqualsInMemory) {
  test::TempDir dir;
  const MatrixXd D = planted_nonnegative(240, 30, 3, 5) + 0.01 * test::uniform(240, 30, 6);
  Tensor<float> t({240, 30});
  for (Eigen::Index i = 0; i < 240; ++i)
    for (Eigen::Index j = 0; j < 30; ++j) t[std::size_t(i * 30 + j)] = float(D(i, j));
  {
    h5::File f = h5::File::create(dir.file("x.h5"));
    f.write("/X", t);
  }
  H5MatrixOptions ho;
  ho.block_bytes = 50 * 30 * sizeof(float);  // 5 blocks: sums in another order than in memory
  const H5MatrixOperator streamed(dir.file("x.h5"), "/X", ho);
  const Eigen::MatrixXf F = Eigen::Map<const Eigen::Matrix<float, -1, -1, Eigen::RowMajor>>(t.data(), 240, 30);
  NmfOptions o;
  o.rank = 3;
  o.stop.max_iterations = 40;
  o.stop.tolerance = 0;
  const Factorization a = nmf(streamed, o), b = nmf(DenseOperator<float>(F), o);
  EXPECT_LE((a.W - b.W).norm(), 1e-9 * b.W.norm());
  EXPECT_LE((a.H - b.H).norm(), 1e-9 * b.H.norm());
  EXPECT_NEAR(a.history.back().relative_error, b.history.back().relative_error, 1e-12);
  EXPECT_NEAR(b.history.back().relative_error, b.relative_error(F.cast<double>()), 1e-9);  // the trace form is exact
}

TEST(Nmf, OperatorInputsAreChecked) {
  test::TempDir dir;
  Tensor<double> t({6, 4});
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = 1.0 + double(i);
  t[4 * 3 + 2] = -2.0;  // entry (3, 2)
  {
    h5::File f = h5::File::create(dir.file("neg.h5"));
    f.write("/X", t);
  }
  NmfOptions o;
  o.rank = 2;
  try {
    nmf(H5MatrixOperator(dir.file("neg.h5"), "/X"), o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("entry (3, 2) is -2, expected non-negative values"), std::string::npos) << e.what();
  }
  // +inf is never the smallest entry, but it is not finite: named as such.
  MatrixXd Y = MatrixXd::Ones(5, 4);
  Y(2, 1) = std::numeric_limits<double>::infinity();
  try {
    nmf(Y, o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("entry (2, 1) is inf, expected finite values"), std::string::npos) << e.what();
  }
  // An operator that does not hold its entries cannot be checked, and says so.
  class Procedural final : public LinearOperator {
   public:
    Eigen::Index rows() const override { return 5; }
    Eigen::Index cols() const override { return 4; }
    void apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { Y = MatrixXd::Ones(5, 4) * X; }
    void apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { Y = MatrixXd::Ones(4, 5) * X; }
    std::string describe() const override { return "procedural"; }
  };
  EXPECT_THROW(nmf(Procedural(), o), InputError);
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
