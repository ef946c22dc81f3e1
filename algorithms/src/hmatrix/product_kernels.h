// Small kernels shared by the H- and H²-matrix products (internal).
#pragma once

#include <algorithm>
#include <type_traits>
#include <utility>
#include <vector>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

#include "aptk/algorithms/hmatrix/cluster_tree.h"

namespace aptk::detail {

/// The output ranges products are parallel over: the tree cut where it first has this many
/// nodes (or its leaves). Fixed, not the thread count, so every sum runs in the same order.
inline constexpr std::size_t kProductRanges = 64;

inline std::vector<std::pair<Eigen::Index, Eigen::Index>> tree_cut(const ClusterTree& t) {
  std::vector<int> cut{t.root()};
  for (;;) {
    if (cut.size() >= kProductRanges) break;
    // Split the largest inner node of the cut.
    auto largest = cut.end();
    for (auto it = cut.begin(); it != cut.end(); ++it)
      if (!t.node(*it).leaf() && (largest == cut.end() || t.node(*it).size() > t.node(*largest).size())) largest = it;
    if (largest == cut.end()) break;
    const ClusterNode& n = t.node(*largest);
    *largest = n.left;
    cut.push_back(n.right);
  }
  std::vector<std::pair<Eigen::Index, Eigen::Index>> ranges;
  for (int v : cut) ranges.push_back({t.node(v).begin, t.node(v).end});
  std::sort(ranges.begin(), ranges.end());
  return ranges;
}

#if defined(__AVX2__) && defined(__FMA__)
/// Matrices whose columns lie at most this far apart (a small matrix of its own, not rows of a
/// tall one) take axpy_short_columns.
inline constexpr Eigen::Index kShortColumns = 32;

/// y += F t for short columns: rows eight at a time held in registers across all k columns,
/// the even and odd columns in separate accumulators so that two FMA chains run at once.
inline void axpy_short_columns(double* y, const double* F, Eigen::Index ld, Eigen::Index m, Eigen::Index k,
                               const double* t) {
  Eigen::Index i0 = 0;
  for (; i0 + 8 <= m; i0 += 8) {
    __m256d e0 = _mm256_loadu_pd(y + i0), e1 = _mm256_loadu_pd(y + i0 + 4);
    __m256d o0 = _mm256_setzero_pd(), o1 = o0;
    Eigen::Index l = 0;
    for (; l + 2 <= k; l += 2) {
      const double* f = F + l * ld + i0;
      const __m256d te = _mm256_broadcast_sd(t + l), to = _mm256_broadcast_sd(t + l + 1);
      e0 = _mm256_fmadd_pd(_mm256_loadu_pd(f), te, e0);
      e1 = _mm256_fmadd_pd(_mm256_loadu_pd(f + 4), te, e1);
      o0 = _mm256_fmadd_pd(_mm256_loadu_pd(f + ld), to, o0);
      o1 = _mm256_fmadd_pd(_mm256_loadu_pd(f + ld + 4), to, o1);
    }
    if (l < k) {
      const double* f = F + l * ld + i0;
      const __m256d te = _mm256_broadcast_sd(t + l);
      e0 = _mm256_fmadd_pd(_mm256_loadu_pd(f), te, e0);
      e1 = _mm256_fmadd_pd(_mm256_loadu_pd(f + 4), te, e1);
    }
    _mm256_storeu_pd(y + i0, _mm256_add_pd(e0, o0));
    _mm256_storeu_pd(y + i0 + 4, _mm256_add_pd(e1, o1));
  }
  for (; i0 + 4 <= m; i0 += 4) {
    __m256d e = _mm256_loadu_pd(y + i0), o = _mm256_setzero_pd();
    Eigen::Index l = 0;
    for (; l + 2 <= k; l += 2) {
      const double* f = F + l * ld + i0;
      e = _mm256_fmadd_pd(_mm256_loadu_pd(f), _mm256_broadcast_sd(t + l), e);
      o = _mm256_fmadd_pd(_mm256_loadu_pd(f + ld), _mm256_broadcast_sd(t + l + 1), o);
    }
    if (l < k) e = _mm256_fmadd_pd(_mm256_loadu_pd(F + l * ld + i0), _mm256_broadcast_sd(t + l), e);
    _mm256_storeu_pd(y + i0, _mm256_add_pd(e, o));
  }
  for (; i0 < m; ++i0) {
    double s = y[i0];
    for (Eigen::Index l = 0; l < k; ++l) s += F[l * ld + i0] * t[l];
    y[i0] = s;
  }
}
#endif

/// y += F t for a column-major F (m x k, leading dimension ld). A small matrix of its own
/// (H²-matrix couplings, transfers and leaf bases, at most 32 x 32) with AVX2: eight rows at a
/// time in registers over all columns, y read and written once. Rows of a tall matrix (the
/// H-matrix's 32-row pieces of its factors, whose columns lie far apart): four columns per pass
/// over y, which streams each column's piece whole, in plain loops the compiler vectorizes (a
/// quarter faster there than eight rows at a time). For the 16-32-row blocks of H- and
/// H²-matrices, Eigen's expressions on dynamic blocks spend as much on peeling and tails as on
/// the arithmetic, and a BLAS call's dispatch costs more than the arithmetic.
inline void axpy_columns(double* y, const double* F, Eigen::Index ld, Eigen::Index m, Eigen::Index k, const double* t) {
#if defined(__AVX2__) && defined(__FMA__)
  if (ld <= kShortColumns) return axpy_short_columns(y, F, ld, m, k, t);
#endif
  Eigen::Index l = 0;
  for (; l + 4 <= k; l += 4) {
    const double *f0 = F + l * ld, *f1 = f0 + ld, *f2 = f1 + ld, *f3 = f2 + ld;
    const double t0 = t[l], t1 = t[l + 1], t2 = t[l + 2], t3 = t[l + 3];
#pragma omp simd
    for (Eigen::Index i = 0; i < m; ++i) y[i] += f0[i] * t0 + f1[i] * t1 + f2[i] * t2 + f3[i] * t3;
  }
  for (; l < k; ++l) {
    const double* f = F + l * ld;
    const double tl = t[l];
#pragma omp simd
    for (Eigen::Index i = 0; i < m; ++i) y[i] += f[i] * tl;
  }
}

/// y += F^T x for a column-major F (m x k, leading dimension ld): four dot products per pass over x.
inline void dot_columns(double* y, const double* F, Eigen::Index ld, Eigen::Index m, Eigen::Index k, const double* x) {
  Eigen::Index l = 0;
#if defined(__AVX2__) && defined(__FMA__)
  // The four sums leave their vector accumulators through one 4 x 4 transpose-and-add (two
  // hadds, two lane permutes): H²-matrix couplings are about 20 x 20, so the reductions that
  // the compiler emits one sum at a time cost as much as the multiplications.
  for (; l + 4 <= k; l += 4) {
    const double *f0 = F + l * ld, *f1 = f0 + ld, *f2 = f1 + ld, *f3 = f2 + ld;
    __m256d a0 = _mm256_setzero_pd(), a1 = a0, a2 = a0, a3 = a0;
    Eigen::Index i = 0;
    for (; i + 4 <= m; i += 4) {
      const __m256d xi = _mm256_loadu_pd(x + i);
      a0 = _mm256_fmadd_pd(_mm256_loadu_pd(f0 + i), xi, a0);
      a1 = _mm256_fmadd_pd(_mm256_loadu_pd(f1 + i), xi, a1);
      a2 = _mm256_fmadd_pd(_mm256_loadu_pd(f2 + i), xi, a2);
      a3 = _mm256_fmadd_pd(_mm256_loadu_pd(f3 + i), xi, a3);
    }
    const __m256d h01 = _mm256_hadd_pd(a0, a1), h23 = _mm256_hadd_pd(a2, a3);
    __m256d sum = _mm256_add_pd(_mm256_permute2f128_pd(h01, h23, 0x20), _mm256_permute2f128_pd(h01, h23, 0x31));
    if (i < m) {
      alignas(32) double tail[4] = {0, 0, 0, 0};
      for (; i < m; ++i) {
        tail[0] += f0[i] * x[i];
        tail[1] += f1[i] * x[i];
        tail[2] += f2[i] * x[i];
        tail[3] += f3[i] * x[i];
      }
      sum = _mm256_add_pd(sum, _mm256_load_pd(tail));
    }
    _mm256_storeu_pd(y + l, _mm256_add_pd(_mm256_loadu_pd(y + l), sum));
  }
#endif
  for (; l + 4 <= k; l += 4) {
    const double *f0 = F + l * ld, *f1 = f0 + ld, *f2 = f1 + ld, *f3 = f2 + ld;
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
#pragma omp simd reduction(+ : s0, s1, s2, s3)
    for (Eigen::Index i = 0; i < m; ++i) {
      s0 += f0[i] * x[i];
      s1 += f1[i] * x[i];
      s2 += f2[i] * x[i];
      s3 += f3[i] * x[i];
    }
    y[l] += s0;
    y[l + 1] += s1;
    y[l + 2] += s2;
    y[l + 3] += s3;
  }
  for (; l < k; ++l) {
    const double* f = F + l * ld;
    double s = 0;
#pragma omp simd reduction(+ : s)
    for (Eigen::Index i = 0; i < m; ++i) s += f[i] * x[i];
    y[l] += s;
  }
}

/// The raw kernels read columns of column-major storage: F column-major with unit inner
/// stride, vectors with unit stride (checked at compile time).
template <class Y, class F, class T>
constexpr void check_layouts() {
  using YY = std::decay_t<Y>;
  using FF = std::decay_t<F>;
  using TT = std::decay_t<T>;
  static_assert(!FF::IsRowMajor && FF::InnerStrideAtCompileTime == 1, "F must be column-major with unit inner stride");
  static_assert(YY::ColsAtCompileTime == 1 && YY::InnerStrideAtCompileTime == 1, "y must be a unit-stride column");
  static_assert(TT::ColsAtCompileTime == 1 && TT::InnerStrideAtCompileTime == 1, "x must be a unit-stride column");
}

/// y += F t for Eigen blocks with unit inner strides (columns of column-major storage).
template <class Y, class F, class T>
void add_columns(Y&& y, const F& f, const T& t) {
  check_layouts<Y, F, T>();
  axpy_columns(y.data(), f.data(), f.outerStride(), f.rows(), f.cols(), t.data());
}

/// y += F^T x for the same blocks.
template <class Y, class F, class X>
void add_dots(Y&& y, const F& f, const X& x) {
  check_layouts<Y, F, X>();
  dot_columns(y.data(), f.data(), f.outerStride(), f.rows(), f.cols(), x.data());
}

/// The rows of X (original order) in the tree's order, and back.
inline Eigen::MatrixXd to_tree_order(const Eigen::Ref<const Eigen::MatrixXd>& X, const ClusterTree& t) {
  Eigen::MatrixXd Xp(X.rows(), X.cols());
  for (Eigen::Index i = 0; i < X.rows(); ++i) Xp.row(i) = X.row(t.perm()[std::size_t(i)]);
  return Xp;
}
inline Eigen::MatrixXd from_tree_order(const Eigen::MatrixXd& Yp, const ClusterTree& t) {
  Eigen::MatrixXd Y(Yp.rows(), Yp.cols());
  for (Eigen::Index i = 0; i < Yp.rows(); ++i) Y.row(t.perm()[std::size_t(i)]) = Yp.row(i);
  return Y;
}

}  // namespace aptk::detail
