#include "aptk/core/skinny_products.h"

#include <algorithm>
#include <cstdlib>
#include <type_traits>
#include <vector>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define APTK_SKINNY_AVX2 1
#endif

#include "aptk/core/error.h"
#include "skinny_large.h"

namespace aptk::detail {

using Eigen::Index;

#ifdef APTK_SKINNY_AVX2
namespace avx2 {

struct S {
  using V = __m256d;
  static constexpr int lanes = 4;
  static V load(const double* p) { return _mm256_loadu_pd(p); }
  static void store(double* p, V v) { _mm256_storeu_pd(p, v); }
  static V fma(V a, V b, V c) { return _mm256_fmadd_pd(a, b, c); }
  static V broadcast(const double* x) { return _mm256_broadcast_sd(x); }
  static V broadcast(const float* x) { return _mm256_set1_pd(double(*x)); }  // float data sum in double
  // Float sums (8 floats per vector), each folded into doubles.
  using F = __m256;
  static constexpr int flanes = 8;
  static F zerof() { return _mm256_setzero_ps(); }
  static F loadf(const float* p) { return _mm256_loadu_ps(p); }
  static F fmaf(F a, F b, F c) { return _mm256_fmadd_ps(a, b, c); }
  static F broadcastf(const float* x) { return _mm256_broadcast_ss(x); }
  static void fold(double* y, F a) {
    _mm256_storeu_pd(y, _mm256_add_pd(_mm256_loadu_pd(y), _mm256_cvtps_pd(_mm256_castps256_ps128(a))));
    _mm256_storeu_pd(y + 4, _mm256_add_pd(_mm256_loadu_pd(y + 4), _mm256_cvtps_pd(_mm256_extractf128_ps(a, 1))));
  }
};

#include "skinny_tiles.inc"

}  // namespace avx2

namespace {

#ifdef APTK_SKINNY_AVX512
/// AVX-512 where the processor has it and the build compiled it (skinny_products_avx512.cpp):
/// twice the FMA width, and the same results bit for bit. APTK_NO_AVX512=1 in the
/// environment keeps AVX2 (to measure what AVX-512 buys).
bool use_avx512() {
  static const bool yes = __builtin_cpu_supports("avx512f") && !std::getenv("APTK_NO_AVX512");
  return yes;
}
#endif

template <bool RM, class T>
void times_skinny_large(const Large<T>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y, Sums sums) {
  if constexpr (std::is_same_v<T, float>) {
    if (sums == Sums::FloatChunks) {
#ifdef APTK_SKINNY_AVX512
      if (use_avx512()) return avx512::times_skinny_float_large<RM>(X, B, Y);
#endif
      return avx2::times_skinny_float_large<RM>(X, B, Y);
    }
  }
#ifdef APTK_SKINNY_AVX512
  if (use_avx512()) return avx512::times_skinny_large<RM, T>(X, B, Y);
#endif
  avx2::times_skinny_large<RM, T>(X, B, Y);
}

template <bool RM, class T>
void transpose_times_skinny_large(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G, Sums sums) {
  if constexpr (std::is_same_v<T, float>) {
    if (sums == Sums::FloatChunks) {
#ifdef APTK_SKINNY_AVX512
      if (use_avx512()) return avx512::transpose_times_skinny_float_large<RM>(W, X, G);
#endif
      return avx2::transpose_times_skinny_float_large<RM>(W, X, G);
    }
  }
#ifdef APTK_SKINNY_AVX512
  if (use_avx512()) return avx512::transpose_times_skinny_large<RM, T>(W, X, G);
#endif
  avx2::transpose_times_skinny_large<RM, T>(W, X, G);
}

}  // namespace

template <class T>
void times_skinny(const Eigen::Ref<const MatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y, Sums sums) {
  times_skinny_large<false, T>({X.data(), X.rows(), X.cols(), X.outerStride()}, B, Y, sums);
}
template <class T>
void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const MatrixT<T>>& X, Eigen::MatrixXd& G,
                            Sums sums) {
  transpose_times_skinny_large<false, T>(W, {X.data(), X.rows(), X.cols(), X.outerStride()}, G, sums);
}
template <class T>
void times_skinny_rows(const Eigen::Ref<const RowMatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y,
                       Sums sums) {
  times_skinny_large<true, T>({X.data(), X.rows(), X.cols(), X.outerStride()}, B, Y, sums);
}
template <class T>
void transpose_times_skinny_rows(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const RowMatrixT<T>>& X, Eigen::MatrixXd& G,
                                 Sums sums) {
  transpose_times_skinny_large<true, T>(W, {X.data(), X.rows(), X.cols(), X.outerStride()}, G, sums);
}

#else  // no AVX2/FMA: the BLAS products (still one call each; float data widened in blocks of columns)

template <class T>
void times_skinny(const Eigen::Ref<const MatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y, Sums) {
  if constexpr (std::is_same_v<T, double>) {
    Y.noalias() = X * B;
  } else {
    Y.setZero(X.rows(), B.cols());
    for (Index c0 = 0; c0 < X.cols(); c0 += 64) {
      const Index nc = std::min<Index>(64, X.cols() - c0);
      Y.noalias() += X.middleCols(c0, nc).template cast<double>() * B.middleRows(c0, nc);
    }
  }
}
template <class T>
void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const MatrixT<T>>& X, Eigen::MatrixXd& G, Sums) {
  if constexpr (std::is_same_v<T, double>) {
    G.noalias() = W.transpose() * X;
  } else {
    G.resize(W.cols(), X.cols());
    for (Index c0 = 0; c0 < X.cols(); c0 += 64) {
      const Index nc = std::min<Index>(64, X.cols() - c0);
      G.middleCols(c0, nc).noalias() = W.transpose() * X.middleCols(c0, nc).template cast<double>();
    }
  }
}
template <class T>
void times_skinny_rows(const Eigen::Ref<const RowMatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y, Sums) {
  Y.noalias() = X.template cast<double>() * B;
}
template <class T>
void transpose_times_skinny_rows(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const RowMatrixT<T>>& X, Eigen::MatrixXd& G,
                                 Sums) {
  G.noalias() = W.transpose() * X.template cast<double>();
}

#endif

namespace {
// One body for both layouts (M: a Ref of either): Z = M X, then Z^T M or Z^T Z.
template <class T, class M>
void block_times(const M& A, const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Z, Sums sums = Sums::Double) {
  if (X.cols() > kSkinnyMaxWidth) {
    Z.noalias() = A.template cast<double>() * X;
  } else if constexpr (M::IsRowMajor) {
    times_skinny_rows<T>(A, X, Z, sums);
  } else {
    times_skinny<T>(A, X, Z, sums);
  }
}

template <class T, class M>
void block_gram(const M& A, const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Gt, Sums sums) {
  Eigen::MatrixXd Z, part;
  block_times<T>(A, X, Z, sums);
  if (Z.cols() > kSkinnyMaxWidth) {
    Gt.noalias() += Z.transpose() * A.template cast<double>();
    return;
  }
  if constexpr (M::IsRowMajor) transpose_times_skinny_rows<T>(Z, A, part, sums);
  else transpose_times_skinny<T>(Z, A, part, sums);
  Gt += part;
}

template <class T, class M>
void block_projected_gram(const M& A, const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& H) {
  Eigen::MatrixXd Z;
  block_times<T>(A, X, Z);
  H.noalias() += Z.transpose() * Z;
}
}  // namespace

template <class T>
void add_block_gram(const Eigen::Ref<const MatrixT<T>, 0, Eigen::OuterStride<>>& M, const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Gt,
                    Sums sums) {
  block_gram<T>(M, X, Gt, sums);
}
template <class T>
void add_block_gram(const Eigen::Ref<const RowMatrixT<T>, 0, Eigen::OuterStride<>>& M, const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Gt,
                    Sums sums) {
  block_gram<T>(M, X, Gt, sums);
}
template <class T>
void add_block_projected_gram(const Eigen::Ref<const MatrixT<T>, 0, Eigen::OuterStride<>>& M, const Eigen::Ref<const Eigen::MatrixXd>& X,
                              Eigen::MatrixXd& H) {
  block_projected_gram<T>(M, X, H);
}
template <class T>
void add_block_projected_gram(const Eigen::Ref<const RowMatrixT<T>, 0, Eigen::OuterStride<>>& M, const Eigen::Ref<const Eigen::MatrixXd>& X,
                              Eigen::MatrixXd& H) {
  block_projected_gram<T>(M, X, H);
}

template void add_block_gram<float>(const Eigen::Ref<const Eigen::MatrixXf, 0, Eigen::OuterStride<>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void add_block_gram<double>(const Eigen::Ref<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void add_block_gram<float>(const Eigen::Ref<const RowMatrixT<float>, 0, Eigen::OuterStride<>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void add_block_gram<double>(const Eigen::Ref<const RowMatrixT<double>, 0, Eigen::OuterStride<>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void add_block_projected_gram<float>(const Eigen::Ref<const Eigen::MatrixXf, 0, Eigen::OuterStride<>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void add_block_projected_gram<double>(const Eigen::Ref<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void add_block_projected_gram<float>(const Eigen::Ref<const RowMatrixT<float>, 0, Eigen::OuterStride<>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void add_block_projected_gram<double>(const Eigen::Ref<const RowMatrixT<double>, 0, Eigen::OuterStride<>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);

template void times_skinny<float>(const Eigen::Ref<const Eigen::MatrixXf>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void times_skinny<double>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void transpose_times_skinny<float>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const Eigen::MatrixXf>&, Eigen::MatrixXd&, Sums);
template void transpose_times_skinny<double>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void times_skinny_rows<float>(const Eigen::Ref<const RowMatrixT<float>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void times_skinny_rows<double>(const Eigen::Ref<const RowMatrixT<double>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&, Sums);
template void transpose_times_skinny_rows<float>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const RowMatrixT<float>>&, Eigen::MatrixXd&, Sums);
template void transpose_times_skinny_rows<double>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const RowMatrixT<double>>&, Eigen::MatrixXd&, Sums);

}  // namespace aptk::detail
