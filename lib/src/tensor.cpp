#include "aptk/core/tensor.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <numeric>
#include <sstream>

#include "aptk/core/error.h"

namespace aptk {

std::size_t shape_product(const Shape& shape, std::size_t first, std::size_t last) {
  last = std::min(last, shape.size());
  std::size_t p = 1;
  for (std::size_t i = first; i < last; ++i) p *= shape[i];
  return p;
}

std::string shape_to_string(const Shape& shape) {
  if (shape.empty()) return "scalar";
  std::string s;
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i) s += 'x';
    s += std::to_string(shape[i]);
  }
  return s;
}

std::vector<std::string> split_axes(std::string_view names) {
  std::vector<std::string> out;
  if (names.empty()) return out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = names.find(',', start);
    std::string_view part = names.substr(start, comma == std::string_view::npos ? names.npos : comma - start);
    while (!part.empty() && part.front() == ' ') part.remove_prefix(1);
    while (!part.empty() && part.back() == ' ') part.remove_suffix(1);
    out.emplace_back(part);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

std::string join_axes(const std::vector<std::string>& names) {
  std::string s;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i) s += ',';
    s += names[i];
  }
  return s;
}

Shape unravel_index(std::size_t linear, const Shape& shape) {
  Shape idx(shape.size());
  for (std::size_t i = shape.size(); i-- > 0;) {
    idx[i] = linear % shape[i];
    linear /= shape[i];
  }
  return idx;
}

template <typename T>
Tensor<T>::Tensor(Shape shape, std::vector<std::string> axes)
    : shape_(std::move(shape)), values_(shape_product(shape_), T(0)) {
  set_axes(std::move(axes));
}

template <typename T>
Tensor<T>::Tensor(Shape shape, std::vector<T> values, std::vector<std::string> axes)
    : shape_(std::move(shape)), values_(std::move(values)) {
  if (values_.size() != shape_product(shape_))
    throw InputError(detail::concat("tensor of shape ", shape_to_string(shape_), " needs ", shape_product(shape_),
                                    " values, got ", values_.size()));
  set_axes(std::move(axes));
}

template <typename T>
void Tensor<T>::set_axes(std::vector<std::string> axes) {
  if (!axes.empty() && axes.size() != shape_.size())
    throw InputError(detail::concat("axis names '", join_axes(axes), "' name ", axes.size(),
                                    " axes but the tensor of shape ", shape_to_string(shape_), " has ",
                                    shape_.size()));
  axes_ = std::move(axes);
}

template <typename T>
bool Tensor<T>::has_axis(std::string_view name) const {
  for (const auto& a : axes_)
    if (a == name) return true;
  return false;
}

template <typename T>
std::size_t Tensor<T>::axis(std::string_view name) const {
  for (std::size_t i = 0; i < axes_.size(); ++i)
    if (axes_[i] == name) return i;
  throw InputError(detail::concat("axis '", name, "' does not exist; the tensor's axes are '",
                                  axes_.empty() ? std::string("(unnamed)") : join_axes(axes_), "'"));
}

template <typename T>
Shape Tensor<T>::strides() const {
  Shape s(shape_.size(), 1);
  for (std::size_t i = shape_.size(); i-- > 1;) s[i - 1] = s[i] * shape_[i];
  return s;
}

template <typename T>
std::size_t Tensor<T>::offset(std::span<const std::size_t> index) const {
  APTK_CHECK(index.size() == shape_.size(), "index of order ", index.size(), " for a tensor of order ",
             shape_.size());
  std::size_t off = 0;
  for (std::size_t i = 0; i < index.size(); ++i) {
    APTK_CHECK(index[i] < shape_[i], "index ", index[i], " out of range ", shape_[i], " on axis ", i);
    off = off * shape_[i] + index[i];
  }
  return off;
}

template <typename T>
typename Tensor<T>::MatrixView Tensor<T>::matrix(std::size_t split) {
  APTK_CHECK(split <= shape_.size());
  return MatrixView(values_.data(), Eigen::Index(shape_product(shape_, 0, split)),
                    Eigen::Index(shape_product(shape_, split)));
}

template <typename T>
typename Tensor<T>::ConstMatrixView Tensor<T>::matrix(std::size_t split) const {
  APTK_CHECK(split <= shape_.size());
  return ConstMatrixView(values_.data(), Eigen::Index(shape_product(shape_, 0, split)),
                         Eigen::Index(shape_product(shape_, split)));
}

template <typename T>
typename Tensor<T>::Matrix Tensor<T>::unfold(std::size_t mode) const {
  APTK_CHECK(mode < shape_.size(), "mode ", mode, " of a tensor of order ", shape_.size());
  const Eigen::Index A = Eigen::Index(shape_product(shape_, 0, mode));
  const Eigen::Index In = Eigen::Index(shape_[mode]);
  const Eigen::Index B = Eigen::Index(shape_product(shape_, mode + 1));
  Matrix M(In, A * B);
  // Element (a, i, b) lives at ((a * In) + i) * B + b and goes to M(i, a * B + b).
  for (Eigen::Index a = 0; a < A; ++a)
    M.middleCols(a * B, B) = ConstMatrixView(values_.data() + std::size_t(a * In * B), In, B);
  return M;
}

template <typename T>
Tensor<T> Tensor<T>::fold(const Eigen::Ref<const Matrix>& M, std::size_t mode, Shape shape,
                          std::vector<std::string> axes) {
  APTK_CHECK(mode < shape.size(), "mode ", mode, " of a tensor of order ", shape.size());
  const Eigen::Index A = Eigen::Index(shape_product(shape, 0, mode));
  const Eigen::Index In = Eigen::Index(shape[mode]);
  const Eigen::Index B = Eigen::Index(shape_product(shape, mode + 1));
  if (M.rows() != In || M.cols() != A * B)
    throw InputError(detail::concat("cannot fold a ", M.rows(), "x", M.cols(), " matrix along mode ", mode,
                                    " into shape ", shape_to_string(shape), ": expected ", In, "x", A * B));
  Tensor out(std::move(shape), std::move(axes));
  for (Eigen::Index a = 0; a < A; ++a)
    MatrixView(out.values_.data() + std::size_t(a * In * B), In, B) = M.middleCols(a * B, B);
  return out;
}

template <typename T>
Tensor<T> Tensor<T>::reshaped(Shape shape, std::vector<std::string> axes) const& {
  Tensor copy = *this;
  return std::move(copy).reshaped(std::move(shape), std::move(axes));
}

template <typename T>
Tensor<T> Tensor<T>::reshaped(Shape shape, std::vector<std::string> axes) && {
  if (shape_product(shape) != values_.size())
    throw InputError(detail::concat("cannot reshape ", shape_to_string(shape_), " (", values_.size(),
                                    " values) to ", shape_to_string(shape)));
  return Tensor(std::move(shape), std::move(values_), std::move(axes));
}

template <typename T>
std::ptrdiff_t Tensor<T>::first_non_finite() const {
  if constexpr (std::is_floating_point_v<T>) {
    // An all-ones exponent is inf or NaN. Tested on the bits, chunk by chunk, so that the
    // loop vectorizes (a pass over a streamed block costs what reading it does).
    using Bits = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
    constexpr Bits kExponent = sizeof(T) == 4 ? Bits(0x7f800000u) : Bits(0x7ff0000000000000ull);
    constexpr std::size_t kChunk = 4096;
    const std::size_t n = values_.size();
    for (std::size_t c0 = 0; c0 < n; c0 += kChunk) {
      const std::size_t c1 = std::min(n, c0 + kChunk);
      Bits bad = 0;
      for (std::size_t i = c0; i < c1; ++i) {
        Bits b;
        std::memcpy(&b, &values_[i], sizeof b);
        bad |= Bits((b & kExponent) == kExponent);
      }
      if (bad)
        for (std::size_t i = c0; i < c1; ++i)
          if (!std::isfinite(values_[i])) return std::ptrdiff_t(i);
    }
  }
  return -1;
}

template <typename T>
void Tensor<T>::require_finite(std::string_view what, std::size_t offset, std::size_t offset_axis) const {
  const std::ptrdiff_t bad = first_non_finite();
  if (bad < 0) return;
  Shape idx = unravel_index(std::size_t(bad), shape_);
  if (offset_axis < idx.size()) idx[offset_axis] += offset;
  std::string where;
  for (std::size_t i = 0; i < idx.size(); ++i) where += (i ? ", " : "") + std::to_string(idx[i]);
  throw InputError(detail::concat(what, ": entry (", where, ") is ", values_[std::size_t(bad)], ", expected finite values"));
}

template class Tensor<float>;
template class Tensor<double>;
template class Tensor<std::int64_t>;
template class Tensor<std::uint8_t>;
template class Tensor<std::uint16_t>;

}  // namespace aptk
