// Products of a large dense matrix with a thin one, X B and W^T X, in a single
// streaming pass over X. X may be float32 (read as stored, widened to double in
// registers, or summed in float chunks where asked: Sums) or float64; the thin side and
// every result are double. They are the inner loop of NMF and of randomized
// range finders; BLAS GEMM handles these shapes (one side of 1..32 columns)
// poorly because it packs the large operand. Results do not depend on the
// thread count: every output entry is summed in a fixed order.
#pragma once

#include <algorithm>

#include "aptk/core/eigen.h"

namespace aptk::detail {

/// Widest thin side the kernels handle; wider products should use GEMM.
constexpr Eigen::Index kSkinnyMaxWidth = 32;

/// How a float32 matrix's products are summed.
/// - Double (the default): float entries widened in registers and every sum in double, so a
///   float matrix and its double copy give the same bits.
/// - FloatChunks: entries, the thin side and the sums in float, each sum folded into a double
///   every 64 terms (skinny_tiles.inc, "Float sums"). Twice the vector lanes, for an error per
///   output within about 66 u (u = 2^-24) of the sum of its terms' magnitudes; storing the data
///   as float already cost u per entry. For sketches, whose subspace needs no more.
/// Double data, and builds without AVX2, always sum in double.
enum class Sums { Double, FloatChunks };

template <class T>
using MatrixT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
template <class T>
using RowMatrixT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Y = X B, X m x n, B n x k (k <= kSkinnyMaxWidth), Y m x k. T: float or double.
template <class T>
void times_skinny(const Eigen::Ref<const MatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y,
                  Sums sums = Sums::Double);
/// G = W^T X, W m x k (k <= kSkinnyMaxWidth), X m x n, G k x n.
template <class T>
void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const MatrixT<T>>& X,
                            Eigen::MatrixXd& G, Sums sums = Sums::Double);

/// The same for a row-major X (a block of rows read from a file, a C-order array): each row
/// a sequential stream, no transposed copy.
template <class T>
void times_skinny_rows(const Eigen::Ref<const RowMatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B,
                       Eigen::MatrixXd& Y, Sums sums = Sums::Double);
template <class T>
void transpose_times_skinny_rows(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const RowMatrixT<T>>& X,
                                 Eigen::MatrixXd& G, Sums sums = Sums::Double);

/// Rows per block for the Gram passes below over a matrix of n columns: 32768 / n (256 KiB of
/// doubles) but at least 256, where the kernels' cost per call stops mattering (a 20000 x 2000
/// block Krylov SVD: 0.29 s with 64-row blocks, 0.18 s with 256; the last-level cache keeps a
/// block between its two products).
inline Eigen::Index gram_block_rows(Eigen::Index n) {
  return std::max<Eigen::Index>(256, (Eigen::Index(1) << 15) / std::max<Eigen::Index>(1, n));
}

/// Gram passes over a block M of rows of a tall matrix (either layout), the block read once and
/// applied twice while in cache: G^T += (M X)^T M, i.e. G += M^T M X, and H += (M X)^T (M X).
/// The skinny kernels up to kSkinnyMaxWidth columns of X, GEMM on M widened to double past it.
/// (The stride is spelled out: clang mangles Ref's defaulted, T-dependent stride differently in
/// different translation units, and a static link then misses the instantiations.)
template <class T>
void add_block_gram(const Eigen::Ref<const MatrixT<T>, 0, Eigen::OuterStride<>>& M, const Eigen::Ref<const Eigen::MatrixXd>& X,
                    Eigen::MatrixXd& Gt, Sums sums = Sums::Double);
template <class T>
void add_block_gram(const Eigen::Ref<const RowMatrixT<T>, 0, Eigen::OuterStride<>>& M, const Eigen::Ref<const Eigen::MatrixXd>& X,
                    Eigen::MatrixXd& Gt, Sums sums = Sums::Double);
template <class T>
void add_block_projected_gram(const Eigen::Ref<const MatrixT<T>, 0, Eigen::OuterStride<>>& M, const Eigen::Ref<const Eigen::MatrixXd>& X,
                              Eigen::MatrixXd& H);
template <class T>
void add_block_projected_gram(const Eigen::Ref<const RowMatrixT<T>, 0, Eigen::OuterStride<>>& M, const Eigen::Ref<const Eigen::MatrixXd>& X,
                              Eigen::MatrixXd& H);

/// The double overloads without naming T (Eigen expressions do not deduce it).
inline void times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& B,
                         Eigen::MatrixXd& Y) {
  times_skinny<double>(X, B, Y);
}
inline void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const Eigen::MatrixXd>& X,
                                   Eigen::MatrixXd& G) {
  transpose_times_skinny<double>(W, X, G);
}

}  // namespace aptk::detail
