// The skinny kernels with 512-bit vectors (8 doubles): the same tiles as AVX2's
// (skinny_tiles.inc), twice the FMA width. Built only where the compiler targets x86-64, with
// -mavx512f for this file alone; skinny_products.cpp calls it when the processor has AVX-512.
#include <immintrin.h>

#include <algorithm>
#include <vector>

#include "aptk/core/error.h"
#include "aptk/core/skinny_products.h"
#include "skinny_large.h"

namespace aptk::detail::avx512 {

using Eigen::Index;

struct S {
  using V = __m512d;
  static constexpr int lanes = 8;
  static V load(const double* p) { return _mm512_loadu_pd(p); }
  static void store(double* p, V v) { _mm512_storeu_pd(p, v); }
  static V fma(V a, V b, V c) { return _mm512_fmadd_pd(a, b, c); }
  static V broadcast(const double* x) { return _mm512_set1_pd(*x); }
  static V broadcast(const float* x) { return _mm512_set1_pd(double(*x)); }  // float data sum in double
  // Float sums (16 floats per vector), each folded into doubles.
  using F = __m512;
  static constexpr int flanes = 16;
  static F zerof() { return _mm512_setzero_ps(); }
  static F loadf(const float* p) { return _mm512_loadu_ps(p); }
  static F fmaf(F a, F b, F c) { return _mm512_fmadd_ps(a, b, c); }
  static F broadcastf(const float* x) { return _mm512_set1_ps(*x); }
  static void fold(double* y, F a) {
    _mm512_storeu_pd(y, _mm512_add_pd(_mm512_loadu_pd(y), _mm512_cvtps_pd(_mm512_castps512_ps256(a))));
    _mm512_storeu_pd(y + 8, _mm512_add_pd(_mm512_loadu_pd(y + 8), _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(a), 1)))));
  }
};

#include "skinny_tiles.inc"

template void times_skinny_large<false, float>(const Large<float>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void times_skinny_large<false, double>(const Large<double>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void times_skinny_large<true, float>(const Large<float>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void times_skinny_large<true, double>(const Large<double>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void transpose_times_skinny_large<false, float>(const Eigen::Ref<const Eigen::MatrixXd>&, const Large<float>&, Eigen::MatrixXd&);
template void transpose_times_skinny_large<false, double>(const Eigen::Ref<const Eigen::MatrixXd>&, const Large<double>&, Eigen::MatrixXd&);
template void transpose_times_skinny_large<true, float>(const Eigen::Ref<const Eigen::MatrixXd>&, const Large<float>&, Eigen::MatrixXd&);
template void transpose_times_skinny_large<true, double>(const Eigen::Ref<const Eigen::MatrixXd>&, const Large<double>&, Eigen::MatrixXd&);

template void times_skinny_float_large<false>(const Large<float>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void times_skinny_float_large<true>(const Large<float>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void transpose_times_skinny_float_large<false>(const Eigen::Ref<const Eigen::MatrixXd>&, const Large<float>&, Eigen::MatrixXd&);
template void transpose_times_skinny_float_large<true>(const Eigen::Ref<const Eigen::MatrixXd>&, const Large<float>&, Eigen::MatrixXd&);

}  // namespace aptk::detail::avx512
