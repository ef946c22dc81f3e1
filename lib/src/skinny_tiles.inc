// The skinny kernels' register-blocked tiles, in the style of BLIS, written once for any
// SIMD width: included by skinny_products.cpp (AVX2, 4 doubles per vector) and
// skinny_products_avx512.cpp (8 doubles), each inside its own namespace with S naming the
// vector operations (load, store, fma, broadcast of a double or a widened float, lanes).
// The thin side (k <= 32) is padded to NV vectors; a tile of R rows (or columns) x NV
// vectors of accumulators stays in registers while the large operand streams through once.
// Every output entry sums its terms in the same order whatever the vector width, the tile
// shape or the thread count, so every variant gives the same bits.
//
// Not a header: no include guard, meant to be included once per instruction set.

using V = typename S::V;


constexpr Index kColumnBlock = 64;  // X B: columns per pass over a row tile (keeps X's lines in L1)
constexpr Index kRowBlock = 960;    // X B: most rows per task (a multiple of every tile height)
constexpr Index kTileRows = 48;     // X B: a multiple of every tile height
constexpr Index kPrefetchBytes = 512; // X B: how far down a column to prefetch


/// X's entry (i, c): column-major (RM false) or row-major, leading dimension ld.
template <bool RM, class T>
inline const T* entry(const T* X, Index ld, Index i, Index c) {
  return RM ? X + i * ld + c : X + c * ld + i;
}

/// Ys (rows x lanes NV, row-major) += X[i0 + r, c] * Bt[c, :] for rows r < R, columns [c0, c1).
template <int NV, int R, bool RM, class T>
inline void xb_tile(const T* X, Index ldx, Index i0, Index c0, Index c1, const double* Bt, double* Ys) {
  V acc[R][NV];
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NV; ++v) acc[r][v] = S::load(Ys + (r * NV + v) * S::lanes);
  for (Index c = c0; c < c1; ++c) {
    // Column-major, the next tiles read further down the same columns: fetch ahead, since
    // the hardware prefetcher does not follow 64 interleaved column streams. Row-major,
    // the R rows are R sequential streams, which it does follow.
    if constexpr (!RM) _mm_prefetch(reinterpret_cast<const char*>(entry<RM>(X, ldx, i0, c)) + kPrefetchBytes, _MM_HINT_T0);
    V b[NV];
    for (int v = 0; v < NV; ++v) b[v] = S::load(Bt + (c * NV + v) * S::lanes);
    for (int r = 0; r < R; ++r) {
      const V xr = S::broadcast(entry<RM>(X, ldx, i0 + r, c));
      for (int v = 0; v < NV; ++v) acc[r][v] = S::fma(xr, b[v], acc[r][v]);
    }
  }
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NV; ++v) S::store(Ys + (r * NV + v) * S::lanes, acc[r][v]);
}

// Float sums for float data (skinny_products.h, Sums::FloatChunks): X, the thin side and the
// tile's sums in float, each sum folded into a double every kFloatChunk terms. Twice the lanes
// of a double FMA, for an error per output of at most about kFloatChunk u (u = 2^-24) of the
// sum of its terms' magnitudes, where the data's own rounding already puts u sqrt(n). Every
// output sums its terms in the same chunks and order whatever the vector width, tile shape or
// thread count.
constexpr Index kFloatChunk = 64;

using F = typename S::F;

/// xb_tile in float sums: Bt float, NF vectors of S::flanes.
template <int NF, int R, bool RM>
inline void xb_tile_float(const float* X, Index ldx, Index i0, Index c0, Index c1, const float* Bt, double* Ys) {
  for (Index cc = c0; cc < c1; cc += kFloatChunk) {
    const Index ce = std::min(c1, cc + kFloatChunk);
    F acc[R][NF];
    for (int r = 0; r < R; ++r)
      for (int v = 0; v < NF; ++v) acc[r][v] = S::zerof();
    for (Index c = cc; c < ce; ++c) {
      if constexpr (!RM) _mm_prefetch(reinterpret_cast<const char*>(entry<RM>(X, ldx, i0, c)) + kPrefetchBytes, _MM_HINT_T0);
      F b[NF];
      for (int v = 0; v < NF; ++v) b[v] = S::loadf(Bt + (c * NF + v) * S::flanes);
      for (int r = 0; r < R; ++r) {
        const F xr = S::broadcastf(entry<RM>(X, ldx, i0 + r, c));
        for (int v = 0; v < NF; ++v) acc[r][v] = S::fmaf(xr, b[v], acc[r][v]);
      }
    }
    for (int r = 0; r < R; ++r)
      for (int v = 0; v < NF; ++v) S::fold(Ys + (r * NF + v) * S::flanes, acc[r][v]);
  }
}

template <class P, int NV, int R, bool RM, class T>
void times_skinny_tiles(const Large<T>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  using Thin = typename P::Thin;
  const Index m = X.m, n = X.n, k = B.cols(), kp = P::lanes * NV;
  std::vector<Thin> Bt(std::size_t(n * kp), Thin(0));  // B^T padded: column c holds kp weights
  for (Index c = 0; c < n; ++c)
    for (Index j = 0; j < k; ++j) Bt[std::size_t(c * kp + j)] = Thin(B(c, j));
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
        for (Index i = 0; i < full; i += R)
          P::template xb<NV, R, RM, T>(X.data, X.ld, i0 + i, c0, c1, Bt.data(), Ys.data() + i * kp);
        for (Index i = full; i < rows; ++i)
          P::template xb<NV, 1, RM, T>(X.data, X.ld, i0 + i, c0, c1, Bt.data(), Ys.data() + i * kp);
      }
      for (Index i = 0; i < rows; ++i)
        for (Index j = 0; j < k; ++j) Y(i0 + i, j) = Ys[std::size_t(i * kp + j)];
    }
  }
}

/// Gt[c, :] += sum_i X[i, c] Wr[i - r0, :] for columns c0 + s (s < C), rows [r0, r1).
template <int NV, int C, bool RM, class T>
inline void wtx_tile(const T* X, Index ldx, Index c0, Index r0, Index r1, const double* Wr, double* Gt) {
  V acc[C][NV];
  for (int s = 0; s < C; ++s)
    for (int v = 0; v < NV; ++v) acc[s][v] = S::load(Gt + ((c0 + s) * NV + v) * S::lanes);
  for (Index i = r0; i < r1; ++i) {
    // Row-major, a tile reads a few entries of each row, 2 KiB or more apart: fetch the
    // lines the next tiles need, which no hardware prefetcher predicts.
    if constexpr (RM) _mm_prefetch(reinterpret_cast<const char*>(entry<RM>(X, ldx, i, c0)) + kPrefetchBytes / 4, _MM_HINT_T0);
    V w[NV];
    for (int v = 0; v < NV; ++v) w[v] = S::load(Wr + ((i - r0) * NV + v) * S::lanes);
    for (int s = 0; s < C; ++s) {
      const V xs = S::broadcast(entry<RM>(X, ldx, i, c0 + s));
      for (int v = 0; v < NV; ++v) acc[s][v] = S::fma(xs, w[v], acc[s][v]);
    }
  }
  for (int s = 0; s < C; ++s)
    for (int v = 0; v < NV; ++v) S::store(Gt + ((c0 + s) * NV + v) * S::lanes, acc[s][v]);
}

/// wtx_tile in float sums: Wr float, NF vectors of S::flanes.
template <int NF, int C, bool RM>
inline void wtx_tile_float(const float* X, Index ldx, Index c0, Index r0, Index r1, const float* Wr, double* Gt) {
  for (Index rr = r0; rr < r1; rr += kFloatChunk) {
    const Index re = std::min(r1, rr + kFloatChunk);
    F acc[C][NF];
    for (int s = 0; s < C; ++s)
      for (int v = 0; v < NF; ++v) acc[s][v] = S::zerof();
    for (Index i = rr; i < re; ++i) {
      if constexpr (RM) _mm_prefetch(reinterpret_cast<const char*>(entry<RM>(X, ldx, i, c0)) + kPrefetchBytes / 4, _MM_HINT_T0);
      F w[NF];
      for (int v = 0; v < NF; ++v) w[v] = S::loadf(Wr + ((i - r0) * NF + v) * S::flanes);
      for (int s = 0; s < C; ++s) {
        const F xs = S::broadcastf(entry<RM>(X, ldx, i, c0 + s));
        for (int v = 0; v < NF; ++v) acc[s][v] = S::fmaf(xs, w[v], acc[s][v]);
      }
    }
    for (int s = 0; s < C; ++s)
      for (int v = 0; v < NF; ++v) S::fold(Gt + ((c0 + s) * NF + v) * S::flanes, acc[s][v]);
  }
}

/// The two ways of summing, for the passes below: the thin side's type, its lanes per vector,
/// and the tiles.
struct DoubleSums {
  using Thin = double;
  static constexpr int lanes = S::lanes;
  template <int NV, int R, bool RM, class T>
  static void xb(const T* X, Index ldx, Index i0, Index c0, Index c1, const double* Bt, double* Ys) {
    xb_tile<NV, R, RM, T>(X, ldx, i0, c0, c1, Bt, Ys);
  }
  template <int NV, int C, bool RM, class T>
  static void wtx(const T* X, Index ldx, Index c0, Index r0, Index r1, const double* Wr, double* Gt) {
    wtx_tile<NV, C, RM, T>(X, ldx, c0, r0, r1, Wr, Gt);
  }
};
struct FloatSums {
  using Thin = float;
  static constexpr int lanes = S::flanes;
  template <int NF, int R, bool RM, class T>
  static void xb(const float* X, Index ldx, Index i0, Index c0, Index c1, const float* Bt, double* Ys) {
    xb_tile_float<NF, R, RM>(X, ldx, i0, c0, c1, Bt, Ys);
  }
  template <int NF, int C, bool RM, class T>
  static void wtx(const float* X, Index ldx, Index c0, Index r0, Index r1, const float* Wr, double* Gt) {
    wtx_tile_float<NF, C, RM>(X, ldx, c0, r0, r1, Wr, Gt);
  }
};

template <class P, int NV, int C, bool RM, class T>
void transpose_times_skinny_tiles(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G) {
  using Thin = typename P::Thin;
  const Index m = X.m, n = X.n, k = W.cols(), kp = P::lanes * NV;
  std::vector<double> Gt(std::size_t(n * kp), 0.0);
  // Rows in blocks whose slice of W stays in L2; the column tiles of each block
  // are shared among the threads, so every G(j, c) is summed by one thread in
  // row-block order whatever the thread count. Each block's slice of W is copied
  // row-major and padded into one small buffer: no m x kp copy (fresh memory costs
  // a page fault per 4 KiB).
  // (A multiple of kFloatChunk, so float sums' chunks start at fixed rows.)
  const Index rows_per_block =
      std::max<Index>(256, (Index(128) * 1024) / (Index(sizeof(Thin)) * kp)) / kFloatChunk * kFloatChunk;
  std::vector<Thin> Wr(std::size_t(std::min(m, rows_per_block) * kp), Thin(0));
  const Index tiles = (n + C - 1) / C;
  for (Index r0 = 0; r0 < m; r0 += rows_per_block) {
    const Index r1 = std::min(m, r0 + rows_per_block);
    for (Index j = 0; j < k; ++j)
      for (Index i = r0; i < r1; ++i) Wr[std::size_t((i - r0) * kp + j)] = Thin(W(i, j));
    const Thin* w = Wr.data();
#pragma omp parallel for schedule(static)
    for (Index t = 0; t < tiles; ++t) {
      const Index c0 = t * C;
      if (c0 + C <= n)
        P::template wtx<NV, C, RM, T>(X.data, X.ld, c0, r0, r1, w, Gt.data());
      else
        for (Index c = c0; c < n; ++c) P::template wtx<NV, 1, RM, T>(X.data, X.ld, c, r0, r1, w, Gt.data());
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

template <class P, int NV, int C, class T>
void transpose_times_skinny_rows_tiles(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G) {
  using Thin = typename P::Thin;
  const Index m = X.m, n = X.n, k = W.cols(), kp = P::lanes * NV;
  // About 32 tasks (at least 4 chunks each), from m alone: partials stay few and the split,
  // hence the sums, does not depend on the thread count.
  const Index task_rows = std::max<Index>(4 * kChunkRows, ((m + 31) / 32 + kChunkRows - 1) / kChunkRows * kChunkRows);
  const Index tasks = (m + task_rows - 1) / task_rows;
  std::vector<double> partial(std::size_t(tasks * n * kp), 0.0);
  const Index tiles = (n + C - 1) / C;
#pragma omp parallel
  {
    std::vector<Thin> Wr(std::size_t(kChunkRows * kp), Thin(0));
#pragma omp for schedule(dynamic)
    for (Index t = 0; t < tasks; ++t) {
      double* Gt = partial.data() + t * n * kp;
      const Index t1 = std::min(m, (t + 1) * task_rows);
      for (Index r0 = t * task_rows; r0 < t1; r0 += kChunkRows) {
        const Index r1 = std::min(t1, r0 + kChunkRows);
        for (Index i = r0; i < r1; ++i)
          for (Index j = 0; j < k; ++j) Wr[std::size_t((i - r0) * kp + j)] = Thin(W(i, j));
        for (Index tile = 0; tile < tiles; ++tile) {
          const Index c0 = tile * C;
          if (c0 + C <= n)
            P::template wtx<NV, C, true, T>(X.data, X.ld, c0, r0, r1, Wr.data(), Gt);
          else
            for (Index c = c0; c < n; ++c) P::template wtx<NV, 1, true, T>(X.data, X.ld, c, r0, r1, Wr.data(), Gt);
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


/// The tile shape for k thin columns: NV vectors, and R rows (columns) per tile, at most
/// 14 accumulators with AVX2 (16 ymm registers), up to 24 with AVX-512 (32 zmm registers; NV <= 4
/// for k <= 32). The AVX-512 heights are measured: for k > 16 tiles of 8 and 6 rows halve the
/// time of 4 and 3 (each vector of B loaded for more rows); k <= 8 keeps 12 (24 was 3x slower).
template <bool RM, class T>
void times_skinny_large(const Large<T>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  APTK_CHECK(B.rows() == X.n, "X is ", X.m, "x", X.n, ", B is ", B.rows(), "x", B.cols());
  APTK_CHECK(B.cols() >= 1 && B.cols() <= kSkinnyMaxWidth);
  const Index nv = (B.cols() + S::lanes - 1) / S::lanes;
  if constexpr (S::lanes == 8) {  // AVX-512, k <= 32: at most 4 vectors; heights measured (100000 x 400)
    switch (nv) {
      case 1: return times_skinny_tiles<DoubleSums, 1, 12, RM, T>(X, B, Y);
      case 2: return times_skinny_tiles<DoubleSums, 2, 6, RM, T>(X, B, Y);
      case 3: return times_skinny_tiles<DoubleSums, 3, 8, RM, T>(X, B, Y);
      default: return times_skinny_tiles<DoubleSums, 4, 6, RM, T>(X, B, Y);
    }
  } else {
    switch (nv) {
      case 1: return times_skinny_tiles<DoubleSums, 1, 12, RM, T>(X, B, Y);
      case 2: return times_skinny_tiles<DoubleSums, 2, 6, RM, T>(X, B, Y);
      case 3: return times_skinny_tiles<DoubleSums, 3, 4, RM, T>(X, B, Y);
      case 4: return times_skinny_tiles<DoubleSums, 4, 3, RM, T>(X, B, Y);
      case 5: return times_skinny_tiles<DoubleSums, 5, 2, RM, T>(X, B, Y);
      case 6: return times_skinny_tiles<DoubleSums, 6, 2, RM, T>(X, B, Y);
      case 7: return times_skinny_tiles<DoubleSums, 7, 2, RM, T>(X, B, Y);
      default: return times_skinny_tiles<DoubleSums, 8, 1, RM, T>(X, B, Y);
    }
  }
}

/// W^T X with the tiles of the layout: columns of tiles walking the rows (column-major), or
/// L2-sized chunks of rows with partials per task (row-major).
template <bool RM, int NV, int C, class T>
void transpose_times_skinny_shape(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G) {
  if constexpr (RM) transpose_times_skinny_rows_tiles<DoubleSums, NV, C, T>(W, X, G);
  else transpose_times_skinny_tiles<DoubleSums, NV, C, RM, T>(W, X, G);
}

template <bool RM, class T>
void transpose_times_skinny_large(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<T>& X, Eigen::MatrixXd& G) {
  APTK_CHECK(W.rows() == X.m, "W is ", W.rows(), "x", W.cols(), ", X is ", X.m, "x", X.n);
  APTK_CHECK(W.cols() >= 1 && W.cols() <= kSkinnyMaxWidth);
  const Index nv = (W.cols() + S::lanes - 1) / S::lanes;
  if constexpr (S::lanes == 8) {
    switch (nv) {
      case 1: return transpose_times_skinny_shape<RM, 1, 12, T>(W, X, G);
      case 2: return transpose_times_skinny_shape<RM, 2, 12, T>(W, X, G);
      case 3: return transpose_times_skinny_shape<RM, 3, 8, T>(W, X, G);
      default: return transpose_times_skinny_shape<RM, 4, 6, T>(W, X, G);
    }
  } else {
    switch (nv) {
      case 1: return transpose_times_skinny_shape<RM, 1, 12, T>(W, X, G);
      case 2: return transpose_times_skinny_shape<RM, 2, 6, T>(W, X, G);
      case 3: return transpose_times_skinny_shape<RM, 3, 4, T>(W, X, G);
      case 4: return transpose_times_skinny_shape<RM, 4, 3, T>(W, X, G);
      case 5: return transpose_times_skinny_shape<RM, 5, 2, T>(W, X, G);
      case 6: return transpose_times_skinny_shape<RM, 6, 2, T>(W, X, G);
      case 7: return transpose_times_skinny_shape<RM, 7, 2, T>(W, X, G);
      default: return transpose_times_skinny_shape<RM, 8, 1, T>(W, X, G);
    }
  }
}

/// The float-sum tiles' shapes: NF float vectors, R rows (columns) per tile.
template <bool RM>
void times_skinny_float_large(const Large<float>& X, const Eigen::Ref<const Eigen::MatrixXd>& B, Eigen::MatrixXd& Y) {
  APTK_CHECK(B.rows() == X.n, "X is ", X.m, "x", X.n, ", B is ", B.rows(), "x", B.cols());
  APTK_CHECK(B.cols() >= 1 && B.cols() <= kSkinnyMaxWidth);
  const Index nf = (B.cols() + S::flanes - 1) / S::flanes;
  if constexpr (S::flanes == 16) {
    switch (nf) {
      case 1: return times_skinny_tiles<FloatSums, 1, 12, RM, float>(X, B, Y);
      default: return times_skinny_tiles<FloatSums, 2, 12, RM, float>(X, B, Y);
    }
  } else {
    switch (nf) {
      case 1: return times_skinny_tiles<FloatSums, 1, 12, RM, float>(X, B, Y);
      case 2: return times_skinny_tiles<FloatSums, 2, 6, RM, float>(X, B, Y);
      case 3: return times_skinny_tiles<FloatSums, 3, 4, RM, float>(X, B, Y);
      default: return times_skinny_tiles<FloatSums, 4, 3, RM, float>(X, B, Y);
    }
  }
}

template <bool RM, int NF, int C>
void transpose_times_skinny_float_shape(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<float>& X, Eigen::MatrixXd& G) {
  if constexpr (RM) transpose_times_skinny_rows_tiles<FloatSums, NF, C, float>(W, X, G);
  else transpose_times_skinny_tiles<FloatSums, NF, C, false, float>(W, X, G);
}

template <bool RM>
void transpose_times_skinny_float_large(const Eigen::Ref<const Eigen::MatrixXd>& W, const Large<float>& X, Eigen::MatrixXd& G) {
  APTK_CHECK(W.rows() == X.m, "W is ", W.rows(), "x", W.cols(), ", X is ", X.m, "x", X.n);
  APTK_CHECK(W.cols() >= 1 && W.cols() <= kSkinnyMaxWidth);
  const Index nf = (W.cols() + S::flanes - 1) / S::flanes;
  if constexpr (S::flanes == 16) {
    switch (nf) {
      case 1: return transpose_times_skinny_float_shape<RM, 1, 12>(W, X, G);
      default: return transpose_times_skinny_float_shape<RM, 2, 12>(W, X, G);
    }
  } else {
    switch (nf) {
      case 1: return transpose_times_skinny_float_shape<RM, 1, 12>(W, X, G);
      case 2: return transpose_times_skinny_float_shape<RM, 2, 6>(W, X, G);
      case 3: return transpose_times_skinny_float_shape<RM, 3, 4>(W, X, G);
      default: return transpose_times_skinny_float_shape<RM, 4, 3>(W, X, G);
    }
  }
}

