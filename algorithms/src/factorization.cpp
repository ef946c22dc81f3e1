#include "aptk/algorithms/factorization.h"

#include <omp.h>

#include <cmath>
#include <sstream>

#include "aptk/core/error.h"

extern "C" {
void openblas_set_num_threads(int num_threads);
int openblas_get_num_threads(void);
}

namespace aptk {

using detail::concat;

void StoppingRule::validate(std::string_view owner) const {
  if (max_iterations < 1)
    throw InputError(concat(owner, ".max_iterations = ", max_iterations, ": must be >= 1"));
  if (!(tolerance >= 0) || !std::isfinite(tolerance))
    throw InputError(concat(owner, ".tolerance = ", tolerance, ": must be a finite number >= 0"));
  if (!(time_budget_seconds >= 0) || !std::isfinite(time_budget_seconds))
    throw InputError(concat(owner, ".time_budget_seconds = ", time_budget_seconds, ": must be a finite number >= 0"));
}

void StoppingRule::describe(OptionValues& out) const {
  out.push_back({"max_iterations", std::to_string(max_iterations)});
  out.push_back({"tolerance", concat(tolerance)});
  out.push_back({"time_budget_seconds", concat(time_budget_seconds)});
}

bool StoppingRule::ends_loop(const Communicator& comm, bool cancelled, const Step& step, Status& status,
                             std::string& message) const {
  Status verdict = Status::NoConvergence;
  std::string why = stop_reason(step, verdict);
  switch (agree_on_stop(comm, cancelled, !why.empty(), verdict == Status::Success)) {
    case StopDecision::Continue: return false;
    case StopDecision::Cancelled:
      status = Status::Cancelled;
      message = "cancelled by the progress callback";
      return true;
    case StopDecision::Converged: status = Status::Success; break;
    case StopDecision::Stopped: status = why.empty() ? Status::NoConvergence : verdict; break;
  }
  message = why.empty() ? "stopped with rank 0" : std::move(why);
  return true;
}

std::string StoppingRule::stop_reason(const Step& step, Status& status) const {
  if (std::isfinite(step.previous)) {
    const double change = step.previous - step.current;  // > 0: an improvement
    const double rise = -change;
    if (step.monotone && rise > step.noise) {
      status = Status::NumericalIssue;
      return concat("the objective rose from ", step.previous, " to ", step.current,
                    ", which this method's exact updates cannot do: the iterates are suspect");
    }
    // Changes within the rounding error of the objective are no change.
    const double improvement = std::abs(change) <= step.noise ? 0.0
                               : step.previous > 0       ? change / step.previous
                                                         : 0.0;
    const bool converged = step.monotone ? improvement < tolerance : std::abs(improvement) < tolerance;
    if (converged) {
      status = Status::Success;
      return concat("relative improvement ", improvement, " < tolerance ", tolerance);
    }
  }
  if (time_budget_seconds > 0 && step.seconds >= time_budget_seconds) {
    status = Status::NoConvergence;
    return concat("time budget of ", time_budget_seconds, " s used");
  }
  return {};
}

double residual_norm2_by_traces(const Eigen::MatrixXd& X, double x_norm2, const Eigen::MatrixXd& W,
                                const Eigen::MatrixXd& H) {
  const Eigen::MatrixXd WtX = W.transpose() * X;  // k x n
  const double cross = (WtX.array() * H.array()).sum();
  const double quad = ((W.transpose() * W).array() * (H * H.transpose()).array()).sum();
  return std::max(0.0, x_norm2 - 2 * cross + quad);
}

double residual_norm2(const Eigen::MatrixXd& X, const Eigen::MatrixXd& W, const Eigen::MatrixXd& H,
                      const Eigen::RowVectorXd& mean) {
  constexpr Eigen::Index kBlock = 256;
  const Eigen::Index blocks = (X.cols() + kBlock - 1) / kBlock;
  std::vector<double> partial(std::size_t(blocks), 0.0);
  const bool centered = mean.size() == X.cols();
#pragma omp parallel for schedule(dynamic)
  for (Eigen::Index b = 0; b < blocks; ++b) {
    const Eigen::Index c0 = b * kBlock, nc = std::min(kBlock, X.cols() - c0);
    Eigen::MatrixXd R = X.middleCols(c0, nc);
    if (W.cols() > 0) R.noalias() -= W * H.middleCols(c0, nc);
    if (centered) R.rowwise() -= mean.segment(c0, nc);
    partial[std::size_t(b)] = R.squaredNorm();
  }
  double s = 0;
  for (double p : partial) s += p;  // fixed order: independent of the thread count
  return s;
}

double Factorization::relative_error(const Eigen::MatrixXd& X) const {
  return relative_error(X, serial_communicator());
}

double Factorization::relative_error(const Eigen::MatrixXd& X, const Communicator& comm) const {
  double sums[2] = {X.squaredNorm(), residual_norm2(X, W, H, mean)};
  comm.sum(sums, 2);
  return sums[0] > 0 ? std::sqrt(sums[1] / sums[0]) : 0.0;
}

double relative_error_of_float32(const Factorization& f, const Eigen::MatrixXf& X) {
  const Eigen::MatrixXd &W = f.W, &H = f.H;
  const Eigen::RowVectorXd& mean = f.mean;
  constexpr Eigen::Index kRows = 4096;
  double x2 = 0, e2 = 0;
  for (Eigen::Index r0 = 0; r0 < X.rows(); r0 += kRows) {
    const Eigen::Index nr = std::min(kRows, X.rows() - r0);
    const Eigen::MatrixXd block = X.middleRows(r0, nr).cast<double>();
    x2 += block.squaredNorm();
    e2 += residual_norm2(block, W.middleRows(r0, nr), H, mean);
  }
  return x2 > 0 ? std::sqrt(e2 / x2) : 0.0;
}

ThreadScope::ThreadScope(int threads) {
  // A negative count is a mistake, a huge one would start that many threads.
  if (threads < 0 || threads > kMaxThreads)
    throw InputError(concat("threads = ", threads, ": expected 0 (all cores) to ", kMaxThreads));
  if (threads == 0) return;
  active_ = true;
  previous_omp_ = omp_get_max_threads();
  previous_blas_ = openblas_get_num_threads();
  omp_set_num_threads(threads);
  openblas_set_num_threads(threads);
}

ThreadScope::~ThreadScope() {
  if (!active_) return;
  omp_set_num_threads(previous_omp_);
  openblas_set_num_threads(previous_blas_);
}

int ThreadScope::current() { return omp_get_max_threads(); }

void require_finite(const Eigen::MatrixXd& X, std::string_view what, Eigen::Index row_offset) {
  if (X.allFinite()) return;
  for (Eigen::Index j = 0; j < X.cols(); ++j)
    for (Eigen::Index i = 0; i < X.rows(); ++i)
      if (!std::isfinite(X(i, j)))
        throw InputError(
            concat(what, ": entry (", i + row_offset, ", ", j, ") is ", X(i, j), ", expected finite values"));
}

void require_nonnegative(const Eigen::MatrixXd& X, std::string_view what, Eigen::Index row_offset) {
  if (X.size() == 0 || X.minCoeff() >= 0) return;
  Eigen::Index i = 0, j = 0;
  const double v = X.minCoeff(&i, &j);
  throw InputError(concat(what, ": entry (", i + row_offset, ", ", j, ") is ", v,
                          ", expected non-negative data (clip or offset it, or factorize it with an SVD)"));
}

void require_rank(int rank, const Eigen::MatrixXd& X, std::string_view owner) {
  require_rank(rank, X.rows(), X.cols(), owner);
}

void require_rank(int rank, Eigen::Index rows, Eigen::Index cols, std::string_view owner) {
  const Eigen::Index limit = std::min(rows, cols);
  if (limit == 0)  // no rank fits: say what is wrong with the data, not with the rank
    throw InputError(concat(owner, ": the data are empty (", rows, " rows and ", cols, " columns)"));
  if (rank < 1 || rank > limit)
    throw InputError(concat(owner, "::rank = ", rank, ": must be in 1..", limit, " (min of the data's ", rows,
                            " rows and ", cols, " columns)"));
}

ComponentErrors component_errors(const Factorization& f, const Eigen::MatrixXd& X) {
  const Eigen::Index k = f.W.cols();
  if (X.rows() != f.W.rows() || X.cols() != f.H.cols())
    throw InputError(detail::concat("component errors: the data are ", X.rows(), " x ", X.cols(), ", the factorization ",
                                    f.W.rows(), " x ", f.H.cols()));
  const bool centred = f.mean.size() == X.cols();
  // With the mean: X - 1 mean in place of X, expanded so that X is not copied.
  const Eigen::RowVectorXd column_sums = X.colwise().sum();
  double x2 = X.squaredNorm();
  Eigen::MatrixXd A = f.W.transpose() * X;  // k x n
  if (centred) {
    x2 += -2.0 * column_sums.dot(f.mean) + double(X.rows()) * f.mean.squaredNorm();
    A -= f.W.colwise().sum().transpose() * f.mean;
  }
  const Eigen::VectorXd cross = (A.cwiseProduct(f.H)).rowwise().sum();  // <W_i H_i, X - 1 mean>
  const Eigen::MatrixXd gram = (f.W.transpose() * f.W).cwiseProduct(f.H * f.H.transpose());
  const double norm = std::sqrt(X.squaredNorm());
  auto error = [&](const std::vector<Eigen::Index>& set) {
    double e = x2;
    for (Eigen::Index i : set) {
      e -= 2.0 * cross(i);
      for (Eigen::Index j : set) e += gram(i, j);
    }
    return norm > 0 ? std::sqrt(std::max(0.0, e)) / norm : 0.0;
  };
  ComponentErrors r;
  r.first.resize(k);
  r.without.resize(k);
  std::vector<Eigen::Index> set;
  for (Eigen::Index i = 0; i < k; ++i) {
    set.push_back(i);
    r.first(i) = error(set);
    std::vector<Eigen::Index> others;
    for (Eigen::Index j = 0; j < k; ++j)
      if (j != i) others.push_back(j);
    r.without(i) = error(others);
  }
  return r;
}

}  // namespace aptk
