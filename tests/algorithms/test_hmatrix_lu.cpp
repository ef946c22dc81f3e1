#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/LU>

#include "../test_util.h"
#include "aptk/algorithms/hmatrix.h"
#include "aptk/algorithms/krylov.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

struct Problem {
  MatrixXd points;
  MatrixXd dense;  // the kernel matrix, for reference solves
  HMatrix H;
};

/// A kernel matrix on a 24 x 24 grid (576 points, leaf 16, so the block tree has 5 levels).
Problem kernel_problem(Kernel k, double h, double eps) {
  Problem p;
  p.points = unit_grid(24);
  const KernelOracle K(p.points, p.points, k, h);
  p.dense.resize(p.points.cols(), p.points.cols());
  for (Eigen::Index j = 0; j < p.dense.cols(); ++j)
    for (Eigen::Index i = 0; i < p.dense.rows(); ++i) p.dense(i, j) = K.entry(i, j);
  HMatrixOptions o;
  o.eps = eps;
  p.H = HMatrix::from_oracle(K, cluster_points(p.points, 16), cluster_points(p.points, 16), o);
  return p;
}

double log_abs_det(const MatrixXd& A) {
  const Eigen::PartialPivLU<MatrixXd> lu(A);
  return lu.matrixLU().diagonal().array().abs().log().sum();
}

TEST(HLu, SolvesAndLogDeterminantsMatchDenseOnShiftedKernels) {
  for (HFactorization kind : {HFactorization::Lu, HFactorization::Cholesky}) {
    const Problem p = kernel_problem(Kernel::Exponential, 0.1, 1e-10);
    HLuOptions o;
    o.kind = kind;
    o.eps = 1e-10;
    o.shift = 0.05;
    const HLu f = HLu::factorize(p.H, o);
    ASSERT_EQ(f.summary().status, Status::Success) << f.summary().message;
    const MatrixXd A = p.dense + 0.05 * MatrixXd::Identity(p.dense.rows(), p.dense.cols());
    const MatrixXd B = test::gaussian(A.rows(), 2, 1);
    const MatrixXd X = f.solve(B), X_dense = A.partialPivLu().solve(B);
    EXPECT_LT((X - X_dense).norm() / X_dense.norm(), 1e-7) << f.summary().method;
    EXPECT_LT((A * X - B).norm() / B.norm(), 1e-8) << f.summary().method;
    EXPECT_NEAR(f.log_abs_determinant(), log_abs_det(A), 1e-7 * std::fabs(log_abs_det(A))) << f.summary().method;
    EXPECT_EQ(f.determinant_sign(), 1);
  }
}

TEST(HLu, ErrorFollowsTheTruncationTolerance) {
  const Problem p = kernel_problem(Kernel::Cauchy, 0.05, 1e-8);
  const MatrixXd A = p.dense + 0.1 * MatrixXd::Identity(p.dense.rows(), p.dense.cols());
  const VectorXd b = test::gaussian(A.rows(), 1, 2);
  const VectorXd x_dense = A.partialPivLu().solve(b);
  double previous = 1;
  std::size_t previous_storage = 0;
  for (double eps : {1e-2, 1e-4, 1e-6, 1e-8}) {
    HLuOptions o;
    o.eps = eps;
    o.shift = 0.1;
    const HLu f = HLu::factorize(p.H, o);
    ASSERT_TRUE(f.summary().usable()) << f.summary().message;
    const double err = (f.solve(b).col(0) - x_dense).norm() / x_dense.norm();
    EXPECT_LT(err, 100 * eps) << "eps " << eps;  // amplified by cond(A) at most modestly
    EXPECT_LT(err, previous) << "eps " << eps;
    EXPECT_GE(f.storage(), previous_storage) << "tighter tolerance, more storage";
    previous = err;
    previous_storage = f.storage();
  }
}

TEST(HLu, NonSymmetricMatricesByLu) {
  // A diagonally dominant, non-symmetric matrix: kernel times (1 + 0.5 (x_i - y_j)), plus 2 I.
  const MatrixXd pts = unit_grid(20);
  const KernelOracle K(pts, pts, Kernel::Cauchy, 0.1);
  const EntryOracle E(pts.cols(), pts.cols(), [&](Eigen::Index i, Eigen::Index j) {
    return K.entry(i, j) * (1 + 0.5 * (pts(0, i) - pts(1, j))) + (i == j ? 2.0 : 0.0);
  });
  MatrixXd A(pts.cols(), pts.cols());
  for (Eigen::Index j = 0; j < A.cols(); ++j)
    for (Eigen::Index i = 0; i < A.rows(); ++i) A(i, j) = E.entry(i, j);
  ASSERT_GT((A - A.transpose()).norm(), 0.03 * A.norm());
  HMatrixOptions ho;
  ho.eps = 1e-10;
  const HMatrix H = HMatrix::from_oracle(E, cluster_points(pts, 16), cluster_points(pts, 16), ho);
  HLuOptions o;
  o.eps = 1e-10;
  const HLu f = HLu::factorize(H, o);
  ASSERT_EQ(f.summary().status, Status::Success) << f.summary().message;
  const VectorXd b = test::gaussian(A.rows(), 1, 3);
  EXPECT_LT((A * f.solve(b).col(0) - b).norm() / b.norm(), 1e-8);
  const Eigen::PartialPivLU<MatrixXd> lu(A);
  const int sign = lu.permutationP().determinant() * ((lu.matrixLU().diagonal().array() < 0).count() % 2 ? -1 : 1);
  EXPECT_NEAR(f.log_abs_determinant(), log_abs_det(A), 1e-8 * std::fabs(log_abs_det(A)));
  EXPECT_EQ(f.determinant_sign(), sign);
}

TEST(HLu, LooseFactorsPreconditionGmres) {
  const Problem p = kernel_problem(Kernel::Exponential, 0.1, 1e-8);
  const ShiftedOperator A(p.H, 0.01);  // ill-conditioned: plain GMRES needs many iterations
  const VectorXd b = test::gaussian(p.H.rows(), 1, 4);
  GmresOptions go;
  go.tolerance = 1e-8;
  go.max_iterations = 2000;
  const GmresResult plain = gmres(A, b, go);
  HLuOptions o;
  o.eps = 1e-2;
  o.shift = 0.01;
  const HLu f = HLu::factorize(p.H, o);
  ASSERT_TRUE(f.summary().usable()) << f.summary().message;
  const GmresResult pre = gmres(A, b, go, [&](const VectorXd& v) { return VectorXd(f.solve(v).col(0)); });
  ASSERT_EQ(pre.summary.status, Status::Success) << pre.summary.message;
  EXPECT_LT(pre.relative_residual, 1e-8);
  EXPECT_LE(pre.summary.iterations, 15);
  EXPECT_GT(plain.summary.iterations, 4 * pre.summary.iterations);
  // GMRES's own residual history never increases (it minimizes over a growing space).
  for (std::size_t i = 1; i < pre.residuals.size(); ++i) EXPECT_LE(pre.residuals[i], pre.residuals[i - 1] * (1 + 1e-12));
  const MatrixXd Ad = p.dense + 0.01 * MatrixXd::Identity(p.dense.rows(), p.dense.cols());
  EXPECT_LT((Ad * pre.x - b).norm() / b.norm(), 1e-6);  // the H-matrix's own error (1e-8) included
}

TEST(HLu, BreakdownIsAStatusAndBadStructureAnError) {
  const Problem p = kernel_problem(Kernel::Exponential, 0.1, 1e-6);
  HLuOptions o;
  o.kind = HFactorization::Cholesky;
  o.shift = -100;  // negative definite
  const HLu f = HLu::factorize(p.H, o);
  EXPECT_EQ(f.summary().status, Status::NumericalIssue);
  EXPECT_THROW(f.solve(VectorXd::Ones(p.H.rows())), InputError);
  const MatrixXd rect = test::uniform(2, 40, 1), other = test::uniform(2, 30, 2);
  const KernelOracle K(rect, other, Kernel::Cauchy, 0.1);
  const HMatrix R = HMatrix::from_oracle(K, cluster_points(rect, 8), cluster_points(other, 8), {});
  EXPECT_THROW(HLu::factorize(R, {}), InputError);
  HLuOptions bad;
  bad.eps = 0;
  EXPECT_THROW(HLu::factorize(p.H, bad), InputError);
  GmresOptions g;
  EXPECT_THROW(gmres(R, VectorXd::Ones(40), g), InputError);
}

}  // namespace
}  // namespace aptk
