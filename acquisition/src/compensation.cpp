#include "aptk/acquisition/compensation.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void CompensationOptions::validate() const {
  if (projector_view < 0 || camera_view < 0)
    throw InputError(concat("compensation views ", projector_view, " and ", camera_view, ": must be >= 0"));
  if (!std::isfinite(black) || !std::isfinite(white) || !(black < white))
    throw InputError(concat("projector range [", black, ", ", white, "]: expected finite black < white"));
  BoundedLeastSquaresOptions b;
  b.regularization = regularization;
  b.max_iterations = max_iterations;
  b.tolerance = tolerance;
  b.validate();
}

OptionValues CompensationOptions::describe() const {
  return {{"projector_view", std::to_string(projector_view)},
          {"camera_view", std::to_string(camera_view)},
          {"black", concat(black)},
          {"white", concat(white)},
          {"regularization", concat(regularization)},
          {"max_iterations", std::to_string(max_iterations)},
          {"tolerance", concat(tolerance)},
          {"threads", std::to_string(threads)}};
}

TransportViewOperator::TransportViewOperator(const TransportFile& t, int projector_view, int camera_view)
    : t_(t), pv_(projector_view), cv_(camera_view) {
  if (!t.T) throw InputError("compensation: the transport holds no matrix");
  if (projector_view < 0 || projector_view >= t.projector_views)
    throw InputError(concat("projector view ", projector_view, " of a transport with ", t.projector_views));
  if (camera_view < 0 || camera_view >= t.camera_views)
    throw InputError(concat("camera view ", camera_view, " of a transport with ", t.camera_views));
}

void TransportViewOperator::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols(), "T_vc X");
  if (t_.projector_views == 1 && t_.camera_views == 1) return t_.T->apply(X, Y);
  MatrixXd P = MatrixXd::Zero(t_.cols(), X.cols()), C;
  P.middleRows(pv_ * cols(), cols()) = X;
  t_.T->apply(P, C);
  const Index n = t_.camera_pixels();
  Y.resize(rows(), X.cols());
  for (int k = 0; k < t_.channels; ++k) Y.middleRows(k * n, n) = C.middleRows(k * t_.channel_rows() + cv_ * n, n);
}

void TransportViewOperator::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, rows(), "T_vc^T X");
  if (t_.projector_views == 1 && t_.camera_views == 1) return t_.T->apply_transpose(X, Y);
  MatrixXd C = MatrixXd::Zero(t_.rows(), X.cols()), P;
  const Index n = t_.camera_pixels();
  for (int k = 0; k < t_.channels; ++k) C.middleRows(k * t_.channel_rows() + cv_ * n, n) = X.middleRows(k * n, n);
  t_.T->apply_transpose(C, P);
  Y = P.middleRows(pv_ * cols(), cols());
}

std::optional<double> TransportViewOperator::squared_norm() const {
  if (t_.projector_views == 1 && t_.camera_views == 1) return t_.T->squared_norm();
  return std::nullopt;  // the block's share is not known without a pass
}

std::string TransportViewOperator::describe() const {
  return concat("projector view ", pv_, " to camera view ", cv_, " of ", t_.T->describe());
}

Compensation compensate(const TransportFile& t, const VectorXd& target, const CompensationOptions& o) {
  o.validate();
  const TransportViewOperator A(t, o.projector_view, o.camera_view);
  if (target.size() != A.rows())
    throw InputError(concat("compensation target of ", target.size(), " values; camera view ", o.camera_view, " has ",
                            A.rows(), " (", t.camera_width, " x ", t.camera_height,
                            t.channels > 1 ? concat(" x ", t.channels, " channels") : "", ")"));
  if (!target.allFinite()) throw InputError("compensation target: non-finite pixels");
  if (target.squaredNorm() == 0) throw InputError("compensation target: every pixel is 0; expected an image to show");

  BoundedLeastSquaresOptions b;
  b.lower = o.black;
  b.upper = o.white;
  b.regularization = o.regularization;
  b.max_iterations = o.max_iterations;
  b.tolerance = o.tolerance;
  b.threads = o.threads;
  b.progress = o.progress;

  Compensation c;
  // What the projector can reach at each camera pixel: the images under black and white.
  // T is linear: the images under black, white and any grey are multiples of T 1.
  const VectorXd ones = A.times(VectorXd::Ones(A.cols())).col(0);
  const VectorXd dark = o.black * ones, bright = o.white * ones;
  const double slack = 1e-3 * target.cwiseAbs().maxCoeff();
  const Eigen::ArrayXd reachable =
      ((target.array() <= bright.array() + slack) && (target.array() >= dark.array() - slack)).cast<double>();
  c.unreachable_pixels = A.rows() - Index(reachable.sum());
  // The best uniform grey: T (s 1) = s (T 1), least squares in s, clamped to the range.
  const double s = ones.squaredNorm() > 0 ? ones.dot(target) / ones.squaredNorm() : o.black;
  c.uniform_level = std::clamp(s, o.black, o.white);
  c.uniform_predicted = c.uniform_level * ones;
  c.uniform_relative_error = (c.uniform_predicted - target).norm() / target.norm();

  BoundedLeastSquaresResult r = bounded_least_squares(A, target, b, VectorXd::Constant(A.cols(), c.uniform_level));
  c.pattern = std::move(r.x);
  c.predicted = std::move(r.Ax);
  c.relative_error = r.relative_residual;
  {
    const double t2 = (target.array() * reachable).matrix().squaredNorm();
    c.reachable_relative_error = t2 > 0 ? ((c.predicted - target).array() * reachable).matrix().norm() / std::sqrt(t2) : 0.0;
  }
  c.at_black = r.at_lower;
  c.at_white = r.at_upper;
  c.objective = std::move(r.objective);
  c.summary = std::move(r.summary);
  c.summary.method = "compensation-" + c.summary.method.substr(c.summary.method.rfind('-') + 1);
  c.summary.options = o.describe();
  return c;
}

}  // namespace aptk::acquisition
