#include <gtest/gtest.h>

#include <Eigen/QR>
#include <cmath>

#include "../test_util.h"
#include "aptk/algorithms/hmatrix.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

BlockAccess access_of(const MatrixXd& A) {
  BlockAccess b;
  b.rows = A.rows();
  b.cols = A.cols();
  b.row = [&A](Eigen::Index i, VectorXd& r) { r = A.row(i).transpose(); };
  b.column = [&A](Eigen::Index j, VectorXd& c) { c = A.col(j); };
  return b;
}

TEST(LowRank, AcaRecoversExactlyLowRankBlocks) {
  const MatrixXd A = test::gaussian(120, 5, 1) * test::gaussian(5, 90, 2);
  for (int variant = 0; variant < 2; ++variant) {
    const LowRank lr = variant == 0 ? aca(access_of(A), 1e-12) : aca_plus(access_of(A), 1e-12);
    EXPECT_EQ(lr.rank(), 5) << variant;
    EXPECT_LT((lr.dense() - A).norm() / A.norm(), 1e-12) << variant;
  }
  const LowRank s = svd_truncate(A, 1e-12);
  EXPECT_EQ(s.rank(), 5);
}

TEST(LowRank, RecompressionHalvesDuplicatedFactors) {
  const MatrixXd U = test::gaussian(60, 4, 3), V = test::gaussian(50, 4, 4);
  LowRank twice{MatrixXd(60, 8), MatrixXd(50, 8)};
  twice.U << U, U;
  twice.V << V, V;
  const LowRank r = recompress(twice, 1e-12);
  EXPECT_EQ(r.rank(), 4);
  EXPECT_LT((r.dense() - 2 * U * V.transpose()).norm() / (2 * U * V.transpose()).norm(), 1e-12);
}

struct Case {
  Kernel kernel;
  double h;
  double eps;
};

class KernelCompression : public ::testing::TestWithParam<Case> {};

TEST_P(KernelCompression, ErrorBelowEpsAndProductsMatchDense) {
  const Case c = GetParam();
  const MatrixXd pts = unit_grid(40);  // 1600 points
  const KernelOracle K(pts, pts, c.kernel, c.h);
  HMatrixOptions o;
  o.eps = c.eps;
  const HMatrix H = HMatrix::from_oracle(K, cluster_points(pts, 32), cluster_points(pts, 32), o);
  MatrixXd A(pts.cols(), pts.cols());
  for (Eigen::Index j = 0; j < A.cols(); ++j)
    for (Eigen::Index i = 0; i < A.rows(); ++i) A(i, j) = K.entry(i, j);
  const ErrorEstimate e = H.error_against(A);
  EXPECT_LT(e.relative_frobenius, c.eps) << to_string(c.kernel) << " eps " << c.eps;
  EXPECT_LT(H.storage(), std::size_t(A.size()) / 2);
  const MatrixXd D = H.to_dense();
  const MatrixXd X = test::gaussian(A.cols(), 3, 5);
  EXPECT_LT((H.apply(X) - D * X).norm() / (D * X).norm(), 1e-13);
  EXPECT_LT((H.apply_transpose(X) - D.transpose() * X).norm() / (D.transpose() * X).norm(), 1e-13);
  EXPECT_LT((H.apply(X) - A * X).norm() / (A * X).norm(), 2 * c.eps);
  EXPECT_NEAR(H.entry(17, 1234), A(17, 1234), 2 * c.eps * A.cwiseAbs().maxCoeff());
  EXPECT_LT((H.row(77) - A.row(77).transpose()).norm(), 2 * c.eps * A.norm());
  EXPECT_NEAR(H.frobenius_norm(), D.norm(), 1e-10 * D.norm());
}

INSTANTIATE_TEST_SUITE_P(Kernels, KernelCompression,
                         ::testing::Values(Case{Kernel::Cauchy, 0.05, 1e-4}, Case{Kernel::Cauchy, 0.05, 1e-6},
                                           Case{Kernel::Exponential, 0.1, 1e-4}, Case{Kernel::Exponential, 0.1, 1e-6},
                                           Case{Kernel::Gaussian, 0.2, 1e-6}));

// recompress_update reuses a recompressed block's bases for an update that lies partly in
// them (as H-arithmetic's updates of one block do): the result equals recompressing the joint
// factors, stays in recompress's form (U's columns orthogonal, V's orthonormal), and a chain
// of updates stays within its accumulated tolerance of the exact sum. Both core truncations
// are covered: the SVD below eps 1e-5, the Gram matrix's eigenvectors above.
TEST(LowRank, UpdatesReuseTheBlocksBasesAndMatchTheJointRecompression) {
  const Eigen::Index m = 300, n = 200;
  for (double eps : {1e-12, 1e-4}) {
    // A block of planted singular values 2^-i and an update: half in its span, half outside.
    const MatrixXd Qu = test::gaussian(m, 40, 5).householderQr().householderQ() * MatrixXd::Identity(m, 40);
    const MatrixXd Qv = test::gaussian(n, 40, 6).householderQr().householderQ() * MatrixXd::Identity(n, 40);
    VectorXd sigma(12);
    for (int i = 0; i < 12; ++i) sigma(i) = std::pow(0.5, i);
    LowRank a = recompress(LowRank{Qu.leftCols(12) * sigma.asDiagonal(), Qv.leftCols(12)}, eps);
    MatrixXd exact = a.dense();
    const MatrixXd U2 = Qu.leftCols(20) * test::gaussian(20, 6, 7), V2 = Qv.leftCols(20) * test::gaussian(20, 6, 8);
    const LowRank up = recompress_update(a, U2, V2, -0.3, eps);
    LowRank joint{MatrixXd(m, a.rank() + 6), MatrixXd(n, a.rank() + 6)};
    joint.U << a.U, -0.3 * U2;
    joint.V << a.V, V2;
    const LowRank ref = recompress(joint, eps);
    exact += -0.3 * U2 * V2.transpose();
    EXPECT_EQ(up.rank(), ref.rank()) << eps;
    EXPECT_LT((up.dense() - ref.dense()).norm(), 1e-12 * exact.norm() + 2 * eps * exact.norm()) << eps;
    EXPECT_LE((up.dense() - exact).norm(), eps * exact.norm() * (1 + 1e-6) + 1e-13 * exact.norm()) << eps;
    const MatrixXd gu = up.U.transpose() * up.U;
    EXPECT_LT((gu - MatrixXd(gu.diagonal().asDiagonal())).norm(), 1e-10 * gu.norm()) << eps;
    EXPECT_LT((up.V.transpose() * up.V - MatrixXd::Identity(up.rank(), up.rank())).norm(), 1e-5) << eps;
    // A chain of ten updates: each truncation adds at most eps of the current sum.
    LowRank c = up;
    double budget = eps * exact.norm();
    for (int t = 0; t < 10; ++t) {
      const MatrixXd Ut = Qu.leftCols(30) * test::gaussian(30, 4, 20 + t), Vt = Qv.leftCols(30) * test::gaussian(30, 4, 40 + t);
      c = recompress_update(c, Ut, Vt, 0.1, eps);
      exact += 0.1 * Ut * Vt.transpose();
      budget += eps * exact.norm() * (1 + 1e-6);
    }
    EXPECT_LE((c.dense() - exact).norm(), budget + 1e-12 * exact.norm()) << eps;
    // Short factors (the bases and the update do not fit beside each other): the joint path.
    const LowRank small = recompress(LowRank{test::gaussian(10, 6, 60), test::gaussian(8, 6, 61)}, 1e-12);
    const MatrixXd Us = test::gaussian(10, 5, 62), Vs = test::gaussian(8, 5, 63);
    const LowRank s2 = recompress_update(small, Us, Vs, 1.0, 1e-12);
    EXPECT_LT((s2.dense() - small.dense() - Us * Vs.transpose()).norm(), 1e-11 * s2.dense().norm());
  }
}

TEST(HMatrix, EveryLowRankMethodAndWeakAdmissibility) {
  const MatrixXd pts = unit_grid(24);
  const KernelOracle K(pts, pts, Kernel::Cauchy, 0.1);
  MatrixXd A(pts.cols(), pts.cols());
  for (Eigen::Index j = 0; j < A.cols(); ++j)
    for (Eigen::Index i = 0; i < A.rows(); ++i) A(i, j) = K.entry(i, j);
  for (LowRankMethod m : {LowRankMethod::AcaPlus, LowRankMethod::Aca, LowRankMethod::Svd, LowRankMethod::Randomized})
    for (Admissibility adm : {Admissibility::Standard, Admissibility::Weak}) {
      HMatrixOptions o;
      o.eps = 1e-5;
      o.method = m;
      o.admissibility = adm;
      const HMatrix H = HMatrix::from_dense(A, cluster_points(pts, 16), cluster_points(pts, 16), o);
      EXPECT_LT(H.error_against(A).relative_frobenius, 1e-5) << to_string(m) << " " << to_string(adm);
    }
}

TEST(HMatrix, StorageGrowsLikeNLogN) {
  std::vector<double> n, storage;
  for (int side : {32, 64, 128}) {  // n = 1024 .. 16384
    const MatrixXd pts = unit_grid(side);
    const KernelOracle K(pts, pts, Kernel::Cauchy, 0.05);
    HMatrixOptions o;
    o.eps = 1e-4;
    const HMatrix H = HMatrix::from_oracle(K, cluster_points(pts, 32), cluster_points(pts, 32), o);
    n.push_back(double(pts.cols()));
    storage.push_back(double(H.storage()));
    EXPECT_LT(H.error_against(K.as_entries(), 20000, 1).relative_frobenius, 1e-4) << side;
  }
  // Growth exponent over 1024..16384: n log n gives 1.12, n log^2 n 1.24, n^2 2.
  const double slope = std::log(storage[2] / storage[0]) / std::log(n[2] / n[0]);
  EXPECT_LT(slope, 1.25) << "storage " << storage[0] << " " << storage[1] << " " << storage[2];
  for (std::size_t i = 0; i < 3; ++i) EXPECT_LT(storage[i], 0.5 * n[i] * n[i]);
}

TEST(HMatrix, CoarseningSavesStorageWithinEps) {
  const MatrixXd pts = unit_grid(40);
  const KernelOracle K(pts, pts, Kernel::Exponential, 0.2);
  HMatrixOptions o;
  o.eps = 1e-4;
  o.coarsen = false;
  const HMatrix fine = HMatrix::from_oracle(K, cluster_points(pts, 16), cluster_points(pts, 16), o);
  o.coarsen = true;
  const HMatrix coarse = HMatrix::from_oracle(K, cluster_points(pts, 16), cluster_points(pts, 16), o);
  EXPECT_LT(coarse.storage(), fine.storage());
  EXPECT_LT(coarse.blocks().size(), fine.blocks().size());
  EXPECT_LT(coarse.error_against(K.as_entries(), 20000, 2).relative_frobenius, 1e-4);
}

TEST(HMatrix, ProductsDoNotDependOnTheThreadCount) {
  const MatrixXd pts = unit_grid(32);
  const KernelOracle K(pts, pts, Kernel::Cauchy, 0.05);
  HMatrixOptions o;
  o.threads = 1;
  const HMatrix H1 = HMatrix::from_oracle(K, cluster_points(pts, 32), cluster_points(pts, 32), o);
  o.threads = 2;
  const HMatrix H2 = HMatrix::from_oracle(K, cluster_points(pts, 32), cluster_points(pts, 32), o);
  const VectorXd x = test::gaussian(pts.cols(), 1, 9);
  EXPECT_EQ((H1.apply(x) - H2.apply(x)).norm(), 0.0);
}

TEST(HMatrix, RectangularTreesAndLowRankUpdates) {
  const MatrixXd a = unit_grid(20), b = unit_grid(14).array() * 0.7 + 0.3;
  const KernelOracle K(a, b, Kernel::Gaussian, 0.3);
  HMatrix H = HMatrix::from_oracle(K, cluster_points(a, 16), cluster_points(b, 16), HMatrixOptions{});
  MatrixXd D = H.to_dense();
  const MatrixXd U = test::gaussian(a.cols(), 2, 3), V = test::gaussian(b.cols(), 2, 4);
  H.add_low_rank(U, V, 1e-12);
  const MatrixXd updated = D + U * V.transpose();
  EXPECT_LT((H.to_dense() - updated).norm() / D.norm(), 1e-10);
  // Products follow the new ranks (their buffer layout changes with them).
  const MatrixXd X = test::gaussian(b.cols(), 3, 5), Y = test::gaussian(a.cols(), 1, 6);
  EXPECT_LT((H.apply(X) - updated * X).norm() / (updated * X).norm(), 1e-10);
  EXPECT_LT((H.apply_transpose(VectorXd(Y)) - updated.transpose() * Y).norm() / (updated.transpose() * Y).norm(), 1e-10);
}

TEST(HMatrix, AnOracleThatThrowsIsAnErrorNotATermination) {
  const MatrixXd p = unit_grid(24);
  const EntryOracle bad(p.cols(), p.cols(), [&](Eigen::Index i, Eigen::Index j) -> double {
    if (i == 300 && j == 300) throw InputError("entry (300, 300) is unreadable");
    return 1.0 / (1.0 + (p.col(i) - p.col(j)).squaredNorm());
  });
  EXPECT_THROW(HMatrix::from_oracle(bad, cluster_points(p, 16), cluster_points(p, 16), {}), InputError);
}

TEST(HMatrix, FileRoundTripAndCorruption) {
  test::TempDir dir;
  const MatrixXd pts = unit_grid(20);
  const KernelOracle K(pts, pts, Kernel::Cauchy, 0.05);
  const HMatrix H = HMatrix::from_oracle(K, cluster_points(pts, 16), cluster_points(pts, 16), HMatrixOptions{});
  {
    h5::File f = h5::File::create(dir.file("h.h5"));
    write_hmatrix(f, H);
  }
  const HMatrix R = read_hmatrix(h5::File::open(dir.file("h.h5")));
  const VectorXd x = test::gaussian(pts.cols(), 1, 1);
  EXPECT_EQ((R.apply(x) - H.apply(x)).norm(), 0.0);
  EXPECT_EQ(R.stats().storage, H.stats().storage);
  {  // a block pointing past the data
    h5::File f = h5::File::open(dir.file("h.h5"), h5::File::Mode::ReadWrite);
    Tensor<std::int64_t> off = f.read<std::int64_t>("/offsets");
    off[0] = 1 << 30;
    f.write("/offsets", off);
  }
  try {
    read_hmatrix(h5::File::open(dir.file("h.h5")));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/data"), std::string::npos) << e.what();
  }
}

TEST(HMatrix, BadOptions) {
  const MatrixXd pts = unit_grid(8);
  const KernelOracle K(pts, pts, Kernel::Cauchy, 0.05);
  for (double eps : {0.0, 1.0, -1e-3}) {
    HMatrixOptions o;
    o.eps = eps;
    EXPECT_THROW(HMatrix::from_oracle(K, cluster_points(pts, 8), cluster_points(pts, 8), o), InputError);
  }
  HMatrixOptions o;
  o.eta = 0;
  EXPECT_THROW(HMatrix::from_oracle(K, cluster_points(pts, 8), cluster_points(pts, 8), o), InputError);
  EXPECT_THROW(cluster_points(pts, 0), InputError);
  EXPECT_THROW(HMatrix::from_oracle(K, cluster_points(pts, 8), cluster_points(unit_grid(5), 8), HMatrixOptions{}),
               InputError);
}

}  // namespace
}  // namespace aptk
