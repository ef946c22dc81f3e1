// Inputs shared by the benchmark suites.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <utility>

namespace aptk::bench {

/// Non-negative rank-8 data plus 5% noise, as the NMF peer generates it (not bit-identical),
/// made once per size.
inline const Eigen::MatrixXd& rank8_data(Eigen::Index m, Eigen::Index n) {
  static std::map<std::pair<Eigen::Index, Eigen::Index>, Eigen::MatrixXd> cache;
  auto& X = cache[{m, n}];
  if (X.size() == 0) {
    std::mt19937_64 rng(0);
    std::uniform_real_distribution<double> u(0, 1);
    std::normal_distribution<double> g(0, 1);
    Eigen::MatrixXd W(m, 8), H(8, n);
    for (Eigen::Index i = 0; i < W.size(); ++i) W.data()[i] = u(rng);
    for (Eigen::Index i = 0; i < H.size(); ++i) H.data()[i] = u(rng);
    X = W * H;
    const double rms = std::sqrt(X.squaredNorm() / double(X.size()));
    for (Eigen::Index i = 0; i < X.size(); ++i) X.data()[i] = std::max(0.0, X.data()[i] + 0.05 * rms * g(rng));
  }
  return X;
}

}  // namespace aptk::bench
