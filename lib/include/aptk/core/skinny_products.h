// Products of a large dense matrix with a thin one, X B and W^T X, in a single
// streaming pass over X. They are the inner loop of NMF and of randomized
// range finders; BLAS GEMM handles these shapes (one side of 1..32 columns)
// poorly because it packs the large operand. Results do not depend on the
// thread count: every output entry is summed in a fixed order.
#pragma once

#include "aptk/core/eigen.h"

namespace aptk::detail {

/// Widest thin side the kernels handle; wider products should use GEMM.
constexpr Eigen::Index kSkinnyMaxWidth = 32;

/// Y = X B, X m x n, B n x k (k <= kSkinnyMaxWidth), Y m x k.
void times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& B,
                  Eigen::MatrixXd& Y);
/// G = W^T X, W m x k (k <= kSkinnyMaxWidth), X m x n, G k x n.
void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const Eigen::MatrixXd>& X,
                            Eigen::MatrixXd& G);

}  // namespace aptk::detail
