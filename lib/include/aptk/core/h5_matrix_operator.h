// A matrix stored in an HDF5 dataset, used as a LinearOperator without reading it
// into memory: every product streams the dataset once in blocks of rows
// (hyperslabs along axis 0, which is how aptk chunks large datasets), so data
// larger than memory can be factorized by the matrix-free algorithms (truncated
// SVD and PCA, NMF). float32 and float64 datasets are read block by block at their
// stored precision and multiplied as DenseOperator multiplies data in memory (thin products
// without a double copy; wide ones widen 256 rows or columns at a time; sums in double).
// An N-D dataset is unfolded with the first `row_axes` axes as rows. Its transpose
// (transposed_view) reads slabs of whole columns instead, so that a wide matrix's Gram steps
// on its short side read the file once.
//
// Products cost one pass over the file each; results equal the in-memory ones up
// to the order of floating-point sums (blocks are summed in a fixed order).
// The operator owns an open file: use it from one thread at a time.
#pragma once

#include <cstddef>
#include <optional>
#include <string>

#include "aptk/core/h5file.h"
#include "aptk/core/linear_operator.h"

namespace aptk {

struct H5MatrixOptions {
  std::size_t row_axes = 1;                       ///< Leading axes that form the rows (>= 1).
  std::size_t block_bytes = std::size_t(64) << 20;  ///< Memory for one block of rows, as stored (>= one row as double).

  void validate(const Shape& shape, const std::string& where) const;
};

class H5MatrixOperator final : public LinearOperator {
 public:
  /// Throws InputError for a missing or non-numeric dataset, or options that do not fit its shape.
  H5MatrixOperator(const std::string& path, const std::string& dataset, H5MatrixOptions options = {});

  Eigen::Index rows() const override { return rows_; }
  Eigen::Index cols() const override { return cols_; }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  /// A^T A X in one pass over the file (each block of rows applied twice as it is read).
  void apply_gram(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  /// The same pass, a float32 dataset's blocks summed in float chunks (LinearOperator).
  void apply_gram_sketch(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  /// A^T, referring to this operator (which must outlive it): its Gram steps, A A^T X, read
  /// the file once in slabs of whole columns, each chunk of a chunked dataset in one slab.
  /// nullptr where a slab of whole chunks would not fit a block (aptk's own chunks hold whole
  /// rows: every slab would read and inflate all of them) and for a 1-D dataset.
  std::shared_ptr<const LinearOperator> transposed_view() const override;
  /// One pass over the file (remembered).
  std::optional<double> squared_norm() const override;
  /// One pass over the file (remembered).
  std::optional<MatrixEntry> smallest_entry() const override;
  std::string describe() const override;

  const Shape& shape() const noexcept { return shape_; }
  /// Rows read per block.
  Eigen::Index block_rows() const noexcept { return Eigen::Index(leading_per_block_ * inner_); }
  /// Whether the dataset stores float32 (read_rows<float>) rather than float64 (read_rows<double>).
  bool stores_float32() const noexcept { return float32_; }

  /// Rows [first, first + count) of the matrix at the stored precision T, row-major, read into
  /// `buffer` (its storage reused from call to call): returns where they start in it. An N-D
  /// dataset is read in whole indices of axis 0, so up to two of them more than asked for.
  /// Throws InputError naming a non-finite entry or for rows out of range, std::logic_error for a T
  /// that is not the stored type.
  template <class T>
  const T* read_rows(Eigen::Index first, Eigen::Index count, Tensor<T>& buffer) const;

 private:
  /// body(first_row, block) for every block of rows, in order; throws InputError naming a
  /// non-finite entry.
  template <class Body>
  void for_each_block(Body&& body) const;
  template <class T, class Body>
  void for_each_block_as(Body& body) const;
  /// apply_gram's pass; `sketch`: float32 blocks summed in float chunks.
  void gram(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y, bool sketch) const;
  /// body(first_column, Bt) for every slab of whole columns (indices of axis row_axes, as
  /// many as a block's bytes hold), in order, Bt the slab's transpose as a column-major
  /// DenseOperator over the slab as read; throws InputError naming a non-finite entry.
  template <class Body>
  void for_each_column_slab(Body&& body) const;
  template <class T, class Body>
  void for_each_column_slab_as(Body& body) const;
  class TransposedView;

  h5::File file_;
  std::string dataset_;
  Shape shape_;
  H5MatrixOptions options_;
  Eigen::Index rows_ = 0, cols_ = 0;
  std::size_t inner_ = 1;              // matrix rows per index of axis 0
  std::size_t leading_per_block_ = 1;  // indices of axis 0 per block
  // Column slabs span a multiple of this many indices of axis row_axes (the chunks' extent
  // there; 1 when contiguous), so that no chunk is read twice in a pass; 0: no slabs (1-D).
  std::size_t slab_multiple_ = 1;
  bool float32_ = false;               // blocks read as float (else double)
  mutable std::optional<double> norm2_;
  mutable std::optional<MatrixEntry> smallest_;
};

}  // namespace aptk
