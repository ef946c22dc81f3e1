#include "aptk/algorithms/hmatrix/hmatrix_arithmetic.h"

#include <cmath>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"
#include "block_tree.h"

namespace aptk {

using detail::concat;

void HArithmeticOptions::validate() const {
  if (!(eps > 0 && eps < 1)) throw InputError(concat("HArithmeticOptions::eps = ", eps, ": must be in (0, 1)"));
}

OptionValues HArithmeticOptions::describe() const {
  return {{"eps", concat(eps)}, {"threads", std::to_string(threads)}};
}

namespace {

/// The same tree: the same permutation and the same nodes.
bool same_tree(const ClusterTree& a, const ClusterTree& b) {
  if (a.perm() != b.perm() || a.nodes().size() != b.nodes().size()) return false;
  for (std::size_t i = 0; i < a.nodes().size(); ++i) {
    const ClusterNode &x = a.nodes()[i], &y = b.nodes()[i];
    if (x.begin != y.begin || x.end != y.end || x.left != y.left || x.right != y.right) return false;
  }
  return true;
}

void require_same(const ClusterTree& a, const char* a_name, const ClusterTree& b, const char* b_name, const char* who) {
  if (!same_tree(a, b))
    throw InputError(concat(who, ": the ", a_name, " (", a.size(), " indices, ", a.nodes().size(), " clusters) must be the ",
                            b_name, " (", b.size(), " indices, ", b.nodes().size(), " clusters)"));
}

/// C's tree, operated on, written back to C.
template <class Op>
Summary update(HMatrix& C, const HArithmeticOptions& o, const char* method, Op&& op) {
  o.validate();
  ThreadScope threads(o.threads);
  Stopwatch clock;
  auto c = detail::block_tree(C, 0.0, method, true);
  op(*c);
  HMatrix out(C.row_tree(), C.col_tree(), C.options());
  out.set_leaves(detail::tree_leaves(*c, C.row_tree(), C.col_tree()));
  C = std::move(out);
  Summary s;
  s.method = method;
  s.options = o.describe();
  s.threads_requested = o.threads;
  s.threads_used = ThreadScope::current();
  s.status = Status::Success;
  s.iterations = 1;
  s.message = concat("the result stores ", C.storage(), " numbers");
  s.total_seconds = clock.seconds();
  return s;
}

}  // namespace

Summary add_scaled(double alpha, const HMatrix& A, HMatrix& C, const HArithmeticOptions& o) {
  const char* who = "H-matrix sum";
  require_same(A.row_tree(), "row tree of the added matrix", C.row_tree(), "row tree of the sum", who);
  require_same(A.col_tree(), "column tree of the added matrix", C.col_tree(), "column tree of the sum", who);
  if (!std::isfinite(alpha)) throw InputError(concat(who, ": the factor ", alpha, " is not finite"));
  const auto a = detail::block_tree(A, 0.0, who, false);
  return update(C, o, "h-add", [&](detail::BlockNode& c) { detail::add_tree(c, alpha, *a, o.eps); });
}

Summary add_product(double alpha, const HMatrix& A, const HMatrix& B, HMatrix& C, const HArithmeticOptions& o) {
  const char* who = "H-matrix product";
  require_same(A.row_tree(), "row tree of the left factor", C.row_tree(), "row tree of the result", who);
  require_same(B.col_tree(), "column tree of the right factor", C.col_tree(), "column tree of the result", who);
  require_same(A.col_tree(), "column tree of the left factor", B.row_tree(), "row tree of the right factor", who);
  if (!std::isfinite(alpha)) throw InputError(concat(who, ": the factor ", alpha, " is not finite"));
  const auto a = detail::block_tree(A, 0.0, who, false);
  const auto b = detail::block_tree(B, 0.0, who, false);
  return update(C, o, "h-multiply", [&](detail::BlockNode& c) { detail::addmul(c, alpha, *a, *b, false, o.eps); });
}

namespace {
/// Zero on A's blocks: empty low-rank blocks where A's are low-rank, zeros where dense.
HMatrix zero_on_blocks_of(const HMatrix& A) {
  std::vector<HBlock> zero;
  for (const HBlock& b : A.blocks()) {
    HBlock z;
    z.row_node = b.row_node;
    z.col_node = b.col_node;
    z.low_rank = b.low_rank;
    const Eigen::Index m = A.row_tree().node(b.row_node).size(), n = A.col_tree().node(b.col_node).size();
    if (b.low_rank) z.lr = LowRank{Eigen::MatrixXd(m, 0), Eigen::MatrixXd(n, 0)};
    else z.dense = Eigen::MatrixXd::Zero(m, n);
    zero.push_back(std::move(z));
  }
  HMatrix C(A.row_tree(), A.col_tree(), A.options());
  C.set_leaves(std::move(zero));
  return C;
}
}  // namespace

HMatrix add(double alpha, const HMatrix& A, double beta, const HMatrix& B, const HArithmeticOptions& o) {
  HMatrix C = zero_on_blocks_of(A);
  add_scaled(alpha, A, C, o);
  add_scaled(beta, B, C, o);
  return C;
}

HMatrix multiply(const HMatrix& A, const HMatrix& B, const HArithmeticOptions& o) {
  require_same(B.col_tree(), "column tree of the right factor", A.col_tree(), "column tree of the left factor",
               "H-matrix product");
  HMatrix C = zero_on_blocks_of(A);
  add_product(1.0, A, B, C, o);
  return C;
}

}  // namespace aptk
