#include "aptk/core/h5_matrix_operator.h"

#include <algorithm>
#include <cmath>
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
  const std::size_t lead_bytes = shape_product(shape_, 1) * sizeof(double);
  leading_per_block_ = std::clamp<std::size_t>(options_.block_bytes / lead_bytes, 1, shape_[0]);
}

template <class Body>
void H5MatrixOperator::for_each_block(Body&& body) const {
  const std::size_t lead = shape_[0];
  const bool vector = file_.shape(dataset_).size() == 1;
  for (std::size_t first = 0; first < lead; first += leading_per_block_) {
    const std::size_t count = std::min(leading_per_block_, lead - first);
    Tensor<double> t = file_.read_rows<double>(dataset_, first, count);
    if (vector) t = std::move(t).reshaped({count, 1});
    t.require_finite(file_.where(dataset_), first);
    body(Index(first * inner_), std::as_const(t).matrix(options_.row_axes));
  }
}

void H5MatrixOperator::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols_, "A X");
  Y.resize(rows_, X.cols());
  for_each_block([&](Index r0, const auto& B) { Y.middleRows(r0, B.rows()).noalias() = B * X; });
}

void H5MatrixOperator::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, rows_, "A^T X");
  Y.setZero(cols_, X.cols());
  for_each_block([&](Index r0, const auto& B) { Y.noalias() += B.transpose() * X.middleRows(r0, B.rows()); });
}

std::optional<double> H5MatrixOperator::squared_norm() const {
  if (!norm2_) {
    double s = 0;
    for_each_block([&](Index, const auto& B) { s += B.squaredNorm(); });
    norm2_ = s;
  }
  return norm2_;
}

std::string H5MatrixOperator::describe() const {
  return concat(file_.where(dataset_), " (", rows_, " x ", cols_, ", streamed in blocks of ", block_rows(), " rows)");
}

}  // namespace aptk
