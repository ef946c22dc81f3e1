// Multilinear algebra on row-major tensors: mode-n products and the Gram
// matrices of unfoldings, without forming the unfolding.
//
// A tensor T of shape (I_1, ..., I_N) is seen, for mode n, as (A, I_n, B) with
// A = I_1 ... I_{n-1} and B = I_{n+1} ... I_N; every operation is a sequence of
// BLAS-3 products on row-major slices, so no permuted copy is made.
#pragma once

#include <cstddef>
#include <optional>

#include "aptk/core/eigen.h"
#include "aptk/core/linear_operator.h"
#include "aptk/core/tensor.h"

namespace aptk {

/// Y = T x_n M: every mode-n fibre multiplied by M (J x I_n); Y has I_n replaced by J.
/// Axis names are kept.
Tensor<double> mode_product(const Tensor<double>& T, const Eigen::MatrixXd& M, std::size_t mode);
/// Y = T x_n M^T (the projection used by Tucker decompositions). A float32 T is widened to
/// double a block of rows at a time; Y is double.
Tensor<double> mode_product_transposed(const Tensor<double>& T, const Eigen::MatrixXd& M, std::size_t mode);
Tensor<double> mode_product_transposed(const Tensor<float>& T, const Eigen::MatrixXd& M, std::size_t mode);
/// G = T_(n) T_(n)^T (I_n x I_n), summed in double in a fixed order (float32 widened in blocks).
Eigen::MatrixXd unfolding_gram(const Tensor<double>& T, std::size_t mode);
Eigen::MatrixXd unfolding_gram(const Tensor<float>& T, std::size_t mode);
/// ||T||_F^2, summed in double.
double squared_norm(const Tensor<double>& T);
double squared_norm(const Tensor<float>& T);

/// Eigen-decomposition of a Gram matrix as singular values and leading left
/// singular vectors: sigma_i = sqrt(lambda_i) in decreasing order, U = the
/// first r eigenvectors, each with its largest-magnitude entry positive.
void leading_singular_vectors(const Eigen::MatrixXd& gram, int r, Eigen::MatrixXd& U, Eigen::VectorXd& sigma);
/// The sign convention of leading_singular_vectors: each column's largest-magnitude entry positive.
void largest_entry_positive(Eigen::MatrixXd& U);

/// The mode-n unfolding T_(n) as a matrix-free operator: I_n x J, J the product of the other
/// modes, column j = a B + b for the indices a before the mode and b after it. A view of T,
/// which must outlive it. The first and the last mode's unfoldings are dense matrices in T's
/// storage (thin products stream T once through the skinny kernels); the others are applied
/// slice by slice, summed in a fixed order. Truncated SVDs of unfoldings (the randomized HOSVD)
/// run on it. Scalar float or double: float32 data are read as stored, every sum in double.
template <class Scalar>
class UnfoldingOperator final : public LinearOperator {
 public:
  /// `squared_norm`: ||T||_F^2 where the caller knows it (saves a pass when an SVD asks).
  UnfoldingOperator(const Tensor<Scalar>& T, std::size_t mode, std::optional<double> squared_norm = std::nullopt);
  Eigen::Index rows() const override { return In_; }
  Eigen::Index cols() const override { return A_ * B_; }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  std::optional<double> squared_norm() const override;
  std::string describe() const override;

  // Passes for the unfolding's short side (left singular vectors without any J-long block):
  // each reads T once, a block of columns of T_(n) at a time, and keeps only I_n-row results.
  /// T_(n) T_(n)^T X: each block of columns is applied twice while it is in cache. `sketch`:
  /// float32 data summed in float chunks (LinearOperator::apply_gram_sketch).
  Eigen::MatrixXd gram_times(const Eigen::Ref<const Eigen::MatrixXd>& X, bool sketch = false) const;
  /// (T_(n)^T X)^T (T_(n)^T X), without storing T_(n)^T X.
  Eigen::MatrixXd projected_gram(const Eigen::Ref<const Eigen::MatrixXd>& X) const;

 private:
  /// Rows [first, first + count) of the first or last mode's unfolding transposed (the tall
  /// matrix in T's storage), widened to double.
  Eigen::MatrixXd tall_rows(Eigen::Index first, Eigen::Index count) const;

  const Tensor<Scalar>& T_;
  std::size_t mode_;
  Eigen::Index A_, In_, B_;
  std::optional<double> squared_norm_;
};

extern template class UnfoldingOperator<float>;
extern template class UnfoldingOperator<double>;

}  // namespace aptk
