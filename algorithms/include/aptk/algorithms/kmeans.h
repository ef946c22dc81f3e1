// k-means clustering of the rows of X (m points in n dimensions) by Lloyd's
// iterations: assign every point to its nearest center, move every center to
// the mean of its points. The objective is the inertia, the sum of squared
// distances of the points to their centers.
//
// Seeding: k-means++ (Arthur and Vassilvitskii 2007) with 2 + log(k) local
// trials per center as in scikit-learn, random points, or given centers.
// Assignment (the same iterates up to rounding, different cost):
//   Gemm     every distance of every point: up to 32 dimensions (AVX2) summed directly, (x - c)^2, in
//            vector lanes over the centers (a GEMM's short dot products cost as much as their
//            reductions there); beyond, ||x||^2 - 2 x.c + ||c||^2 by one product per block;
//   KdTree   exact nearest-center search in a FLANN kd-tree over the centers (low dimension, many centers);
//   Hamerly  Hamerly's (2010) bounds skip the points whose assignment provably cannot change;
//            exact Lloyd iterations with far fewer distance evaluations once centers settle. As
//            in the paper, the clusters' sums follow the changed labels alone, so a pass reads
//            only the points in doubt, and an iteration's inertia (history, progress) comes
//            from those sums and each cluster's scatter about the centers it was last summed
//            for (digits kept for points far from the origin); the final inertia is always
//            summed from direct distances.
//   Auto     Hamerly: in docs/performance.md's cases, GEMM is at most 1.7x faster (few centers
//            that settle at once), and up to 3.5x slower (many centers, or many iterations).
// Stopping (as scikit-learn's lloyd): labels unchanged, or the total squared
// center shift <= tolerance * mean variance of the columns of X, or max_iterations.
// Empty clusters are re-seeded with the points farthest from their centers.
// With restarts > 1 the run of least inertia is kept; restart r uses seed stream r.
// The result as a factorization: W = one-hot labels (m x k), H = centers (k x n).
#pragma once

#include <cstdint>
#include <optional>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/linear_operator.h"

namespace aptk {

enum class KmeansInit { KmeansPlusPlus, Random, Custom };
enum class KmeansAssign { Auto, Gemm, KdTree, Hamerly };
std::string_view to_string(KmeansInit i) noexcept;
std::string_view to_string(KmeansAssign a) noexcept;
KmeansInit parse_kmeans_init(std::string_view s);
KmeansAssign parse_kmeans_assign(std::string_view s);

struct KmeansOptions {
  int clusters = 8;
  KmeansInit init = KmeansInit::KmeansPlusPlus;
  KmeansAssign assign = KmeansAssign::Auto;
  StoppingRule stop{300, 1e-4, 0};
  int restarts = 1;
  std::uint64_t seed = 0;
  int threads = 0;
  std::optional<Eigen::MatrixXd> initial_centers;  ///< Custom init: k x n.
  bool one_hot_w = true;  ///< Fill Factorization::W with the one-hot labels (m x k doubles).
  /// Column-major points in memory (a MatrixXd, a DenseOperator): true copies them once into
  /// point-major order (the fastest passes); false transposes one block of points at a time on
  /// every pass instead, so no second copy of the data is made (what ACLS's start uses, to stay
  /// near its input's size; the same result bit for bit).
  bool copy_points = true;
  ProgressCallback progress;

  void validate(const Eigen::MatrixXd& X) const;
  /// For a block of rows of a matrix with `total_rows` rows.
  void validate(const Eigen::MatrixXd& X, Eigen::Index total_rows) const;
  /// For a rows x cols block of a matrix with `total_rows` rows.
  void validate(Eigen::Index rows, Eigen::Index cols, Eigen::Index total_rows) const;
  OptionValues describe() const;
};

Factorization kmeans(const Eigen::MatrixXd& X, const KmeansOptions& options);
/// k-means of a dense matrix at its own precision: a row-major one in memory (RowMajorOperator,
/// a C-order numpy array) is used as it lies, a column-major one (DenseOperator) is transposed
/// once (or block by block on every pass: KmeansOptions::copy_points), and an H5MatrixOperator is streamed from its file, chunk after chunk of rows, on every
/// pass (one per iteration, one per k-means++ center, and one for the squared norms), keeping
/// only per-point labels, distances and bounds in memory. float32 points stay float32, distances
/// and sums in double, in fixed blocks of points: the three give the same result bit for bit, equal
/// to kmeans() of the same matrix in double. Any other operator is an InputError.
Factorization kmeans(const LinearOperator& X, const KmeansOptions& options);
Factorization kmeans(const LinearOperator& X, const KmeansOptions& options, const Communicator& comm);

/// Row-distributed k-means (docs/scaling.md), collective over `comm`: X holds this
/// process's block of points (blocks in rank order); returns this block's labels
/// and rows of W, and all the centers (H), the same on every process. Per
/// iteration: one allreduce of the centers' sums and counts (k (n + 1) numbers)
/// and of two scalars; seeding draws the serial streams over all points. Equal to
/// kmeans() of the stacked matrix up to the order of floating-point sums.
Factorization kmeans(const Eigen::MatrixXd& X, const KmeansOptions& options, const Communicator& comm);

/// k-means++ seeding alone: k x n centers chosen among the rows of X.
Eigen::MatrixXd kmeans_plusplus(const Eigen::MatrixXd& X, int k, std::uint64_t seed);

}  // namespace aptk
