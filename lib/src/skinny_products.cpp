#include "aptk/core/skinny_products.h"

#include <algorithm>
#include <type_traits>
#include <vector>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define APTK_SKINNY_AVX2 1
#endif

#include "aptk/core/error.h"

namespace aptk::detail {

using Eigen::Index;

#ifdef APTK_SKINNY_AVX2
namespace {

// Register-blocked micro-kernels in the style of BLIS: the thin side (k <= 16)
// is padded to NV vectors of 4 doubles; a tile of R rows (or columns) x NV
// vectors of accumulators stays in the 16 ymm registers while the large
// operand streams through once.

constexpr Index kColumnBlock = 64;  // X B: columns per pass over a row tile (keeps X's lines in L1)
constexpr Index kRowBlock = 960;    // X B: most rows per task (a multiple of every tile height)
constexpr Index kTileRows = 48;     // X B: a multiple of every tile height
constexpr Index kPrefetchBytes = 512; // X B: how far down a column to prefetch

/// One entry of X, widened to double and broadcast to 4 lanes (float data accumulate in double).
inline __m256d broadcast(const double* x) { return _mm256_broadcast_sd(x); }
inline __m256d broadcast(const float* x) { return _mm256_set1_pd(double(*x)); }

/// X's entry (i, c): column-major (RM false) or row-major, leading dimension ld.
template <bool RM, class T>
inline const T* entry(const T* X, Index ld, Index i, Index c) {
  return RM ? X + i * ld + c : X + c * ld + i;
}

/// Ys (rows x 4 NV, row-major) += X[i0 + r, c] * Bt[c, :] for rows r < R, columns [c0, c1).
template <int NV, int R, bool RM, class T>
inline void xb_tile(const T* X, Index ldx, Index i0, Index c0, Index c1, const double* Bt, double* Ys) {
  __m256d acc[R][NV];
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NV; ++v) acc[r][v] = _mm256_loadu_pd(Ys + (r * NV + v) * 4);
  for (Index c = c0; c < c1; ++c) {
    // Column-major, the next tiles read further down the same columns: fetch ahead, since
    // the hardware prefetcher does not follow 64 interleaved column streams. Row-major,
    // the R rows are R sequential streams, which it does follow.
    if constexpr (!RM) _mm_prefetch(reinterpret_cast<const char*>(entry<RM>(X, ldx, i0, c)) + kPrefetchBytes, _MM_HINT_T0);
    __m256d b[NV];
    for (int v = 0; v < NV; ++v) b[v] = _mm256_loadu_pd(Bt + (c * NV + v) * 4);
    for (int r = 0; r < R; ++r) {
      const __m256d xr = broadcast(entry<RM>(X, ldx, i0 + r, c));
      for (int v = 0; v < NV; ++v) acc[r][v] = _mm256_fmadd_pd(xr, b[v], acc[r][v]);
    }
  }
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NV; ++v) _mm256_storeu_pd(Ys + (r * NV + v) * 4, acc[r][v]);
}

/// A strided view of the large operand: m x n, leading dimension ld.
template <class T>
struct Large {
  const T* data;
  Index m, n, ld;
};

template <int NV, int R, bool RM, class T>
void times_skinny_avx2(const Large<T>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  const Index m = X.m, n = X.n, k = B.cols(), kp = 4 * NV;
  std::vector<double> Bt(std::size_t(n * kp), 0.0);  // B^T padded: column c holds kp weights
  for (Index c = 0; c < n; ++c)
    for (Index j = 0; j < k; ++j) Bt[std::size_t(c * kp + j)] = B(c, j);
  Y.resize(m, k);
  // At least 8 tasks when X has few rows (a transposed block: rows are its columns). Each
  // row is summed over the columns in order whatever the split, so the result does not
  // depend on the block size or the thread count.
  const Index row_block = std::clamp<Index>((m / 8 + kTileRows - 1) / kTileRows * kTileRows, kTileRows, kRowBlock);
  const Index blocks = (m + row_block - 1) / row_block;
#pragma omp parallel
  {
    std::vector<double> Ys(std::size_t(row_block * kp));
#pragma omp for schedule(dynamic)
    for (Index blk = 0; blk < blocks; ++blk) {
      const Index i0 = blk * row_block, rows = std::min(row_block, m - i0);
      std::fill(Ys.begin(), Ys.end(), 0.0);
      const Index full = rows / R * R;
      // Row-major, whole rows per tile: R long sequential streams for the prefetcher.
      const Index column_block = RM ? n : kColumnBlock;
      for (Index c0 = 0; c0 < n; c0 += column_block) {
        const Index c1 = std::min(n, c0 + column_block);
        for (Index i = 0; i < full; i += R) xb_tile<NV, R, RM, T>(X.data, X.ld, i0 + i, c0, c1, Bt.data(), Ys.data() + i * kp);
        for (Index i = full; i < rows; ++i) xb_tile<NV, 1, RM, T>(X.data, X.ld, i0 + i, c0, c1, Bt.data(), Ys.data() + i * kp);
      }
      for (Index i = 0; i < rows; ++i)
        for (Index j = 0; j < k; ++j) Y(i0 + i, j) = Ys[std::size_t(i * kp + j)];
    }
  }
}

/// Gt[c, :] += sum_i X[i, c] Wr[i - r0, :] for columns c0 + s (s < C), rows [r0, r1).
template <int NV, int C, bool RM, class T>
inline void wtx_tile(const T* X, Index ldx, Index c0, Index r0, Index r1, const double* Wr, double* Gt) {
  __m256d acc[C][NV];
  for (int s = 0; s < C; ++s)
    for (int v = 0; v < NV; ++v) acc[s][v] = _mm256_loadu_pd(Gt + ((c0 + s) * NV + v) * 4);
  for (Index i = r0; i < r1; ++i) {
    // Row-major, a tile reads a few entries of each row, 2 KiB or more apart: fetch the
    // lines the next tiles need, which no hardware prefetcher predicts.
    if constexpr (RM) _mm_prefetch(reinterpret_cast<const char*>(entry<RM>(X, ldx, i, c0)) + kPrefetchBytes / 4, _MM_HINT_T0);
    __m256d w[NV];
    for (int v = 0; v < NV; ++v) w[v] = _mm256_loadu_pd(Wr + ((i - r0) * NV + v) * 4);
    for (int s = 0; s < C; ++s) {
      const __m256d xs = broadcast(entry<RM>(X, ldx, i, c0 + s));
      for (int v = 0; v < NV; ++v) acc[s][v] = _mm256_fmadd_pd(xs, w[v], acc[s][v]);
    }
  }
  for (int s = 0; s < C; ++s)
    for (int v = 0; v < NV; ++v) _mm256_storeu_pd(Gt + ((c0 + s) * NV + v) * 4, acc[s][v]);
}

template <int NV, int C, bool RM, class T>
void transpose_times_skinny_avx2(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G) {
  const Index m = X.m, n = X.n, k = W.cols(), kp = 4 * NV;
  std::vector<double> Gt(std::size_t(n * kp), 0.0);
  // Rows in blocks whose slice of W stays in L2; the column tiles of each block
  // are shared among the threads, so every G(j, c) is summed by one thread in
  // row-block order whatever the thread count. Each block's slice of W is copied
  // row-major and padded into one small buffer: no m x kp copy (fresh memory costs
  // a page fault per 4 KiB).
  const Index rows_per_block = std::max<Index>(256, (Index(128) * 1024) / (8 * kp));
  std::vector<double> Wr(std::size_t(std::min(m, rows_per_block) * kp), 0.0);
  const Index tiles = (n + C - 1) / C;
  for (Index r0 = 0; r0 < m; r0 += rows_per_block) {
    const Index r1 = std::min(m, r0 + rows_per_block);
    for (Index j = 0; j < k; ++j)
      for (Index i = r0; i < r1; ++i) Wr[std::size_t((i - r0) * kp + j)] = W(i, j);
    const double* w = Wr.data();
#pragma omp parallel for schedule(static)
    for (Index t = 0; t < tiles; ++t) {
      const Index c0 = t * C;
      if (c0 + C <= n)
        wtx_tile<NV, C, RM, T>(X.data, X.ld, c0, r0, r1, w, Gt.data());
      else
        for (Index c = c0; c < n; ++c) wtx_tile<NV, 1, RM, T>(X.data, X.ld, c, r0, r1, w, Gt.data());
    }
  }
  G.resize(k, n);
  for (Index c = 0; c < n; ++c)
    for (Index j = 0; j < k; ++j) G(j, c) = Gt[std::size_t(c * kp + j)];
}

/// W^T X for a row-major X. A tile of columns walks down the rows as in the column-major
/// case, but over chunks of kChunkRows rows that stay in L2, so that each line of X comes
/// from memory once although several column tiles read it. Each task sums a fixed range
/// of rows into its own partial G, and the partials are added in task order: the result
/// does not depend on the thread count.
constexpr Index kChunkRows = 64;

template <int NV, int C, class T>
void transpose_times_skinny_rows_avx2(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G) {
  const Index m = X.m, n = X.n, k = W.cols(), kp = 4 * NV;
  const Index task_rows = std::max<Index>(8192, (m + 31) / 32 / kChunkRows * kChunkRows + kChunkRows);
  const Index tasks = (m + task_rows - 1) / task_rows;
  std::vector<double> partial(std::size_t(tasks * n * kp), 0.0);
  const Index tiles = (n + C - 1) / C;
#pragma omp parallel
  {
    std::vector<double> Wr(std::size_t(kChunkRows * kp), 0.0);
#pragma omp for schedule(dynamic)
    for (Index t = 0; t < tasks; ++t) {
      double* Gt = partial.data() + t * n * kp;
      const Index t1 = std::min(m, (t + 1) * task_rows);
      for (Index r0 = t * task_rows; r0 < t1; r0 += kChunkRows) {
        const Index r1 = std::min(t1, r0 + kChunkRows);
        for (Index i = r0; i < r1; ++i)
          for (Index j = 0; j < k; ++j) Wr[std::size_t((i - r0) * kp + j)] = W(i, j);
        for (Index tile = 0; tile < tiles; ++tile) {
          const Index c0 = tile * C;
          if (c0 + C <= n)
            wtx_tile<NV, C, true, T>(X.data, X.ld, c0, r0, r1, Wr.data(), Gt);
          else
            for (Index c = c0; c < n; ++c) wtx_tile<NV, 1, true, T>(X.data, X.ld, c, r0, r1, Wr.data(), Gt);
        }
      }
    }
  }
  G.resize(k, n);
  for (Index c = 0; c < n; ++c)
    for (Index j = 0; j < k; ++j) {
      double g = 0;
      for (Index t = 0; t < tasks; ++t) g += partial[std::size_t((t * n + c) * kp + j)];
      G(j, c) = g;
    }
}

template <bool RM, class T>
void times_skinny_large(const Large<T>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  APTK_CHECK(B.rows() == X.n, "X is ", X.m, "x", X.n, ", B is ", B.rows(), "x", B.cols());
  APTK_CHECK(B.cols() >= 1 && B.cols() <= kSkinnyMaxWidth);
  switch ((B.cols() + 3) / 4) {  // tiles of R rows x NV vectors: at most 14 accumulators
    case 1: return times_skinny_avx2<1, 12, RM, T>(X, B, Y);
    case 2: return times_skinny_avx2<2, 6, RM, T>(X, B, Y);
    case 3: return times_skinny_avx2<3, 4, RM, T>(X, B, Y);
    case 4: return times_skinny_avx2<4, 3, RM, T>(X, B, Y);
    case 5: return times_skinny_avx2<5, 2, RM, T>(X, B, Y);
    case 6: return times_skinny_avx2<6, 2, RM, T>(X, B, Y);
    case 7: return times_skinny_avx2<7, 2, RM, T>(X, B, Y);
    default: return times_skinny_avx2<8, 1, RM, T>(X, B, Y);
  }
}

template <bool RM, class T>
void transpose_times_skinny_large(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G) {
  APTK_CHECK(W.rows() == X.m, "W is ", W.rows(), "x", W.cols(), ", X is ", X.m, "x", X.n);
  APTK_CHECK(W.cols() >= 1 && W.cols() <= kSkinnyMaxWidth);
  if constexpr (RM) {
    switch ((W.cols() + 3) / 4) {
      case 1: return transpose_times_skinny_rows_avx2<1, 12, T>(W, X, G);
      case 2: return transpose_times_skinny_rows_avx2<2, 6, T>(W, X, G);
      case 3: return transpose_times_skinny_rows_avx2<3, 4, T>(W, X, G);
      case 4: return transpose_times_skinny_rows_avx2<4, 3, T>(W, X, G);
      case 5: return transpose_times_skinny_rows_avx2<5, 2, T>(W, X, G);
      case 6: return transpose_times_skinny_rows_avx2<6, 2, T>(W, X, G);
      case 7: return transpose_times_skinny_rows_avx2<7, 2, T>(W, X, G);
      default: return transpose_times_skinny_rows_avx2<8, 1, T>(W, X, G);
    }
  }
  switch ((W.cols() + 3) / 4) {
    case 1: return transpose_times_skinny_avx2<1, 12, RM, T>(W, X, G);
    case 2: return transpose_times_skinny_avx2<2, 6, RM, T>(W, X, G);
    case 3: return transpose_times_skinny_avx2<3, 4, RM, T>(W, X, G);
    case 4: return transpose_times_skinny_avx2<4, 3, RM, T>(W, X, G);
    case 5: return transpose_times_skinny_avx2<5, 2, RM, T>(W, X, G);
    case 6: return transpose_times_skinny_avx2<6, 2, RM, T>(W, X, G);
    case 7: return transpose_times_skinny_avx2<7, 2, RM, T>(W, X, G);
    default: return transpose_times_skinny_avx2<8, 1, RM, T>(W, X, G);
  }
}

}  // namespace

template <class T>
void times_skinny(const Eigen::Ref<const MatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  times_skinny_large<false, T>({X.data(), X.rows(), X.cols(), X.outerStride()}, B, Y);
}
template <class T>
void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const MatrixT<T>>& X, Eigen::MatrixXd& G) {
  transpose_times_skinny_large<false, T>(W, {X.data(), X.rows(), X.cols(), X.outerStride()}, G);
}
template <class T>
void times_skinny_rows(const Eigen::Ref<const RowMatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  times_skinny_large<true, T>({X.data(), X.rows(), X.cols(), X.outerStride()}, B, Y);
}
template <class T>
void transpose_times_skinny_rows(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const RowMatrixT<T>>& X, Eigen::MatrixXd& G) {
  transpose_times_skinny_large<true, T>(W, {X.data(), X.rows(), X.cols(), X.outerStride()}, G);
}

#else  // no AVX2/FMA: the BLAS products (still one call each; float data widened in blocks of columns)

template <class T>
void times_skinny(const Eigen::Ref<const MatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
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
void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const MatrixT<T>>& X, Eigen::MatrixXd& G) {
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
void times_skinny_rows(const Eigen::Ref<const RowMatrixT<T>>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  Y.noalias() = X.template cast<double>() * B;
}
template <class T>
void transpose_times_skinny_rows(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const RowMatrixT<T>>& X, Eigen::MatrixXd& G) {
  G.noalias() = W.transpose() * X.template cast<double>();
}

#endif

template void times_skinny<float>(const Eigen::Ref<const Eigen::MatrixXf>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void times_skinny<double>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void transpose_times_skinny<float>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const Eigen::MatrixXf>&, Eigen::MatrixXd&);
template void transpose_times_skinny<double>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void times_skinny_rows<float>(const Eigen::Ref<const RowMatrixT<float>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void times_skinny_rows<double>(const Eigen::Ref<const RowMatrixT<double>>&, const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::MatrixXd&);
template void transpose_times_skinny_rows<float>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const RowMatrixT<float>>&, Eigen::MatrixXd&);
template void transpose_times_skinny_rows<double>(const Eigen::Ref<const Eigen::MatrixXd>&, const Eigen::Ref<const RowMatrixT<double>>&, Eigen::MatrixXd&);

}  // namespace aptk::detail
