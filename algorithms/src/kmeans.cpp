#include "aptk/algorithms/kmeans.h"

#include <flann/flann.hpp>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define APTK_KMEANS_AVX2 1
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numeric>
#include <type_traits>
#include <unordered_map>

#include "aptk/core/error.h"
#include "aptk/core/h5_matrix_operator.h"
#include "aptk/core/rng.h"
#include "aptk/core/skinny_products.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string_view to_string(KmeansInit i) noexcept {
  switch (i) {
    case KmeansInit::KmeansPlusPlus: return "k-means++";
    case KmeansInit::Random: return "random";
    case KmeansInit::Custom: return "custom";
  }
  return "?";
}

std::string_view to_string(KmeansAssign a) noexcept {
  switch (a) {
    case KmeansAssign::Auto: return "auto";
    case KmeansAssign::Gemm: return "gemm";
    case KmeansAssign::KdTree: return "kdtree";
    case KmeansAssign::Hamerly: return "hamerly";
  }
  return "?";
}

KmeansInit parse_kmeans_init(std::string_view s) {
  if (s == "k-means++" || s == "kmeans++" || s == "kmeanspp") return KmeansInit::KmeansPlusPlus;
  if (s == "random") return KmeansInit::Random;
  if (s == "custom") return KmeansInit::Custom;
  throw InputError(concat("k-means initialization '", s, "' is unknown; expected k-means++, random or custom"));
}

KmeansAssign parse_kmeans_assign(std::string_view s) {
  for (KmeansAssign a : {KmeansAssign::Auto, KmeansAssign::Gemm, KmeansAssign::KdTree, KmeansAssign::Hamerly})
    if (to_string(a) == s) return a;
  throw InputError(concat("k-means assignment '", s, "' is unknown; expected auto, gemm, kdtree or hamerly"));
}

void KmeansOptions::validate(const MatrixXd& X) const { validate(X.rows(), X.cols(), X.rows()); }

void KmeansOptions::validate(const MatrixXd& X, Index total_rows) const { validate(X.rows(), X.cols(), total_rows); }

void KmeansOptions::validate(Index /*rows*/, Index cols, Index total_rows) const {
  if (clusters < 1 || clusters > total_rows)
    throw InputError(concat("KmeansOptions::clusters = ", clusters, ": must be in 1..", total_rows,
                            " (the number of rows)"));
  stop.validate("KmeansOptions::stop");
  if (restarts < 1) throw InputError(concat("KmeansOptions::restarts = ", restarts, ": must be >= 1"));
  if (init == KmeansInit::Custom) {
    if (!initial_centers) throw InputError("KmeansOptions::init = custom needs initial_centers");
    if (initial_centers->rows() != clusters || initial_centers->cols() != cols)
      throw InputError(concat("KmeansOptions::initial_centers is ", initial_centers->rows(), "x",
                              initial_centers->cols(), ", expected ", clusters, "x", cols));
    require_finite(*initial_centers, "KmeansOptions::initial_centers");
  }
}

OptionValues KmeansOptions::describe() const {
  OptionValues v{{"clusters", std::to_string(clusters)},
                 {"init", std::string(to_string(init))},
                 {"assign", std::string(to_string(assign))},
                 {"restarts", std::to_string(restarts)},
                 {"copy_points", copy_points ? "true" : "false"},
                 {"seed", std::to_string(seed)},
                 {"threads", std::to_string(threads)}};
  stop.describe(v);
  return v;
}

namespace {

constexpr Index kBlock = 4096;  // points per block: fixed, so sums do not depend on the thread count
constexpr Index kGroupBlocks = 16;  // blocks in memory whose partial sums are kept before they are folded

template <class T>
using MatrixT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;

/// Points as the columns of an n x m matrix of float or double (X row-major), with squared
/// norms: a view of row-major data where they lie, a transposed copy of a column-major X (or
/// a view of it, transposed block by block on every pass), or an HDF5 dataset streamed in
/// chunks of whole blocks. Every pass goes through for_each_block, so all give the same sums
/// in the same order.
template <class T>
class Points {
 public:
  using Block = Eigen::Map<const MatrixT<T>>;

  Index count() const { return m_; }
  Index dim() const { return n_; }
  const VectorXd& norm2() const { return norm2_; }

  /// A view of m row-major points of n coordinates at `rows`, which must outlive the points.
  static Points view(const T* rows, Index m, Index n, std::shared_ptr<const void> owner = nullptr) {
    Points p;
    p.data_ = rows;
    p.n_ = n;
    p.m_ = m;
    p.owner_ = std::move(owner);
    return p;
  }

  /// Transposes in parallel (rows_as_points).
  static Points from_rows(const Eigen::Ref<const MatrixT<T>>& X) {
    const Index m = X.rows(), n = X.cols();
    auto copy = std::make_shared<MatrixT<T>>(n, m);
    T* P = copy->data();
#pragma omp parallel for schedule(static)
    for (Index i0 = 0; i0 < m; i0 += kTile)
      rows_as_points(X.data(), X.outerStride(), n, i0, std::min(kTile, m - i0), P + i0 * n);
    return view(P, m, n, std::move(copy));
  }

  /// A view of the rows of a column-major m x n matrix at `X` (which must outlive the points):
  /// each pass transposes one block of points at a time into its thread's buffer, so the data
  /// are not copied whole, at the price of a block copy per block and pass.
  static Points columns(const Eigen::Ref<const MatrixT<T>>& X) {
    Points p;
    p.columns_ = X.data();
    p.ld_ = X.outerStride();
    p.n_ = X.cols();
    p.m_ = X.rows();
    p.row_buffer_ = std::make_shared<Tensor<T>>(Shape{std::size_t(X.cols())});
    return p;
  }

  /// The rows of an HDF5 dataset stored as T, read `chunk_blocks` blocks at a time on every pass.
  static Points stream(const H5MatrixOperator& X, Index chunk_blocks) {
    Points p;
    p.stream_ = &X;
    p.n_ = X.cols();
    p.m_ = X.rows();
    p.chunk_rows_ = std::max<Index>(1, chunk_blocks) * kBlock;
    p.buffer_ = std::make_shared<Tensor<T>>();
    p.row_buffer_ = std::make_shared<Tensor<T>>();
    return p;
  }

  /// body(b, i0, B) for every block b of kBlock points (the last may be fewer) starting at point
  /// i0, B its n x nb coordinates; blocks in parallel (a streamed chunk's, chunk after chunk).
  template <class Body>
  void for_each_block(Body&& body) const {
    for_each_block(body, [](Index, Index) {});
  }
  /// The same in groups of at most group_blocks() blocks (a streamed chunk's), each followed by
  /// fold(first, end) for its blocks [first, end) on the calling thread: per-block partial
  /// results need room for one group only, and folded in order they give the same sums.
  template <class Body, class Fold>
  void for_each_block(Body&& body, Fold&& fold) const {
    const Index group_rows = group_blocks() * kBlock;
    for (Index c0 = 0; c0 < m_; c0 += group_rows) {
      const Index rows = std::min(group_rows, m_ - c0);
      if (columns_) parallel_transposed_blocks(c0, rows, body);
      else parallel_blocks(stream_ ? stream_->read_rows<T>(c0, rows, *buffer_) : data_ + c0 * n_, c0, rows, body);
      fold(c0 / kBlock, (c0 + rows + kBlock - 1) / kBlock);
    }
  }
  Index group_blocks() const { return stream_ ? chunk_rows_ / kBlock : kGroupBlocks; }

  /// The first pass: the squared norms of the points (kept), the column sums and sums of
  /// squares (returned, 2n), and the check for non-finite coordinates: InputError naming the
  /// first by its row (after `first_row`) and column of X (a stream names it as read).
  VectorXd prepare(Index first_row) {
    const Index blocks = (m_ + kBlock - 1) / kBlock;
    norm2_.resize(m_);
    std::vector<VectorXd> partial(static_cast<std::size_t>(blocks));
    std::vector<std::pair<Index, Index>> bad(std::size_t(blocks), {-1, -1});  // per block: its first non-finite entry
    for_each_block([&](Index b, Index i0, const Block& B) {
      if (!B.allFinite()) {
        for (Index i = 0; i < B.cols() && bad[std::size_t(b)].first < 0; ++i)
          for (Index j = 0; j < n_; ++j)
            if (!std::isfinite(double(B(j, i)))) {
              bad[std::size_t(b)] = {i0 + i, j};
              break;
            }
        return;
      }
      const auto wide = B.template cast<double>();
      norm2_.segment(i0, B.cols()) = wide.colwise().squaredNorm().transpose();
      VectorXd& v = partial[std::size_t(b)];
      v.resize(2 * n_);
      v.head(n_) = wide.rowwise().sum();
      v.tail(n_) = wide.rowwise().squaredNorm();
    });
    for (const auto& [i, j] : bad)
      if (i >= 0)
        throw InputError(concat("k-means input: entry (", first_row + i, ", ", j, ") is ", point(i)(j),
                                ", expected finite values"));
    // Per block, then summed in block order: the same sums for any split into chunks or threads.
    VectorXd moments = VectorXd::Zero(2 * n_);
    for (const VectorXd& v : partial) moments += v;
    return moments;
  }

  /// The points with the given indices, widened to double: n x t.
  MatrixXd points(const std::vector<Index>& ids) const {
    MatrixXd C(n_, Index(ids.size()));
    for (std::size_t t = 0; t < ids.size(); ++t) C.col(Index(t)) = point(ids[t]).template cast<double>();
    return C;
  }

  /// Point i, read from the file for a stream, gathered from its row for a column view (a seed,
  /// a relocated center; valid until the next call).
  Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>> point(Index i) const {
    if (columns_) {
      T* x = row_buffer_->data();
      for (Index j = 0; j < n_; ++j) x[j] = columns_[i + j * ld_];
      return {x, n_};
    }
    return {stream_ ? stream_->read_rows<T>(i, 1, *row_buffer_) : data_ + i * n_, n_};
  }

 private:
  /// Blocks of the `rows` points at `d`, the first of which is point `first`.
  template <class Body>
  void parallel_blocks(const T* d, Index first, Index rows, Body& body) const {
    const Index blocks = (rows + kBlock - 1) / kBlock;
#pragma omp parallel for schedule(dynamic)
    for (Index b = 0; b < blocks; ++b) {
      const Index i0 = b * kBlock, nb = std::min(kBlock, rows - i0);
      body((first + i0) / kBlock, first + i0, Block(d + i0 * n_, n_, nb));
    }
  }

  /// Rows [i0, i0 + count) of the column-major matrix X (n columns, leading dimension ld) as
  /// points, one after another at `out`; in tiles, since a plain strided copy of a tall matrix
  /// thrashes the cache.
  static constexpr Index kTile = 64;
  static void rows_as_points(const T* X, Index ld, Index n, Index i0, Index count, T* out) {
    for (Index t0 = 0; t0 < count; t0 += kTile)
      for (Index j0 = 0; j0 < n; j0 += kTile) {
        const Index t1 = std::min(count, t0 + kTile), j1 = std::min(n, j0 + kTile);
        for (Index j = j0; j < j1; ++j) {
          const T* column = X + j * ld + i0;
          for (Index t = t0; t < t1; ++t) out[t * n + j] = column[t];
        }
      }
  }

  /// One block's buffer per thread, shared by every pass (a thread_local inside the template
  /// below would be one per pass's body type: three blocks of 4096 points per thread, all kept).
  static std::vector<T>& thread_block_buffer() {
    thread_local std::vector<T> buffer;
    return buffer;
  }

  /// The same from a column view: each block's points transposed into the thread's buffer.
  template <class Body>
  void parallel_transposed_blocks(Index first, Index rows, Body& body) const {
    const Index blocks = (rows + kBlock - 1) / kBlock;
#pragma omp parallel for schedule(dynamic)
    for (Index b = 0; b < blocks; ++b) {
      const Index i0 = first + b * kBlock, nb = std::min(kBlock, rows - b * kBlock);
      std::vector<T>& buffer = thread_block_buffer();
      buffer.resize(std::size_t(n_ * nb));
      rows_as_points(columns_, ld_, n_, i0, nb, buffer.data());
      body(i0 / kBlock, i0, Block(buffer.data(), n_, nb));
    }
  }

  const T* data_ = nullptr;
  const T* columns_ = nullptr;  // a column view: the matrix, leading dimension ld_
  Index ld_ = 0;
  const H5MatrixOperator* stream_ = nullptr;
  Index n_ = 0, m_ = 0, chunk_rows_ = 0;
  std::shared_ptr<const void> owner_;  // keeps a copy (or the caller's buffer) alive
  std::shared_ptr<Tensor<T>> buffer_, row_buffer_;  // a streamed chunk, and single points
  VectorXd norm2_;
};

/// An expression at double precision: float data are widened, double passed through.
template <class E>
auto wide(const E& e) {
  if constexpr (std::is_same_v<typename E::Scalar, double>) return e;
  else return e.template cast<double>();
}

/// sum += sign * x over n coordinates, x widened to double: a plain loop. Eigen's dynamic-size
/// column sum peels for alignment on every call, which in 16 dimensions made the clusters'
/// sums a fifth of a k-means pass (a plain loop: 1.25x faster passes).
template <class T>
void accumulate_point(double* sum, const T* x, Index n, double sign = 1.0) {
  for (Index t = 0; t < n; ++t) sum[t] += sign * double(x[t]);
}

/// Y(i, j) = x_i . c_j for the points of a block (B, n x nb, each point's coordinates
/// contiguous) and centers C (n x k). For long points and few centers the skinny kernels read
/// each point once as a row of a row-major nb x n matrix (BLAS would first pack the block, a
/// second pass over it): 15-20% faster at n = 200, k = 8. For short points BLAS is faster (at
/// n = 36, 1.2-1.6x with k = 8 and 3x with k = 32, on the real reflectance fields).
template <class Block>
void center_products(const Block& B, const MatrixXd& C, MatrixXd& Y) {
  using T = typename Block::Scalar;
  const Index n = B.rows(), k = C.cols();
  if (k <= detail::kSkinnyMaxWidth && n >= 64 && n >= 4 * k) {
    const Eigen::Map<const detail::RowMatrixT<T>> rows(B.data(), B.cols(), n);
    detail::times_skinny_rows<T>(rows, C, Y);
  } else {
    Y.noalias() = wide(B).transpose() * C;
  }
}

/// Squared distances from every point to candidate points `C` (n x t), min-reduced into `best`
/// per candidate: returns the t x m matrix of squared distances computed blockwise.
template <class T>
MatrixXd squared_distances(const Points<T>& X, const MatrixXd& C) {
  const VectorXd c2 = C.colwise().squaredNorm().transpose();
  MatrixXd D(C.cols(), X.count());
  X.for_each_block([&](Index, Index i0, const auto& B) {
    // The products as the assignment takes them: float points are read as stored, not first
    // widened into a block-sized double temporary (16 MB per block of 500-D points).
    thread_local MatrixXd Y;  // nb x t
    center_products(B, C, Y);
    auto Db = D.middleCols(i0, B.cols());
    Db.noalias() = -2.0 * Y.transpose();
    Db.colwise() += c2;
    Db.rowwise() += X.norm2().segment(i0, B.cols()).transpose();
    Db = Db.cwiseMax(0.0);
  });
  return D;
}

/// The points of a row-distributed X: this process's, and where every process's start.
struct Distributed {
  const Communicator& comm;
  std::vector<Index> firsts;  // every process's first global row, and the total at the end

  Distributed(const Communicator& c, Index local) : comm(c) {
    const double mine = double(local);
    const std::vector<double> counts = c.gather_all({&mine, 1});
    firsts.push_back(0);
    for (double v : counts) firsts.push_back(firsts.back() + Index(v));
  }
  Index total() const { return firsts.back(); }
  Index first() const { return firsts[std::size_t(comm.rank())]; }
  /// Points with the given global indices (n x t), on every process: each from its
  /// owner, summed with the others' zeros in one allreduce (exact).
  template <class T>
  MatrixXd points(const Points<T>& X, const std::vector<Index>& global) const {
    MatrixXd C = MatrixXd::Zero(X.dim(), Index(global.size()));
    std::vector<Index> mine, where;
    for (std::size_t t = 0; t < global.size(); ++t) {
      const Index local = global[t] - first();
      if (local >= 0 && local < X.count()) {
        mine.push_back(local);
        where.push_back(Index(t));
      }
    }
    const MatrixXd found = X.points(mine);
    for (std::size_t t = 0; t < where.size(); ++t) C.col(where[t]) = found.col(Index(t));
    comm.sum(C);
    return C;
  }
};

}  // namespace

template <class T>
Eigen::MatrixXd kmeans_plusplus_points(const Points<T>& X, int k, Rng& rng, const Distributed& dist) {
  const Communicator& comm = dist.comm;
  const Index m = X.count();
  MatrixXd centers(X.dim(), k);
  const int trials = 2 + int(std::log(double(k)));
  const Index first = Index(rng.index(std::uint64_t(dist.total())));
  centers.col(0) = dist.points(X, {first}).col(0);
  VectorXd closest = squared_distances(X, centers.col(0)).row(0).transpose();
  double potential = comm.sum(closest.sum());
  std::vector<double> cumulative(static_cast<std::size_t>(m));
  for (int c = 1; c < k; ++c) {
    std::partial_sum(closest.data(), closest.data() + m, cumulative.begin());
    // D^2 sampling over the processes' blocks in rank order: each process's total
    // mass, then a search within the block that holds the draw.
    const double mine = m > 0 ? cumulative.back() : 0.0;
    const std::vector<double> masses = comm.gather_all({&mine, 1});
    std::vector<Index> ids(static_cast<std::size_t>(trials));
    for (int t = 0; t < trials; ++t) {
      const double r = rng.uniform() * potential;
      // The owner of the draw: the last process with rows when rounding puts r past the end.
      int owner = -1;
      double before = 0, owner_before = 0;
      bool inside = false;
      for (int p = 0; p < comm.size() && !inside; ++p) {
        if (dist.firsts[std::size_t(p) + 1] == dist.firsts[std::size_t(p)]) continue;
        owner = p;
        owner_before = before;
        inside = r < before + masses[std::size_t(p)];
        before += masses[std::size_t(p)];
      }
      const Index rows = dist.firsts[std::size_t(owner) + 1] - dist.firsts[std::size_t(owner)];
      Index id = rows - 1;  // past the end: the last row, as the serial search's clamp
      if (owner == comm.rank() && inside)
        id = std::min(Index(std::upper_bound(cumulative.begin(), cumulative.end(), r - owner_before) -
                            cumulative.begin()),
                      m - 1);
      double found = double(id);
      comm.broadcast(&found, sizeof found, owner);
      ids[std::size_t(t)] = dist.firsts[std::size_t(owner)] + Index(found);
    }
    const MatrixXd cand = dist.points(X, ids);
    const MatrixXd D = squared_distances(X, cand);
    VectorXd pots(trials);
    for (int t = 0; t < trials; ++t) pots(t) = D.row(t).transpose().cwiseMin(closest).sum();
    comm.sum(pots);
    int best = 0;
    double best_pot = std::numeric_limits<double>::infinity();
    for (int t = 0; t < trials; ++t) {
      const double pot = pots(t);
      if (pot < best_pot) {
        best_pot = pot;
        best = t;
      }
    }
    centers.col(c) = cand.col(best);
    closest = closest.cwiseMin(D.row(best).transpose());
    potential = best_pot;
  }
  return centers;
}

namespace {

struct Assignment {
  std::vector<int> labels;
  VectorXd dist2;  // squared distance to the assigned center
};

/// Nearest-center assignment, block by block: begin() once per pass with the centers, then
/// assign() for every block (concurrently for different blocks), then end().
template <class T>
class Assigner {
 public:
  using Block = typename Points<T>::Block;
  virtual ~Assigner() = default;
  virtual void begin(const Points<T>& X, const MatrixXd& C) = 0;
  /// Assigns the points of block b (B, from point i0) to their nearest centers, setting their
  /// labels and (possibly bounds-based) squared distances; returns the labels that changed.
  virtual Index assign(Index b, Index i0, const Block& B, Assignment& a) const = 0;
  virtual void end() {}
  /// Whether the distances assign() leaves are stale (bounds: no use for the inertia) rather
  /// than computed (by the expansion ||x||^2 - 2 x.c + ||c||^2, or FLANN's sums: fine to report
  /// an iteration's inertia, not for the final one or to rank the farthest points).
  virtual bool stale() const = 0;
  /// Whether the pass just begun reassigns only the points its bounds let through (and leaves
  /// the others' labels alone), so the clusters' sums are best updated by the changes alone.
  virtual bool incremental() const { return false; }
  /// Whether its passes may be incremental (their distances then stale, the inertia from sums).
  virtual bool bounded() const { return false; }
  /// Whether a full pass leaves direct squared distances (x - c)^2, not the expansion's.
  virtual bool direct() const { return false; }
  /// Called after the centers moved from `before` to `after` (Hamerly keeps bounds).
  virtual void centers_moved(const MatrixXd& /*before*/, const MatrixXd& /*after*/) {}
  virtual void reset() {}
};

/// The nearest and second-nearest of k centers by distance(j): their distances, and the nearest.
struct NearestTwo {
  double d1, d2;
  Index best;
};
template <class Distance>
NearestTwo nearest_two(Index k, Distance&& distance) {
  NearestTwo n{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(), 0};
  for (Index j = 0; j < k; ++j) {
    const double d = distance(j);
    if (d < n.d1) {
      n.d2 = n.d1;
      n.d1 = d;
      n.best = j;
    } else if (d < n.d2) {
      n.d2 = d;
    }
  }
  return n;
}

/// Squared distances computed directly, sum over t of (x_t - c_t)^2, from points to all centers
/// at once: the centers stored coordinate by coordinate (center j's coordinate t at t * kp + j,
/// kp = k rounded up to whole chunks), so that one coordinate of a point meets a chunk of
/// centers in vector lanes, and a few points share each load of the centers. In low dimension
/// this is several times faster than a GEMM of the expansion (whose short dot products cost as
/// much as their reductions), reads each point once, and its distances are direct sums (no
/// cancellation between ||x||^2 and ||c||^2).
class CentersByCoordinate {
 public:
  static constexpr Index kChunk = 8;  // centers per vector chunk
  static constexpr int kPoints = 4;   // points sharing the centers' loads

  explicit CentersByCoordinate(const MatrixXd& C)
      : n_(C.rows()), k_(C.cols()), kp_((C.cols() + kChunk - 1) / kChunk * kChunk), v_(std::size_t(n_ * kp_), 0.0) {
    for (Index j = 0; j < k_; ++j)
      for (Index t = 0; t < n_; ++t) v_[std::size_t(t * kp_ + j)] = C(t, j);
  }
  /// d[p * kp + j] = squared distance from point x[p] (n coordinates) to center j, for the
  /// P <= kPoints points (entries j >= k are padding).
  template <int P, class T>
  void distances(const T* const* x, double* d) const {
    for (Index c0 = 0; c0 < kp_; c0 += kChunk) {
#ifdef APTK_KMEANS_AVX2
      __m256d acc[P][2];
      for (int p = 0; p < P; ++p) acc[p][0] = acc[p][1] = _mm256_setzero_pd();
      for (Index t = 0; t < n_; ++t) {
        const double* c = v_.data() + t * kp_ + c0;
        __m256d c_lo = _mm256_loadu_pd(c), c_hi = _mm256_loadu_pd(c + 4);
        // Kept in registers: g++ would fold them into every subtraction as a memory operand,
        // three loads per FMA pair, and the loads (not the FMAs) would bound the loop.
        asm("" : "+x"(c_lo), "+x"(c_hi));
        for (int p = 0; p < P; ++p) {
          const __m256d xt = _mm256_set1_pd(double(x[p][t]));
          const __m256d lo = _mm256_sub_pd(xt, c_lo), hi = _mm256_sub_pd(xt, c_hi);
          acc[p][0] = _mm256_fmadd_pd(lo, lo, acc[p][0]);
          acc[p][1] = _mm256_fmadd_pd(hi, hi, acc[p][1]);
        }
      }
      for (int p = 0; p < P; ++p) {
        _mm256_storeu_pd(d + p * kp_ + c0, acc[p][0]);
        _mm256_storeu_pd(d + p * kp_ + c0 + 4, acc[p][1]);
      }
#else
      for (int p = 0; p < P; ++p)
        for (Index l = 0; l < kChunk; ++l) {
          double sum = 0;
          for (Index t = 0; t < n_; ++t) {
            const double diff = double(x[p][t]) - v_[std::size_t(t * kp_ + c0 + l)];
            sum += diff * diff;
          }
          d[p * kp_ + c0 + l] = sum;
        }
#endif
    }
  }

  /// body(i, d) for every point i of a block (B, n x nb) with d its squared distances to the
  /// centers (k values, then padding at +inf), kPoints points at a time; `points` picks which
  /// (all, or a list of indices into the block).
  template <class Block, class Body>
  void for_points(const Block& B, const Index* points, Index count, Body&& body) const {
    using T = typename Block::Scalar;
    thread_local std::vector<double> d;
    d.resize(std::size_t(kPoints * kp_));
    const T* x[kPoints];
    auto emit = [&](Index p, Index i) {
      double* di = d.data() + p * kp_;
      std::fill(di + k_, di + kp_, std::numeric_limits<double>::infinity());
      body(i, di);
    };
    // A list of points is a gather the hardware prefetcher cannot follow (from memory, each
    // point would cost a miss's latency): fetch the points a few groups ahead.
    constexpr Index kAhead = 4 * kPoints;
    const std::size_t bytes = std::size_t(n_) * sizeof(T);
    Index i = 0;
    for (; i + kPoints <= count; i += kPoints) {
      if (points && i + kAhead + kPoints <= count)
        for (int p = 0; p < kPoints; ++p) {
          const char* ahead = reinterpret_cast<const char*>(B.data() + points[i + kAhead + p] * n_);
          for (std::size_t b = 0; b < bytes; b += 64) __builtin_prefetch(ahead + b);
          __builtin_prefetch(ahead + bytes - 1);
        }
      for (int p = 0; p < kPoints; ++p) x[p] = B.data() + (points ? points[i + p] : i + p) * n_;
      distances<kPoints>(x, d.data());
      for (int p = 0; p < kPoints; ++p) emit(p, points ? points[i + p] : i + p);
    }
    for (; i < count; ++i) {
      x[0] = B.data() + (points ? points[i] : i) * n_;
      distances<1>(x, d.data());
      emit(0, points ? points[i] : i);
    }
  }

  /// The first index of the least of d's kp values (as std::min_element), and that value.
  std::pair<Index, double> nearest(const double* d) const {
#ifdef APTK_KMEANS_AVX2
    __m256d m = _mm256_loadu_pd(d);
    for (Index c = 4; c < kp_; c += 4) m = _mm256_min_pd(m, _mm256_loadu_pd(d + c));
    m = _mm256_min_pd(m, _mm256_permute2f128_pd(m, m, 1));
    m = _mm256_min_pd(m, _mm256_permute_pd(m, 0b0101));  // every lane the least
    // Where it is, 64 lanes at a time without a branch per chunk (which would mispredict).
    for (Index c0 = 0; c0 < kp_; c0 += 64) {
      std::uint64_t hits = 0;
      for (Index c = c0; c < std::min(kp_, c0 + 64); c += 4)
        hits |= std::uint64_t(_mm256_movemask_pd(_mm256_cmp_pd(_mm256_loadu_pd(d + c), m, _CMP_EQ_OQ))) << (c - c0);
      if (hits) return {c0 + Index(__builtin_ctzll(hits)), _mm256_cvtsd_f64(m)};
    }
    return {0, d[0]};  // (unreachable for finite points: distances are never NaN)
#else
    const Index best = Index(std::min_element(d, d + kp_) - d);
    return {best, d[best]};
#endif
  }

  /// The nearest and second-nearest.
  NearestTwo nearest_two(const double* d) const {
    const auto [best, d1] = nearest(d);
#ifdef APTK_KMEANS_AVX2
    // The least of the other lanes without writing d (a scalar store under the vector loads
    // that follow would stall their forwarding): of the lanes above d1, or d1 if it is tied.
    const __m256d least = _mm256_set1_pd(d1), inf = _mm256_set1_pd(std::numeric_limits<double>::infinity());
    __m256d rest = inf;
    int ties = 0;
    for (Index c = 0; c < kp_; c += 4) {
      const __m256d v = _mm256_loadu_pd(d + c), tied = _mm256_cmp_pd(v, least, _CMP_EQ_OQ);
      ties += __builtin_popcount(unsigned(_mm256_movemask_pd(tied)));
      rest = _mm256_min_pd(rest, _mm256_blendv_pd(v, inf, tied));
    }
    rest = _mm256_min_pd(rest, _mm256_permute2f128_pd(rest, rest, 1));
    rest = _mm256_min_pd(rest, _mm256_permute_pd(rest, 0b0101));
    return {d1, ties > 1 ? d1 : _mm256_cvtsd_f64(rest), best};
#else
    double d2 = std::numeric_limits<double>::infinity();
    for (Index j = 0; j < kp_; ++j)
      if (j != best) d2 = std::min(d2, d[j]);
    return {d1, d2, best};
#endif
  }

 private:
  Index n_, k_, kp_;
  std::vector<double> v_;
};

/// Dimensions up to which assignment computes distances directly rather than by GEMM (where
/// the processor's vectors make it pay).
#ifdef APTK_KMEANS_AVX2
constexpr Index kDirectMaxDim = 32;
#else
constexpr Index kDirectMaxDim = 0;
#endif

template <class T>
class GemmAssigner final : public Assigner<T> {
 public:
  using Block = typename Assigner<T>::Block;
  void begin(const Points<T>& X, const MatrixXd& C) override {
    X_ = &X;
    C_ = &C;
    c2_ = C.colwise().squaredNorm().transpose();
    if (X.dim() <= kDirectMaxDim) direct_.emplace(C);
    else direct_.reset();
  }

  bool stale() const override { return false; }

  Index assign(Index, Index i0, const Block& B, Assignment& a) const override {
    const Index k = C_->cols();
    Index changed = 0;
    auto set = [&](Index i, Index best, double d2) {
      const Index p = i0 + i;
      if (a.labels[std::size_t(p)] != int(best)) ++changed;
      a.labels[std::size_t(p)] = int(best);
      a.dist2(p) = d2;
    };
    if (direct_) {
      direct_->for_points(B, nullptr, B.cols(), [&](Index i, double* d) {
        const auto [best, d2] = direct_->nearest(d);
        set(i, best, d2);
      });
      return changed;
    }
    thread_local MatrixXd G;  // nb x k
    center_products(B, *C_, G);
    for (Index i = 0; i < B.cols(); ++i) {
      Index best = 0;
      double bd = std::numeric_limits<double>::infinity();
      for (Index j = 0; j < k; ++j) {
        const double d = c2_(j) - 2.0 * G(i, j);
        if (d < bd) {
          bd = d;
          best = j;
        }
      }
      set(i, best, std::max(0.0, bd + X_->norm2()(i0 + i)));
    }
    return changed;
  }

 private:
  const Points<T>* X_ = nullptr;
  const MatrixXd* C_ = nullptr;
  VectorXd c2_;
  std::optional<CentersByCoordinate> direct_;  // low dimension: distances directly
};

template <class T>
class KdTreeAssigner final : public Assigner<T> {
 public:
  using Block = typename Assigner<T>::Block;
  void begin(const Points<T>& X, const MatrixXd& C) override {
    n_ = X.dim();
    centers_ = C;  // FLANN reads rows: a column-major n x k matrix is k rows of n
    flann::Matrix<double> data(centers_.data(), std::size_t(C.cols()), std::size_t(C.rows()));
    index_ = std::make_unique<flann::Index<flann::L2<double>>>(data, flann::KDTreeSingleIndexParams(8));
    index_->buildIndex();
  }

  bool stale() const override { return false; }

  Index assign(Index, Index i0, const Block& B, Assignment& a) const override {
    const Index nb = B.cols();
    MatrixXd block;  // FLANN's index is double: float points are widened block by block
    const double* points = nullptr;
    if constexpr (std::is_same_v<T, double>) {
      points = B.data();
    } else {
      block = B.template cast<double>();
      points = block.data();
    }
    flann::Matrix<double> q(const_cast<double*>(points), std::size_t(nb), std::size_t(n_));
    std::vector<int> idx(static_cast<std::size_t>(nb));
    std::vector<double> d(static_cast<std::size_t>(nb));
    flann::Matrix<int> mi(idx.data(), std::size_t(nb), 1);
    flann::Matrix<double> md(d.data(), std::size_t(nb), 1);
    flann::SearchParams sp(flann::FLANN_CHECKS_UNLIMITED);
    sp.cores = 1;
    index_->knnSearch(q, mi, md, 1, sp);
    Index changed = 0;
    for (Index i = 0; i < nb; ++i) {
      const Index p = i0 + i;
      if (a.labels[std::size_t(p)] != idx[std::size_t(i)]) ++changed;
      a.labels[std::size_t(p)] = idx[std::size_t(i)];
      a.dist2(p) = d[std::size_t(i)];
    }
    return changed;
  }

  void end() override { index_.reset(); }

 private:
  Index n_ = 0;
  MatrixXd centers_;
  std::unique_ptr<flann::Index<flann::L2<double>>> index_;
};

/// Relative margin on bounds from direct distances: their rounding (about n ulps) must not let
/// an upper bound fall below the true distance, or a lower bound rise above it.
constexpr double kBoundSlack = 1e-12;

/// Hamerly (2010): an upper bound u on the distance to the assigned center and a
/// lower bound l on the distance to every other center; a point whose u is below
/// max(l, half the distance from its center to the nearest other center) keeps
/// its label without computing any distance.
template <class T>
class HamerlyAssigner final : public Assigner<T> {
 public:
  using Block = typename Assigner<T>::Block;
  void reset() override {
    initialized_ = false;
    recomputed_ = 0;
    drift_pending_ = false;
  }

  void begin(const Points<T>& X, const MatrixXd& C) override {
    const Index m = X.count(), k = C.cols();
    X_ = &X;
    C_ = &C;
    if (!initialized_) {
      upper_.resize(m);
      lower_.resize(m);
    }
    // s(j): half the distance from center j to its nearest other center.
    s_ = VectorXd::Constant(k, std::numeric_limits<double>::infinity());
    for (Index j = 0; j < k; ++j)
      for (Index l = 0; l < k; ++l)
        if (l != j) s_(j) = std::min(s_(j), 0.5 * (C.col(j) - C.col(l)).norm());
    c2_ = C.colwise().squaredNorm().transpose();
    direct_.emplace(C);
    // Every distance, by blocks, on the first pass and whenever the bounds let most points
    // through anyway (early iterations, when centers move far; the bounds are then refreshed).
    full_ = !initialized_ || recomputed_ > m / 3;
    recomputed_blocks_.assign(std::size_t((m + kBlock - 1) / kBlock), 0);
  }

  bool stale() const override { return !full_; }

  Index assign(Index b, Index i0, const Block& B, Assignment& a) const override {
    return full_ ? assign_all(i0, B, a) : assign_bounded(b, i0, B, a);
  }

  void end() override {
    recomputed_ = full_ ? 0 : std::accumulate(recomputed_blocks_.begin(), recomputed_blocks_.end(), Index(0));
    initialized_ = true;
    drift_pending_ = false;  // applied by the bounded pass, or superseded by a full one
  }

  bool incremental() const override { return !full_; }
  bool bounded() const override { return true; }
  bool direct() const override { return X_->dim() <= kDirectMaxDim; }

  /// Keeps the centers' drift: the next bounded pass widens each point's bounds by it as it
  /// reaches the point, so the bounds are read and written once per pass, not twice.
  void centers_moved(const MatrixXd& before, const MatrixXd& after) override {
    if (!initialized_) return;
    if (drift_pending_) apply_drift(0, upper_.size());  // two moves without a pass between
    const Index k = before.cols();
    drift_.resize(k);
    for (Index j = 0; j < k; ++j) drift_(j) = (after.col(j) - before.col(j)).norm();
    drift_max_ = drift_.maxCoeff(&drift_argmax_);
    drift_second_ = 0;
    for (Index j = 0; j < k; ++j)
      if (j != drift_argmax_) drift_second_ = std::max(drift_second_, drift_(j));
    drift_pending_ = true;
  }

  void bind(const std::vector<int>* labels) { labels_ = labels; }

 private:
  Index assign_all(Index i0, const Block& B, Assignment& a) const {
    const Index k = C_->cols();
    Index changed = 0;
    auto set = [&](Index i, Index best) -> int& {
      int& label = a.labels[std::size_t(i0 + i)];
      if (label != int(best)) ++changed;
      label = int(best);
      return label;
    };
    if (B.rows() <= kDirectMaxDim) {
      direct_->for_points(B, nullptr, B.cols(), [&](Index i, double* d) {
        const auto [d1, d2, best] = direct_->nearest_two(d);
        set(i, best);
        upper_(i0 + i) = std::sqrt(d1) * (1 + kBoundSlack);
        lower_(i0 + i) = std::sqrt(d2) * (1 - kBoundSlack);
        a.dist2(i0 + i) = d1;
      });
      return changed;
    }
    thread_local MatrixXd G;  // nb x k
    center_products(B, *C_, G);
    for (Index i = 0; i < B.cols(); ++i) {
      const auto [d1, d2, best] = nearest_two(k, [&](Index j) { return c2_(j) - 2.0 * G(i, j); });
      set(i, best);
      // Bounds must hold for the true distances: shade them by the expansion's rounding.
      const Index p = i0 + i;
      const double x2 = X_->norm2()(p), slack = 1e-12 * (x2 + c2_.maxCoeff());
      upper_(p) = std::sqrt(std::max(0.0, d1 + x2 + slack));
      lower_(p) = std::sqrt(std::max(0.0, d2 + x2 - slack));
      a.dist2(p) = std::max(0.0, d1 + x2);
    }
    return changed;
  }

  /// Widens the bounds of points [i0, i1) by the centers' last drift: the upper bound by its
  /// center's, the lower by the largest of the others'.
  void apply_drift(Index i0, Index i1) const {
    const std::vector<int>& labels = *labels_;
    for (Index i = i0; i < i1; ++i) widen(i, labels[std::size_t(i)]);
  }
  void widen(Index i, int label) const {
    upper_(i) += drift_(label);
    lower_(i) -= (label == drift_argmax_ ? drift_second_ : drift_max_);
  }

  /// The points whose bounds hold keep their labels unread; where there are more centers than
  /// one vector chunk, the others' distance to their own center tightens the upper bound
  /// first. The points still in doubt are measured against every center, a few at a time.
  /// The tests are branch-free (a point in doubt is a coin toss the predictor would lose).
  Index assign_bounded(Index b, Index i0, const Block& B, Assignment& a) const {
    const MatrixXd& C = *C_;
    const Index nb = B.cols();
    thread_local std::vector<Index> doubt;
    doubt.resize(std::size_t(nb));
    Index in_doubt = 0;
    const int* labels = a.labels.data() + i0;
    double* upper = upper_.data() + i0;
    double* lower = lower_.data() + i0;
    if (drift_pending_) {
      for (Index i = 0; i < nb; ++i) {
        const int label = labels[i];
        widen(i0 + i, label);
        doubt[std::size_t(in_doubt)] = i;
        in_doubt += upper[i] > std::max(s_(label), lower[i]);
      }
    } else {
      for (Index i = 0; i < nb; ++i) {
        doubt[std::size_t(in_doubt)] = i;
        in_doubt += upper[i] > std::max(s_(labels[i]), lower[i]);
      }
    }
    if (C.cols() > CentersByCoordinate::kChunk) {
      Index kept = 0;
      for (Index q = 0; q < in_doubt; ++q) {
        const Index i = doubt[std::size_t(q)];
        const int label = labels[i];
        const double u = (wide(B.col(i)) - C.col(label)).norm();
        a.dist2(i0 + i) = u * u;
        upper[i] = u * (1 + kBoundSlack);
        doubt[std::size_t(kept)] = i;
        kept += upper[i] > std::max(s_(label), lower[i]);
      }
      in_doubt = kept;
    }
    doubt.resize(std::size_t(in_doubt));
    Index changed = 0;
    direct_->for_points(B, doubt.data(), Index(doubt.size()), [&](Index i, double* d) {
      const auto [d1, d2, best] = direct_->nearest_two(d);
      int& label = a.labels[std::size_t(i0 + i)];
      if (label != int(best)) ++changed;
      label = int(best);
      upper_(i0 + i) = std::sqrt(d1) * (1 + kBoundSlack);
      lower_(i0 + i) = std::sqrt(d2) * (1 - kBoundSlack);
      a.dist2(i0 + i) = d1;
    });
    recomputed_blocks_[std::size_t(b)] = Index(doubt.size());
    return changed;
  }

  const Points<T>* X_ = nullptr;
  const MatrixXd* C_ = nullptr;
  VectorXd s_, c2_;
  bool full_ = true;
  bool initialized_ = false;
  Index recomputed_ = 0;  // points whose distances the last pass computed in full
  // Per point, written by the block that holds it.
  mutable VectorXd upper_, lower_;
  mutable std::vector<Index> recomputed_blocks_;
  const std::vector<int>* labels_ = nullptr;
  std::optional<CentersByCoordinate> direct_;  // the centers for direct distances
  // The centers' last move, not yet added to the bounds.
  VectorXd drift_;
  double drift_max_ = 0, drift_second_ = 0;
  Index drift_argmax_ = 0;
  bool drift_pending_ = false;
};

/// Direct squared distances of a block's points (B, from point i0) to their assigned centers;
/// returns their sum.
template <class Block>
double refresh_block(Index i0, const Block& B, const MatrixXd& C, Assignment& a) {
  double s = 0;
  for (Index i = i0; i < i0 + B.cols(); ++i) {
    a.dist2(i) = (wide(B.col(i - i0)) - C.col(a.labels[std::size_t(i)])).squaredNorm();
    s += a.dist2(i);
  }
  return s;
}

/// Direct squared distances of every point to its assigned center; returns their sum.
template <class T>
double exact_distances(const Points<T>& X, const MatrixXd& C, Assignment& a) {
  std::vector<double> partial(std::size_t((X.count() + kBlock - 1) / kBlock), 0.0);
  X.for_each_block([&](Index b, Index i0, const auto& B) { partial[std::size_t(b)] = refresh_block(i0, B, C, a); });
  return std::accumulate(partial.begin(), partial.end(), 0.0);
}

/// The sums of each cluster's points (n x k) and their counts, over this process's points.
/// With a bounded assigner also each cluster's scatter about a reference center (the centers
/// of the pass that last summed them afresh), for an inertia that keeps its digits where the
/// points lie far from the origin: sum ||x - c||^2 = scatter - 2 (c - r).(S - n r) + n ||c - r||^2.
struct ClusterSums {
  MatrixXd sums;
  VectorXd counts;
  MatrixXd reference;  // n x k (bounded assigners only)
  VectorXd scatter;    // sum over cluster j of ||x - reference_j||^2
};

/// What one pass over the points gathers, summed over blocks in block order.
struct PassTotals {
  Index changed = 0;   // labels changed
  double inertia = 0;  // squared distances to the assigned centers (direct where `exact`)
};

/// One pass, fused per block: assign the block's points, refresh their squared distances
/// directly, (x - c)^2, where `exact` asks for it, and, given `clusters`, bring their sums up to
/// date: from the changed labels alone where the assigner reassigns only what its bounds let
/// through (Hamerly: most points are then never read), else summed afresh. Fixed blocks, reduced
/// in order: the same sums for any chunking or thread count. Without `exact` the inertia is the
/// assigner's distances, or (stale bounds) the clusters' scatter about their reference centers
/// moved to the current ones (ClusterSums), which serves an iteration's history.
template <class T>
PassTotals assignment_pass(const Points<T>& X, const MatrixXd& C, Assigner<T>& assigner, Assignment& a,
                           ClusterSums* clusters, bool exact) {
  const Index n = X.dim(), k = C.cols(), blocks = (X.count() + kBlock - 1) / kBlock;
  const Index group = X.group_blocks();
  std::vector<Index> changed(std::size_t(blocks), 0);
  std::vector<double> inertia(std::size_t(blocks), 0.0);
  assigner.begin(X, C);
  const bool with_sums = clusters != nullptr;
  const bool incremental = with_sums && assigner.incremental() && clusters->sums.cols() == k;
  const bool stale = !exact && assigner.stale();
  const bool scatter = with_sums && assigner.bounded();
  const bool direct = assigner.direct();  // a full pass's distances serve the scatter as they are
  // The clusters' sums (or their changes) of one group of blocks, allocated here (not in the
  // parallel loop), folded into the totals in block order after each group.
  std::vector<MatrixXd> sums(with_sums ? std::size_t(group) : 0, MatrixXd(n, k));
  std::vector<VectorXd> counts(with_sums ? std::size_t(group) : 0, VectorXd(k));
  std::vector<VectorXd> scatters(scatter ? std::size_t(group) : 0, VectorXd(k));
  std::vector<std::vector<int>> before(incremental ? std::size_t(group) : 0);
  if (with_sums && !incremental)
    *clusters = {MatrixXd::Zero(n, k), VectorXd::Zero(k), scatter ? C : MatrixXd(), VectorXd::Zero(scatter ? k : 0)};
  const MatrixXd* reference = scatter ? &clusters->reference : nullptr;
  X.for_each_block(
      [&](Index b, Index i0, const auto& B) {
        const std::size_t sb = std::size_t(b), slot = std::size_t(b % group);
        const auto labels = a.labels.begin() + std::ptrdiff_t(i0);
        if (incremental) before[slot].assign(labels, labels + std::ptrdiff_t(B.cols()));
        changed[sb] = assigner.assign(b, i0, B, a);
        if (exact) inertia[sb] = refresh_block(i0, B, C, a);
        else if (!stale) inertia[sb] = a.dist2.segment(i0, B.cols()).sum();
        if (!with_sums || (incremental && changed[sb] == 0)) return;  // (the fold skips it)
        MatrixXd& sum = sums[slot];
        VectorXd& count = counts[slot];
        sum.setZero();
        count.setZero();
        if (scatter) scatters[slot].setZero();
        if (incremental) {
          for (Index i = 0; i < B.cols(); ++i) {
            const int from = before[slot][std::size_t(i)], to = labels[i];
            if (from == to) continue;
            const auto x = wide(B.col(i));
            accumulate_point(sum.col(from).data(), B.col(i).data(), n, -1.0);
            accumulate_point(sum.col(to).data(), B.col(i).data(), n);
            count(from) -= 1;
            count(to) += 1;
            scatters[slot](from) -= (x - reference->col(from)).squaredNorm();
            scatters[slot](to) += (x - reference->col(to)).squaredNorm();
          }
          return;
        }
        for (Index i = 0; i < B.cols(); ++i) {
          const int l = labels[i];
          accumulate_point(sum.col(l).data(), B.col(i).data(), n);
          count(l) += 1;
          if (scatter)
            scatters[slot](l) += direct ? a.dist2(i0 + i) : (wide(B.col(i)) - reference->col(l)).squaredNorm();
        }
      },
      [&](Index first, Index end) {
        if (!with_sums) return;
        for (Index b = first; b < end; ++b) {
          if (incremental && changed[std::size_t(b)] == 0) continue;
          clusters->sums += sums[std::size_t(b % group)];
          clusters->counts += counts[std::size_t(b % group)];
          if (scatter) clusters->scatter += scatters[std::size_t(b % group)];
        }
      });
  assigner.end();
  PassTotals t;
  t.changed = std::accumulate(changed.begin(), changed.end(), Index(0));
  if (stale && scatter) {
    for (Index j = 0; j < k; ++j) {
      const VectorXd shift = C.col(j) - clusters->reference.col(j);
      const double n_j = clusters->counts(j);
      t.inertia += clusters->scatter(j) + n_j * shift.squaredNorm() -
                   2.0 * shift.dot(clusters->sums.col(j) - n_j * clusters->reference.col(j));
    }
    t.inertia = std::max(0.0, t.inertia);
  } else {
    t.inertia = std::accumulate(inertia.begin(), inertia.end(), 0.0);
  }
  return t;
}

struct Run {
  MatrixXd centers;  // n x k
  Assignment assignment;
  double inertia = 0;
  int iterations = 0;
  Status status = Status::NoConvergence;
  std::string message;
  std::vector<IterationRecord> history;
};

/// New centers = means of their points (`total` and `count` over this process's points).
/// Empty clusters take the points farthest from their current centers C (as scikit-learn),
/// ranked by direct distances (refreshed first: the assigner's may be stale or rounded).
template <class T>
MatrixXd update_centers(const Points<T>& X, const MatrixXd& C, Assignment& a, MatrixXd total,
                        VectorXd count, int& relocated, const Distributed& dist) {
  const Index k = total.cols(), m = X.count();
  dist.comm.sum_together(total, count);  // over the processes' blocks
  relocated = 0;
  const Index empty = (count.array() == 0).count();
  if (empty > 0) {
    exact_distances(X, C, a);  // the expansion clamps and ties where points lie far out
    // The points farthest from their centers, in decreasing distance (ties: lower index
    // first, as a stable sort), over all processes: each offers its own farthest.
    std::vector<Index> far(static_cast<std::size_t>(m));
    std::iota(far.begin(), far.end(), Index(0));
    const std::size_t offered = std::min<std::size_t>(std::size_t(empty), far.size());
    std::partial_sort(far.begin(), far.begin() + std::ptrdiff_t(offered), far.end(), [&](Index p, Index q) {
      return a.dist2(p) > a.dist2(q) || (a.dist2(p) == a.dist2(q) && p < q);
    });
    std::vector<double> mine;  // (distance, global index) pairs
    for (std::size_t i = 0; i < offered; ++i) {
      mine.push_back(a.dist2(far[i]));
      mine.push_back(double(dist.first() + far[i]));
    }
    const std::vector<double> all = dist.comm.gather_all(mine);
    std::vector<std::pair<double, Index>> candidates;
    for (std::size_t i = 0; i + 1 < all.size(); i += 2) candidates.emplace_back(all[i], Index(all[i + 1]));
    std::sort(candidates.begin(), candidates.end(), [](const auto& p, const auto& q) {
      return p.first > q.first || (p.first == q.first && p.second < q.second);
    });
    std::vector<Index> chosen;
    for (std::size_t i = 0; i < std::size_t(empty) && i < candidates.size(); ++i) chosen.push_back(candidates[i].second);
    const MatrixXd points = dist.points(X, chosen);
    for (Index j = 0; j < k; ++j) {
      if (count(j) > 0) continue;
      total.col(j) = points.col(relocated);
      count(j) = 1;
      ++relocated;
    }
  }
  for (Index j = 0; j < k; ++j) total.col(j) /= count(j);
  return total;
}

/// Lloyd's iterations, one pass over the points each (assignment and the clusters' sums fused;
/// the history's inertia from the assigner's distances or the clusters' sums), and one more at
/// the end for the inertia from direct distances (and, unless the labels settled, the labels of
/// the last centers).
template <class T>
Run lloyd(const Points<T>& X, MatrixXd centers, Assigner<T>& assigner, const KmeansOptions& o, double shift_tolerance,
          const Stopwatch& clock, ProgressReporter& progress, const Distributed& dist) {
  const Communicator& comm = dist.comm;
  Run run;
  run.assignment.labels.assign(std::size_t(X.count()), -1);
  run.assignment.dist2 = VectorXd::Zero(X.count());
  if (auto* h = dynamic_cast<HamerlyAssigner<T>*>(&assigner)) h->bind(&run.assignment.labels);
  assigner.reset();
  bool strict = false;
  run.message = concat("reached max_iterations = ", o.stop.max_iterations);
  ClusterSums clusters;  // kept across passes: a bounded pass updates them by its changes
  for (int it = 1; it <= o.stop.max_iterations; ++it) {
    const PassTotals pass = assignment_pass(X, centers, assigner, run.assignment, &clusters, false);
    double sums[2] = {double(pass.changed), pass.inertia};
    comm.sum(sums, 2);  // labels changed, inertia
    const Index changed = Index(sums[0]);
    const double inertia = sums[1];
    run.iterations = it;
    if (it > 1 && changed == 0) {
      strict = true;
      run.status = Status::Success;
      run.message = "labels unchanged";
      run.history.push_back({it, inertia, 0, clock.seconds()});
      run.inertia = inertia;
      break;
    }
    int relocated = 0;
    MatrixXd next = update_centers(X, centers, run.assignment, clusters.sums, clusters.counts, relocated, dist);
    const double shift = (next - centers).squaredNorm();
    if (relocated > 0) assigner.reset();
    else assigner.centers_moved(centers, next);
    centers = std::move(next);
    run.history.push_back({it, inertia, 0, clock.seconds()});
    const bool cancelled = !progress.update(std::size_t(it), concat("inertia ", inertia));
    const bool out_of_time = o.stop.time_budget_seconds > 0 && clock.seconds() >= o.stop.time_budget_seconds;
    // Rank 0 decides for all: the time budget and the progress callback are its own.
    const StopDecision decision = agree_on_stop(comm, cancelled, shift <= shift_tolerance || out_of_time,
                                                shift <= shift_tolerance);
    if (decision == StopDecision::Cancelled) {
      run.status = Status::Cancelled;
      run.message = "cancelled by the progress callback";
      break;
    }
    if (decision == StopDecision::Converged) {
      run.status = Status::Success;
      run.message = concat("center shift ", shift, " <= tolerance ", shift_tolerance);
      break;
    }
    if (decision == StopDecision::Stopped) {
      run.message = concat("time budget of ", o.stop.time_budget_seconds, " s used");
      break;
    }
  }
  if (!strict) {  // labels and distances consistent with the final centers
    assigner.reset();
    run.inertia = comm.sum(assignment_pass(X, centers, assigner, run.assignment, nullptr, true).inertia);
  } else {  // the labels stand; their distances, directly
    run.inertia = comm.sum(exact_distances(X, centers, run.assignment));
  }
  run.centers = std::move(centers);
  return run;
}

}  // namespace

namespace {

/// k-means of the points (this process's block of them), after the checks.
template <class T>
Factorization kmeans_points(Points<T> P, const KmeansOptions& o, const Communicator& comm) {
  const Distributed dist(comm, P.count());
  require_rows_on_every_process(comm, {std::size_t(dist.first()), std::size_t(P.count()), std::size_t(dist.total())},
                                "k-means");
  ThreadScope threads(o.threads);
  Stopwatch clock;
  // scikit-learn's scale: tolerance times the mean variance of the columns,
  // var_j = mean(x_j^2) - mean(x_j)^2, from the first pass over the points.
  VectorXd moments;  // column sums, then sums of squares
  collectively(comm, [&] {
    o.validate(P.count(), P.dim(), dist.total());
    moments = P.prepare(dist.first());
  });
  ProgressReporter progress(o.progress, "k-means", std::size_t(o.stop.max_iterations) * o.restarts);
  const Index n = P.dim();
  comm.sum(moments);
  const double rows = double(dist.total());
  double mean_variance = 0;
  for (Index j = 0; j < n; ++j) {
    const double mu = moments(j) / rows;
    mean_variance += std::max(0.0, moments(n + j) / rows - mu * mu);
  }
  mean_variance /= double(n);
  const double shift_tolerance = o.stop.tolerance * mean_variance;

  KmeansAssign assign = o.assign;
  if (assign == KmeansAssign::Auto) assign = KmeansAssign::Hamerly;
  std::unique_ptr<Assigner<T>> assigner;
  switch (assign) {
    case KmeansAssign::KdTree: assigner = std::make_unique<KdTreeAssigner<T>>(); break;
    case KmeansAssign::Hamerly: assigner = std::make_unique<HamerlyAssigner<T>>(); break;
    default: assigner = std::make_unique<GemmAssigner<T>>(); break;
  }

  Run best;
  best.inertia = std::numeric_limits<double>::infinity();
  double init_seconds = 0;
  for (int r = 0; r < o.restarts; ++r) {
    Stopwatch init_clock;
    Rng rng(o.seed, std::uint64_t(r));
    MatrixXd centers;
    if (o.init == KmeansInit::Custom) {
      centers = o.initial_centers->transpose();
    } else if (o.init == KmeansInit::Random) {
      // Partial Fisher-Yates over all rows (distinct points), keeping only the swapped entries.
      std::unordered_map<Index, Index> swapped;
      auto at = [&](Index i) {
        const auto it = swapped.find(i);
        return it == swapped.end() ? i : it->second;
      };
      std::vector<Index> chosen;
      for (int j = 0; j < o.clusters; ++j) {
        const Index other = Index(j) + Index(rng.index(std::uint64_t(dist.total() - j)));
        const Index a = at(j), b = at(other);
        swapped[j] = b;
        swapped[other] = a;
        chosen.push_back(b);
      }
      centers = dist.points(P, chosen);
    } else {
      centers = kmeans_plusplus_points(P, o.clusters, rng, dist);
    }
    init_seconds += init_clock.seconds();
    Run run = lloyd(P, std::move(centers), *assigner, o, shift_tolerance, clock, progress, dist);
    const bool cancelled = run.status == Status::Cancelled;
    if (run.inertia < best.inertia || r == 0) best = std::move(run);
    if (cancelled) {  // whichever restart was best so far, the call ends cancelled
      best.status = Status::Cancelled;
      best.message = "cancelled by the progress callback";
      break;
    }
  }

  Factorization f;
  f.H = best.centers.transpose();
  f.labels = std::move(best.assignment.labels);
  f.inertia = best.inertia;
  if (o.one_hot_w) {
    f.W = MatrixXd::Zero(P.count(), o.clusters);
    for (Index i = 0; i < P.count(); ++i) f.W(i, f.labels[std::size_t(i)]) = 1.0;
  }
  const double x2 = comm.sum(P.norm2().sum());
  f.data_squared_norm = x2;
  for (auto& h : best.history) h.relative_error = x2 > 0 ? std::sqrt(h.objective / x2) : 0.0;
  f.history = std::move(best.history);
  f.summary.method = "kmeans-" + std::string(to_string(assign));
  f.summary.status = best.status;
  f.summary.message = best.message + concat(", inertia ", best.inertia);
  f.summary.iterations = best.iterations;
  f.summary.init_seconds = init_seconds;
  f.summary.total_seconds = clock.seconds();
  f.summary.threads_requested = o.threads;
  f.summary.threads_used = ThreadScope::current();
  f.summary.options = o.describe();
  return f;
}

}  // namespace

Eigen::MatrixXd kmeans_plusplus(const MatrixXd& X, int k, std::uint64_t seed) {
  if (k < 1 || k > X.rows()) throw InputError(concat("k-means++: k = ", k, ", must be in 1..", X.rows()));
  Points<double> P = Points<double>::from_rows(X);
  P.prepare(0);  // the squared norms
  Rng rng(seed);
  return kmeans_plusplus_points(P, k, rng, Distributed(serial_communicator(), X.rows())).transpose();
}

namespace {
/// Column-major points: copied once, or viewed and transposed block by block (copy_points).
template <class T>
Points<T> column_major_points(const Eigen::Ref<const MatrixT<T>>& X, const KmeansOptions& o) {
  return o.copy_points ? Points<T>::from_rows(X) : Points<T>::columns(X);
}
}  // namespace

Factorization kmeans(const MatrixXd& X, const KmeansOptions& o) { return kmeans(X, o, serial_communicator()); }

Factorization kmeans(const MatrixXd& X, const KmeansOptions& o, const Communicator& comm) {
  const ThreadScope threads(o.threads);  // the transposed copy is parallel too
  if (comm.size() == 1) o.validate(X.rows(), X.cols(), X.rows());  // before copying anything
  return kmeans_points(column_major_points<double>(X, o), o, comm);
}

Factorization kmeans(const LinearOperator& X, const KmeansOptions& o) { return kmeans(X, o, serial_communicator()); }

Factorization kmeans(const LinearOperator& X, const KmeansOptions& o, const Communicator& comm) {
  const ThreadScope threads(o.threads);  // the transposed copy is parallel too
  if (comm.size() == 1) o.validate(X.rows(), X.cols(), X.rows());  // before copying anything
  // Row-major data are the points as they lie; column-major data are transposed once.
  if (const auto* r = dynamic_cast<const RowMajorOperator<float>*>(&X))
    return kmeans_points(Points<float>::view(r->matrix().data(), X.rows(), X.cols()), o, comm);
  if (const auto* r = dynamic_cast<const RowMajorOperator<double>*>(&X))
    return kmeans_points(Points<double>::view(r->matrix().data(), X.rows(), X.cols()), o, comm);
  if (const auto* c = dynamic_cast<const DenseOperator<float>*>(&X))
    return kmeans_points(column_major_points<float>(c->matrix(), o), o, comm);
  if (const auto* c = dynamic_cast<const DenseOperator<double>*>(&X))
    return kmeans_points(column_major_points<double>(c->matrix(), o), o, comm);
  if (const auto* h = dynamic_cast<const H5MatrixOperator*>(&X)) {
    if (comm.size() > 1) throw InputError("k-means streams an HDF5 dataset on one process only: run it without mpirun, or "
                           "distribute the rows in memory (no --memory)");
    // Chunks of whole blocks, about the operator's block of rows: the same sums as in memory.
    const Index chunk_blocks = std::max<Index>(1, h->block_rows() / kBlock);
    if (h->stores_float32()) return kmeans_points(Points<float>::stream(*h, chunk_blocks), o, comm);
    return kmeans_points(Points<double>::stream(*h, chunk_blocks), o, comm);
  }
  throw InputError(concat("k-means input (", X.describe(), ") is not a dense matrix; k-means takes a dense float32 "
                          "or float64 matrix in memory or an HDF5 dataset streamed from its file"));
}

}  // namespace aptk
