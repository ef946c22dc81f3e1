// Tensor<T>: a dense N-dimensional array, row-major (the last axis varies
// fastest, as in numpy and h5py), with optional axis names.
//
// Views: matrix(split) maps the tensor as a (prod of the first `split`
// dimensions) x (prod of the rest) row-major Eigen matrix without copying.
// Unfolding: unfold(n) is the mode-n unfolding, an I_n x prod_{k != n} I_k
// matrix whose column index is the row-major linear index of the remaining
// modes in their original order; fold() is its exact inverse.
//
// Instantiated for float, double, std::int64_t, std::uint8_t and std::uint16_t.
#pragma once

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "aptk/core/eigen.h"

namespace aptk {

using Shape = std::vector<std::size_t>;

/// Product of the dimensions in [first, last) of a shape (1 for an empty range).
std::size_t shape_product(const Shape& shape, std::size_t first = 0, std::size_t last = static_cast<std::size_t>(-1));
/// "64x64x8x3"
std::string shape_to_string(const Shape& shape);
/// Splits "y,x,light" into {"y","x","light"}; empty string gives {}.
std::vector<std::string> split_axes(std::string_view names);
/// Joins {"y","x"} into "y,x".
std::string join_axes(const std::vector<std::string>& names);

template <typename T>
class Tensor {
 public:
  using Scalar = T;
  using RowMatrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using MatrixView = Eigen::Map<RowMatrix>;
  using ConstMatrixView = Eigen::Map<const RowMatrix>;

  Tensor() = default;
  /// Zero-filled tensor. `axes`, if given, must name every dimension.
  explicit Tensor(Shape shape, std::vector<std::string> axes = {});
  /// Takes ownership of `values` (row-major, size must equal the shape's product).
  /// `axes` has no default so that Tensor(shape, {"y", "x"}) always means axis names.
  Tensor(Shape shape, std::vector<T> values, std::vector<std::string> axes);

  std::size_t order() const { return shape_.size(); }
  const Shape& shape() const { return shape_; }
  std::size_t dim(std::size_t mode) const { return shape_.at(mode); }
  std::size_t size() const { return values_.size(); }
  bool empty() const { return values_.empty(); }
  std::string shape_string() const { return shape_to_string(shape_); }

  const std::vector<std::string>& axes() const { return axes_; }
  void set_axes(std::vector<std::string> axes);
  /// Index of the axis with this name; throws InputError listing the known names.
  std::size_t axis(std::string_view name) const;
  bool has_axis(std::string_view name) const;

  T* data() { return values_.data(); }
  const T* data() const { return values_.data(); }
  std::span<T> values() { return values_; }
  std::span<const T> values() const { return values_; }
  std::vector<T>& storage() { return values_; }

  /// Row-major strides in elements.
  Shape strides() const;
  /// Linear offset of a multi-index; checks bounds.
  std::size_t offset(std::span<const std::size_t> index) const;
  T& at(std::initializer_list<std::size_t> index) { return values_[offset({index.begin(), index.size()})]; }
  const T& at(std::initializer_list<std::size_t> index) const {
    return values_[offset({index.begin(), index.size()})];
  }
  T& operator[](std::size_t linear) { return values_[linear]; }
  const T& operator[](std::size_t linear) const { return values_[linear]; }

  /// Row-major matrix view: rows = product of the first `split` dimensions.
  MatrixView matrix(std::size_t split);
  ConstMatrixView matrix(std::size_t split) const;

  /// Mode-n unfolding (a copy, column-major).
  Matrix unfold(std::size_t mode) const;
  /// Inverse of unfold: M must be shape[mode] x (product of the other dimensions).
  static Tensor fold(const Eigen::Ref<const Matrix>& M, std::size_t mode, Shape shape,
                     std::vector<std::string> axes = {});

  /// Same values with a new shape of equal size.
  Tensor reshaped(Shape shape, std::vector<std::string> axes = {}) const&;
  Tensor reshaped(Shape shape, std::vector<std::string> axes = {}) &&;

  template <typename U>
  Tensor<U> cast() const {
    std::vector<U> out(values_.begin(), values_.end());
    return Tensor<U>(shape_, std::move(out), axes_);
  }

  /// First non-finite value's linear index, or -1 when all are finite.
  std::ptrdiff_t first_non_finite() const;
  /// InputError "WHAT: entry (i, j, ...) is nan, expected finite values" at the first
  /// non-finite value; `offset` is added to the index along `offset_axis` (a slab read
  /// from a larger tensor names the larger tensor's entry).
  void require_finite(std::string_view what, std::size_t offset = 0, std::size_t offset_axis = 0) const;

 private:
  Shape shape_;
  std::vector<std::string> axes_;
  std::vector<T> values_;
};

extern template class Tensor<float>;
extern template class Tensor<double>;
extern template class Tensor<std::int64_t>;
extern template class Tensor<std::uint8_t>;
extern template class Tensor<std::uint16_t>;

/// Multi-index of a linear row-major offset.
Shape unravel_index(std::size_t linear, const Shape& shape);

}  // namespace aptk
