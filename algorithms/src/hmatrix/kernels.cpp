#include "aptk/algorithms/hmatrix/kernels.h"

#include <cmath>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

std::string_view to_string(Kernel k) noexcept {
  switch (k) {
    case Kernel::Cauchy: return "cauchy";
    case Kernel::Exponential: return "exponential";
    case Kernel::Gaussian: return "gaussian";
    case Kernel::Inverse: return "inverse";
  }
  return "?";
}

Kernel parse_kernel(std::string_view s) {
  for (Kernel k : {Kernel::Cauchy, Kernel::Exponential, Kernel::Gaussian, Kernel::Inverse})
    if (to_string(k) == s) return k;
  throw InputError(concat("kernel '", s, "' is unknown; expected cauchy, exponential, gaussian or inverse"));
}

double kernel_value(Kernel k, double r, double h) {
  switch (k) {
    case Kernel::Cauchy: return 1.0 / (1.0 + r * r / (h * h));
    case Kernel::Exponential: return std::exp(-r / h);
    case Kernel::Gaussian: return std::exp(-r * r / (h * h));
    case Kernel::Inverse: return 1.0 / (r + h);
  }
  return 0;
}

KernelOracle::KernelOracle(Eigen::MatrixXd rows, Eigen::MatrixXd cols, Kernel kernel, double h)
    : x_(std::move(rows)), y_(std::move(cols)), kernel_(kernel), h_(h) {
  if (x_.rows() != y_.rows())
    throw InputError(concat("kernel points of dimension ", x_.rows(), " and ", y_.rows(), " do not match"));
  if (!(h > 0)) throw InputError(concat("kernel scale h = ", h, ", must be > 0"));
}

double KernelOracle::entry(Index i, Index j) const { return kernel_value(kernel_, (x_.col(i) - y_.col(j)).norm(), h_); }

void KernelOracle::row(Index i, const std::vector<Index>& cols, Eigen::VectorXd& out) const {
  out.resize(Index(cols.size()));
  for (std::size_t k = 0; k < cols.size(); ++k) out(Index(k)) = entry(i, cols[k]);
}

void KernelOracle::column(Index j, const std::vector<Index>& rows, Eigen::VectorXd& out) const {
  out.resize(Index(rows.size()));
  for (std::size_t k = 0; k < rows.size(); ++k) out(Index(k)) = entry(rows[k], j);
}

EntryOracle KernelOracle::as_entries() const {
  return EntryOracle(rows(), cols(), [this](Index i, Index j) { return entry(i, j); });
}

Eigen::MatrixXd unit_grid(int side) {
  Eigen::MatrixXd p(2, Index(side) * side);
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) p.col(Index(y) * side + x) << (x + 0.5) / side, (y + 0.5) / side;
  return p;
}

}  // namespace aptk
