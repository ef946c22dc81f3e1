#include "aptk/algorithms/hmatrix/hmatrix_io.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

namespace {

void write_tree(h5::File& f, const std::string& g, const ClusterTree& t) {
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

ClusterTree read_tree(const h5::File& f, const std::string& g) {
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

}  // namespace

void write_hmatrix(h5::File& f, const HMatrix& H) {
  write_tree(f, "/row_tree", H.row_tree());
  write_tree(f, "/col_tree", H.col_tree());
  const auto& blocks = H.blocks();
  Tensor<std::int64_t> table({blocks.size(), 4}, {"block", "row_node,col_node,kind,rank"});
  Tensor<std::int64_t> offsets({blocks.size()});
  std::vector<double> data;
  data.reserve(H.storage());
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const HBlock& h = blocks[b];
    table.at({b, 0}) = h.row_node;
    table.at({b, 1}) = h.col_node;
    table.at({b, 2}) = h.low_rank ? 1 : 0;
    table.at({b, 3}) = h.low_rank ? h.lr.rank() : 0;
    offsets[b] = std::int64_t(data.size());
    if (h.low_rank) {
      data.insert(data.end(), h.lr.U.data(), h.lr.U.data() + h.lr.U.size());
      data.insert(data.end(), h.lr.V.data(), h.lr.V.data() + h.lr.V.size());
    } else {
      for (Index i = 0; i < h.dense.rows(); ++i)
        for (Index j = 0; j < h.dense.cols(); ++j) data.push_back(h.dense(i, j));
    }
  }
  f.write("/blocks", table);
  f.write("/offsets", offsets);
  const std::size_t n = data.size();
  f.write("/data", Tensor<double>({n}, std::move(data), {}));
  const auto& o = H.options();
  f.set_attribute("/", "rows", std::int64_t(H.rows()));
  f.set_attribute("/", "cols", std::int64_t(H.cols()));
  f.set_attribute("/", "eps", o.eps);
  f.set_attribute("/", "eta", o.eta);
  f.set_attribute("/", "admissibility", std::string(to_string(o.admissibility)));
  f.set_attribute("/", "method", std::string(to_string(o.method)));
  const HMatrixStats s = H.stats();
  f.set_attribute("/", "storage", std::int64_t(s.storage));
  f.set_attribute("/", "compression", s.compression);
  f.set_attribute("/", "kind", "hmatrix");
}

HMatrix read_hmatrix(const h5::File& f) {
  if (f.string_attribute("/", "kind").value_or("") != "hmatrix")
    throw InputError(concat("file '", f.path(), "' is not an aptk H-matrix (no kind = hmatrix attribute)"));
  HMatrixOptions recorded;
  recorded.eps = f.number_attribute("/", "eps").value_or(recorded.eps);
  recorded.eta = f.number_attribute("/", "eta").value_or(recorded.eta);
  if (auto a = f.string_attribute("/", "admissibility")) recorded.admissibility = parse_admissibility(*a);
  if (auto m = f.string_attribute("/", "method")) recorded.method = parse_low_rank_method(*m);
  HMatrix H(read_tree(f, "/row_tree"), read_tree(f, "/col_tree"), recorded);
  const Tensor<std::int64_t> table = f.read<std::int64_t>("/blocks");
  const Tensor<std::int64_t> offsets = f.read<std::int64_t>("/offsets");
  const Tensor<double> data = f.read<double>("/data");
  if (table.order() != 2 || table.dim(1) != 4 || offsets.size() != table.dim(0))
    throw InputError(concat(f.where("/blocks"), ": shape ", table.shape_string(), " with ", offsets.size(),
                            " offsets, expected B x 4 and B offsets"));
  const int nr = int(H.row_tree().nodes().size()), nc = int(H.col_tree().nodes().size());
  std::vector<HBlock> leaves;
  leaves.reserve(table.dim(0));
  for (std::size_t b = 0; b < table.dim(0); ++b) {
    const std::int64_t r = table.at({b, 0}), c = table.at({b, 1}), kind = table.at({b, 2}), k = table.at({b, 3});
    if (r < 0 || r >= nr || c < 0 || c >= nc)
      throw InputError(concat(f.where("/blocks"), ": block ", b, " names the nodes (", r, ", ", c,
                              "), outside the trees (", nr, " and ", nc, " nodes)"));
    if (kind != 0 && kind != 1)
      throw InputError(concat(f.where("/blocks"), ": block ", b, " has kind ", kind, ", expected 0 (dense) or 1 (low rank)"));
    const bool low = kind == 1;
    const Index m = H.row_tree().node(int(r)).size(), n = H.col_tree().node(int(c)).size();
    if (low && (k < 0 || k > std::min(m, n)))  // also keeps (m + n) k from overflowing
      throw InputError(concat(f.where("/blocks"), ": block ", b, " (", m, " x ", n, ") has rank ", k, ", expected 0..",
                              std::min(m, n)));
    const std::size_t need = low ? std::size_t((m + n) * k) : std::size_t(m * n);
    const std::size_t off = std::size_t(offsets[b]);
    if (offsets[b] < 0 || off + need > data.size())
      throw InputError(concat(f.where("/data"), ": block ", b, " needs ", need, " values at offset ", offsets[b],
                              " but /data holds ", data.size()));
    for (std::size_t i = 0; i < need; ++i)
      if (!std::isfinite(data[off + i]))
        throw InputError(concat(f.where("/data"), ": value ", i, " of block ", b, " (entry ", off + i, ") is ",
                                data[off + i], ", expected finite values"));
    HBlock leaf;
    leaf.row_node = int(r);
    leaf.col_node = int(c);
    leaf.low_rank = low;
    if (low) {
      leaf.lr = {Eigen::Map<const Eigen::MatrixXd>(data.data() + off, m, k),
                 Eigen::Map<const Eigen::MatrixXd>(data.data() + off + std::size_t(m * k), n, k)};
    } else {
      leaf.dense.resize(m, n);
      for (Index i = 0; i < m; ++i)
        for (Index j = 0; j < n; ++j) leaf.dense(i, j) = data[off + std::size_t(i * n + j)];
    }
    leaves.push_back(std::move(leaf));
  }
  H.set_leaves(std::move(leaves));  // one indexing pass: set_leaf per block would be quadratic
  H.check_partition();
  return H;
}

}  // namespace aptk
