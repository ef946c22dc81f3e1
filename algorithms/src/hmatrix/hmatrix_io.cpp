#include "aptk/algorithms/hmatrix/hmatrix_io.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"
#include "cluster_tree_io.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

void write_hmatrix(h5::File& f, const HMatrix& H) {
  detail::write_cluster_tree(f, "/row_tree", H.row_tree());
  detail::write_cluster_tree(f, "/col_tree", H.col_tree());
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
  const std::string kind = f.string_attribute("/", "kind").value_or("");
  if (kind == "h2matrix")
    throw InputError(concat("file '", f.path(), "' is an H²-matrix (aptk hmatrix h2): this needs an H-matrix (aptk hmatrix build)"));
  if (kind != "hmatrix")
    throw InputError(concat("file '", f.path(), "' is not an aptk H-matrix (no kind = hmatrix attribute)"));
  HMatrixOptions recorded;
  recorded.eps = f.number_attribute("/", "eps").value_or(recorded.eps);
  recorded.eta = f.number_attribute("/", "eta").value_or(recorded.eta);
  if (auto a = f.string_attribute("/", "admissibility")) recorded.admissibility = parse_admissibility(*a);
  if (auto m = f.string_attribute("/", "method")) recorded.method = parse_low_rank_method(*m);
  HMatrix H(detail::read_cluster_tree(f, "/row_tree"), detail::read_cluster_tree(f, "/col_tree"), recorded);
  const Tensor<std::int64_t> table = f.read<std::int64_t>("/blocks");
  const Tensor<std::int64_t> offsets = f.read<std::int64_t>("/offsets");
  const Tensor<double> data = f.read<double>("/data");
  if (table.order() != 2 || table.dim(1) != 4 || offsets.size() != table.dim(0))
    throw InputError(concat(f.where("/blocks"), ": shape ", table.shape_string(), " with ", offsets.size(),
                            " offsets, expected B x 4 and B offsets"));
  const int nr = int(H.row_tree().nodes().size()), nc = int(H.col_tree().nodes().size());
  std::vector<HBlock> leaves;
  leaves.reserve(table.dim(0));
  std::size_t next_offset = 0;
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
    // The blocks' values follow one another: an offset elsewhere would share another block's values.
    if (off != next_offset)
      throw InputError(concat(f.where("/offsets"), ": block ", b, " starts at ", offsets[b], ", expected ", next_offset,
                              " (where block ", b == 0 ? std::string("0 begins") : concat(b - 1, " ends"), ")"));
    next_offset = off + need;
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
