// Hierarchical matrices (Hackbusch 1999) for light transport and kernels.
//
// The block cluster tree pairs a row cluster tree and a column cluster tree:
// a pair (tau, sigma) is an admissible leaf, stored as U V^T, when
//   Standard:  min(diam(tau), diam(sigma)) <= eta dist(tau, sigma)
//   Weak:      the clusters differ (same tree) or their boxes are disjoint (HODLR-style);
// an inadmissible pair with a leaf on either side is a dense leaf; otherwise
// the four child pairs are examined. Admissible blocks are compressed to the
// relative Frobenius tolerance eps (ACA+, ACA, SVD or a randomized range
// finder), so the whole matrix is approximated to about eps relative; blocks
// whose rank would pass the storage crossover m n / (m + n) are stored dense.
// The block tree is built depth first and coarsened on the way up: four sibling
// leaves (low-rank or dense) become one low-rank leaf where that is cheaper at the
// same eps (Grasedyck 2005), so the uncoarsened blocks are never all held at once.
// Compression and coarsening each use eps / sqrt(2), as their errors add in quadrature.
//
// Products run over the stored blocks in two phases: t = V^T x for every low-rank
// block into one buffer, then y += U t and the dense leaves' products, one call
// per block, over a fixed partition of the output tree into disjoint row ranges
// (a block above the partition is cut at its ranges only). So they are parallel
// without write conflicts, allocate two buffers per product, and give results
// independent of the thread count. Indices in the public interface are the
// original ones; the permutations of the trees stay inside.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "aptk/algorithms/hmatrix/cluster_tree.h"
#include "aptk/algorithms/hmatrix/low_rank.h"
#include "aptk/core/image.h"
#include "aptk/core/linear_operator.h"
#include "aptk/core/summary.h"
#include "aptk/core/progress.h"

namespace aptk {

enum class Admissibility { Standard, Weak };
enum class LowRankMethod { AcaPlus, Aca, Svd, Randomized };
std::string_view to_string(Admissibility a) noexcept;
std::string_view to_string(LowRankMethod m) noexcept;
Admissibility parse_admissibility(std::string_view s);
LowRankMethod parse_low_rank_method(std::string_view s);

struct HMatrixOptions {
  double eps = 1e-4;          ///< Relative Frobenius tolerance of every admissible block, 0 < eps < 1.
  double eta = 2.0;           ///< Standard admissibility parameter, > 0.
  Admissibility admissibility = Admissibility::Standard;
  LowRankMethod method = LowRankMethod::AcaPlus;
  Eigen::Index max_rank = 0;  ///< 0: no limit besides the storage crossover.
  bool coarsen = true;
  std::uint64_t seed = 0;
  int threads = 0;
  ProgressCallback progress;

  void validate() const;
  OptionValues describe() const;
};

/// Rows and columns of a matrix in original indices (what acquisition measures).
class MatrixOracle {
 public:
  virtual ~MatrixOracle() = default;
  virtual Eigen::Index rows() const = 0;
  virtual Eigen::Index cols() const = 0;
  /// out[k] = A(i, cols[k])
  virtual void row(Eigen::Index i, const std::vector<Eigen::Index>& cols, Eigen::VectorXd& out) const = 0;
  /// out[k] = A(rows[k], j)
  virtual void column(Eigen::Index j, const std::vector<Eigen::Index>& rows, Eigen::VectorXd& out) const = 0;
};

/// An oracle from an entry function A(i, j).
class EntryOracle final : public MatrixOracle {
 public:
  EntryOracle(Eigen::Index rows, Eigen::Index cols, std::function<double(Eigen::Index, Eigen::Index)> entry)
      : rows_(rows), cols_(cols), entry_(std::move(entry)) {}
  Eigen::Index rows() const override { return rows_; }
  Eigen::Index cols() const override { return cols_; }
  void row(Eigen::Index i, const std::vector<Eigen::Index>& cols, Eigen::VectorXd& out) const override;
  void column(Eigen::Index j, const std::vector<Eigen::Index>& rows, Eigen::VectorXd& out) const override;
  double entry(Eigen::Index i, Eigen::Index j) const { return entry_(i, j); }

 private:
  Eigen::Index rows_, cols_;
  std::function<double(Eigen::Index, Eigen::Index)> entry_;
};

struct HBlock {
  int row_node = 0;  ///< Node of the row tree.
  int col_node = 0;  ///< Node of the column tree.
  bool low_rank = false;
  LowRank lr;              ///< When low_rank: rows x k and cols x k (permuted order within the block).
  Eigen::MatrixXd dense;   ///< Otherwise: rows x cols.
  std::size_t storage() const { return low_rank ? std::size_t(lr.U.size() + lr.V.size()) : std::size_t(dense.size()); }
};

struct HMatrixStats {
  Eigen::Index rows = 0, cols = 0;
  std::size_t low_rank_blocks = 0, dense_blocks = 0;
  std::size_t storage = 0;     ///< Numbers stored.
  double compression = 0;      ///< rows cols / storage
  Eigen::Index max_rank = 0;
  double mean_rank = 0;
  std::vector<std::size_t> blocks_per_level;  ///< By the row node's level.
  std::vector<std::size_t> rank_histogram;    ///< rank_histogram[k] = low-rank blocks of rank k.
  std::string report() const;
};

struct ErrorEstimate {
  double relative_frobenius = 0;  ///< sqrt(sum (a - a_h)^2 / sum a^2) over the samples (or every entry).
  double max_abs = 0;
  std::size_t samples = 0;
};

/// An H-matrix is a LinearOperator: the SVD, relighting and the simulated rig take it as is.
class HMatrix final : public LinearOperator {
 public:
  HMatrix() = default;
  /// An empty (zero) H-matrix over the two trees: leaves are added with set_leaf. `recorded`
  /// are the parameters it stands for (an acquired H-matrix's eps), kept for files and reports.
  HMatrix(ClusterTree rows, ClusterTree cols, HMatrixOptions recorded = {});

  /// Throws InputError for bad input and Cancelled when the progress callback asks to stop.
  static HMatrix from_dense(const Eigen::MatrixXd& A, ClusterTree rows, ClusterTree cols, const HMatrixOptions& o);
  static HMatrix from_oracle(const MatrixOracle& A, ClusterTree rows, ClusterTree cols, const HMatrixOptions& o);

  Eigen::Index rows() const override { return rows_.size(); }
  Eigen::Index cols() const override { return cols_.size(); }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  std::optional<double> squared_norm() const override;
  std::string describe() const override;
  const ClusterTree& row_tree() const { return rows_; }
  const ClusterTree& col_tree() const { return cols_; }
  const std::vector<HBlock>& blocks() const { return blocks_; }

  /// Adds a leaf for (row_node, col_node); U/V or dense are in original index order of the block's rows/cols.
  void set_leaf(int row_node, int col_node, LowRank block_in_original_order);
  void set_leaf(int row_node, int col_node, Eigen::MatrixXd dense_in_original_order);
  /// Adds many leaves at once (indexing the structure once), their data in the trees' order
  /// within each block, as HBlock holds it; a rank-0 low-rank leaf is a zero block.
  void set_leaves(std::vector<HBlock> leaves);
  /// Throws InputError unless the leaves tile the matrix exactly once.
  void check_partition() const;
  /// The rows of one row-tree node as an H-matrix of their own, over the node's subtree (its
  /// rows renumbered from 0 in their original order; ClusterTree::subtree) and the same
  /// columns, with every leaf under the node: one channel's plane of a colour transport.
  /// InputError unless the node's rows are contiguous and no leaf spans more than the node.
  HMatrix row_slice(int row_node) const;

  Eigen::VectorXd apply(const Eigen::VectorXd& x) const;
  Eigen::MatrixXd apply(const Eigen::MatrixXd& X) const;
  Eigen::VectorXd apply_transpose(const Eigen::VectorXd& x) const;
  Eigen::MatrixXd apply_transpose(const Eigen::MatrixXd& X) const;

  double entry(Eigen::Index i, Eigen::Index j) const;
  Eigen::VectorXd row(Eigen::Index i) const;
  Eigen::VectorXd column(Eigen::Index j) const;
  Eigen::MatrixXd to_dense() const override;
  double frobenius_norm() const;

  /// A += U V^T (U rows x k, V cols x k, original order), recompressed to eps per block.
  void add_low_rank(const Eigen::MatrixXd& U, const Eigen::MatrixXd& V, double eps);
  /// Merges sibling leaves where one low-rank leaf is cheaper at eps.
  void coarsen(double eps);

  ErrorEstimate error_against(const Eigen::MatrixXd& dense) const;
  ErrorEstimate error_against(const EntryOracle& A, std::size_t samples, std::uint64_t seed = 0) const;
  HMatrixStats stats() const;
  std::size_t storage() const;
  /// The block structure: admissible blocks shaded by rank, dense leaves in red.
  Image picture(int size = 800) const;

  /// Parameters the matrix was built with (kept for files and reports; progress is not kept).
  const HMatrixOptions& options() const noexcept { return options_; }
  /// How the construction went: method, time, blocks compressed, options.
  const Summary& summary() const noexcept { return summary_; }

 private:
  void sort_blocks();
  void index_blocks();
  Eigen::MatrixXd multiply(const Eigen::Ref<const Eigen::MatrixXd>& X, bool transpose) const;
  /// multiply for one vector, already in the input tree's order.
  Eigen::VectorXd multiply_vector(const Eigen::VectorXd& x_permuted, bool transpose) const;

  /// How a product in one direction runs: where each block's t = F^T x goes, and which
  /// (pieces of) blocks each output range sums, in a fixed order.
  struct ProductPlan {
    struct Piece {
      int block = 0;
      Eigen::Index offset = 0;  ///< First row of the block's output side that the piece covers.
      Eigen::Index length = 0;
    };
    std::vector<Eigen::Index> t_offset;  ///< Per block: first row of its t in the buffer.
    Eigen::Index t_rows = 0;
    std::vector<std::pair<Eigen::Index, Eigen::Index>> ranges;  ///< Disjoint [begin, end) of the output.
    std::vector<std::vector<Piece>> pieces;                      ///< Per range.
  };
  ProductPlan make_plan(bool transpose) const;

  HMatrixOptions options_;
  Summary summary_;
  ClusterTree rows_, cols_;
  std::vector<HBlock> blocks_;
  std::vector<std::vector<int>> row_leaf_blocks_, col_leaf_blocks_;  // blocks overlapping each tree leaf
  ProductPlan row_plan_, col_plan_;  // for A x and A^T x
};

/// Points d x n -> the tree with the options' leaf size; throws InputError for bad input.
ClusterTree cluster_points(const Eigen::MatrixXd& points, int leaf_size);

}  // namespace aptk
