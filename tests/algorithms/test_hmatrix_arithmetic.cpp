#include <gtest/gtest.h>

#include <cmath>

#include "aptk/algorithms/hmatrix.h"
#include "aptk/core/error.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;

/// A kernel matrix on a 24 x 24 grid (576 points, leaf 16, five levels of blocks).
HMatrix kernel_hmatrix(Kernel k, double h, double eps, bool coarsen) {
  const MatrixXd points = unit_grid(24);
  const KernelOracle K(points, points, k, h);
  HMatrixOptions o;
  o.eps = eps;
  o.coarsen = coarsen;
  return HMatrix::from_oracle(K, cluster_points(points, 16), cluster_points(points, 16), o);
}

double relative(const MatrixXd& a, const MatrixXd& b) { return (a - b).norm() / b.norm(); }

// C += alpha A where A's blocks are partitioned differently from C's (coarsened against not):
// the error against the dense sum of the two H-matrices is the truncation's, within eps. (A is
// built loosely so that coarsening merges blocks; only its H-matrix form matters here.)
TEST(HArithmetic, SumsOfDifferentlyPartitionedMatricesAreWithinEps) {
  const HMatrix A = kernel_hmatrix(Kernel::Exponential, 0.3, 1e-3, true);
  const HMatrix B = kernel_hmatrix(Kernel::Cauchy, 0.05, 1e-8, false);
  ASSERT_LT(A.blocks().size(), B.blocks().size());
  const MatrixXd exact = A.to_dense() + 0.5 * B.to_dense();
  for (double eps : {1e-4, 1e-8}) {
    HMatrix C = A;
    HArithmeticOptions o;
    o.eps = eps;
    const Summary s = add_scaled(0.5, B, C, o);
    EXPECT_EQ(s.status, Status::Success);
    EXPECT_LT(relative(C.to_dense(), exact), 2 * eps) << eps;
    EXPECT_EQ(C.blocks().size(), A.blocks().size()) << "the sum keeps C's blocks";
  }
}

// A B against the dense product of the two H-matrices: within a few eps, and the error follows
// eps; C -= A B into an existing matrix gives the dense A - A B.
TEST(HArithmetic, ProductsFollowTheTruncationTolerance) {
  const HMatrix A = kernel_hmatrix(Kernel::Exponential, 0.1, 1e-8, true);
  const HMatrix B = kernel_hmatrix(Kernel::Cauchy, 0.05, 1e-8, false);
  const MatrixXd Ad = A.to_dense(), Bd = B.to_dense(), AB = Ad * Bd;
  double previous = 1;
  for (double eps : {1e-3, 1e-5, 1e-8}) {
    HArithmeticOptions o;
    o.eps = eps;
    const HMatrix P = multiply(A, B, o);
    const double e = relative(P.to_dense(), AB);
    EXPECT_LT(e, 10 * eps) << eps;
    EXPECT_LT(e, previous) << eps;
    previous = e;
    EXPECT_LT(double(P.storage()), 2.0 * double(A.storage())) << "the product is stored as compactly as its factor";
  }
  HMatrix C = A;
  HArithmeticOptions o;
  o.eps = 1e-8;
  add_product(-1.0, A, B, C, o);
  EXPECT_LT(relative(C.to_dense(), Ad - AB), 1e-6);
}

TEST(HArithmetic, MismatchedTreesAndBadOptionsAreInputErrors) {
  const HMatrix A = kernel_hmatrix(Kernel::Exponential, 0.1, 1e-6, true);
  const MatrixXd points = unit_grid(24);
  const KernelOracle K(points, points, Kernel::Exponential, 0.1);
  HMatrix other = HMatrix::from_oracle(K, cluster_points(points, 8), cluster_points(points, 8), HMatrixOptions{});
  const MatrixXd before = other.to_dense();
  EXPECT_THROW(add_scaled(1.0, A, other), InputError);
  EXPECT_THROW(add_product(1.0, A, A, other), InputError);
  EXPECT_THROW((void)multiply(A, other), InputError);
  EXPECT_EQ((other.to_dense() - before).norm(), 0.0) << "a refused update leaves the target as it was";
  HMatrix C = A;
  HArithmeticOptions o;
  o.eps = 0;
  EXPECT_THROW(add_scaled(1.0, A, C, o), InputError);
  EXPECT_THROW(add_scaled(std::nan(""), A, C), InputError);
}

}  // namespace
}  // namespace aptk
