// H²-matrices (Hackbusch, Khoromskij and Sauter 2000; Börm, "Efficient Numerical Methods
// for Non-local Operators", 2010): the low-rank blocks of an H-matrix share nested cluster
// bases, A|_{t x s} ~ Q_t S_b Q_s^T, where every row cluster t has one orthonormal basis Q_t
// and a parent's basis is its children's times small transfer matrices,
//   Q_t = [Q_t1 E_t1; Q_t2 E_t2],
// so only the leaves' bases, the transfers and the k_t x k_s couplings S_b are stored: a
// block costs k_t k_s numbers instead of (|t| + |s|) k.
//
// The bases are built from an H-matrix by algebraic compression (Börm 2010, chapter 6, the
// "H-to-H²" conversion with orthogonal bases): bottom up over each tree, a cluster's basis
// spans the leading left singular vectors of its total matrix, every low-rank block of t and
// of t's ancestors restricted to t's rows (U weighted by R^T of V = Q R, which has the block's
// Gram matrix), seen through the children's bases already built. What a cluster discards adds
// to the error in quadrature (the bases are orthonormal and nested), so the discarded squared
// singular values, summed over all clusters of a tree, may reach eps^2 ||H||_F^2 / 2, and the
// H² matrix is within eps ||H||_F of the H-matrix in the Frobenius norm.
//
// The budget is spent in two passes: first each cluster discards at most its share
// (|t| / (n levels) of it), which guarantees the bound and gives every cluster's spectrum; then
// one threshold for all clusters, the largest that fits the budget in those spectra, so
// singular values are dropped where they are smallest (about 4% less storage at equal error
// than the shares alone). Discarding more below moves the spectra above down, so the
// threshold's total is checked after each pass and lowered by what it went over (at most four
// passes), and the shares are rebuilt if it never fits. Dense blocks stay as they are. Trees
// are walked by their structure (preorder), so trees read from files work in any numbering.
//
// Products are the classical three sweeps: forward (x_s = Q_s^T x up the column tree),
// couplings (y_t += S_b x_s), backward (y down the row tree, Q_t y_t at the leaves), plus the
// dense blocks. Indices in the interface are the original ones.
#pragma once

#include <vector>

#include "aptk/algorithms/hmatrix/hmatrix.h"

namespace aptk {

struct H2Options {
  /// The Frobenius error the bases may add, relative to ||H||_F, 1e-7 <= eps < 1 (below 1e-7 the
  /// rounding of the clusters' Gram matrices, about sqrt(unit roundoff x levels) relative, could
  /// exceed the budget). The H-matrix's own error adds (at most) to it: build the H-matrix at a
  /// few times smaller eps than this.
  double eps = 1e-4;
  int threads = 0;  ///< 0: the OpenMP default.

  void validate() const;
  OptionValues describe() const;
};

/// Nested orthonormal bases over one cluster tree. Node indices are the tree's.
struct ClusterBasis {
  std::vector<Eigen::Index> rank;         ///< k_t per node
  std::vector<Eigen::MatrixXd> leaf;      ///< per node: |t| x k_t for a leaf (trees' order), empty otherwise
  std::vector<Eigen::MatrixXd> transfer;  ///< per node: k_t x k_parent (empty at the root)
  std::vector<int> parent;                ///< per node, -1 at the root
  /// per node: where its k_t coefficients start in one vector of every node's (products)
  std::vector<Eigen::Index> offset;
  Eigen::Index total_rank = 0;            ///< sum of k_t

  std::size_t storage() const;  ///< Numbers stored (leaf bases and transfers).
  /// Q_t written out, |t| x k_t in the tree's order (for tests and small nodes).
  Eigen::MatrixXd expanded(const ClusterTree& tree, int node) const;
};

struct H2Block {
  int row_node = 0, col_node = 0;
  bool coupling = false;   ///< true: S (k_t x k_s) couples the bases; false: a dense block
  Eigen::MatrixXd matrix;  ///< S, or the dense block (rows x cols in the trees' order)
};

struct H2Stats {
  std::size_t storage = 0;        ///< Numbers stored in all.
  std::size_t basis_storage = 0;  ///< Row and column bases (leaves and transfers).
  std::size_t coupling_storage = 0;
  std::size_t near_storage = 0;   ///< Dense blocks.
  std::size_t coupling_blocks = 0, dense_blocks = 0;
  Eigen::Index max_rank = 0;      ///< Largest k_t over both trees.
  double mean_leaf_rank = 0;      ///< Mean k_t over the leaves of both trees.
  std::string report() const;
};

class H2Matrix final : public LinearOperator {
 public:
  H2Matrix() = default;
  /// The H²-matrix of H's blocks to o.eps (H's trees and its dense blocks are kept). Works on any
  /// H-matrix; built without coarsening, H's low-rank blocks are all admissible far-field blocks,
  /// which is where shared bases pay (coarsened near-field blocks raise the ranks of their clusters).
  static H2Matrix from_hmatrix(const HMatrix& H, const H2Options& o = {});
  /// Rebuilds from saved parts (HDF5, h2matrix_io.h): of each basis, its ranks, leaf bases and
  /// transfers are used (parents and offsets follow from the tree). Checks every basis, transfer
  /// and block against the trees, that values are finite, and that the blocks cover the matrix
  /// exactly once; InputError names what is wrong. `eps` is the tolerance it was built to.
  static H2Matrix from_parts(ClusterTree rows, ClusterTree cols, ClusterBasis row_basis, ClusterBasis col_basis,
                             std::vector<H2Block> blocks, double eps);

  Eigen::Index rows() const override { return rows_.size(); }
  Eigen::Index cols() const override { return cols_.size(); }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  std::string describe() const override;
  Eigen::VectorXd apply(const Eigen::VectorXd& x) const;
  Eigen::VectorXd apply_transpose(const Eigen::VectorXd& x) const;
  Eigen::MatrixXd apply(const Eigen::MatrixXd& X) const;
  Eigen::MatrixXd apply_transpose(const Eigen::MatrixXd& X) const;
  Eigen::MatrixXd to_dense() const override;

  const ClusterTree& row_tree() const { return rows_; }
  const ClusterTree& col_tree() const { return cols_; }
  const ClusterBasis& row_basis() const { return row_basis_; }
  const ClusterBasis& col_basis() const { return col_basis_; }
  const std::vector<H2Block>& blocks() const { return blocks_; }
  std::size_t storage() const;
  H2Stats stats() const;
  /// The block structure, as HMatrix::picture: couplings shaded by sqrt(k_t k_s) and labelled
  /// k_t x k_s where it fits, dense blocks red. size: pixels along the longer side.
  Image picture(int size = 800) const;
  /// ||A - B||_F / ||B||_F estimated from `probes` Gaussian vectors (E ||(A - B) x||^2 = ||A - B||_F^2):
  /// how far the conversion moved from the H-matrix it came from, without forming either.
  double relative_difference(const LinearOperator& B, int probes = 8, std::uint64_t seed = 0) const;
  /// How the conversion went: time, ranks, storage against the H-matrix's, options.
  const Summary& summary() const noexcept { return summary_; }
  /// The relative tolerance the bases were built to (H2Options::eps).
  double eps() const noexcept { return eps_; }

 private:
  Eigen::MatrixXd multiply(const Eigen::Ref<const Eigen::MatrixXd>& X, bool transpose) const;
  void index();  // the blocks of each node and each output range

  Summary summary_;
  double eps_ = 0;
  ClusterTree rows_, cols_;
  ClusterBasis row_basis_, col_basis_;
  std::vector<H2Block> blocks_;
  std::vector<std::vector<int>> blocks_by_row_, blocks_by_col_;  // coupling blocks of each node
  std::vector<std::vector<int>> dense_by_range_[2];  // dense blocks per output range (A x, A^T x)
  std::vector<std::pair<Eigen::Index, Eigen::Index>> ranges_[2];
  std::vector<int> preorder_[2];  // row and column trees' nodes, parents before children
};

}  // namespace aptk
