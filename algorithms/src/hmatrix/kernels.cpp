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

namespace {
/// out[k] = kernel(|p - Q.col(idx[k])|): the kernel's switch is taken once per row or column
/// and 2-D points (pixel grids) get a fixed-size distance, since construction spends most of
/// its time here.
template <class Fn>
void kernel_values(const Eigen::MatrixXd& Q, const Eigen::Ref<const Eigen::VectorXd>& p, const std::vector<Index>& idx,
                   Eigen::VectorXd& out, Fn fn) {
  out.resize(Index(idx.size()));
  if (Q.rows() == 2) {
    const double px = p(0), py = p(1);
    for (std::size_t k = 0; k < idx.size(); ++k) {
      const double dx = px - Q(0, idx[k]), dy = py - Q(1, idx[k]);
      out(Index(k)) = fn(dx * dx + dy * dy);
    }
  } else {
    for (std::size_t k = 0; k < idx.size(); ++k) out(Index(k)) = fn((p - Q.col(idx[k])).squaredNorm());
  }
}

void kernel_values(Kernel kernel, double h, const Eigen::MatrixXd& Q, const Eigen::Ref<const Eigen::VectorXd>& p,
                   const std::vector<Index>& idx, Eigen::VectorXd& out) {
  const double ih = 1.0 / h, ih2 = ih * ih;
  switch (kernel) {
    case Kernel::Cauchy: return kernel_values(Q, p, idx, out, [&](double r2) { return 1.0 / (1.0 + r2 * ih2); });
    case Kernel::Exponential: return kernel_values(Q, p, idx, out, [&](double r2) { return std::exp(-std::sqrt(r2) * ih); });
    case Kernel::Gaussian: return kernel_values(Q, p, idx, out, [&](double r2) { return std::exp(-r2 * ih2); });
    case Kernel::Inverse: return kernel_values(Q, p, idx, out, [&](double r2) { return 1.0 / (std::sqrt(r2) + h); });
  }
}
}  // namespace

void KernelOracle::row(Index i, const std::vector<Index>& cols, Eigen::VectorXd& out) const {
  kernel_values(kernel_, h_, y_, x_.col(i), cols, out);
}

void KernelOracle::column(Index j, const std::vector<Index>& rows, Eigen::VectorXd& out) const {
  kernel_values(kernel_, h_, x_, y_.col(j), rows, out);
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
