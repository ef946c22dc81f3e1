#include "block_tree.h"

#include <functional>
#include <map>

#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk::detail {

using Eigen::Index;
using Eigen::MatrixXd;
using Mat = Eigen::Ref<MatrixXd>;
using CMat = Eigen::Ref<const MatrixXd>;
using Kind = BlockNode::Kind;

MatrixXd to_dense(const BlockNode& a) {
  switch (a.kind) {
    case Kind::Dense: return a.D;
    case Kind::LowRank: return a.L.U * a.L.V.transpose();
    case Kind::Split: break;
  }
  MatrixXd D(a.rows, a.cols);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) D.block(a.row_off(i), a.col_off(j), a.row_len(i), a.col_len(j)) = to_dense(a.at(i, j));
  return D;
}

std::size_t storage(const BlockNode& a) {
  switch (a.kind) {
    case Kind::Dense: return std::size_t(a.D.size());
    case Kind::LowRank: return std::size_t(a.L.U.size() + a.L.V.size());
    case Kind::Split: break;
  }
  std::size_t s = 0;
  for (const auto& k : a.kid)
    if (k) s += storage(*k);
  return s;
}

/// Y += alpha op(A) X, op = transpose or not.
void mul(const BlockNode& a, bool trans, double alpha, const CMat& X, Mat Y) {
  switch (a.kind) {
    case Kind::Dense:
      if (trans) Y.noalias() += alpha * (a.D.transpose() * X);
      else Y.noalias() += alpha * (a.D * X);
      return;
    case Kind::LowRank:
      if (a.L.rank() == 0) return;
      if (trans) Y.noalias() += alpha * (a.L.V * (a.L.U.transpose() * X));
      else Y.noalias() += alpha * (a.L.U * (a.L.V.transpose() * X));
      return;
    case Kind::Split:
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j) {
          if (trans)
            mul(a.at(i, j), true, alpha, X.middleRows(a.row_off(i), a.row_len(i)), Y.middleRows(a.col_off(j), a.col_len(j)));
          else
            mul(a.at(i, j), false, alpha, X.middleRows(a.col_off(j), a.col_len(j)), Y.middleRows(a.row_off(i), a.row_len(i)));
        }
      return;
  }
}

MatrixXd times(const BlockNode& a, bool trans, const CMat& X) {
  MatrixXd Y = MatrixXd::Zero(trans ? a.cols : a.rows, X.cols());
  mul(a, trans, 1.0, X, Y);
  return Y;
}

/// A low-rank block past the storage crossover is kept dense instead.
static void settle(BlockNode& c) {
  if (c.kind == Kind::LowRank && c.L.rank() * (c.rows + c.cols) >= c.rows * c.cols) {
    c.D = c.L.U * c.L.V.transpose();
    c.L = {};
    c.L_recompressed = false;
    c.kind = Kind::Dense;
  }
}

/// C += alpha U V^T, truncated to eps.
void add_low_rank(BlockNode& c, const CMat& U, const CMat& V, double alpha, double eps) {
  if (U.cols() == 0) return;
  switch (c.kind) {
    case Kind::Dense: c.D.noalias() += alpha * (U * V.transpose()); return;
    case Kind::LowRank: {
      c.L = c.L_recompressed ? recompress_update(c.L, U, V, alpha, eps) : recompress_sum(c.L, U, V, alpha, eps);
      c.L_recompressed = true;
      settle(c);
      return;
    }
    case Kind::Split:
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
          add_low_rank(c.at(i, j), U.middleRows(c.row_off(i), c.row_len(i)), V.middleRows(c.col_off(j), c.col_len(j)), alpha, eps);
      return;
  }
}

/// C += alpha M (M dense, C's size), truncated to eps.
void add_dense(BlockNode& c, const CMat& M, double alpha, double eps) {
  switch (c.kind) {
    case Kind::Dense: c.D.noalias() += alpha * M; return;
    case Kind::LowRank: {
      MatrixXd S = alpha * M;
      if (c.L.rank() > 0) S.noalias() += c.L.U * c.L.V.transpose();
      LowRank lr = aca_full_pivoting(std::move(S), eps, std::max<Index>(1, c.rows * c.cols / (c.rows + c.cols)));
      if (!lr.converged) {
        MatrixXd D = alpha * M;
        if (c.L.rank() > 0) D.noalias() += c.L.U * c.L.V.transpose();
        c.D = std::move(D);
        c.L = {};
        c.kind = Kind::Dense;
      } else {
        c.L = std::move(lr);
      }
      c.L_recompressed = false;
      return;
    }
    case Kind::Split:
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
          add_dense(c.at(i, j), M.block(c.row_off(i), c.col_off(j), c.row_len(i), c.col_len(j)), alpha, eps);
      return;
  }
}

/// Splits a dense or low-rank block at (r1, c1) into four, for a product of split factors.
static void split(BlockNode& c, Index r1, Index c1) {
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      auto k = std::make_unique<BlockNode>();
      k->rows = i ? c.rows - r1 : r1;
      k->cols = j ? c.cols - c1 : c1;
      const Index ro = i ? r1 : 0, co = j ? c1 : 0;
      if (c.kind == Kind::Dense) {
        k->kind = Kind::Dense;
        k->D = c.D.block(ro, co, k->rows, k->cols);
      } else {
        k->kind = Kind::LowRank;
        k->L = LowRank{c.L.U.middleRows(ro, k->rows), c.L.V.middleRows(co, k->cols)};
      }
      c.kid[std::size_t(2 * i + j)] = std::move(k);
    }
  c.r1 = r1;
  c.c1 = c1;
  c.D = MatrixXd();
  c.L = {};
  c.L_recompressed = false;
  c.kind = Kind::Split;
}

/// Undoes split: the four parts back into one dense or low-rank block (to eps).
static void unsplit(BlockNode& c, Kind kind, double eps) {
  bool all_low_rank = kind == Kind::LowRank;
  for (const auto& k : c.kid) all_low_rank = all_low_rank && k->kind == Kind::LowRank;
  if (all_low_rank) {
    Index k = 0;
    for (const auto& kd : c.kid) k += kd->L.rank();
    LowRank joint{MatrixXd::Zero(c.rows, k), MatrixXd::Zero(c.cols, k)};
    Index at = 0;
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) {
        const LowRank& p = c.at(i, j).L;
        joint.U.block(c.row_off(i), at, p.rows(), p.rank()) = p.U;
        joint.V.block(c.col_off(j), at, p.cols(), p.rank()) = p.V;
        at += p.rank();
      }
    c.L = recompress(std::move(joint), eps);
    c.L_recompressed = true;
    c.kind = Kind::LowRank;
    for (auto& kd : c.kid) kd.reset();
    settle(c);
    return;
  }
  MatrixXd D = to_dense(c);
  for (auto& kd : c.kid) kd.reset();
  c.D = std::move(D);
  c.kind = Kind::Dense;
  if (kind == Kind::LowRank) {  // it was low-rank: compress again if that still pays
    LowRank lr = aca_full_pivoting(c.D, eps, std::max<Index>(1, c.rows * c.cols / (c.rows + c.cols)));
    if (lr.converged) {
      c.L = std::move(lr);
      c.D = MatrixXd();
      c.kind = Kind::LowRank;
    }
  }
}

/// op(B)'s block (k, j): B's (k, j), or the transpose of B's (j, k).
static const BlockNode& op_kid(const BlockNode& b, bool trans, int k, int j) { return trans ? b.at(j, k) : b.at(k, j); }

/// C += alpha A op(B), in H-arithmetic (truncated to eps).
void addmul(BlockNode& c, double alpha, const BlockNode& a, const BlockNode& b, bool tb, double eps) {
  if (a.kind == Kind::LowRank) {  // (U V^T) op(B) = U (op(B)^T V)^T
    if (a.L.rank() == 0) return;
    const MatrixXd W = times(b, !tb, a.L.V);
    add_low_rank(c, a.L.U, W, alpha, eps);
    return;
  }
  if (b.kind == Kind::LowRank) {  // A (P Q^T) = (A P) Q^T
    if (b.L.rank() == 0) return;
    const MatrixXd& P = tb ? b.L.V : b.L.U;
    const MatrixXd& Q = tb ? b.L.U : b.L.V;
    add_low_rank(c, times(a, false, P), Q, alpha, eps);
    return;
  }
  if (a.kind == Kind::Dense) {  // A op(B) = (op(B)^T A^T)^T
    const MatrixXd Z = times(b, !tb, a.D.transpose());
    add_dense(c, Z.transpose(), alpha, eps);
    return;
  }
  if (b.kind == Kind::Dense) {
    const MatrixXd W = tb ? times(a, false, b.D.transpose()) : times(a, false, b.D);
    add_dense(c, W, alpha, eps);
    return;
  }
  if (c.kind == Kind::LowRank) {
    // An admissible target: the product's range is found from products with it (adaptive
    // randomized range finder), instead of splitting C and adding and recompressing term
    // by term. Its tolerance is relative to the product, so at least as tight as C's.
    const auto product = [&](const MatrixXd& X) { return times(a, false, times(b, tb, X)); };
    const std::uint64_t seed = std::uint64_t(c.rows) * 1000003u + std::uint64_t(c.cols);
    const LowRank p = randomized_low_rank(c.rows, c.cols, product,
                                          [&](const MatrixXd& X) { return times(b, !tb, times(a, true, X)); }, 0.5 * eps, 0, seed);
    // Checked a posteriori on fresh probes (Halko et al. 2011, sec. 4.3): on an acquired
    // transport's products the sketch missed 1.6e-4 of the product whatever the tolerance,
    // so a sketch that fails its check gives way to the split recursion below.
    Rng rng(seed ^ 0x9E3779B97F4A7C15ULL);
    MatrixXd probes(c.cols, 4);
    for (Index j = 0; j < probes.cols(); ++j)
      for (Index i = 0; i < probes.rows(); ++i) probes(i, j) = rng.normal();
    const MatrixXd exact = product(probes);
    const double miss = (exact - p.U * (p.V.transpose() * probes)).norm();
    if (miss <= eps * exact.norm()) {
      add_low_rank(c, p.U, p.V, alpha, eps);
      return;
    }
  }
  // Both split: C_ij += sum_k A_ik op(B)_kj, C split the same way for the duration.
  const Kind was = c.kind;
  if (was != Kind::Split) split(c, a.r1, tb ? b.r1 : b.c1);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      for (int k = 0; k < 2; ++k) addmul(c.at(i, j), alpha, a.at(i, k), op_kid(b, tb, k, j), tb, eps);
  if (was != Kind::Split) unsplit(c, was, eps);
}


void add_tree(BlockNode& c, double alpha, const BlockNode& a, double eps) {
  switch (a.kind) {
    case Kind::LowRank: return add_low_rank(c, a.L.U, a.L.V, alpha, eps);
    case Kind::Dense: return add_dense(c, a.D, alpha, eps);
    case Kind::Split: break;
  }
  // A split where C is a leaf: C split the same way for the duration (as addmul does).
  const Kind was = c.kind;
  if (was != Kind::Split) split(c, a.r1, a.c1);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) add_tree(c.at(i, j), alpha, a.at(i, j), eps);
  if (was != Kind::Split) unsplit(c, was, eps);
}

std::unique_ptr<BlockNode> block_tree(const HMatrix& A, double shift, const char* who, bool target) {
  const ClusterTree& rt = A.row_tree();
  const ClusterTree& ct = A.col_tree();
  std::map<std::pair<int, int>, const HBlock*> leaf;
  for (const HBlock& b : A.blocks()) leaf[{b.row_node, b.col_node}] = &b;
  std::function<std::unique_ptr<BlockNode>(int, int)> build = [&](int r, int c) -> std::unique_ptr<BlockNode> {
    const ClusterNode& rn = rt.node(r);
    const ClusterNode& cn = ct.node(c);
    auto n = std::make_unique<BlockNode>();
    n->rows = rn.size();
    n->cols = cn.size();
    if (auto it = leaf.find({r, c}); it != leaf.end()) {
      const HBlock& b = *it->second;
      if (b.low_rank) {
        n->kind = Kind::LowRank;
        n->L = LowRank{b.lr.U, b.lr.V};
        // Only a block that takes updates needs to know (aptk's own builds leave this form).
        n->L_recompressed = target && in_recompressed_form(n->L, 1e-8);
      } else {
        n->kind = Kind::Dense;
        n->D = b.dense;
      }
      if (r == c && shift != 0) {
        if (n->kind == Kind::LowRank) {
          n->D = n->L.U * n->L.V.transpose();
          n->L = {};
          n->L_recompressed = false;
          n->kind = Kind::Dense;
        }
        n->D.diagonal().array() += shift;
      }
      return n;
    }
    if (rn.leaf() || cn.leaf())
      throw InputError(concat(who, ": no leaf covers the block of rows [", rn.begin, ", ", rn.end, ") and columns [",
                              cn.begin, ", ", cn.end, "); the blocks must be split with rows and columns together"));
    n->kind = Kind::Split;
    n->r1 = rt.node(rn.left).size();
    n->c1 = ct.node(cn.left).size();
    n->kid[0] = build(rn.left, cn.left);
    n->kid[1] = build(rn.left, cn.right);
    n->kid[2] = build(rn.right, cn.left);
    n->kid[3] = build(rn.right, cn.right);
    return n;
  };
  return build(rt.root(), ct.root());
}

std::vector<HBlock> tree_leaves(const BlockNode& root, const ClusterTree& rows, const ClusterTree& cols) {
  std::vector<HBlock> out;
  std::function<void(const BlockNode&, int, int)> walk = [&](const BlockNode& n, int r, int c) {
    if (n.kind == Kind::Split) {
      const ClusterNode& rn = rows.node(r);
      const ClusterNode& cn = cols.node(c);
      walk(n.at(0, 0), rn.left, cn.left);
      walk(n.at(0, 1), rn.left, cn.right);
      walk(n.at(1, 0), rn.right, cn.left);
      walk(n.at(1, 1), rn.right, cn.right);
      return;
    }
    HBlock b;
    b.row_node = r;
    b.col_node = c;
    b.low_rank = n.kind == Kind::LowRank;
    if (b.low_rank) b.lr = LowRank{n.L.U, n.L.V};
    else b.dense = n.D;
    out.push_back(std::move(b));
  };
  walk(root, rows.root(), cols.root());
  return out;
}

}  // namespace aptk::detail
