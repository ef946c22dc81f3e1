// The QP sub-problems and ACLS: KKT conditions, monotone objective, planted
// recovery with missing data, constraints that hold exactly, clear errors.
#include <gtest/gtest.h>

#include <numbers>

#include "../test_util.h"
#include "aptk/algorithms/acls.h"
#include "aptk/algorithms/matching.h"
#include "aptk/algorithms/qp.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

MatrixXd random_psd(int n, int rank, unsigned seed) {
  const MatrixXd G = test::gaussian(n, rank, seed);
  return G * G.transpose() + 1e-3 * MatrixXd::Identity(n, n);
}

TEST(Qp, KktConditionsHoldOnRandomProblems) {
  const unsigned seed = test::test_seed();
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 3 + trial % 8;
    const MatrixXd Q = random_psd(n, n + 2, seed + unsigned(trial));
    const VectorXd q = 3 * test::gaussian(n, 1, seed + 100 + unsigned(trial));
    QpConstraints c;
    c.lower = VectorXd::Zero(n);
    c.upper = VectorXd::Constant(n, 0.8);
    if (trial % 2) {  // sum = 1 (feasible: n x 0.8 >= 1)
      c.E = MatrixXd::Ones(1, n);
      c.f = VectorXd::Ones(1);
    }
    if (trial % 3 == 0) {  // a couple of general inequalities satisfied by the uniform point
      c.A = test::gaussian(2, n, seed + 200 + unsigned(trial));
      c.b = c.A * VectorXd::Constant(n, 1.0 / n) + VectorXd::Constant(2, 0.1);
    }
    const QpResult r = solve_qp(Q, q, c);
    ASSERT_EQ(r.summary.status, Status::Success) << "trial " << trial << ": " << r.summary.message;
    EXPECT_LT(kkt_residual(Q, q, c, r), 1e-9) << "trial " << trial << " seed " << seed;
    EXPECT_GE(r.x.minCoeff(), -1e-12);
    EXPECT_LE(r.x.maxCoeff(), 0.8 + 1e-12);
    if (trial % 2) {
      EXPECT_NEAR(r.x.sum(), 1.0, 1e-12);
    }
  }
}

TEST(Qp, MatchesTheUnconstrainedMinimumWhenNothingBinds) {
  const MatrixXd Q = random_psd(5, 7, 3);
  const VectorXd x0 = VectorXd::Constant(5, 0.5);
  const QpResult r = solve_qp(Q, Q * x0, QpConstraints{{}, {}, {}, {}, VectorXd::Zero(5), VectorXd::Ones(5), {}});
  EXPECT_LT((r.x - x0).norm(), 1e-9);
  EXPECT_EQ(r.multipliers.cwiseAbs().maxCoeff(), 0.0);
}

TEST(Qp, ReportsInfeasibleConstraints) {
  QpConstraints c;
  c.lower = VectorXd::Zero(3);
  c.upper = VectorXd::Constant(3, 0.2);  // 3 x 0.2 < 1
  c.E = MatrixXd::Ones(1, 3);
  c.f = VectorXd::Ones(1);
  const QpResult r = solve_qp(MatrixXd::Identity(3, 3), VectorXd::Zero(3), c);
  EXPECT_EQ(r.summary.status, Status::Infeasible);
  EXPECT_FALSE(r.summary.message.empty());
}

/// Planted V = W H with sparse rows of W on the simplex (at most two materials a
/// texel) and non-negative H.
struct Planted {
  MatrixXd W, H, V;
};
Planted planted(Eigen::Index m, Eigen::Index n, int K, unsigned seed) {
  Planted p;
  p.W = MatrixXd::Zero(m, K);
  const MatrixXd u = test::uniform(m, 2, seed);
  for (Eigen::Index i = 0; i < m; ++i) {
    const int a = int(i % K);
    if (i < m / 2) {
      p.W(i, a) = 1.0;  // pure
    } else {
      const int b = int((i / K) % (K - 1) + 1 + a) % K;
      p.W(i, a) = 0.3 + 0.4 * u(i, 0);
      p.W(i, b) = 1.0 - p.W(i, a);
    }
  }
  p.H = test::uniform(K, n, seed + 1);
  p.H = (p.H.array() < 0.25).select(0.0, p.H);
  p.V = p.W * p.H;
  return p;
}

TEST(Acls, RecoversPlantedSparseFactorsWithMissingEntries) {
  const unsigned seed = test::test_seed();
  const Planted p = planted(240, 60, 4, seed);
  MatrixXd C = (test::uniform(240, 60, seed + 2).array() < 0.3).select(0.0, MatrixXd::Ones(240, 60));
  MatrixXd V = p.V;
  V = (C.array() == 0).select(123.0, V);  // missing entries hold garbage that must not matter
  AclsOptions o;
  o.rank = 4;
  o.w.sum = SumConstraint::Equal;
  o.confidence = C;
  o.restarts = 3;
  o.stop.max_iterations = 500;
  o.stop.tolerance = 1e-13;
  const Factorization f = acls(V, o);
  const MatrixXd R = C.array() * (p.V - f.W * f.H).array();
  EXPECT_LT(R.norm() / (C.array() * p.V.array()).matrix().norm(), 1e-6) << "seed " << seed;
  EXPECT_LT(matched_weight_error(f.W, p.W), 1e-5) << "seed " << seed;
  // The missing entries are predicted too: the model is exact.
  const MatrixXd missing = (1.0 - C.array()) * (p.V - f.W * f.H).array();
  EXPECT_LT(missing.norm() / p.V.norm(), 1e-5) << "seed " << seed;
}

TEST(Acls, Float32DataGiveTheDoubleResult) {
  // float32 data are read as stored and every sum is double: the result is ACLS of the double
  // copy of the same values, up to the order of sums. Covered: k-means and random starts, the
  // skinny products (rank <= 32) and the blocked wide ones (rank 34, more than one block of
  // 4096 rows), a confidence matrix, and the NNDSVD start on non-negative data.
  const unsigned seed = test::test_seed();
  const Planted p = planted(150, 40, 4, seed);
  const Eigen::MatrixXf V32 = (p.V + 0.05 * test::uniform(150, 40, seed + 3)).cast<float>();
  const MatrixXd V64 = V32.cast<double>();
  const Eigen::MatrixXf tall32 = test::uniform(4200, 36, seed + 5).cast<float>();
  for (int variant = 0; variant < 4; ++variant) {
    AclsOptions o;
    o.rank = variant == 3 ? 34 : 4;
    o.w.sum = variant == 3 ? SumConstraint::None : SumConstraint::AtMost;
    o.init = variant == 1 ? AclsInit::Random : variant == 2 ? AclsInit::Nndsvd : AclsInit::KMeans;
    if (variant == 1) o.confidence = MatrixXd(0.2 + test::uniform(150, 40, seed + 4).array());
    o.stop.max_iterations = variant == 3 ? 2 : 30;
    o.stop.tolerance = 0;
    const Eigen::MatrixXf& X32 = variant == 3 ? tall32 : V32;
    const MatrixXd X64 = X32.cast<double>();
    const Factorization d = acls(X64, o), f = acls(X32, o);
    const double tol = variant == 2 ? 1e-6 : 1e-9;  // NNDSVD's SVD runs on an operator for float32
    EXPECT_NEAR(f.history.back().relative_error, d.history.back().relative_error,
                tol * d.history.back().relative_error) << "variant " << variant;
    EXPECT_LT((f.W * f.H - d.W * d.H).norm(), tol * (d.W * d.H).norm()) << "variant " << variant;
  }
  Eigen::MatrixXf bad = V32;
  bad(7, 3) = std::numeric_limits<float>::infinity();
  AclsOptions o;
  o.rank = 3;
  try {
    acls(bad, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("entry (7, 3) is inf"), std::string::npos) << e.what();
  }
}

TEST(Acls, ObjectiveNeverIncreases) {
  const unsigned seed = test::test_seed();
  const Planted p = planted(150, 40, 5, seed);
  const MatrixXd V = p.V + 0.05 * test::uniform(150, 40, seed + 3);
  const MatrixXd C = 0.2 + test::uniform(150, 40, seed + 4).array();
  for (int variant = 0; variant < 3; ++variant) {
    AclsOptions o;
    o.rank = 5;
    o.init = variant == 2 ? AclsInit::Random : AclsInit::Nndsvd;
    o.sparsity = variant == 0 ? 0.0 : 0.05;  // L1 under sum <= 1
    o.w.sum = SumConstraint::AtMost;
    o.h.upper = variant == 1 ? 0.9 : std::numeric_limits<double>::infinity();
    if (variant > 0) o.confidence = C;
    o.stop.max_iterations = 60;
    o.stop.tolerance = 0;
    const Factorization f = acls(V, o);
    ASSERT_GE(f.history.size(), 2u);
    for (std::size_t i = 1; i < f.history.size(); ++i)
      EXPECT_LE(f.history[i].objective, f.history[i - 1].objective * (1 + 1e-12))
          << "variant " << variant << " iteration " << f.history[i].iteration;
  }
}

TEST(Acls, ConstraintsHoldInTheOutput) {
  const unsigned seed = test::test_seed();
  const Planted p = planted(120, 3 * 12, 3, seed);
  // Columns as 12 lights x 1 view x 3 channels on a spiral: energy groups per channel.
  Eigen::Matrix3Xd lights(3, 12), views(3, 1);
  for (int l = 0; l < 12; ++l) {
    const double t = 0.1 + 1.1 * l / 11.0, ph = 2.4 * l;
    lights.col(l) << std::sin(t) * std::cos(ph), std::sin(t) * std::sin(ph), std::cos(t);
  }
  views.col(0) = Eigen::Vector3d::UnitZ();
  AclsOptions o;
  o.rank = 3;
  o.w.sum = SumConstraint::Equal;
  o.w.upper = 0.95;
  o.w.fixed = {{2, 0.05}};
  o.sparsity = 0.01;
  o.sparsity_form = SparsityForm::PairwiseProducts;
  o.energy = svbrdf_energy_groups(lights, views);
  o.energy->bound = 0.3;  // binding: forces H down
  o.stop.max_iterations = 80;
  const Factorization f = acls(p.V * 4.0, o);
  EXPECT_GE(f.W.minCoeff(), -1e-12);
  EXPECT_LE(f.W.maxCoeff(), 0.95 + 1e-9);
  EXPECT_LT((f.W.rowwise().sum().array() - 1.0).abs().maxCoeff(), 1e-9);
  EXPECT_LT((f.W.col(2).array() - 0.05).abs().maxCoeff(), 1e-9);
  EXPECT_GE(f.H.minCoeff(), 0.0);
  double worst = 0;
  for (const auto& g : o.energy->groups)
    for (Eigen::Index k = 0; k < 3; ++k) {
      double e = 0;
      for (Eigen::Index j : g) e += f.H(k, j) * o.energy->weights(j);
      worst = std::max(worst, e);
    }
  EXPECT_LE(worst, 0.3 + 1e-9);
  EXPECT_GT(worst, 0.3 - 1e-3);  // it binds
}

TEST(Acls, InfeasibleConstraintsAreReported) {
  const Planted p = planted(30, 10, 3, 1);
  AclsOptions o;
  o.rank = 3;
  o.w.sum = SumConstraint::Equal;
  o.w.upper = 0.2;  // 3 x 0.2 < 1
  try {
    acls(p.V, o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("infeasible"), std::string::npos) << e.what();
  }
}

TEST(Acls, RejectsBadOptions) {
  const Planted p = planted(30, 10, 3, 1);
  AclsOptions o;
  o.rank = 11;
  EXPECT_THROW(acls(p.V, o), InputError);  // rank > min(m, n)
  o.rank = 3;
  o.confidence = MatrixXd::Ones(5, 5);
  EXPECT_THROW(acls(p.V, o), InputError);  // wrong shape
  o.confidence = -MatrixXd::Ones(30, 10);
  EXPECT_THROW(acls(p.V, o), InputError);  // negative
  o.confidence.reset();
  MatrixXd bad = p.V;
  bad(3, 4) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(acls(bad, o), InputError);
}

TEST(Acls, UnobservedRowsGetTheMinimumNormFeasibleWeights) {
  const Planted p = planted(60, 20, 3, 5);
  MatrixXd C = MatrixXd::Ones(60, 20);
  C.row(7).setZero();
  AclsOptions o;
  o.rank = 3;
  o.w.sum = SumConstraint::Equal;
  o.confidence = C;
  o.init = AclsInit::Random;
  const Factorization f = acls(p.V, o);
  ASSERT_TRUE(f.W.allFinite() && f.H.allFinite());
  EXPECT_LT((f.W.row(7).array() - 1.0 / 3).abs().maxCoeff(), 1e-12);
  EXPECT_NE(f.summary.message.find("no observed entry"), std::string::npos) << f.summary.message;
}

TEST(Acls, PairwiseSparsityIsolatesMaterialsBetterThanNone) {
  // Mixed texels pulled toward pure ones: with sparsity, a row's weights concentrate.
  const unsigned seed = test::test_seed();
  const Planted p = planted(200, 50, 4, seed);
  const MatrixXd V = p.V + 0.01 * test::gaussian(200, 50, seed + 9);
  auto mixing = [&](double lambda) {
    AclsOptions o;
    o.rank = 4;
    o.w.sum = SumConstraint::Equal;
    o.sparsity = lambda;
    o.sparsity_form = SparsityForm::PairwiseProducts;
    const Factorization f = acls(V, o);
    return (f.W.rowwise().sum().array().square() - f.W.rowwise().squaredNorm().array()).sum();
  };
  EXPECT_LT(mixing(0.5), mixing(0.0));
}

}  // namespace
}  // namespace aptk
