#include "aptk/algorithms/matching.h"

#include <algorithm>
#include <limits>

#include "aptk/core/error.h"

namespace aptk {

std::vector<int> min_cost_assignment(const Eigen::MatrixXd& cost) {
  // Square the problem with zero-cost padding, then the classic
  // potentials-and-augmenting-paths Hungarian method (1-based arrays).
  const int r = int(cost.rows()), c = int(cost.cols()), n = std::max(r, c);
  const double inf = std::numeric_limits<double>::infinity();
  auto a = [&](int i, int j) { return (i < r && j < c) ? cost(i, j) : 0.0; };
  std::vector<double> u(std::size_t(n) + 1, 0), v(std::size_t(n) + 1, 0);
  std::vector<int> p(std::size_t(n) + 1, 0), way(std::size_t(n) + 1, 0);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(std::size_t(n) + 1, inf);
    std::vector<char> used(std::size_t(n) + 1, 0);
    do {
      used[std::size_t(j0)] = 1;
      const int i0 = p[std::size_t(j0)];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= n; ++j)
        if (!used[std::size_t(j)]) {
          const double cur = a(i0 - 1, j - 1) - u[std::size_t(i0)] - v[std::size_t(j)];
          if (cur < minv[std::size_t(j)]) {
            minv[std::size_t(j)] = cur;
            way[std::size_t(j)] = j0;
          }
          if (minv[std::size_t(j)] < delta) {
            delta = minv[std::size_t(j)];
            j1 = j;
          }
        }
      for (int j = 0; j <= n; ++j) {
        if (used[std::size_t(j)]) {
          u[std::size_t(p[std::size_t(j)])] += delta;
          v[std::size_t(j)] -= delta;
        } else {
          minv[std::size_t(j)] -= delta;
        }
      }
      j0 = j1;
    } while (p[std::size_t(j0)] != 0);
    do {
      const int j1 = way[std::size_t(j0)];
      p[std::size_t(j0)] = p[std::size_t(j1)];
      j0 = j1;
    } while (j0);
  }
  std::vector<int> result(std::size_t(r), -1);
  for (int j = 1; j <= n; ++j)
    if (p[std::size_t(j)] >= 1 && p[std::size_t(j)] <= r && j <= c) result[std::size_t(p[std::size_t(j)] - 1)] = j - 1;
  return result;
}

double matched_accuracy(const std::vector<int>& labels, int k, const std::vector<int>& truth, int t) {
  APTK_CHECK_EQ(labels.size(), truth.size());
  if (labels.empty()) return 1.0;
  Eigen::MatrixXd confusion = Eigen::MatrixXd::Zero(k, t);
  for (std::size_t i = 0; i < labels.size(); ++i) confusion(labels[i], truth[i]) += 1;
  const std::vector<int> m = min_cost_assignment(-confusion);
  double hits = 0;
  for (int i = 0; i < k; ++i)
    if (m[std::size_t(i)] >= 0) hits += confusion(i, m[std::size_t(i)]);
  return hits / double(labels.size());
}

double matched_weight_error(const Eigen::MatrixXd& W, const Eigen::MatrixXd& T) {
  APTK_CHECK_EQ(W.rows(), T.rows());
  const double total = T.squaredNorm();
  if (total == 0) return 0;
  Eigen::MatrixXd cost(W.cols(), T.cols());
  for (Eigen::Index a = 0; a < W.cols(); ++a) {
    const double ww = W.col(a).squaredNorm();
    for (Eigen::Index b = 0; b < T.cols(); ++b) {
      const double wt = W.col(a).dot(T.col(b));
      cost(a, b) = std::max(0.0, T.col(b).squaredNorm() - (ww > 0 ? wt * wt / ww : 0.0));
    }
  }
  const std::vector<int> m = min_cost_assignment(cost);
  double err = 0;
  std::vector<char> matched(std::size_t(T.cols()), 0);
  for (Eigen::Index a = 0; a < W.cols(); ++a)
    if (m[std::size_t(a)] >= 0) {
      err += cost(a, m[std::size_t(a)]);
      matched[std::size_t(m[std::size_t(a)])] = 1;
    }
  for (Eigen::Index b = 0; b < T.cols(); ++b)
    if (!matched[std::size_t(b)]) err += T.col(b).squaredNorm();
  return std::sqrt(err / total);
}

Eigen::MatrixXd align_components(const Eigen::MatrixXd& W, const Eigen::MatrixXd& T) {
  if (T.size() == 0) return W;
  Eigen::MatrixXd cost(W.cols(), T.cols());
  for (Eigen::Index a = 0; a < W.cols(); ++a)
    for (Eigen::Index b = 0; b < T.cols(); ++b) {
      const double ww = W.col(a).squaredNorm(), wt = W.col(a).dot(T.col(b));
      cost(a, b) = T.col(b).squaredNorm() - (ww > 0 ? wt * wt / ww : 0.0);
    }
  const std::vector<int> m = min_cost_assignment(cost);
  std::vector<Eigen::Index> order;
  for (Eigen::Index b = 0; b < T.cols(); ++b)
    for (Eigen::Index a = 0; a < W.cols(); ++a)
      if (m[std::size_t(a)] == int(b)) order.push_back(a);
  for (Eigen::Index a = 0; a < W.cols(); ++a)
    if (m[std::size_t(a)] < 0) order.push_back(a);
  Eigen::MatrixXd out(W.rows(), W.cols());
  for (std::size_t i = 0; i < order.size(); ++i) {
    // Flip signed maps so that the matched map is positive where the truth is.
    const double sign = Eigen::Index(i) < T.cols() && W.col(order[i]).dot(T.col(Eigen::Index(i))) < 0 ? -1.0 : 1.0;
    out.col(Eigen::Index(i)) = sign * W.col(order[i]);
  }
  return out;
}


}  // namespace aptk
