#include "cluster_tree_io.h"

#include <cmath>

#include "aptk/core/error.h"

namespace aptk::detail {

using Eigen::Index;

void write_cluster_tree(h5::File& f, const std::string& g, const ClusterTree& t) {
  const std::size_t n = t.nodes().size(), d = std::size_t(t.node(0).lo.size());
  Tensor<std::int64_t> nodes({n, 5}, {"node", "begin,end,left,right,level"});
  Tensor<double> lo({n, d}), hi({n, d});
  for (std::size_t i = 0; i < n; ++i) {
    const ClusterNode& c = t.node(int(i));
    const std::int64_t v[5] = {c.begin, c.end, c.left, c.right, c.level};
    for (std::size_t k = 0; k < 5; ++k) nodes.at({i, k}) = v[k];
    for (std::size_t k = 0; k < d; ++k) {
      lo.at({i, k}) = c.lo(Index(k));
      hi.at({i, k}) = c.hi(Index(k));
    }
  }
  f.write(g + "/nodes", nodes);
  f.write(g + "/lo", lo);
  f.write(g + "/hi", hi);
  Tensor<std::int64_t> perm({t.perm().size()});
  for (std::size_t i = 0; i < t.perm().size(); ++i) perm[i] = t.perm()[i];
  f.write(g + "/perm", perm);
}

ClusterTree read_cluster_tree(const h5::File& f, const std::string& g) {
  const Tensor<std::int64_t> nodes = f.read<std::int64_t>(g + "/nodes");
  const Tensor<double> lo = f.read<double>(g + "/lo"), hi = f.read<double>(g + "/hi");
  const Tensor<std::int64_t> perm = f.read<std::int64_t>(g + "/perm");
  if (nodes.order() != 2 || nodes.dim(1) != 5 || lo.order() != 2 || lo.shape() != hi.shape() ||
      lo.dim(0) != nodes.dim(0))
    throw InputError(concat(f.where(g + "/nodes"), ": cluster tree arrays have inconsistent shapes ",
                            nodes.shape_string(), ", ", lo.shape_string(), ", ", hi.shape_string()));
  // Every value within its range before it is narrowed to int, every box finite.
  const auto count = std::int64_t(nodes.dim(0));
  for (std::size_t i = 0; i < nodes.dim(0); ++i) {
    for (std::size_t k = 2; k < 5; ++k)
      if (nodes.at({i, k}) < -1 || nodes.at({i, k}) >= count)
        throw InputError(concat(f.where(g + "/nodes"), ": node ", i, " has ", k == 2 ? "left child " : k == 3 ? "right child " : "level ",
                                nodes.at({i, k}), ", expected -1 (none) or a node in 0..", count - 1));
    for (std::size_t k = 0; k < lo.dim(1); ++k)
      if (!std::isfinite(lo.at({i, k})) || !std::isfinite(hi.at({i, k})) || lo.at({i, k}) > hi.at({i, k}))
        throw InputError(concat(f.where(g + "/lo"), ": node ", i, " has the box [", lo.at({i, k}), ", ", hi.at({i, k}),
                                "] along axis ", k, ", expected finite lo <= hi"));
  }
  std::vector<ClusterNode> out(nodes.dim(0));
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = {Index(nodes.at({i, 0})), Index(nodes.at({i, 1})), int(nodes.at({i, 2})), int(nodes.at({i, 3})),
              int(nodes.at({i, 4})), Eigen::VectorXd(lo.dim(1)), Eigen::VectorXd(lo.dim(1))};
    for (std::size_t k = 0; k < lo.dim(1); ++k) {
      out[i].lo(Index(k)) = lo.at({i, k});
      out[i].hi(Index(k)) = hi.at({i, k});
    }
  }
  std::vector<Index> p(perm.values().begin(), perm.values().end());
  try {
    return ClusterTree::from_parts(std::move(out), std::move(p));
  } catch (const InputError& e) {
    throw InputError(concat("file '", f.path(), "', group '", g, "': ", e.what()));
  }
}

}  // namespace aptk::detail
