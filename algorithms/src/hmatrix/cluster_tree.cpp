#include "aptk/algorithms/hmatrix/cluster_tree.h"

#include <algorithm>
#include <numeric>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

void ClusterTreeOptions::validate() const {
  if (leaf_size < 1) throw InputError(concat("leaf size ", leaf_size, ", must be >= 1"));
  if (!(min_son_fraction >= 0 && min_son_fraction < 0.5))
    throw InputError(concat("ClusterTreeOptions::min_son_fraction = ", min_son_fraction, ": must be in [0, 0.5)"));
}

double box_distance(const ClusterNode& a, const ClusterNode& b) {
  double d2 = 0;
  for (Index k = 0; k < a.lo.size(); ++k) {
    const double gap = std::max({0.0, a.lo(k) - b.hi(k), b.lo(k) - a.hi(k)});
    d2 += gap * gap;
  }
  return std::sqrt(d2);
}

ClusterTree::ClusterTree(const Eigen::MatrixXd& points, const ClusterTreeOptions& o) {
  o.validate();
  const Index n = points.cols();
  if (n == 0) throw InputError("cluster tree of zero points");
  if (!points.allFinite()) throw InputError("cluster tree: a point coordinate is not finite");
  perm_.resize(std::size_t(n));
  std::iota(perm_.begin(), perm_.end(), Index(0));
  // Iterative construction (no recursion depth limits on degenerate inputs).
  struct Work {
    int node;
  };
  nodes_.push_back({0, n, -1, -1, 0, {}, {}});
  std::vector<Work> stack{{0}};
  while (!stack.empty()) {
    const int id = stack.back().node;
    stack.pop_back();
    ClusterNode nd = nodes_[std::size_t(id)];
    const Index d = points.rows();
    nd.lo = Eigen::VectorXd::Constant(d, std::numeric_limits<double>::infinity());
    nd.hi = -nd.lo;
    for (Index p = nd.begin; p < nd.end; ++p) {
      nd.lo = nd.lo.cwiseMin(points.col(perm_[std::size_t(p)]));
      nd.hi = nd.hi.cwiseMax(points.col(perm_[std::size_t(p)]));
    }
    nodes_[std::size_t(id)].lo = nd.lo;
    nodes_[std::size_t(id)].hi = nd.hi;
    if (nd.size() <= o.leaf_size) continue;
    Index axis = 0;
    (nd.hi - nd.lo).maxCoeff(&axis);
    if (!(nd.hi(axis) > nd.lo(axis))) continue;  // all points coincide: cannot split
    const double mid = 0.5 * (nd.lo(axis) + nd.hi(axis));
    auto first = perm_.begin() + nd.begin, last = perm_.begin() + nd.end;
    auto split = std::stable_partition(first, last, [&](Index i) { return points(axis, i) < mid; });
    Index left = Index(split - first);
    const Index min_side = Index(o.min_son_fraction * double(nd.size()));
    if (left < std::max<Index>(1, min_side) || nd.size() - left < std::max<Index>(1, min_side)) {
      // Degenerate bisection: split at the median coordinate instead.
      std::stable_sort(first, last, [&](Index a, Index b) { return points(axis, a) < points(axis, b); });
      left = nd.size() / 2;
    }
    const int l = int(nodes_.size()), r = l + 1;
    nodes_[std::size_t(id)].left = l;
    nodes_[std::size_t(id)].right = r;
    nodes_.push_back({nd.begin, nd.begin + left, -1, -1, nd.level + 1, {}, {}});
    nodes_.push_back({nd.begin + left, nd.end, -1, -1, nd.level + 1, {}, {}});
    stack.push_back({r});
    stack.push_back({l});
  }
  finish();
}

ClusterTree ClusterTree::for_image(int width, int height, const ClusterTreeOptions& o) {
  if (width < 1 || height < 1) throw InputError(concat("image grid ", width, "x", height, ": both must be >= 1"));
  Eigen::MatrixXd p(2, Index(width) * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) p.col(Index(y) * width + x) << x + 0.5, y + 0.5;
  return ClusterTree(p, o);
}

ClusterTree ClusterTree::from_parts(std::vector<ClusterNode> nodes, std::vector<Index> perm) {
  ClusterTree t;
  const Index n = Index(perm.size());
  std::vector<char> seen(perm.size(), 0);
  for (Index v : perm) {
    if (v < 0 || v >= n || seen[std::size_t(v)]) throw InputError("cluster tree: the permutation is not a permutation");
    seen[std::size_t(v)] = 1;
  }
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const auto& nd = nodes[i];
    if (nd.begin < 0 || nd.end > n || nd.begin >= nd.end || nd.left >= int(nodes.size()) || nd.right >= int(nodes.size()) ||
        (nd.left >= 0) != (nd.right >= 0))
      throw InputError(concat("cluster tree: node ", i, " is inconsistent"));
    if (nd.left >= 0 && (nodes[std::size_t(nd.left)].begin != nd.begin || nodes[std::size_t(nd.right)].end != nd.end ||
                         nodes[std::size_t(nd.left)].end != nodes[std::size_t(nd.right)].begin))
      throw InputError(concat("cluster tree: the children of node ", i, " do not split its range"));
  }
  if (nodes.empty() || nodes[0].begin != 0 || nodes[0].end != n) throw InputError("cluster tree: the root does not cover every index");
  // A tree: every node but the root is the child of exactly one node, and all hang from the root
  // (a node outside it, or shared by two parents, would disagree with walks from the root).
  std::vector<int> parent(nodes.size(), -1);
  for (std::size_t i = 0; i < nodes.size(); ++i)
    for (int c : {nodes[i].left, nodes[i].right}) {
      if (c < 0) continue;
      if (c == 0 || parent[std::size_t(c)] >= 0)
        throw InputError(concat("cluster tree: node ", c, " is a child of ", c == 0 ? "node " : "both nodes ",
                                c == 0 ? "" : concat(parent[std::size_t(c)], " and "), i, ", expected one parent (none for the root)"));
      parent[std::size_t(c)] = int(i);
    }
  std::vector<char> reached(nodes.size(), 0);
  std::vector<int> stack{0};
  std::size_t count = 0;
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    if (reached[std::size_t(v)]) continue;
    reached[std::size_t(v)] = 1;
    ++count;
    if (nodes[std::size_t(v)].left >= 0) stack.insert(stack.end(), {nodes[std::size_t(v)].right, nodes[std::size_t(v)].left});
  }
  if (count != nodes.size())
    for (std::size_t i = 0; i < nodes.size(); ++i)
      if (!reached[i]) throw InputError(concat("cluster tree: node ", i, " does not hang from the root (node 0)"));
  t.nodes_ = std::move(nodes);
  t.perm_ = std::move(perm);
  t.finish();
  return t;
}

ClusterTree ClusterTree::subtree(int node, std::vector<int>* new_id) const {
  if (node < 0 || node >= int(nodes_.size()))
    throw InputError(concat("cluster tree: node ", node, " does not exist (the tree has ", nodes_.size(), ")"));
  const ClusterNode& top = nodes_[std::size_t(node)];
  const auto first_it = std::min_element(perm_.begin() + top.begin, perm_.begin() + top.end);
  const Index first = *first_it;
  const Index last = *std::max_element(perm_.begin() + top.begin, perm_.begin() + top.end);
  if (last - first + 1 != top.size())
    throw InputError(concat("cluster tree: node ", node, " holds ", top.size(), " indices spread over [", first, ", ", last,
                            "]; a subtree needs one contiguous range"));
  std::vector<int> id(nodes_.size(), -1);
  std::vector<int> order;  // the subtree's nodes, in ascending id here (children after parents)
  std::vector<int> stack{node};
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    order.push_back(v);
    if (!nodes_[std::size_t(v)].leaf()) stack.insert(stack.end(), {nodes_[std::size_t(v)].right, nodes_[std::size_t(v)].left});
  }
  std::sort(order.begin() + 1, order.end());
  for (std::size_t k = 0; k < order.size(); ++k) id[std::size_t(order[k])] = int(k);
  std::vector<ClusterNode> nodes;
  nodes.reserve(order.size());
  for (int v : order) {
    ClusterNode c = nodes_[std::size_t(v)];
    c.begin -= top.begin;
    c.end -= top.begin;
    c.level -= top.level;
    if (!c.leaf()) c.left = id[std::size_t(c.left)], c.right = id[std::size_t(c.right)];
    nodes.push_back(std::move(c));
  }
  std::vector<Index> perm(perm_.begin() + top.begin, perm_.begin() + top.end);
  for (Index& i : perm) i -= first;
  if (new_id) *new_id = std::move(id);
  return from_parts(std::move(nodes), std::move(perm));
}

std::vector<int> ClusterTree::parents() const {
  std::vector<int> parent(nodes_.size(), -1);
  for (std::size_t t = 0; t < nodes_.size(); ++t)
    if (!nodes_[t].leaf()) parent[std::size_t(nodes_[t].left)] = parent[std::size_t(nodes_[t].right)] = int(t);
  return parent;
}

void ClusterTree::finish() {
  iperm_.assign(perm_.size(), 0);
  for (std::size_t p = 0; p < perm_.size(); ++p) iperm_[std::size_t(perm_[p])] = Index(p);
  leaves_.clear();
  depth_ = 0;
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    depth_ = std::max(depth_, nodes_[i].level);
    if (nodes_[i].leaf()) leaves_.push_back(int(i));
  }
  std::sort(leaves_.begin(), leaves_.end(), [&](int a, int b) { return nodes_[std::size_t(a)].begin < nodes_[std::size_t(b)].begin; });
}

}  // namespace aptk
