#include "aptk/core/linear_operator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>
#include <vector>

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

void LinearOperator::apply_gram(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  MatrixXd Z;
  apply(X, Z);
  apply_transpose(Z, Y);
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

template <class Scalar, int Layout>
DenseOperator<Scalar, Layout>::DenseOperator(const Matrix& A) : A_(A.data(), A.rows(), A.cols()) {}

template <class Scalar, int Layout>
DenseOperator<Scalar, Layout>::DenseOperator(Matrix&& A) : DenseOperator(std::make_shared<const Matrix>(std::move(A))) {}

template <class Scalar, int Layout>
DenseOperator<Scalar, Layout>::DenseOperator(const std::shared_ptr<const Matrix>& owned)
    : owned_(owned), A_(owned->data(), owned->rows(), owned->cols()) {}

template <class Scalar, int Layout>
DenseOperator<Scalar, Layout>::DenseOperator(const Scalar* data, Index rows, Index cols, std::shared_ptr<const void> owner)
    : owned_(std::move(owner)), A_(data, rows, cols) {}

template <class Scalar, int Layout>
void DenseOperator<Scalar, Layout>::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols(), "A X");
  constexpr bool row_major = Layout == Eigen::RowMajor;
  // Thin blocks (the SVD's sketches, NMF's factors) stream A once through the skinny
  // kernels, float data read as stored; BLAS GEMM packs the large operand and is slower there.
  if (X.cols() >= 1 && X.cols() <= detail::kSkinnyMaxWidth && A_.size() > 0) {
    if constexpr (row_major) detail::times_skinny_rows<Scalar>(A_, X, Y);
    else detail::times_skinny<Scalar>(A_, X, Y);
  } else if constexpr (std::is_same_v<Scalar, double>) {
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

template <class Scalar, int Layout>
void DenseOperator<Scalar, Layout>::apply_gram(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  gram(X, Y, false);
}

template <class Scalar, int Layout>
void DenseOperator<Scalar, Layout>::apply_gram_sketch(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  gram(X, Y, true);
}

template <class Scalar, int Layout>
void DenseOperator<Scalar, Layout>::gram(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y, bool float_sums) const {
  require_rows(X, cols(), "A^T A X");
  const detail::Sums sums = float_sums ? detail::Sums::FloatChunks : detail::Sums::Double;
  // Blocks of rows (gram_block_rows), in fixed chunks whose partial sums are added in chunk
  // order (the same result on any thread count); Y is summed transposed, the skinny kernels'
  // Z^T A_b.
  const Index m = rows(), n = cols();
  const Index nb = detail::gram_block_rows(n);
  const Index blocks = (m + nb - 1) / nb, chunks = std::min<Index>(16, blocks);
  std::vector<MatrixXd> partial(std::size_t(std::max<Index>(chunks, 1)), MatrixXd::Zero(X.cols(), n));
#pragma omp parallel for schedule(static)
  for (Index c = 0; c < chunks; ++c)
    for (Index b = c * blocks / chunks; b < (c + 1) * blocks / chunks; ++b) {
      const Index r0 = b * nb, nr = std::min(nb, m - r0);
      if constexpr (Layout == Eigen::RowMajor)
        detail::add_block_gram<Scalar>(Eigen::Ref<const detail::RowMatrixT<Scalar>>(A_.middleRows(r0, nr)), X,
                                       partial[std::size_t(c)], sums);
      else
        detail::add_block_gram<Scalar>(Eigen::Ref<const detail::MatrixT<Scalar>>(A_.middleRows(r0, nr)), X,
                                       partial[std::size_t(c)], sums);
    }
  for (std::size_t c = 1; c < partial.size(); ++c) partial[0] += partial[c];
  Y = partial[0].transpose();
}

template <class Scalar, int Layout>
void DenseOperator<Scalar, Layout>::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, rows(), "A^T X");
  constexpr bool row_major = Layout == Eigen::RowMajor;
  if (X.cols() >= 1 && X.cols() <= detail::kSkinnyMaxWidth && A_.size() > 0) {
    MatrixXd Yt;
    if constexpr (row_major) detail::transpose_times_skinny_rows<Scalar>(X, A_, Yt);
    else detail::transpose_times_skinny<Scalar>(X, A_, Yt);
    Y = Yt.transpose();
  } else if constexpr (std::is_same_v<Scalar, double>) {
    Y.noalias() = A_.transpose() * X;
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

template <class Scalar, int Layout>
std::shared_ptr<const LinearOperator> DenseOperator<Scalar, Layout>::transposed_view() const {
  // A column-major m x n matrix is a row-major n x m one over the same entries, and back.
  constexpr int other = Layout == Eigen::RowMajor ? Eigen::ColMajor : Eigen::RowMajor;
  return std::make_shared<const DenseOperator<Scalar, other>>(A_.data(), A_.cols(), A_.rows(), owned_);
}

template <class Scalar, int Layout>
std::optional<double> DenseOperator<Scalar, Layout>::squared_norm() const {
  double s = 0;
  for (Index j = 0; j < A_.outerSize(); ++j) {
    const Scalar* p = A_.data() + j * A_.innerSize();
    s += Eigen::Map<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>(p, A_.innerSize()).template cast<double>().squaredNorm();
  }
  return s;
}

template <class Scalar, int Layout>
std::optional<MatrixEntry> DenseOperator<Scalar, Layout>::smallest_entry() const {
  MatrixEntry e{std::numeric_limits<double>::infinity(), 0, 0};
  constexpr bool row_major = Layout == Eigen::RowMajor;
  // In storage order, so a NaN found first is the first in memory.
  for (Index o = 0; o < A_.outerSize(); ++o)
    for (Index i = 0; i < A_.innerSize(); ++i) {
      const double v = double(A_.data()[o * A_.innerSize() + i]);
      const Index r = row_major ? o : i, c = row_major ? i : o;
      if (!std::isfinite(v)) return MatrixEntry{v, r, c};
      if (v < e.value) e = {v, r, c};
    }
  return e;
}

template <class Scalar, int Layout>
MatrixXd DenseOperator<Scalar, Layout>::to_dense() const {
  return A_.template cast<double>();
}

template <class Scalar, int Layout>
std::string DenseOperator<Scalar, Layout>::describe() const {
  return concat("dense ", rows(), " x ", cols(), " (", sizeof(Scalar) == 4 ? "float32" : "float64",
                Layout == Eigen::RowMajor ? ", row-major" : "", ")");
}

template class DenseOperator<float>;
template class DenseOperator<double>;
template class DenseOperator<float, Eigen::RowMajor>;
template class DenseOperator<double, Eigen::RowMajor>;

// ---------------------------------------------------------------------------
// CSR

SparseOperator::SparseOperator(Csr A) : SparseOperator(std::make_shared<const Csr>(std::move(A))) {}

SparseOperator::SparseOperator(std::shared_ptr<const Csr> A) : A_(std::move(A)) {
  APTK_CHECK(A_ != nullptr, "no matrix");
}

namespace {
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The CSR kernels work on row-major blocks: each stored entry then reads (or adds to) one
// contiguous row of p numbers. A column-major block read row by row cost a cache line per entry
// and column: that was 65% of a rank-16 SVD of a 65536 x 36864 transport.

// The panel width for a wide block, measured on a 65536 x 36864 transport: at 128 columns A X
// took 133 ms whole, 64 ms in panels of 32 and 43 ms in panels of 16, but a rank-16 SVD (blocks
// of 26 columns, randomized) was 15-40% slower in panels of 16, which read A twice.
constexpr Index kPanel = 32;

/// z += a_i X for row i of A (X row-major, p columns).
void add_row_times(const SparseOperator::Csr& A, Index i, const double* X, Index p, double* z) {
  for (SparseOperator::Csr::InnerIterator it(A, i); it; ++it) {
    const double v = it.value(), *x = X + it.col() * p;
    for (Index c = 0; c < p; ++c) z[c] += v * x[c];
  }
}

/// Y += a_i^T z for row i of A (Y row-major, p columns): z scattered to the row's columns.
void scatter_row(const SparseOperator::Csr& A, Index i, const double* z, Index p, double* Y) {
  for (SparseOperator::Csr::InnerIterator it(A, i); it; ++it) {
    const double v = it.value();
    double* y = Y + it.col() * p;
    for (Index c = 0; c < p; ++c) y[c] += v * z[c];
  }
}

/// Y = sum over the rows i of A of a_i^T z_i, with z_i = z_of(i, buffer) (a p-vector it fills in
/// the buffer or points to). Rows go in fixed chunks, each scattering into its own cols x p sum,
/// added in chunk order: the same bits on any thread count. A scatter target per chunk is what
/// parallelism costs here, so the chunks' sums together stay within half of A's storage (2 to
/// 16 chunks).
template <class ZOf>
void scatter_rows(const SparseOperator::Csr& A, Index p, ZOf z_of, MatrixXd& Y) {
  const Index n = A.cols();
  const double storage = double(A.nonZeros()) * (sizeof(double) + sizeof(int));
  const Index chunks = std::clamp<Index>(Index(storage / std::max(1.0, 16.0 * double(n) * double(p))), 2, 16);
  std::vector<RowMatrixXd> partial(static_cast<std::size_t>(chunks));
#pragma omp parallel for schedule(static)
  for (Index c = 0; c < chunks; ++c) {
    RowMatrixXd& sum = partial[std::size_t(c)];
    sum.setZero(n, p);
    std::vector<double> buffer(static_cast<std::size_t>(p));
    for (Index i = c * A.rows() / chunks; i < (c + 1) * A.rows() / chunks; ++i)
      scatter_row(A, i, z_of(i, buffer.data()), p, sum.data());
  }
  for (std::size_t c = 1; c < partial.size(); ++c) partial[0] += partial[c];
  Y = partial[0];
}

/// product(panel, Y_panel) for X in panels of up to kPanel columns, each panel's result written
/// into its columns of Y (rows x X.cols()): the row-major blocks stay in cache, and small, for a
/// wide X (many patterns relit at once).
template <class Product>
void by_panels(const Eigen::Ref<const MatrixXd>& X, Index rows, Product product, MatrixXd& Y) {
  if (X.cols() <= kPanel) {
    product(X, Y);
    return;
  }
  Y.resize(rows, X.cols());
  MatrixXd part;
  for (Index c0 = 0; c0 < X.cols(); c0 += kPanel) {
    const Index w = std::min(kPanel, X.cols() - c0);
    product(X.middleCols(c0, w), part);
    Y.middleCols(c0, w) = part;
  }
}
}  // namespace

void SparseOperator::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols(), "A X");
  const Csr& A = *A_;
  by_panels(X, A.rows(), [&](const Eigen::Ref<const MatrixXd>& panel, MatrixXd& out) {
    const Index p = panel.cols();
    const RowMatrixXd Xr = panel;
    RowMatrixXd Yr = RowMatrixXd::Zero(A.rows(), p);
    // Row by row: each output row sums its row's entries in order, so threads never share one.
#pragma omp parallel for schedule(dynamic, 256)
    for (Index i = 0; i < A.rows(); ++i) add_row_times(A, i, Xr.data(), p, Yr.data() + i * p);
    out = Yr;
  }, Y);
}

void SparseOperator::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, rows(), "A^T X");
  by_panels(X, cols(), [&](const Eigen::Ref<const MatrixXd>& panel, MatrixXd& out) {
    const RowMatrixXd Xr = panel;
    const Index p = panel.cols();
    scatter_rows(*A_, p, [&](Index i, double*) { return Xr.data() + i * p; }, out);
  }, Y);
}

void SparseOperator::apply_gram(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols(), "A^T A X");
  // One read of A per panel: each row's z = a_i X, then a_i^T z scattered while the row is in cache.
  const Csr& A = *A_;
  by_panels(X, cols(), [&](const Eigen::Ref<const MatrixXd>& panel, MatrixXd& out) {
    const RowMatrixXd Xr = panel;
    const Index p = panel.cols();
    scatter_rows(A, p, [&](Index i, double* z) {
      std::fill(z, z + p, 0.0);
      add_row_times(A, i, Xr.data(), p, z);
      return static_cast<const double*>(z);
    }, out);
  }, Y);
}

std::optional<double> SparseOperator::squared_norm() const { return A_->squaredNorm(); }

std::optional<MatrixEntry> SparseOperator::smallest_entry() const {
  const Csr& A = *A_;
  // An implicit zero is an entry too; report the first one when nothing stored is smaller.
  MatrixEntry e{std::numeric_limits<double>::infinity(), 0, 0};
  bool zero_seen = false;
  for (Index i = 0; i < A.rows(); ++i) {
    Index expected = 0;  // next column without a stored entry, scanning in order
    for (Csr::InnerIterator it(A, i); it; ++it) {
      if (!std::isfinite(it.value())) return MatrixEntry{it.value(), i, it.col()};
      if (it.value() < e.value) e = {it.value(), i, it.col()};
      if (!zero_seen && it.col() > expected) {
        zero_seen = true;
        if (0.0 < e.value) e = {0.0, i, expected};
      }
      expected = it.col() + 1;
    }
    if (!zero_seen && expected < A.cols()) {
      zero_seen = true;
      if (0.0 < e.value) e = {0.0, i, expected};
    }
  }
  return e;
}

MatrixXd SparseOperator::to_dense() const { return MatrixXd(*A_); }

std::string SparseOperator::describe() const {
  return concat("CSR ", rows(), " x ", cols(), ", ", A_->nonZeros(), " entries");
}

}  // namespace aptk
