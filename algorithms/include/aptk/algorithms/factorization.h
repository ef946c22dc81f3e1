// The result shape shared by every matrix factorization in aptk: X ~ W H with
// W m x k (per-row weights: texels, for an SVBRDF) and H k x n (per-column
// factors: basis BRDFs), the per-iteration history needed to plot
// convergence, and a Summary that says whether the result is usable.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "aptk/core/eigen.h"

#include "aptk/core/communicator.h"
#include "aptk/core/progress.h"
#include "aptk/core/status.h"
#include "aptk/core/summary.h"

namespace aptk {

/// When an iterative algorithm stops. It stops at the first rule that holds:
///   iteration >= max_iterations, or
///   0 <= (f_prev - f) / f_prev < tolerance   (relative improvement of the objective f), or
///   elapsed seconds >= time_budget_seconds (when > 0).
/// A rise of the objective is never convergence: for a method whose objective cannot rise
/// in exact arithmetic (`monotone`), a rise beyond the objective's rounding error stops the
/// loop with Status::NumericalIssue; a non-monotone method goes on while |f_prev - f| / f_prev
/// >= tolerance.
struct StoppingRule {
  int max_iterations = 200;
  double tolerance = 1e-4;
  double time_budget_seconds = 0;

  /// Throws InputError "<owner>.max_iterations = 0: must be >= 1" and the like (owner: "NmfOptions::stop").
  void validate(std::string_view owner) const;
  void describe(OptionValues& out) const;

  /// What an iteration did: the objective from `previous` (non-finite: no previous
  /// iteration) to `current`, `seconds` into the call. `noise` is the absolute rounding
  /// error of the objective's evaluation: changes within it are no change.
  struct Step {
    double previous = 0, current = 0, seconds = 0;
    double noise = 0;
    bool monotone = true;
  };
  /// A reason to stop, with the status it ends in (Success for convergence, NumericalIssue
  /// for a rising monotone objective, NoConvergence for the time budget), or an empty string
  /// to go on.
  std::string stop_reason(const Step& step, Status& status) const;
  /// The same test with the progress callback's `cancelled`, agreed by every process of
  /// `comm` (rank 0's view decides: the clock and the callback are its own). True when the
  /// loop ends, with `status` and `message` set for it.
  bool ends_loop(const Communicator& comm, bool cancelled, const Step& step, Status& status,
                 std::string& message) const;
};

struct IterationRecord {
  int iteration = 0;          ///< 1-based.
  double objective = 0;       ///< The algorithm's own objective (documented per algorithm).
  double relative_error = 0;  ///< ||X - W H||_F / ||X||_F.
  double seconds = 0;         ///< Since the start of the call, initialization included.
};

struct Factorization {
  Eigen::MatrixXd W;  ///< m x k
  Eigen::MatrixXd H;  ///< k x n
  std::vector<IterationRecord> history;
  Summary summary;

  // Method-specific outputs; empty when not applicable.
  Eigen::VectorXd singular_values;           ///< SVD/PCA: sigma_1 >= ... >= sigma_k.
  Eigen::VectorXd explained_variance_ratio;  ///< PCA: sigma_i^2 / ||X - mean||_F^2.
  Eigen::RowVectorXd mean;                   ///< PCA: column means that were subtracted (1 x n).
  std::vector<int> labels;                   ///< k-means: cluster of every row.
  double inertia = 0;                        ///< k-means: sum of squared distances to the centers.
  /// ||X||_F^2 where the method took it on its way (k-means' first pass), so that a caller needs
  /// no pass of its own for relative errors; 0 otherwise.
  double data_squared_norm = 0;

  /// ||X - (W H + 1 mean)||_F / ||X||_F, computed without an m x n temporary.
  double relative_error(const Eigen::MatrixXd& X) const;
  /// The same for a row-distributed result: X and W hold this process's rows (collective).
  double relative_error(const Eigen::MatrixXd& X, const Communicator& comm) const;
};

/// f.relative_error(X) of float32 data, widened a block of rows at a time (no double copy).
double relative_error_of_float32(const Factorization& f, const Eigen::MatrixXf& X);

/// ||X - W H||_F^2 via ||X||^2 - 2 tr(W^T X H^T) + tr((W^T W)(H H^T)); x_norm2 = ||X||_F^2.
/// Accurate to about eps * ||X||^2, so prefer the explicit residual for errors below ~1e-7.
double residual_norm2_by_traces(const Eigen::MatrixXd& X, double x_norm2, const Eigen::MatrixXd& W,
                                const Eigen::MatrixXd& H);
/// ||X - W H (- 1 mean)||_F^2 by explicit residual blocks (exact, O(m n k), no m x n temporary).
double residual_norm2(const Eigen::MatrixXd& X, const Eigen::MatrixXd& W, const Eigen::MatrixXd& H,
                      const Eigen::RowVectorXd& mean = {});

/// What each component of a factorization explains of X, relative to ||X||_F as
/// Factorization::relative_error: `first[k]` is the error of components 0..k alone (with the
/// mean, when there is one), `without[k]` that of all components but k. By traces (about
/// eps ||X||^2 accurate): one pass over X.
struct ComponentErrors {
  Eigen::VectorXd first;
  Eigen::VectorXd without;
};
ComponentErrors component_errors(const Factorization& f, const Eigen::MatrixXd& X);

/// Sets the OpenMP and OpenBLAS thread counts for a scope and restores them.
/// threads = 0 leaves them unchanged; InputError outside 0..kMaxThreads.
class ThreadScope {
 public:
  static constexpr int kMaxThreads = 1024;
  explicit ThreadScope(int threads);
  ~ThreadScope();
  ThreadScope(const ThreadScope&) = delete;
  ThreadScope& operator=(const ThreadScope&) = delete;
  /// Threads an OpenMP parallel region will use now.
  static int current();

 private:
  int previous_omp_ = 0;
  int previous_blas_ = 0;
  bool active_ = false;
};

/// Throws InputError when X holds NaN or Inf, naming the first such entry.
/// `row_offset` is added to the row named (a block of a row-distributed matrix).
void require_finite(const Eigen::MatrixXd& X, std::string_view what, Eigen::Index row_offset = 0);
/// Throws InputError when X holds a negative entry, naming the first one.
void require_nonnegative(const Eigen::MatrixXd& X, std::string_view what, Eigen::Index row_offset = 0);
/// Throws InputError unless 1 <= rank <= min(m, n).
void require_rank(int rank, const Eigen::MatrixXd& X, std::string_view owner);
void require_rank(int rank, Eigen::Index rows, Eigen::Index cols, std::string_view owner);

}  // namespace aptk
