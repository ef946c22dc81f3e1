#include "aptk/core/skinny_products.h"

#include <algorithm>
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
constexpr Index kRowBlock = 960;    // X B: rows per task (a multiple of every tile height)
constexpr Index kPrefetchRows = 64; // X B: how far down a column to prefetch

/// Ys (rows x 4 NV, row-major) += X[i0 + r, c] * Bt[c, :] for rows r < R, columns [c0, c1).
template <int NV, int R>
inline void xb_tile(const double* X, Index ldx, Index i0, Index c0, Index c1, const double* Bt, double* Ys) {
  __m256d acc[R][NV];
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NV; ++v) acc[r][v] = _mm256_loadu_pd(Ys + (r * NV + v) * 4);
  for (Index c = c0; c < c1; ++c) {
    const double* x = X + c * ldx + i0;
    // The next tiles read further down the same columns: fetch ahead, since
    // the hardware prefetcher does not follow 64 interleaved column streams.
    _mm_prefetch(reinterpret_cast<const char*>(x + kPrefetchRows), _MM_HINT_T0);
    __m256d b[NV];
    for (int v = 0; v < NV; ++v) b[v] = _mm256_loadu_pd(Bt + (c * NV + v) * 4);
    for (int r = 0; r < R; ++r) {
      const __m256d xr = _mm256_broadcast_sd(x + r);
      for (int v = 0; v < NV; ++v) acc[r][v] = _mm256_fmadd_pd(xr, b[v], acc[r][v]);
    }
  }
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NV; ++v) _mm256_storeu_pd(Ys + (r * NV + v) * 4, acc[r][v]);
}

template <int NV, int R>
void times_skinny_avx2(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  const Index m = X.rows(), n = X.cols(), k = B.cols(), kp = 4 * NV;
  std::vector<double> Bt(std::size_t(n * kp), 0.0);  // B^T padded: column c holds kp weights
  for (Index c = 0; c < n; ++c)
    for (Index j = 0; j < k; ++j) Bt[std::size_t(c * kp + j)] = B(c, j);
  Y.resize(m, k);
  const Index blocks = (m + kRowBlock - 1) / kRowBlock;
#pragma omp parallel
  {
    std::vector<double> Ys(std::size_t(kRowBlock * kp));
#pragma omp for schedule(dynamic)
    for (Index blk = 0; blk < blocks; ++blk) {
      const Index i0 = blk * kRowBlock, rows = std::min(kRowBlock, m - i0);
      std::fill(Ys.begin(), Ys.end(), 0.0);
      const Index full = rows / R * R;
      for (Index c0 = 0; c0 < n; c0 += kColumnBlock) {
        const Index c1 = std::min(n, c0 + kColumnBlock);
        for (Index i = 0; i < full; i += R) xb_tile<NV, R>(X.data(), X.outerStride(), i0 + i, c0, c1, Bt.data(), Ys.data() + i * kp);
        for (Index i = full; i < rows; ++i) xb_tile<NV, 1>(X.data(), X.outerStride(), i0 + i, c0, c1, Bt.data(), Ys.data() + i * kp);
      }
      for (Index i = 0; i < rows; ++i)
        for (Index j = 0; j < k; ++j) Y(i0 + i, j) = Ys[std::size_t(i * kp + j)];
    }
  }
}

/// Gt[c, :] += sum_i X[i, c] Wr[i, :] for columns c0 + s (s < C), rows [r0, r1).
template <int NV, int C>
inline void wtx_tile(const double* X, Index ldx, Index c0, Index r0, Index r1, const double* Wr, double* Gt) {
  __m256d acc[C][NV];
  for (int s = 0; s < C; ++s)
    for (int v = 0; v < NV; ++v) acc[s][v] = _mm256_loadu_pd(Gt + ((c0 + s) * NV + v) * 4);
  const double* x[C];
  for (int s = 0; s < C; ++s) x[s] = X + (c0 + s) * ldx;
  for (Index i = r0; i < r1; ++i) {
    __m256d w[NV];
    for (int v = 0; v < NV; ++v) w[v] = _mm256_loadu_pd(Wr + (i * NV + v) * 4);
    for (int s = 0; s < C; ++s) {
      const __m256d xs = _mm256_broadcast_sd(x[s] + i);
      for (int v = 0; v < NV; ++v) acc[s][v] = _mm256_fmadd_pd(xs, w[v], acc[s][v]);
    }
  }
  for (int s = 0; s < C; ++s)
    for (int v = 0; v < NV; ++v) _mm256_storeu_pd(Gt + ((c0 + s) * NV + v) * 4, acc[s][v]);
}

template <int NV, int C>
void transpose_times_skinny_avx2(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& G) {
  const Index m = X.rows(), n = X.cols(), k = W.cols(), kp = 4 * NV;
  std::vector<double> Wr(std::size_t(m * kp), 0.0);  // W row-major, padded
  for (Index j = 0; j < k; ++j)
    for (Index i = 0; i < m; ++i) Wr[std::size_t(i * kp + j)] = W(i, j);
  std::vector<double> Gt(std::size_t(n * kp), 0.0);
  // Rows in blocks whose slice of W stays in L2; the column tiles of each block
  // are shared among the threads, so every G(j, c) is summed by one thread in
  // row-block order whatever the thread count.
  const Index rows_per_block = std::max<Index>(256, (Index(128) * 1024) / (8 * kp));
  const Index tiles = (n + C - 1) / C;
  for (Index r0 = 0; r0 < m; r0 += rows_per_block) {
    const Index r1 = std::min(m, r0 + rows_per_block);
#pragma omp parallel for schedule(static)
    for (Index t = 0; t < tiles; ++t) {
      const Index c0 = t * C;
      if (c0 + C <= n)
        wtx_tile<NV, C>(X.data(), X.outerStride(), c0, r0, r1, Wr.data(), Gt.data());
      else
        for (Index c = c0; c < n; ++c) wtx_tile<NV, 1>(X.data(), X.outerStride(), c, r0, r1, Wr.data(), Gt.data());
    }
  }
  G.resize(k, n);
  for (Index c = 0; c < n; ++c)
    for (Index j = 0; j < k; ++j) G(j, c) = Gt[std::size_t(c * kp + j)];
}

}  // namespace

void times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  APTK_CHECK(B.rows() == X.cols(), "X is ", X.rows(), "x", X.cols(), ", B is ", B.rows(), "x", B.cols());
  APTK_CHECK(B.cols() >= 1 && B.cols() <= kSkinnyMaxWidth);
  switch ((B.cols() + 3) / 4) {  // tiles of R rows x NV vectors: at most 14 accumulators
    case 1: return times_skinny_avx2<1, 12>(X, B, Y);
    case 2: return times_skinny_avx2<2, 6>(X, B, Y);
    case 3: return times_skinny_avx2<3, 4>(X, B, Y);
    case 4: return times_skinny_avx2<4, 3>(X, B, Y);
    case 5: return times_skinny_avx2<5, 2>(X, B, Y);
    case 6: return times_skinny_avx2<6, 2>(X, B, Y);
    case 7: return times_skinny_avx2<7, 2>(X, B, Y);
    default: return times_skinny_avx2<8, 1>(X, B, Y);
  }
}

void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& G) {
  APTK_CHECK(W.rows() == X.rows(), "W is ", W.rows(), "x", W.cols(), ", X is ", X.rows(), "x", X.cols());
  APTK_CHECK(W.cols() >= 1 && W.cols() <= kSkinnyMaxWidth);
  switch ((W.cols() + 3) / 4) {
    case 1: return transpose_times_skinny_avx2<1, 12>(W, X, G);
    case 2: return transpose_times_skinny_avx2<2, 6>(W, X, G);
    case 3: return transpose_times_skinny_avx2<3, 4>(W, X, G);
    case 4: return transpose_times_skinny_avx2<4, 3>(W, X, G);
    case 5: return transpose_times_skinny_avx2<5, 2>(W, X, G);
    case 6: return transpose_times_skinny_avx2<6, 2>(W, X, G);
    case 7: return transpose_times_skinny_avx2<7, 2>(W, X, G);
    default: return transpose_times_skinny_avx2<8, 1>(W, X, G);
  }
}

#else  // no AVX2/FMA: the BLAS products (still one call each)

void times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) { Y.noalias() = X * B; }
void transpose_times_skinny(const Eigen::Ref<const Eigen::MatrixXd>& W, const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& G) {
  G.noalias() = W.transpose() * X;
}

#endif

}  // namespace aptk::detail
