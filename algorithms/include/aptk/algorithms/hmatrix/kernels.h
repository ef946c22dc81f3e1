// Kernel matrices K(x_i, y_j) = k(|x_i - y_j|) between two point sets, as
// matrix oracles for H-matrix construction and as benchmarks.
//   cauchy       1 / (1 + r^2 / h^2)
//   exponential  exp(-r / h)
//   gaussian     exp(-r^2 / h^2)
//   inverse      1 / (r + h)         (a regularized 1/r)
#pragma once

#include <string_view>

#include "aptk/algorithms/hmatrix/hmatrix.h"

namespace aptk {

enum class Kernel { Cauchy, Exponential, Gaussian, Inverse };
std::string_view to_string(Kernel k) noexcept;
Kernel parse_kernel(std::string_view s);
double kernel_value(Kernel k, double r, double h);

class KernelOracle final : public MatrixOracle {
 public:
  /// rows: d x m points, cols: d x n points (may be the same set).
  KernelOracle(Eigen::MatrixXd rows, Eigen::MatrixXd cols, Kernel kernel, double h);
  Eigen::Index rows() const override { return x_.cols(); }
  Eigen::Index cols() const override { return y_.cols(); }
  double entry(Eigen::Index i, Eigen::Index j) const;
  void row(Eigen::Index i, const std::vector<Eigen::Index>& cols, Eigen::VectorXd& out) const override;
  void column(Eigen::Index j, const std::vector<Eigen::Index>& rows, Eigen::VectorXd& out) const override;
  EntryOracle as_entries() const;

 private:
  Eigen::MatrixXd x_, y_;
  Kernel kernel_;
  double h_;
};

/// Points of a square grid on the unit square: side x side points (pixel centres).
Eigen::MatrixXd unit_grid(int side);

}  // namespace aptk
