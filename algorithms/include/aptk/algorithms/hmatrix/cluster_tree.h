// Cluster trees over index sets with geometry (Hackbusch's H-matrices): every
// node is a contiguous range of a permutation of the indices, split by
// bisecting the bounding box along its longest side.
#pragma once

#include <cstdint>
#include <vector>

#include "aptk/core/eigen.h"

namespace aptk {

struct ClusterTreeOptions {
  int leaf_size = 32;  ///< A node with at most this many indices is a leaf (>= 1).
  /// A bisection at the box midpoint that leaves fewer than this fraction of the
  /// indices on one side splits at the median coordinate instead (keeps the tree balanced).
  double min_son_fraction = 0.2;
  void validate() const;
};

struct ClusterNode {
  Eigen::Index begin = 0;  ///< Range [begin, end) of the permuted order.
  Eigen::Index end = 0;
  int left = -1;           ///< Children (-1 for a leaf).
  int right = -1;
  int level = 0;
  Eigen::VectorXd lo, hi;  ///< Bounding box of the node's points.

  Eigen::Index size() const { return end - begin; }
  bool leaf() const { return left < 0; }
  double diameter() const { return (hi - lo).norm(); }
};

/// Euclidean distance between two nodes' boxes (0 when they touch or overlap).
double box_distance(const ClusterNode& a, const ClusterNode& b);

class ClusterTree {
 public:
  ClusterTree() = default;
  /// points: d x n, one column per index.
  ClusterTree(const Eigen::MatrixXd& points, const ClusterTreeOptions& options = {});
  /// A grid of width x height pixels (index = y * width + x), with pixel-centre coordinates.
  static ClusterTree for_image(int width, int height, const ClusterTreeOptions& options = {});

  const std::vector<ClusterNode>& nodes() const { return nodes_; }
  const ClusterNode& node(int i) const { return nodes_[std::size_t(i)]; }
  int root() const { return 0; }
  Eigen::Index size() const { return Eigen::Index(perm_.size()); }
  int depth() const { return depth_; }
  /// perm[p] = original index at permuted position p; iperm is its inverse.
  const std::vector<Eigen::Index>& perm() const { return perm_; }
  const std::vector<Eigen::Index>& iperm() const { return iperm_; }
  /// Leaves in permuted order.
  const std::vector<int>& leaves() const { return leaves_; }
  /// Each node's parent, -1 for the root.
  std::vector<int> parents() const;

  /// Rebuilds from saved parts (HDF5): InputError unless they form a tree (children that split
  /// their parent's range, one parent per node, every node under the root) over a permutation.
  static ClusterTree from_parts(std::vector<ClusterNode> nodes, std::vector<Eigen::Index> perm);

  /// The subtree under `node` as a tree of its own: its indices renumbered from 0 (original
  /// index i becomes i - first, `first` the smallest), its nodes in their order here, levels
  /// from 0. `new_id`, when given, gets each node's id in the subtree (-1 outside it).
  /// InputError unless the node's original indices are one contiguous range.
  ClusterTree subtree(int node, std::vector<int>* new_id = nullptr) const;

 private:
  void finish();
  std::vector<ClusterNode> nodes_;
  std::vector<Eigen::Index> perm_, iperm_;
  std::vector<int> leaves_;
  int depth_ = 0;
};

}  // namespace aptk
