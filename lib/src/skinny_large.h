// What the skinny kernels' instruction-set variants share: the view of the large operand
// and the AVX-512 entry points (skinny_products_avx512.cpp, compiled with -mavx512f alone, so
// that the rest of aptk keeps the build's instruction set).
#pragma once

#include "aptk/core/eigen.h"

namespace aptk::detail {

/// A strided view of the large operand: m x n, leading dimension ld.
template <class T>
struct Large {
  const T* data;
  Eigen::Index m, n, ld;
};

namespace avx512 {
/// Y = X B and G = W^T X; RM: X row-major. Instantiated for float and double.
template <bool RM, class T>
void times_skinny_large(const Large<T>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y);
template <bool RM, class T>
void transpose_times_skinny_large(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G);
/// The same for float data in float sums (skinny_tiles.inc, "Float sums").
template <bool RM>
void times_skinny_float_large(const Large<float>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y);
template <bool RM>
void transpose_times_skinny_float_large(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<float>& X, Eigen::MatrixXd& G);
}  // namespace avx512

}  // namespace aptk::detail
