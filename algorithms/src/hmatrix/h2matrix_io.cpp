#include "aptk/algorithms/hmatrix/h2matrix_io.h"

#include <cmath>

#include "aptk/core/error.h"
#include "cluster_tree_io.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;

namespace {

void append(std::vector<double>& data, const MatrixXd& m) { data.insert(data.end(), m.data(), m.data() + m.size()); }

void write_basis(h5::File& f, const std::string& g, const ClusterTree& tree, const ClusterBasis& basis) {
  const std::size_t N = basis.rank.size();
  Tensor<std::int64_t> ranks({N}), offsets({N});
  std::vector<double> data;
  data.reserve(basis.storage());
  for (std::size_t t = 0; t < N; ++t) {
    ranks[t] = basis.rank[t];
    offsets[t] = std::int64_t(data.size());
    if (tree.node(int(t)).leaf()) append(data, basis.leaf[t]);
    append(data, basis.transfer[t]);
  }
  f.write(g + "/ranks", ranks);
  f.write(g + "/offsets", offsets);
  const std::size_t n = data.size();
  f.write(g + "/data", Tensor<double>({n}, std::move(data), {}));
}

/// The parts of a basis as stored; their shapes against the tree are H2Matrix::from_parts's to check
/// (here only what reading needs: sizes that fit in /data).
ClusterBasis read_basis(const h5::File& f, const std::string& g, const ClusterTree& tree) {
  const Tensor<std::int64_t> ranks = f.read<std::int64_t>(g + "/ranks");
  const Tensor<std::int64_t> offsets = f.read<std::int64_t>(g + "/offsets");
  const Tensor<double> data = f.read<double>(g + "/data");
  const std::size_t N = tree.nodes().size();
  if (ranks.order() != 1 || ranks.size() != N || offsets.order() != 1 || offsets.size() != N)
    throw InputError(concat(f.where(g + "/ranks"), " has shape ", ranks.shape_string(), " and ", g, "/offsets ",
                            offsets.shape_string(), ", expected one of each per node of the tree (", N, ")"));
  const std::vector<int> parent = tree.parents();
  // Ranks within their nodes' sizes (so that the sizes below cannot overflow; the rest of their
  // checks are H2Matrix::from_parts's), offsets from 0 upward.
  for (std::size_t t = 0; t < N; ++t) {
    if (ranks[t] < 0 || ranks[t] > tree.node(int(t)).size())
      throw InputError(concat(f.where(g + "/ranks"), ": node ", t, " has rank ", ranks[t], ", expected 0..",
                              tree.node(int(t)).size(), " (the node's size)"));
    if (offsets[t] < 0 || (t == 0 && offsets[t] != 0))
      throw InputError(concat(f.where(g + "/offsets"), ": node ", t, " starts at ", offsets[t], ", expected ",
                              t == 0 ? "0" : "an offset >= 0"));
  }
  ClusterBasis basis;
  basis.rank.assign(ranks.values().begin(), ranks.values().end());
  basis.leaf.resize(N);
  basis.transfer.resize(N);
  for (std::size_t t = 0; t < N; ++t) {
    const ClusterNode& nd = tree.node(int(t));
    const Index k = basis.rank[t];
    const Index leaf_rows = nd.leaf() ? nd.size() : 0, leaf_cols = nd.leaf() ? k : 0;
    const Index up_rows = parent[t] < 0 ? 0 : k, up_cols = parent[t] < 0 ? 0 : basis.rank[std::size_t(parent[t])];
    const std::size_t need = std::size_t(leaf_rows * leaf_cols + up_rows * up_cols);
    const std::size_t off = std::size_t(offsets[t]);
    if (off + need > data.size())
      throw InputError(concat(f.where(g + "/data"), ": node ", t, " needs ", need, " values at offset ", offsets[t],
                              " but the basis data holds ", data.size()));
    // The nodes' values are contiguous, in node order: most ranks changed since writing show here.
    const std::size_t next = t + 1 < N ? std::size_t(offsets[t + 1]) : data.size();
    if (off + need != next)
      throw InputError(concat(f.where(g + "/data"), ": node ", t, "'s ", need, " values (its leaf basis and transfer, by the ranks) end at ",
                              off + need, " but ", t + 1 < N ? concat("node ", t + 1, "'s begin") : std::string("the data end"), " at ", next,
                              ": the ranks do not match the data"));
    basis.leaf[t] = Eigen::Map<const MatrixXd>(data.data() + off, leaf_rows, leaf_cols);
    basis.transfer[t] = Eigen::Map<const MatrixXd>(data.data() + off + std::size_t(leaf_rows * leaf_cols), up_rows, up_cols);
  }
  return basis;
}

}  // namespace

std::string hierarchical_matrix_kind(const h5::File& f) {
  const std::string kind = f.string_attribute("/", "kind").value_or("");
  return kind == "hmatrix" || kind == "h2matrix" ? kind : "";
}

void write_h2matrix(h5::File& f, const H2Matrix& A) {
  detail::write_cluster_tree(f, "/row_tree", A.row_tree());
  detail::write_cluster_tree(f, "/col_tree", A.col_tree());
  write_basis(f, "/row_basis", A.row_tree(), A.row_basis());
  write_basis(f, "/col_basis", A.col_tree(), A.col_basis());
  const auto& blocks = A.blocks();
  Tensor<std::int64_t> table({blocks.size(), 3}, {"block", "row_node,col_node,kind"});
  Tensor<std::int64_t> offsets({blocks.size()});
  std::vector<double> data;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const H2Block& h = blocks[b];
    table.at({b, 0}) = h.row_node;
    table.at({b, 1}) = h.col_node;
    table.at({b, 2}) = h.coupling ? 1 : 0;
    offsets[b] = std::int64_t(data.size());
    if (h.coupling) {
      append(data, h.matrix);
    } else {
      for (Index i = 0; i < h.matrix.rows(); ++i)
        for (Index j = 0; j < h.matrix.cols(); ++j) data.push_back(h.matrix(i, j));
    }
  }
  f.write("/blocks", table);
  f.write("/offsets", offsets);
  const std::size_t n = data.size();
  f.write("/data", Tensor<double>({n}, std::move(data), {}));
  f.set_attribute("/", "rows", std::int64_t(A.rows()));
  f.set_attribute("/", "cols", std::int64_t(A.cols()));
  f.set_attribute("/", "eps", A.eps());
  f.set_attribute("/", "storage", std::int64_t(A.storage()));
  f.set_attribute("/", "kind", "h2matrix");
}

H2Matrix read_h2matrix(const h5::File& f) {
  const std::string kind = f.string_attribute("/", "kind").value_or("");
  if (kind == "hmatrix")
    throw InputError(concat("file '", f.path(), "' is an H-matrix, not an H²-matrix (aptk hmatrix h2 converts it)"));
  if (kind != "h2matrix")
    throw InputError(concat("file '", f.path(), "' is not an aptk H²-matrix (no kind = h2matrix attribute)"));
  ClusterTree rows = detail::read_cluster_tree(f, "/row_tree"), cols = detail::read_cluster_tree(f, "/col_tree");
  ClusterBasis row_basis = read_basis(f, "/row_basis", rows), col_basis = read_basis(f, "/col_basis", cols);
  const Tensor<std::int64_t> table = f.read<std::int64_t>("/blocks");
  const Tensor<std::int64_t> offsets = f.read<std::int64_t>("/offsets");
  const Tensor<double> data = f.read<double>("/data");
  if (table.order() != 2 || table.dim(1) != 3 || offsets.size() != table.dim(0))
    throw InputError(concat(f.where("/blocks"), ": shape ", table.shape_string(), " with ", offsets.size(),
                            " offsets, expected B x 3 and B offsets"));
  const int nr = int(rows.nodes().size()), nc = int(cols.nodes().size());
  std::vector<H2Block> blocks(table.dim(0));
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const std::int64_t r = table.at({b, 0}), c = table.at({b, 1}), kind = table.at({b, 2});
    if (r < 0 || r >= nr || c < 0 || c >= nc)
      throw InputError(concat(f.where("/blocks"), ": block ", b, " names the nodes (", r, ", ", c,
                              "), outside the trees (", nr, " and ", nc, " nodes)"));
    if (kind != 0 && kind != 1)
      throw InputError(concat(f.where("/blocks"), ": block ", b, " has kind ", kind, ", expected 0 (dense) or 1 (coupling)"));
    const bool coupling = kind == 1;
    const Index m = coupling ? row_basis.rank[std::size_t(r)] : rows.node(int(r)).size();
    const Index n = coupling ? col_basis.rank[std::size_t(c)] : cols.node(int(c)).size();
    const std::size_t need = std::size_t(m * n), off = std::size_t(offsets[b]);
    if (offsets[b] < 0 || off + need > data.size())
      throw InputError(concat(f.where("/data"), ": block ", b, " needs ", need, " values at offset ", offsets[b],
                              " but /data holds ", data.size()));
    H2Block& blk = blocks[b];
    blk.row_node = int(r);
    blk.col_node = int(c);
    blk.coupling = coupling;
    if (coupling) {
      blk.matrix = Eigen::Map<const MatrixXd>(data.data() + off, m, n);
    } else {
      blk.matrix.resize(m, n);
      for (Index i = 0; i < m; ++i)
        for (Index j = 0; j < n; ++j) blk.matrix(i, j) = data[off + std::size_t(i * n + j)];
    }
  }
  const double eps = f.number_attribute("/", "eps").value_or(0.0);
  if (!std::isfinite(eps) || eps < 0)
    throw InputError(concat("file '", f.path(), "': attribute eps is ", eps, ", expected a tolerance >= 0"));
  for (const auto& [name, size] : {std::pair<const char*, Index>{"rows", rows.size()}, {"cols", cols.size()}})
    if (const auto v = f.number_attribute("/", name); v && *v != double(size))
      throw InputError(concat("file '", f.path(), "': attribute ", name, " is ", *v, " but the ", name == std::string("rows") ? "row" : "column",
                              " tree has ", size, " indices"));
  try {
    return H2Matrix::from_parts(std::move(rows), std::move(cols), std::move(row_basis), std::move(col_basis),
                                std::move(blocks), eps);
  } catch (const InputError& e) {
    throw InputError(concat("file '", f.path(), "': ", e.what()));
  }
}

}  // namespace aptk
