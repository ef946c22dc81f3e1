// Restarted GMRES (Saad and Schultz 1986) for square, non-symmetric systems A x = b over
// any LinearOperator, right-preconditioned: it solves A M^-1 u = b and returns x = M^-1 u,
// so the residual it minimizes and reports is the true ||b - A x||. With an H-LU at a loose
// tolerance as M (hmatrix_lu.h) it converges in a handful of iterations where plain GMRES
// needs hundreds (inverse light transport, regularized kernel systems).
#pragma once

#include <functional>
#include <optional>
#include <vector>

#include "aptk/core/linear_operator.h"
#include "aptk/core/progress.h"
#include "aptk/core/summary.h"

namespace aptk {

struct GmresOptions {
  int restart = 50;           ///< Krylov vectors kept before a restart (>= 1).
  int max_iterations = 1000;  ///< Matrix-vector products at most.
  double tolerance = 1e-8;    ///< Stop at ||b - A x|| <= tolerance ||b||.
  int threads = 0;
  ProgressCallback progress;

  void validate() const;
  OptionValues describe() const;
};

struct GmresResult {
  Eigen::VectorXd x;
  double relative_residual = 0;       ///< ||b - A x|| / ||b||, recomputed at the end.
  std::vector<double> residuals;      ///< The relative residual after every iteration.
  Summary summary;
};

/// A + shift I as an operator (a regularized kernel matrix, a damped transport); A must be square.
class ShiftedOperator final : public LinearOperator {
 public:
  ShiftedOperator(const LinearOperator& A, double shift);
  Eigen::Index rows() const override { return A_.rows(); }
  Eigen::Index cols() const override { return A_.cols(); }
  void apply(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  void apply_transpose(const Eigen::Ref<const Eigen::MatrixXd>& X, Eigen::MatrixXd& Y) const override;
  std::string describe() const override;

 private:
  const LinearOperator& A_;
  double shift_;
};

/// M^-1 v, the preconditioner's action (an H-LU solve, a block-diagonal inverse, ...).
using Preconditioner = std::function<Eigen::VectorXd(const Eigen::VectorXd&)>;

/// InputError for a non-square operator, sizes that do not match or non-finite input.
GmresResult gmres(const LinearOperator& A, const Eigen::VectorXd& b, const GmresOptions& options = {},
                  const Preconditioner& preconditioner = {}, const std::optional<Eigen::VectorXd>& x0 = std::nullopt);

}  // namespace aptk
