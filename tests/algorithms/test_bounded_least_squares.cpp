#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include "../test_util.h"
#include "aptk/algorithms/bounded_least_squares.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

/// The exact box-constrained minimizer of a small problem: every assignment of the
/// entries to lower, upper or free, the free ones solved exactly, the best feasible kept.
VectorXd brute_force(const MatrixXd& A, const VectorXd& b, double lo, double hi) {
  const Eigen::Index n = A.cols();
  int combos = 1;
  for (Eigen::Index i = 0; i < n; ++i) combos *= 3;
  double best = std::numeric_limits<double>::infinity();
  VectorXd best_x;
  for (int c = 0; c < combos; ++c) {
    VectorXd x = VectorXd::Zero(n);
    std::vector<Eigen::Index> free;
    int code = c;
    for (Eigen::Index i = 0; i < n; ++i, code /= 3) {
      if (code % 3 == 0) x(i) = lo;
      else if (code % 3 == 1) x(i) = hi;
      else free.push_back(i);
    }
    if (!free.empty()) {
      MatrixXd Af(A.rows(), Eigen::Index(free.size()));
      for (std::size_t k = 0; k < free.size(); ++k) Af.col(Eigen::Index(k)) = A.col(free[k]);
      const VectorXd xf = Af.colPivHouseholderQr().solve(b - A * x);
      for (std::size_t k = 0; k < free.size(); ++k) x(free[k]) = xf(Eigen::Index(k));
      if ((x.array() < lo - 1e-12).any() || (x.array() > hi + 1e-12).any()) continue;
    }
    const double f = (A * x - b).squaredNorm();
    if (f < best) {
      best = f;
      best_x = x;
    }
  }
  return best_x;
}

TEST(BoundedLeastSquares, RecoversAnInteriorSolution) {
  const MatrixXd A = test::gaussian(80, 40, 1);
  const VectorXd x_true = (0.2 + 0.6 * test::uniform(40, 1, 2).array()).matrix();
  const DenseOperator<double> op(A);
  const BoundedLeastSquaresResult r = bounded_least_squares(op, A * x_true);
  EXPECT_EQ(r.summary.status, Status::Success) << r.summary.message;
  EXPECT_LT((r.x - x_true).norm() / x_true.norm(), 1e-5);
  EXPECT_LT(r.relative_residual, 1e-5);
  EXPECT_EQ(r.at_lower + r.at_upper, 0);
}

TEST(BoundedLeastSquares, MatchesTheExactMinimizerWhenBoundsAreActive) {
  for (unsigned seed = 0; seed < 5; ++seed) {
    const MatrixXd A = test::gaussian(12, 5, 10 + seed);
    const VectorXd b = 2 * test::gaussian(12, 1, 20 + seed);  // far outside what [0, 1] reaches
    const VectorXd exact = brute_force(A, b, 0, 1);
    const DenseOperator<double> op(A);
    BoundedLeastSquaresOptions o;
    o.tolerance = 1e-10;
    o.max_iterations = 5000;
    const BoundedLeastSquaresResult r = bounded_least_squares(op, b, o);
    EXPECT_EQ(r.summary.status, Status::Success) << r.summary.message;
    EXPECT_LT((r.x - exact).lpNorm<Eigen::Infinity>(), 1e-6) << "seed " << seed;
    EXPECT_GE((A * r.x - b).squaredNorm(), (A * exact - b).squaredNorm() - 1e-9);
    EXPECT_TRUE((r.x.array() >= 0).all() && (r.x.array() <= 1).all());
    EXPECT_GT(r.at_lower + r.at_upper, 0) << "the test should exercise the bounds";
  }
}

TEST(BoundedLeastSquares, ObjectiveStaysBelowItsStartAndKktHolds) {
  const MatrixXd A = test::uniform(200, 150, 3);  // non-negative, ill-conditioned, like a transport
  const VectorXd b = test::uniform(200, 1, 4);
  const DenseOperator<double> op(A);
  BoundedLeastSquaresOptions o;
  o.max_iterations = 3000;
  o.tolerance = 1e-9;
  const BoundedLeastSquaresResult r = bounded_least_squares(op, b, o);
  ASSERT_TRUE(r.summary.usable()) << r.summary.message;
  // Non-monotone, but never above the start and far below it at the end.
  for (double f : r.objective) EXPECT_LE(f, r.objective.front() * (1 + 1e-12));
  EXPECT_LT(r.objective.back(), 0.5 * r.objective.front());
  // First-order optimality: the gradient pushes every bound entry outward, vanishes inside.
  const VectorXd g = A.transpose() * (A * r.x - b);
  const double scale = (A.transpose() * b).lpNorm<Eigen::Infinity>();
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    if (r.x(i) <= 0) EXPECT_GT(g(i), -1e-6 * scale) << i;
    else if (r.x(i) >= 1) EXPECT_LT(g(i), 1e-6 * scale) << i;
    else EXPECT_LT(std::fabs(g(i)), 1e-6 * scale) << i;
  }
}

TEST(BoundedLeastSquares, RegularizedUnboundedIsTheRidgeSolution) {
  const MatrixXd A = test::gaussian(30, 20, 5);
  const VectorXd b = test::gaussian(30, 1, 6);
  const DenseOperator<double> op(A);
  BoundedLeastSquaresOptions o;
  o.lower = -std::numeric_limits<double>::infinity();
  o.upper = std::numeric_limits<double>::infinity();
  o.regularization = 0.1;
  o.tolerance = 1e-10;
  o.max_iterations = 5000;
  const BoundedLeastSquaresResult r = bounded_least_squares(op, b, o);
  const double lambda = 0.1 * A.squaredNorm() / double(A.cols());
  const VectorXd ridge =
      (A.transpose() * A + lambda * MatrixXd::Identity(20, 20)).ldlt().solve(A.transpose() * b);
  EXPECT_LT((r.x - ridge).norm() / ridge.norm(), 1e-7);
}

TEST(BoundedLeastSquares, RejectsBadInput) {
  const MatrixXd A = test::gaussian(5, 4, 7);
  const DenseOperator<double> op(A);
  EXPECT_THROW(bounded_least_squares(op, VectorXd::Ones(4)), InputError);
  BoundedLeastSquaresOptions o;
  o.lower = 1;
  o.upper = 0;
  EXPECT_THROW(bounded_least_squares(op, VectorXd::Ones(5), o), InputError);
  VectorXd nan = VectorXd::Ones(5);
  nan(2) = std::nan("");
  EXPECT_THROW(bounded_least_squares(op, nan), InputError);
  EXPECT_THROW(bounded_least_squares(op, VectorXd::Ones(5), {}, VectorXd::Ones(3)), InputError);
}

}  // namespace
}  // namespace aptk
