// The quadtree over a rig's pixels that symmetric photography subdivides, embedded
// in a binary cluster tree (the H-matrix's): a rectangle of one view splits into
// its top and bottom halves, each into left and right, so every quadtree node is
// a node of the binary tree. With several views the root's children are the
// views themselves. Positions in the tree's order are contiguous per node.
#pragma once

#include <vector>

#include "aptk/algorithms/hmatrix/cluster_tree.h"

namespace aptk::acquisition::internal {

struct PixelHierarchy {
  ClusterTree tree;
  std::vector<int> tree_node;               ///< Per quadtree node: its node in `tree` (-1 below the tree's leaves).
  std::vector<int> parent;                  ///< Per quadtree node (-1 at the root).
  std::vector<std::vector<int>> children;   ///< Per quadtree node (empty: a single pixel).
  std::vector<int> level;                   ///< Per quadtree node: 0 at the root.
  std::vector<Eigen::Index> first, count;   ///< Per quadtree node: its range in the tree's order.

  int root() const { return 0; }
  Eigen::Index begin(int q) const { return first[std::size_t(q)]; }
  Eigen::Index size(int q) const { return count[std::size_t(q)]; }
  /// The node itself if it is in the binary tree, else its ancestor that is a tree leaf.
  int in_tree(int q) const {
    while (tree_node[std::size_t(q)] < 0) q = parent[std::size_t(q)];
    return q;
  }
  bool pixel(int q) const { return children[std::size_t(q)].empty(); }
  /// What a node splits into: its children, or itself when it is a pixel.
  std::vector<int> parts(int q) const { return pixel(q) ? std::vector<int>{q} : children[std::size_t(q)]; }
};

/// views x (width x height) pixels, pixel index = view * width * height + y * width + x.
PixelHierarchy build_pixel_hierarchy(int width, int height, int views, Eigen::Index leaf_pixels = 16);

/// The row tree of a colour transport over `tree`'s pixels: one copy of `tree` per channel
/// plane (index channel * n + pixel), under binary nodes that split the planes. plane_root[k]
/// is the node of plane k's root; a node t of `tree` is node plane_root[k] + t there.
ClusterTree stack_planes(const ClusterTree& tree, int planes, std::vector<int>& plane_root);

}  // namespace aptk::acquisition::internal
