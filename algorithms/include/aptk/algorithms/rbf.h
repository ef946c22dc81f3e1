// Scattered-data interpolation with radial basis functions,
//
//   s(x) = sum_i lambda_i phi(epsilon ||D (x - y_i)||) + sum_l c_l q_l(x),
//
// with the side conditions sum_i lambda_i q_l(y_i) = 0 for every monomial q_l of
// the polynomial tail, and (s(y_i) - f_i) = -smoothing lambda_i (exact
// interpolation when smoothing = 0). D = diag(axis_scale) weighs the axes of
// a mixed domain (the spatial and angular axes of reflectance sharing).
//
// The conventions follow scipy.interpolate.RBFInterpolator, so results agree
// with it: the same kernels (signs included), epsilon multiplying distances,
// the tail in monomials of coordinates shifted and scaled to [-1, 1] over the
// centres used, and `neighbors`: 0 solves one global system (N + P unknowns,
// exact for small N), k solves at every query the system of its k nearest
// centres (FLANN kd-tree), once per distinct neighbourhood, for large N.
#pragma once

#include "aptk/core/eigen.h"
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "aptk/core/error.h"
#include "aptk/core/summary.h"

namespace aptk {

enum class RbfKernel {
  Linear,               ///< -r
  ThinPlateSpline,      ///< r^2 log r
  Cubic,                ///< r^3
  Quintic,              ///< -r^5
  Multiquadric,         ///< -sqrt(1 + r^2)
  InverseMultiquadric,  ///< 1 / sqrt(1 + r^2)
  InverseQuadratic,     ///< 1 / (1 + r^2)
  Gaussian,             ///< exp(-r^2)
  Wendland,             ///< (1 - r)_+^(l+1) ((l+1) r + 1), l = floor(d/2) + 2: compact support r < 1, C2, positive definite in d dims
};

std::string_view to_string(RbfKernel k) noexcept;
/// Accepts the names above in snake case (thin_plate_spline, inverse_multiquadric, ...) and tps.
RbfKernel parse_rbf_kernel(std::string_view name);
/// The lowest tail degree that makes the system well posed (-1: none needed).
int rbf_minimum_degree(RbfKernel k) noexcept;

struct RbfOptions {
  RbfKernel kernel = RbfKernel::ThinPlateSpline;
  double epsilon = 1.0;  ///< Shape parameter (> 0): phi(epsilon r); the Wendland support radius is 1 / epsilon.
  /// Polynomial tail degree: -2 = the kernel's minimum, or 0 when it has none (scipy's default);
  /// -1 = no tail. Below the kernel's minimum the system may be singular (validate() refuses it).
  int degree = -2;
  double smoothing = 0;          ///< >= 0, added to the kernel matrix's diagonal; 0 interpolates.
  Eigen::VectorXd axis_scale;    ///< d weights > 0 multiplying the coordinates (empty = all 1).
  int neighbors = 0;             ///< 0 = global solve; k >= 1 = local solves over the k nearest centres.
  /// Local solves: a prediction is kept within the range of its neighbours' values widened by this
  /// fraction of that range on each side (< 0: unbounded, as scipy). A local tail fitted to samples
  /// on a thin slice of the domain can extrapolate without bound just off it; this caps it.
  double range_margin = -1;
  int threads = 0;               ///< OpenMP threads for evaluation (0 = all cores).

  /// The degree actually used (resolving -2).
  int tail_degree() const noexcept;
  /// Throws InputError naming the field and the rule for dimension `dim`.
  void validate(Eigen::Index dim) const;
  OptionValues describe() const;
};

/// Number of monomials of degree <= degree in dim variables (0 for degree < 0).
Eigen::Index rbf_tail_terms(Eigen::Index dim, int degree);

class RbfInterpolator {
 public:
  RbfInterpolator() = default;
  /// centers: N x d sites; values: N x c (c >= 1 channels share one solve). Throws
  /// InputError for non-finite entries, duplicate sites (without smoothing) and fewer sites
  /// than the tail needs. A global system that is singular or nearly so is not an exception:
  /// summary() says Status::NumericalIssue (with the advice to raise RbfOptions::smoothing)
  /// and the interpolator evaluates to NaN.
  RbfInterpolator(const Eigen::MatrixXd& centers, const Eigen::MatrixXd& values, RbfOptions options);

  /// Q x c values at Q x d query points, queries in parallel. A query whose local system
  /// (neighbors > 0) is singular gets NaN.
  Eigen::MatrixXd operator()(const Eigen::MatrixXd& queries) const { return evaluate(queries, nullptr); }
  /// The same, reporting in `summary` (when given) how many queries got NaN and why
  /// (Status::NumericalIssue), or Success.
  Eigen::MatrixXd evaluate(const Eigen::MatrixXd& queries, Summary* summary) const;
  /// How the fit went: method (rbf-global or rbf-local), status, message, time, options.
  const Summary& summary() const noexcept { return summary_; }

  const Eigen::MatrixXd& centers() const noexcept { return centers_; }
  const Eigen::MatrixXd& values() const noexcept { return values_; }
  const RbfOptions& options() const noexcept { return options_; }
  /// Global solve only: (N + P) x c, the lambdas then the tail's coefficients.
  const Eigen::MatrixXd& coefficients() const noexcept { return coefficients_; }
  /// Global solve: LAPACK-style estimate of the system's reciprocal condition number
  /// (below ~1e-12 the coefficients are inaccurate, though values between centres often are not).
  double reciprocal_condition() const noexcept { return rcond_; }
  Eigen::Index dim() const noexcept { return centers_.cols(); }
  Eigen::Index channels() const noexcept { return values_.cols(); }

 private:
  struct KdTree;  // over the scaled centres
  Eigen::MatrixXd centers_, values_, scaled_;  // scaled_: centres times axis_scale, N x d
  Eigen::MatrixXd coefficients_;
  Eigen::RowVectorXd shift_, scale_;            // the global tail's coordinate map
  std::vector<std::vector<int>> exponents_;     // the tail's monomials
  RbfOptions options_;
  double rcond_ = 1;
  Summary summary_;
  std::shared_ptr<const KdTree> index_;
};

}  // namespace aptk
