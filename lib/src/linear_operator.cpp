#include "aptk/core/linear_operator.h"

#include <algorithm>
#include <type_traits>

#include "aptk/core/error.h"
#include "aptk/core/skinny_products.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;

namespace {
constexpr Index kIdentityBlock = 256;  // columns of the identity per product in to_dense()
constexpr Index kCastBlock = 256;      // float data: rows (columns) converted to double at a time
}  // namespace

void LinearOperator::require_rows(const Eigen::Ref<const MatrixXd>& X, Index expected, const char* what) const {
  if (X.rows() != expected)
    throw InputError(concat(what, ": the operator (", describe(), ") needs ", expected, " rows, the block has ",
                            X.rows()));
}

MatrixXd LinearOperator::to_dense() const {
  MatrixXd A(rows(), cols()), Y;
  for (Index c0 = 0; c0 < cols(); c0 += kIdentityBlock) {
    const Index nc = std::min(kIdentityBlock, cols() - c0);
    MatrixXd E = MatrixXd::Zero(cols(), nc);
    for (Index j = 0; j < nc; ++j) E(c0 + j, j) = 1;
    apply(E, Y);
    A.middleCols(c0, nc) = Y;
  }
  return A;
}

MatrixXd LinearOperator::times(const Eigen::Ref<const MatrixXd>& X) const {
  MatrixXd Y;
  apply(X, Y);
  return Y;
}

MatrixXd LinearOperator::transpose_times(const Eigen::Ref<const MatrixXd>& X) const {
  MatrixXd Y;
  apply_transpose(X, Y);
  return Y;
}

// ---------------------------------------------------------------------------
// Dense

template <class Scalar>
DenseOperator<Scalar>::DenseOperator(const Matrix& A) : A_(A.data(), A.rows(), A.cols()) {}

template <class Scalar>
DenseOperator<Scalar>::DenseOperator(Matrix&& A)
    : owned_(std::make_shared<const Matrix>(std::move(A))), A_(owned_->data(), owned_->rows(), owned_->cols()) {}

template <class Scalar>
void DenseOperator<Scalar>::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols(), "A X");
  if constexpr (std::is_same_v<Scalar, double>) {
    // Thin blocks (the SVD's sketches, NMF's factors) stream A once through the skinny
    // kernels; BLAS GEMM packs the large operand and is slower there.
    if (X.cols() >= 1 && X.cols() <= detail::kSkinnyMaxWidth && A_.size() > 0)
      detail::times_skinny(A_, X, Y);
    else
      Y.noalias() = A_ * X;
  } else {
    Y.resize(rows(), X.cols());
    const Index blocks = (rows() + kCastBlock - 1) / kCastBlock;
    // Each block of rows is converted to double and multiplied on its own: the output rows
    // are disjoint, so the result does not depend on the thread count.
#pragma omp parallel for schedule(dynamic)
    for (Index b = 0; b < blocks; ++b) {
      const Index r0 = b * kCastBlock, nr = std::min(kCastBlock, rows() - r0);
      const MatrixXd block = A_.middleRows(r0, nr).template cast<double>();
      Y.middleRows(r0, nr).noalias() = block * X;
    }
  }
}

template <class Scalar>
void DenseOperator<Scalar>::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, rows(), "A^T X");
  if constexpr (std::is_same_v<Scalar, double>) {
    if (X.cols() >= 1 && X.cols() <= detail::kSkinnyMaxWidth && A_.size() > 0) {
      MatrixXd Yt;
      detail::transpose_times_skinny(X, A_, Yt);
      Y = Yt.transpose();
    } else {
      Y.noalias() = A_.transpose() * X;
    }
  } else {
    Y.resize(cols(), X.cols());
    const Index blocks = (cols() + kCastBlock - 1) / kCastBlock;
#pragma omp parallel for schedule(dynamic)
    for (Index b = 0; b < blocks; ++b) {
      const Index c0 = b * kCastBlock, nc = std::min(kCastBlock, cols() - c0);
      const MatrixXd block = A_.middleCols(c0, nc).template cast<double>();
      Y.middleRows(c0, nc).noalias() = block.transpose() * X;
    }
  }
}

template <class Scalar>
std::optional<double> DenseOperator<Scalar>::squared_norm() const {
  double s = 0;
  for (Index j = 0; j < A_.cols(); ++j) s += A_.col(j).template cast<double>().squaredNorm();
  return s;
}

template <class Scalar>
MatrixXd DenseOperator<Scalar>::to_dense() const {
  return A_.template cast<double>();
}

template <class Scalar>
std::string DenseOperator<Scalar>::describe() const {
  return concat("dense ", rows(), " x ", cols(), " (", sizeof(Scalar) == 4 ? "float32" : "float64", ")");
}

template class DenseOperator<float>;
template class DenseOperator<double>;

// ---------------------------------------------------------------------------
// CSR

SparseOperator::SparseOperator(Csr A) : SparseOperator(std::make_shared<const Csr>(std::move(A))) {}

SparseOperator::SparseOperator(std::shared_ptr<const Csr> A) : A_(std::move(A)) {
  APTK_CHECK(A_ != nullptr, "no matrix");
}

void SparseOperator::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols(), "A X");
  const Csr& A = *A_;
  Y.setZero(rows(), X.cols());
  // Row by row: each output row sums its row's entries in order, so threads never share one.
#pragma omp parallel for schedule(dynamic, 256)
  for (Index i = 0; i < A.rows(); ++i)
    for (Csr::InnerIterator it(A, i); it; ++it) Y.row(i) += it.value() * X.row(it.col());
}

void SparseOperator::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, rows(), "A^T X");
  Y.noalias() = A_->transpose() * X;  // a scatter in row order: serial, so independent of the thread count
}

std::optional<double> SparseOperator::squared_norm() const { return A_->squaredNorm(); }

MatrixXd SparseOperator::to_dense() const { return MatrixXd(*A_); }

std::string SparseOperator::describe() const {
  return concat("CSR ", rows(), " x ", cols(), ", ", A_->nonZeros(), " entries");
}

}  // namespace aptk
