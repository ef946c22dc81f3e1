#include "pixel_hierarchy.h"

#include <array>

#include "aptk/core/error.h"

namespace aptk::acquisition::internal {

using Eigen::Index;

namespace {

struct Rect {
  int view, x0, y0, x1, y1;
  bool pixel() const { return x1 - x0 == 1 && y1 - y0 == 1; }
};

class Builder {
 public:
  Builder(int width, int height, Index leaf_pixels) : width_(width), height_(height), leaf_pixels_(leaf_pixels) {}

  int new_quad(int level, int parent) {
    h.children.emplace_back();
    h.level.push_back(level);
    h.tree_node.push_back(-1);
    h.parent.push_back(parent);
    h.first.push_back(Index(perm_.size()));
    h.count.push_back(0);
    return int(h.children.size()) - 1;
  }

  static std::vector<Rect> quadrants(const Rect& r) {
    const int xm = r.x1 - r.x0 > 1 ? (r.x0 + r.x1) / 2 : r.x1, ym = r.y1 - r.y0 > 1 ? (r.y0 + r.y1) / 2 : r.y1;
    std::vector<Rect> parts;
    for (const auto& p : std::array<Rect, 4>{{{r.view, r.x0, r.y0, xm, ym}, {r.view, xm, r.y0, r.x1, ym},
                                              {r.view, r.x0, ym, xm, r.y1}, {r.view, xm, ym, r.x1, r.y1}}})
      if (p.x1 > p.x0 && p.y1 > p.y0) parts.push_back(p);
    return parts;
  }

  /// The pixels' positions of quadtree node q (rectangle r) and its quadtree below, outside the tree.
  void fill(const Rect& r, int level, int q) {
    if (r.pixel()) {
      perm_.push_back(Index(r.view) * width_ * height_ + Index(r.y0) * width_ + r.x0);
    } else {
      std::vector<int> kids;
      for (const Rect& p : quadrants(r)) {
        const int kid = new_quad(level + 1, q);
        fill(p, level + 1, kid);
        h.count[std::size_t(kid)] = Index(perm_.size()) - h.first[std::size_t(kid)];
        kids.push_back(kid);
      }
      h.children[std::size_t(q)] = kids;
    }
  }

  /// A quadtree node for the rectangle (and its binary-tree node); returns its quadtree id.
  int quad(const Rect& r, int level, int tree_level, int parent) {
    const int q = new_quad(level, parent);
    const Index pixels = Index(r.x1 - r.x0) * (r.y1 - r.y0);
    if (pixels <= leaf_pixels_) {  // a tree leaf holding the whole rectangle
      const int node = open(tree_level, r, r);
      h.tree_node[std::size_t(q)] = node;
      fill(r, level, q);
      nodes_[std::size_t(node)].end = Index(perm_.size());
      h.count[std::size_t(q)] = Index(perm_.size()) - h.first[std::size_t(q)];
      return q;
    }
    const std::vector<Rect> parts = quadrants(r);
    std::vector<int> kids;
    h.tree_node[std::size_t(q)] = split(parts, 0, parts.size(), level + 1, tree_level, kids, q);
    h.children[std::size_t(q)] = kids;
    h.count[std::size_t(q)] = Index(perm_.size()) - h.first[std::size_t(q)];
    return q;
  }

  /// Binary splits of parts[first, last): halves of rows first (top, bottom), then columns.
  int split(const std::vector<Rect>& parts, std::size_t first, std::size_t last, int level, int tree_level,
            std::vector<int>& kids, int parent) {
    if (last - first == 1) {
      kids.push_back(quad(parts[first], level, tree_level, parent));
      return h.tree_node[std::size_t(kids.back())];
    }
    const int node = open(tree_level, parts[first], parts[last - 1]);
    const std::size_t mid = first + (last - first + 1) / 2;
    const int left = split(parts, first, mid, level, tree_level + 1, kids, parent);
    const int right = split(parts, mid, last, level, tree_level + 1, kids, parent);
    nodes_[std::size_t(node)].left = left;
    nodes_[std::size_t(node)].right = right;
    nodes_[std::size_t(node)].end = Index(perm_.size());
    return node;
  }

  PixelHierarchy finish() {
    h.tree = ClusterTree::from_parts(std::move(nodes_), std::move(perm_));
    return std::move(h);
  }

  PixelHierarchy h;

 private:
  int open(int tree_level, const Rect& a, const Rect& b) {
    ClusterNode n;
    n.begin = Index(perm_.size());
    n.level = tree_level;
    n.lo = Eigen::Vector3d(std::min(a.x0, b.x0), std::min(a.y0, b.y0), std::min(a.view, b.view));
    n.hi = Eigen::Vector3d(std::max(a.x1, b.x1), std::max(a.y1, b.y1), std::max(a.view, b.view) + 1);
    nodes_.push_back(std::move(n));
    return int(nodes_.size()) - 1;
  }
  int width_, height_;
  Index leaf_pixels_;
  std::vector<ClusterNode> nodes_;
  std::vector<Index> perm_;
};

}  // namespace

PixelHierarchy build_pixel_hierarchy(int width, int height, int views, Index leaf_pixels) {
  APTK_CHECK(width >= 1 && height >= 1 && views >= 1 && leaf_pixels >= 1, "a rig with pixels");
  Builder b(width, height, leaf_pixels);
  if (views == 1) {
    b.quad({0, 0, 0, width, height}, 0, 0, -1);
    return b.finish();
  }
  // The root is a quadtree node whose children are the views.
  const int root = b.new_quad(0, -1);
  std::vector<Rect> parts;
  for (int v = 0; v < views; ++v) parts.push_back({v, 0, 0, width, height});
  std::vector<int> kids;
  b.h.tree_node[std::size_t(root)] = b.split(parts, 0, parts.size(), 1, 0, kids, root);
  b.h.children[std::size_t(root)] = kids;
  b.h.count[std::size_t(root)] = Index(width) * height * views;
  return b.finish();
}


ClusterTree stack_planes(const ClusterTree& tree, int planes, std::vector<int>& plane_root) {
  APTK_CHECK(planes >= 1, "at least one plane");
  const Index n = tree.size();
  const auto& copy = tree.nodes();
  std::vector<ClusterNode> nodes;
  plane_root.assign(std::size_t(planes), -1);
  // Planes [first, last): one copy of the tree, or a node splitting them in two halves.
  auto build = [&](auto&& self, int first, int last, int level) -> int {
    const int id = int(nodes.size());
    if (last - first == 1) {
      plane_root[std::size_t(first)] = id;
      for (ClusterNode c : copy) {
        c.begin += first * n;
        c.end += first * n;
        if (!c.leaf()) c.left += id, c.right += id;
        c.level += level;
        nodes.push_back(std::move(c));
      }
      return id;
    }
    nodes.emplace_back();
    const int mid = (first + last) / 2;
    const int left = self(self, first, mid, level + 1), right = self(self, mid, last, level + 1);
    ClusterNode& node = nodes[std::size_t(id)];
    node.begin = first * n;
    node.end = last * n;
    node.left = left;
    node.right = right;
    node.level = level;
    node.lo = copy[0].lo;
    node.hi = copy[0].hi;
    return id;
  };
  build(build, 0, planes, 0);
  std::vector<Index> perm(std::size_t(n) * std::size_t(planes));
  for (int k = 0; k < planes; ++k)
    for (Index p = 0; p < n; ++p) perm[std::size_t(k * n + p)] = k * n + tree.perm()[std::size_t(p)];
  return ClusterTree::from_parts(std::move(nodes), std::move(perm));
}

}  // namespace aptk::acquisition::internal
