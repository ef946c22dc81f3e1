// The matrix-free algorithms on every operator: the SVD and PCA of a CSR matrix, an
// H-matrix, a procedural scene and a dataset streamed from HDF5 equal those of the
// dense matrix; the H-matrix and the scene are operators of their own products.
#include <gtest/gtest.h>

#include <Eigen/SVD>

#include "../test_util.h"
#include "aptk/algorithms/hmatrix.h"
#include "aptk/algorithms/svd.h"
#include "aptk/core/h5_matrix_operator.h"
#include "aptk/datasets/symmetric_scene.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;

/// A procedural operator that knows no norm (the SVD then estimates its error).
class Unnormed final : public LinearOperator {
 public:
  explicit Unnormed(const MatrixXd& A) : A_(A) {}
  Eigen::Index rows() const override { return A_.rows(); }
  Eigen::Index cols() const override { return A_.cols(); }
  void apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { Y = A_ * X; }
  void apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { Y = A_.transpose() * X; }
  std::string describe() const override { return "unnormed"; }

 private:
  const MatrixXd& A_;
};

/// A smooth kernel matrix on a grid of points (numerically low rank) and its H-matrix.
MatrixXd kernel_matrix(const Eigen::Matrix2Xd& pts) {
  MatrixXd A(pts.cols(), pts.cols());
  for (Eigen::Index i = 0; i < pts.cols(); ++i)
    for (Eigen::Index j = 0; j < pts.cols(); ++j) A(i, j) = 1.0 / (1.0 + (pts.col(i) - pts.col(j)).squaredNorm() / 9.0);
  return A;
}

Eigen::Matrix2Xd grid_points(int side) {
  Eigen::Matrix2Xd pts(2, side * side);
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) pts.col(y * side + x) << x, y;
  return pts;
}

/// Singular values, the error and (for well-separated spectra) the components agree with
/// the dense reference to `tol`. A spectrum with equal singular values (a kernel on a
/// symmetric grid) fixes only their span, so `components` is false there.
void expect_same_svd(const Factorization& f, const Factorization& ref, double tol, const std::string& what,
                     bool components = true) {
  EXPECT_LT((f.singular_values - ref.singular_values).cwiseAbs().maxCoeff(), tol * ref.singular_values(0)) << what;
  // Signs are fixed the same way, so the components agree up to round-off.
  if (components) {
    EXPECT_LT((f.H - ref.H).norm(), 1e3 * tol * std::sqrt(double(f.H.rows()))) << what;
  }
  EXPECT_NEAR(f.history.back().relative_error, ref.history.back().relative_error, 1e3 * tol) << what;
}

TEST(OperatorSvd, CsrEqualsDense) {
  MatrixXd D = test::uniform(200, 90, 11);
  D = (D.array() > 0.7).select(D, 0.0);
  const SparseOperator S{SparseOperator::Csr(D.sparseView())};
  for (SvdMethod m : {SvdMethod::Exact, SvdMethod::Lanczos, SvdMethod::Randomized}) {
    SvdOptions o;
    o.rank = 4;
    o.method = m;
    o.power_iterations = 8;
    const Factorization ref = truncated_svd(D, o), f = truncated_svd(S, o);
    expect_same_svd(f, ref, 1e-9, std::string(to_string(m)));
    const Factorization p_ref = pca(D, o), p = pca(S, o);
    expect_same_svd(p, p_ref, 1e-9, "pca " + std::string(to_string(m)));
    EXPECT_LT((p.mean - p_ref.mean).norm(), 1e-12 * p_ref.mean.norm());
  }
}

TEST(OperatorSvd, HMatrixIsAnOperatorOfItsProduct) {
  const Eigen::Matrix2Xd pts = grid_points(16);
  const MatrixXd A = kernel_matrix(pts);
  HMatrixOptions ho;
  ho.eps = 1e-10;
  const HMatrix H = HMatrix::from_dense(A, cluster_points(pts, 16), cluster_points(pts, 16), ho);
  const LinearOperator& op = H;
  const MatrixXd X = test::gaussian(A.cols(), 5, 3);
  EXPECT_LT((op.times(X) - A * X).norm(), 1e-9 * (A * X).norm());
  EXPECT_LT((op.transpose_times(X) - A.transpose() * X).norm(), 1e-9 * (A * X).norm());
  EXPECT_NEAR(*op.squared_norm(), A.squaredNorm(), 1e-9 * A.squaredNorm());
  EXPECT_EQ(H.summary().method, "hmatrix-aca+");
  EXPECT_EQ(H.summary().status, Status::Success);
  SvdOptions o;
  o.rank = 6;
  o.method = SvdMethod::Randomized;
  o.power_iterations = 6;
  expect_same_svd(truncated_svd(H, o), truncated_svd(A, o), 1e-8, "randomized", false);
  o.method = SvdMethod::Lanczos;
  expect_same_svd(truncated_svd(H, o), truncated_svd(A, o), 1e-8, "lanczos", false);
}

TEST(OperatorSvd, SymmetricSceneIsItsOwnTranspose) {
  datasets::SymmetricSceneOptions so;
  so.width = so.height = 16;
  const datasets::SymmetricScene scene(so);
  const MatrixXd T = scene.dense();
  const LinearOperator& op = scene;
  const MatrixXd X = test::uniform(T.cols(), 3, 5);
  EXPECT_LT((op.times(X) - T * X).norm(), 1e-12 * (T * X).norm());
  EXPECT_LT((op.transpose_times(X) - T.transpose() * X).norm(), 1e-9 * (T * X).norm());  // T = T^T to kernel_eps
  EXPECT_FALSE(op.squared_norm().has_value());
  SvdOptions o;
  o.rank = 3;
  o.method = SvdMethod::Randomized;
  const Factorization f = truncated_svd(scene, o), ref = truncated_svd(T, o);
  EXPECT_LT((f.singular_values - ref.singular_values).norm(), 1e-6 * ref.singular_values(0));
  // The scene knows no norm: the error is estimated with probes, and says so.
  EXPECT_NE(f.summary.message.find("estimated with 16 Gaussian probes"), std::string::npos) << f.summary.message;
  EXPECT_NEAR(f.history.back().relative_error, ref.history.back().relative_error, 0.35 * ref.history.back().relative_error);
}

TEST(OperatorSvd, AnOperatorWithoutANormGetsAnEstimatedError) {
  const MatrixXd A = test::gaussian(120, 40, 8);
  const Unnormed op(A);
  SvdOptions o;
  o.rank = 10;
  o.method = SvdMethod::Randomized;
  const Factorization f = truncated_svd(op, o), ref = truncated_svd(A, o);
  EXPECT_LT((f.singular_values - ref.singular_values).norm(), 1e-10 * ref.singular_values(0));
  // Hutchinson-style estimates of ||A - A_k|| and ||A|| with 16 probes: within ~35%.
  EXPECT_NEAR(f.history.back().relative_error, ref.history.back().relative_error, 0.35 * ref.history.back().relative_error);
}

TEST(OperatorSvd, AStreamedDatasetEqualsTheInMemoryOne) {
  test::TempDir dir;
  const MatrixXd D = test::gaussian(333, 45, 9) * test::gaussian(45, 45, 10);
  {
    h5::File f = h5::File::create(dir.file("d.h5"));
    f.write_matrix("/X", D);
  }
  H5MatrixOptions ho;
  ho.block_bytes = 40 * 45 * sizeof(double);  // 9 blocks
  const H5MatrixOperator streamed(dir.file("d.h5"), "/X", ho);
  for (bool center : {false, true}) {
    SvdOptions o;
    o.rank = 5;
    o.center = center;
    o.method = SvdMethod::Randomized;
    expect_same_svd(truncated_svd(streamed, o), truncated_svd(D, o), 1e-10, center ? "pca" : "svd");
  }
}

TEST(OperatorSvd, LanczosThatDoesNotConvergeIsAStatusNotAnException) {
  const MatrixXd A = test::gaussian(300, 200, 12);  // a flat spectrum converges slowly
  SvdOptions o;
  o.rank = 20;
  o.method = SvdMethod::Lanczos;
  o.lanczos_max_iterations = 1;
  o.lanczos_tolerance = 1e-15;
  const Factorization f = truncated_svd(A, o);
  EXPECT_EQ(f.summary.status, Status::NumericalIssue);
  EXPECT_NE(f.summary.message.find("SvdOptions::lanczos_max_iterations"), std::string::npos) << f.summary.message;
  EXPECT_EQ(f.W.cols(), 20);
}

}  // namespace
}  // namespace aptk
