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
  Builder(int width, int height) : width_(width), height_(height) {}

  /// A quadtree node for the rectangle (and its binary-tree node); returns its quadtree id.
  int quad(const Rect& r, int level, int tree_level) {
    const int q = int(h.children.size());
    h.children.emplace_back();
    h.level.push_back(level);
    h.tree_node.push_back(-1);
    if (r.pixel()) {
      h.tree_node[std::size_t(q)] = leaf(r, tree_level);
      return q;
    }
    const int xm = r.x1 - r.x0 > 1 ? (r.x0 + r.x1) / 2 : r.x1, ym = r.y1 - r.y0 > 1 ? (r.y0 + r.y1) / 2 : r.y1;
    std::vector<Rect> parts;
    for (const auto& p : std::array<Rect, 4>{{{r.view, r.x0, r.y0, xm, ym}, {r.view, xm, r.y0, r.x1, ym},
                                              {r.view, r.x0, ym, xm, r.y1}, {r.view, xm, ym, r.x1, r.y1}}})
      if (p.x1 > p.x0 && p.y1 > p.y0) parts.push_back(p);
    std::vector<int> kids;
    h.tree_node[std::size_t(q)] = split(parts, 0, parts.size(), level + 1, tree_level, kids);
    h.children[std::size_t(q)] = kids;
    return q;
  }

  /// Binary splits of parts[first, last): halves of rows first (top, bottom), then columns.
  int split(const std::vector<Rect>& parts, std::size_t first, std::size_t last, int level, int tree_level,
            std::vector<int>& kids) {
    if (last - first == 1) {
      kids.push_back(quad(parts[first], level, tree_level));
      return h.tree_node[std::size_t(kids.back())];
    }
    const int node = open(tree_level, parts[first], parts[last - 1]);
    const std::size_t mid = first + (last - first + 1) / 2;
    const int left = split(parts, first, mid, level, tree_level + 1, kids);
    const int right = split(parts, mid, last, level, tree_level + 1, kids);
    nodes_[std::size_t(node)].left = left;
    nodes_[std::size_t(node)].right = right;
    nodes_[std::size_t(node)].end = Index(perm_.size());
    return node;
  }

  int leaf(const Rect& r, int tree_level) {
    const int node = open(tree_level, r, r);
    perm_.push_back(Index(r.view) * width_ * height_ + Index(r.y0) * width_ + r.x0);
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
  std::vector<ClusterNode> nodes_;
  std::vector<Index> perm_;
};

}  // namespace

PixelHierarchy build_pixel_hierarchy(int width, int height, int views) {
  APTK_CHECK(width >= 1 && height >= 1 && views >= 1, "a rig with pixels");
  Builder b(width, height);
  if (views == 1) {
    b.quad({0, 0, 0, width, height}, 0, 0);
    return b.finish();
  }
  // The root is a quadtree node whose children are the views.
  b.h.children.emplace_back();
  b.h.level.push_back(0);
  b.h.tree_node.push_back(-1);
  std::vector<Rect> parts;
  for (int v = 0; v < views; ++v) parts.push_back({v, 0, 0, width, height});
  std::vector<int> kids;
  b.h.tree_node[0] = b.split(parts, 0, parts.size(), 1, 0, kids);
  b.h.children[0] = kids;
  return b.finish();
}

}  // namespace aptk::acquisition::internal
