#include "aptk/core/h5_matrix_operator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;

void H5MatrixOptions::validate(const Shape& shape, const std::string& where) const {
  if (row_axes < 1 || row_axes >= std::max<std::size_t>(shape.size(), 2))
    throw InputError(concat("H5MatrixOptions::row_axes = ", row_axes, ": must be in 1..",
                            std::max<std::size_t>(shape.size(), 2) - 1, " for ", where, " of shape ",
                            shape_to_string(shape)));
  const std::size_t row_bytes = shape_product(shape, 1) * sizeof(double);
  if (block_bytes < row_bytes)
    throw InputError(concat("H5MatrixOptions::block_bytes = ", block_bytes, ": must hold one index of axis 0 of ",
                            where, " (", row_bytes, " bytes as double)"));
}

H5MatrixOperator::H5MatrixOperator(const std::string& path, const std::string& dataset, H5MatrixOptions options)
    : file_(h5::File::open(path)), dataset_(dataset), options_(options) {
  shape_ = file_.shape(dataset_);
  if (shape_.empty()) throw InputError(concat(file_.where(dataset_), ": is a scalar, expected a matrix"));
  if (shape_.size() == 1) shape_.push_back(1);  // a vector is one column
  options_.validate(shape_, file_.where(dataset_));
  inner_ = shape_product(shape_, 1, options_.row_axes);
  rows_ = Index(shape_product(shape_, 0, options_.row_axes));
  cols_ = Index(shape_product(shape_, options_.row_axes));
  if (rows_ == 0 || cols_ == 0)
    throw InputError(concat(file_.where(dataset_), ": is empty (shape ", shape_to_string(shape_), ")"));
  const h5::ObjectInfo info = file_.info(dataset_);
  float32_ = info.type == "float32";
  // A chunk may reach past an extendible dataset's extent: its span within the extent counts.
  const bool chunks_known = info.chunked && info.chunk.size() == info.shape.size();
  const auto chunk_span = [&](std::size_t axis) { return std::clamp<std::size_t>(info.chunk[axis], 1, shape_[axis]); };
  slab_multiple_ = info.shape.size() < 2 || (info.chunked && !chunks_known) ? 0 : chunks_known ? chunk_span(options_.row_axes) : 1;
  const std::size_t lead_bytes = shape_product(shape_, 1) * (float32_ ? sizeof(float) : sizeof(double));
  leading_per_block_ = std::clamp<std::size_t>(options_.block_bytes / lead_bytes, 1, shape_[0]);
  // Blocks of whole chunks where a block holds one: a chunk cut by two blocks is inflated twice.
  if (chunks_known && chunk_span(0) <= leading_per_block_) leading_per_block_ -= leading_per_block_ % chunk_span(0);
  // A header that claims more than the file holds is refused now, not after hours of fill values.
  file_.require_readable(dataset_, float32_ ? sizeof(float) : sizeof(double), std::uint64_t(leading_per_block_ * inner_) * std::uint64_t(cols_));
}

template <class Body>
void H5MatrixOperator::for_each_block(Body&& body) const {
  if (float32_) for_each_block_as<float>(body);
  else for_each_block_as<double>(body);
}

template <class T, class Body>
void H5MatrixOperator::for_each_block_as(Body& body) const {
  const std::size_t lead = shape_[0];
  Tensor<T> t;
  for (std::size_t first = 0; first < lead; first += leading_per_block_) {
    const std::size_t count = std::min(leading_per_block_, lead - first);
    // Read at the stored precision (HDF5 converts nothing) and used in place, row-major.
    file_.read_rows_into<T>(dataset_, first, count, t);
    t.require_finite(file_.where(dataset_), first);
    const Index rows = Index(count * inner_);
    body(Index(first * inner_), Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(t.data(), rows, cols_));
  }
}

template <class T>
const T* H5MatrixOperator::read_rows(Index first, Index count, Tensor<T>& buffer) const {
  if (float32_ != std::is_same_v<T, float>)  // a caller's mistake: stores_float32() says which
    throw std::logic_error(concat("H5MatrixOperator::read_rows: ", file_.where(dataset_), " stores ",
                                  float32_ ? "float32" : "float64", ", not ", std::is_same_v<T, float> ? "float32" : "float64"));
  if (first < 0 || count < 1 || first + count > rows_)
    throw InputError(concat(file_.where(dataset_), ": rows [", first, ", ", first + count, ") requested but it has ",
                            rows_, " rows"));
  const std::size_t lead0 = std::size_t(first) / inner_;
  const std::size_t lead1 = (std::size_t(first + count) + inner_ - 1) / inner_;
  file_.read_rows_into<T>(dataset_, lead0, lead1 - lead0, buffer);
  buffer.require_finite(file_.where(dataset_), lead0);
  return buffer.data() + (std::size_t(first) - lead0 * inner_) * std::size_t(cols_);
}
template const float* H5MatrixOperator::read_rows<float>(Index, Index, Tensor<float>&) const;
template const double* H5MatrixOperator::read_rows<double>(Index, Index, Tensor<double>&) const;

// Each block is a row-major dense matrix for the time of one product: the same kernels (thin
// products) and the same blockwise widening for GEMM (wide ones) as data in memory.
void H5MatrixOperator::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols_, "A X");
  Y.resize(rows_, X.cols());
  MatrixXd Z;
  for_each_block([&](Index r0, const auto& B) {
    using T = typename std::decay_t<decltype(B)>::Scalar;
    RowMajorOperator<T>(B.data(), B.rows(), B.cols(), nullptr).apply(X, Z);
    Y.middleRows(r0, B.rows()) = Z;
  });
}

void H5MatrixOperator::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, rows_, "A^T X");
  Y.setZero(cols_, X.cols());
  MatrixXd Z;
  for_each_block([&](Index r0, const auto& B) {
    using T = typename std::decay_t<decltype(B)>::Scalar;
    RowMajorOperator<T>(B.data(), B.rows(), B.cols(), nullptr).apply_transpose(X.middleRows(r0, B.rows()), Z);
    Y += Z;
  });
}

void H5MatrixOperator::apply_gram(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  gram(X, Y, false);
}

void H5MatrixOperator::apply_gram_sketch(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  gram(X, Y, true);
}

void H5MatrixOperator::gram(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y, bool sketch) const {
  require_rows(X, cols_, "A^T A X");
  MatrixXd part;
  Y.setZero(cols_, X.cols());
  for_each_block([&](Index, const auto& B) {
    using T = typename std::decay_t<decltype(B)>::Scalar;
    const RowMajorOperator<T> block(B.data(), B.rows(), B.cols(), nullptr);
    if (sketch) block.apply_gram_sketch(X, part);
    else block.apply_gram(X, part);
    Y += part;
  });
}

template <class Body>
void H5MatrixOperator::for_each_column_slab(Body&& body) const {
  if (float32_) for_each_column_slab_as<float>(body);
  else for_each_column_slab_as<double>(body);
}

template <class T, class Body>
void H5MatrixOperator::for_each_column_slab_as(Body& body) const {
  const std::size_t axis = options_.row_axes, extent = shape_[axis];
  const std::size_t trailing = shape_product(shape_, axis + 1);  // columns per index of the axis
  const std::size_t index_bytes = std::size_t(rows_) * trailing * sizeof(T);
  const std::size_t whole_chunks = options_.block_bytes / index_bytes / slab_multiple_ * slab_multiple_;
  const std::size_t step = std::clamp<std::size_t>(whole_chunks, slab_multiple_, extent);
  Tensor<T> slab;
  for (std::size_t first = 0; first < extent; first += step) {
    const std::size_t count = std::min(step, extent - first);
    file_.read_slab_into<T>(dataset_, axis, first, count, slab);
    slab.require_finite(file_.where(dataset_), first, axis);
    // The slab holds A's columns of these indices, row-major: as a column-major matrix, their
    // transpose.
    body(Index(first * trailing), DenseOperator<T>(slab.data(), Index(count * trailing), rows_, nullptr));
  }
}

/// A^T. Its products come from slabs of A's columns, so each reads the file once and writes
/// (or sums) only the short side: A^T X fills its rows slab by slab, and A A^T X is the sum
/// of the slabs' Gram steps, B B^T X. A X is A's own pass over blocks of rows.
class H5MatrixOperator::TransposedView final : public LinearOperator {
 public:
  explicit TransposedView(const H5MatrixOperator& A) : A_(A) {}
  Index rows() const override { return A_.cols(); }
  Index cols() const override { return A_.rows(); }
  void apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override {
    require_rows(X, cols(), "A X");
    Y.resize(rows(), X.cols());
    MatrixXd Z;
    A_.for_each_column_slab([&](Index c0, const auto& Bt) {
      Bt.apply(X, Z);
      Y.middleRows(c0, Z.rows()) = Z;
    });
  }
  void apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { A_.apply(X, Y); }
  void apply_gram(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { gram(X, Y, false); }
  void apply_gram_sketch(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { gram(X, Y, true); }
  std::optional<double> squared_norm() const override { return A_.squared_norm(); }
  std::string describe() const override { return "the transpose of " + A_.describe(); }

 private:
  void gram(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y, bool sketch) const {
    require_rows(X, cols(), "A^T A X");
    Y.setZero(cols(), X.cols());
    MatrixXd part;
    A_.for_each_column_slab([&](Index, const auto& Bt) {
      if (sketch) Bt.apply_gram_sketch(X, part);
      else Bt.apply_gram(X, part);
      Y += part;
    });
  }
  const H5MatrixOperator& A_;
};

std::shared_ptr<const LinearOperator> H5MatrixOperator::transposed_view() const {
  if (slab_multiple_ == 0) return nullptr;
  const std::size_t slab_bytes = std::size_t(rows_) * shape_product(shape_, options_.row_axes + 1) * slab_multiple_ *
                                 (float32_ ? sizeof(float) : sizeof(double));
  if (slab_bytes > options_.block_bytes) return nullptr;
  return std::make_shared<const TransposedView>(*this);
}

std::optional<double> H5MatrixOperator::squared_norm() const {
  if (!norm2_) {
    double s = 0;
    for_each_block([&](Index, const auto& B) { s += B.template cast<double>().squaredNorm(); });
    norm2_ = s;
  }
  return norm2_;
}

std::optional<MatrixEntry> H5MatrixOperator::smallest_entry() const {
  if (!smallest_) {
    MatrixEntry e{std::numeric_limits<double>::infinity(), 0, 0};
    for_each_block([&](Index r0, const auto& B) {
      using T = typename std::decay_t<decltype(B)>::Scalar;
      const MatrixEntry low = *RowMajorOperator<T>(B.data(), B.rows(), B.cols(), nullptr).smallest_entry();
      if (low.value < e.value) e = {low.value, r0 + low.row, low.col};
    });
    smallest_ = e;
  }
  return smallest_;
}

std::string H5MatrixOperator::describe() const {
  return concat(file_.where(dataset_), " (", rows_, " x ", cols_, ", streamed in blocks of ", block_rows(), " rows)");
}

}  // namespace aptk
