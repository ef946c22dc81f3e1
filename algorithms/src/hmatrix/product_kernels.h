// Small kernels shared by the H- and H²-matrix products (internal).
#pragma once

#include <algorithm>
#include <utility>
#include <vector>

#include "aptk/algorithms/hmatrix/cluster_tree.h"

namespace aptk::detail {

/// The output ranges products are parallel over: the tree cut where it first has this many
/// nodes (or its leaves). Fixed, not the thread count, so every sum runs in the same order.
inline constexpr std::size_t kProductRanges = 64;

inline std::vector<std::pair<Eigen::Index, Eigen::Index>> tree_cut(const ClusterTree& t) {
  std::vector<int> cut{t.root()};
  for (;;) {
    if (cut.size() >= kProductRanges) break;
    // Split the largest inner node of the cut.
    auto largest = cut.end();
    for (auto it = cut.begin(); it != cut.end(); ++it)
      if (!t.node(*it).leaf() && (largest == cut.end() || t.node(*it).size() > t.node(*largest).size())) largest = it;
    if (largest == cut.end()) break;
    const ClusterNode& n = t.node(*largest);
    *largest = n.left;
    cut.push_back(n.right);
  }
  std::vector<std::pair<Eigen::Index, Eigen::Index>> ranges;
  for (int v : cut) ranges.push_back({t.node(v).begin, t.node(v).end});
  std::sort(ranges.begin(), ranges.end());
  return ranges;
}

/// y += F t, column by column in fours: one pass over y per four columns, vectorized by
/// Eigen without a BLAS call (whose dispatch costs more than a 32-row block's arithmetic).
template <class Y, class F, class T>
void add_columns(Y&& y, const F& f, const T& t) {
  const Eigen::Index k = f.cols();
  Eigen::Index l = 0;
  for (; l + 4 <= k; l += 4)
    y += f.col(l) * t(l) + f.col(l + 1) * t(l + 1) + f.col(l + 2) * t(l + 2) + f.col(l + 3) * t(l + 3);
  for (; l < k; ++l) y += f.col(l) * t(l);
}

/// The rows of X (original order) in the tree's order, and back.
inline Eigen::MatrixXd to_tree_order(const Eigen::Ref<const Eigen::MatrixXd>& X, const ClusterTree& t) {
  Eigen::MatrixXd Xp(X.rows(), X.cols());
  for (Eigen::Index i = 0; i < X.rows(); ++i) Xp.row(i) = X.row(t.perm()[std::size_t(i)]);
  return Xp;
}
inline Eigen::MatrixXd from_tree_order(const Eigen::MatrixXd& Yp, const ClusterTree& t) {
  Eigen::MatrixXd Y(Yp.rows(), Yp.cols());
  for (Eigen::Index i = 0; i < Yp.rows(); ++i) Y.row(t.perm()[std::size_t(i)]) = Yp.row(i);
  return Y;
}

/// y += F^T x by dot products (the transposed counterpart of add_columns).
template <class Y, class F, class X>
void add_dots(Y&& y, const F& f, const X& x) {
  for (Eigen::Index l = 0; l < f.cols(); ++l) y(l) += f.col(l).dot(x);
}

}  // namespace aptk::detail
