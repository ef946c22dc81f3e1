// Matrix-free linear operators (after Spectra's DenseSymMatProd and nanoflann's
// adaptors): anything that multiplies a block of vectors by itself and by its
// transpose. Truncated SVD/PCA, relighting, dual images and the simulated rig take
// any LinearOperator, so a dense matrix, a sparse (CSR) transport, an H-matrix
// (aptk/algorithms/hmatrix/hmatrix.h), a procedural scene
// (aptk/datasets/symmetric_scene.h), a matrix streamed from HDF5
// (aptk/core/h5_matrix_operator.h) and a tensor's unfolding (aptk/algorithms/multilinear.h)
// are used the same way.
//
// Contract: apply(X, Y) sets Y = A X for X with cols() rows and any number p of
// columns, resizing Y to rows() x p; apply_transpose(X, Y) sets Y = A^T X. X and Y
// must not alias. Both are const and called from one thread at a time (they may use
// OpenMP inside); results do not depend on the thread count. NaN in X gives NaN in Y.
//
//   aptk::DenseOperator<double> A(X);                 // a view of X: no copy
//   Eigen::MatrixXd Y = A.times(B);                   // X B
//   aptk::Factorization f = aptk::truncated_svd(A, options);
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "aptk/core/eigen.h"
#include <Eigen/SparseCore>

namespace aptk {

/// One entry of a matrix and where it is.
struct MatrixEntry {
  double value = 0;
  Eigen::Index row = 0, col = 0;
};

class LinearOperator {
 public:
  virtual ~LinearOperator() = default;

  virtual Eigen::Index rows() const = 0;
  virtual Eigen::Index cols() const = 0;
  /// Y = A X.
  virtual void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const = 0;
  /// Y = A^T X.
  virtual void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const = 0;

  /// Y = A^T A X (X with cols() rows): the randomized SVDs' products on the columns' side. The
  /// default takes two products with a rows() x p block between them; a dense or CSR matrix
  /// reads itself once, applying each block of rows twice while it is in cache.
  virtual void apply_gram(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const;
  /// A^T A X for a sketch: where A is stored as float32, summed in float chunks folded into
  /// double (detail::Sums::FloatChunks in skinny_products.h: an error of the order of the
  /// data's own rounding, for twice the vector lanes); elsewhere apply_gram. The randomized
  /// SVDs' range finders use it; their final projection stays in double sums.
  virtual void apply_gram_sketch(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const { apply_gram(X, Y); }

  /// A^T as an operator over the same storage, where the backend has one (a dense matrix: the
  /// other layout over the same entries; an HDF5 dataset: slabs of whole columns), so
  /// that A^T's products, apply_gram and its sketch included, read A once in its own kernels;
  /// nullptr elsewhere (a caller then takes A^T's products from apply and apply_transpose). A
  /// dense view keeps storage that A owns alive, and needs a caller's matrix as A does; an
  /// HDF5 view refers to A, which must outlive it.
  virtual std::shared_ptr<const LinearOperator> transposed_view() const { return nullptr; }

  /// ||A||_F^2 when the backend knows it exactly at the cost of a pass over its storage;
  /// nullopt for a procedural operator (algorithms then estimate it with random probes).
  virtual std::optional<double> squared_norm() const { return std::nullopt; }
  /// The smallest entry (the first non-finite one, if any) at the cost of a pass over the storage, for
  /// algorithms that need non-negative data (NMF); nullopt when the operator does not hold its
  /// entries. CSR counts its implicit zeros.
  virtual std::optional<MatrixEntry> smallest_entry() const { return std::nullopt; }
  /// The whole matrix; the default applies A to blocks of the identity (cols() / 256 products).
  virtual Eigen::MatrixXd to_dense() const;
  /// What the operator is, for messages and files: "dense 64 x 48 (float32)", "CSR ...".
  virtual std::string describe() const = 0;

  /// A X and A^T X as values (a vector argument gives a one-column result).
  Eigen::MatrixXd times(const Eigen::Ref<const Eigen::MatrixXd>& X) const;
  Eigen::MatrixXd transpose_times(const Eigen::Ref<const Eigen::MatrixXd>& X) const;

 protected:
  /// InputError unless X has `expected` rows; `what` names the product ("A X", "A^T X").
  void require_rows(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::Index expected, const char* what) const;
};

/// A dense matrix of float or double, column-major (Eigen's default) or row-major (numpy's
/// and HDF5's order). Thin products stream it once through the skinny kernels (float data
/// widened in registers, every sum in double; apply_gram_sketch sums float data in float
/// chunks); wide ones convert row (column) blocks to double for GEMM. No double copy of A is
/// made either way.
template <class Scalar, int Layout = Eigen::ColMajor>
class DenseOperator final : public LinearOperator {
 public:
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Layout>;
  /// A view of A: nothing is copied, and A must outlive the operator.
  explicit DenseOperator(const Matrix& A);
  /// Takes A over (a temporary, or std::move of a matrix).
  explicit DenseOperator(Matrix&& A);
  /// A view of rows x cols entries at `data` in this layout, kept alive by `owner` (a numpy
  /// array, a buffer read from a file).
  DenseOperator(const Scalar* data, Eigen::Index rows, Eigen::Index cols, std::shared_ptr<const void> owner);

  Eigen::Index rows() const override { return A_.rows(); }
  Eigen::Index cols() const override { return A_.cols(); }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_gram(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_gram_sketch(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  /// A^T: the other layout over the same entries.
  std::shared_ptr<const LinearOperator> transposed_view() const override;
  std::optional<double> squared_norm() const override;
  std::optional<MatrixEntry> smallest_entry() const override;
  Eigen::MatrixXd to_dense() const override;
  std::string describe() const override;

  const Eigen::Map<const Matrix>& matrix() const noexcept { return A_; }

 private:
  explicit DenseOperator(const std::shared_ptr<const Matrix>& owned);
  void gram(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y, bool float_sums) const;

  std::shared_ptr<const void> owned_;
  Eigen::Map<const Matrix> A_;
};

/// A row-major dense matrix: DenseOperator<Scalar, Eigen::RowMajor>.
template <class Scalar>
using RowMajorOperator = DenseOperator<Scalar, Eigen::RowMajor>;

extern template class DenseOperator<float>;
extern template class DenseOperator<double>;
extern template class DenseOperator<float, Eigen::RowMajor>;
extern template class DenseOperator<double, Eigen::RowMajor>;

/// A compressed sparse row matrix (the layout of aptk's CSR transports).
class SparseOperator final : public LinearOperator {
 public:
  using Csr = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  explicit SparseOperator(Csr A);
  explicit SparseOperator(std::shared_ptr<const Csr> A);

  Eigen::Index rows() const override { return A_->rows(); }
  Eigen::Index cols() const override { return A_->cols(); }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  /// One read of the rows: a_i X, then a_i^T (a_i X) while the row is in cache.
  void apply_gram(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  std::optional<double> squared_norm() const override;
  std::optional<MatrixEntry> smallest_entry() const override;
  Eigen::MatrixXd to_dense() const override;
  std::string describe() const override;

  const Csr& matrix() const noexcept { return *A_; }

 private:
  std::shared_ptr<const Csr> A_;
};

}  // namespace aptk
