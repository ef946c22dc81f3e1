// Linear systems with an H-matrix: (H + shift I) X = B, by GMRES preconditioned with a
// loose H-LU (the default: robust, and cheap where a direct factorization would need a
// tight tolerance), or directly by H-LU or H-Cholesky (hmatrix_lu.h, krylov.h).
#pragma once

#include <optional>

#include "aptk/algorithms/hmatrix/hmatrix_lu.h"
#include "aptk/algorithms/krylov.h"

namespace aptk {

enum class HSolveMethod { Gmres, Lu, Cholesky };
std::string_view to_string(HSolveMethod m) noexcept;
HSolveMethod parse_hsolve_method(std::string_view s);

struct HSolveOptions {
  HSolveMethod method = HSolveMethod::Gmres;
  double shift = 0.0;
  double lu_eps = 1e-8;            ///< Truncation tolerance of a direct factorization.
  /// GMRES's H-LU preconditioner (0: none). 1e-4 keeps GMRES to a few iterations on kernel
  /// matrices of 65536 points; 1e-2 suffices for small ones but breaks down on large ones.
  double precondition_eps = 1e-4;
  GmresOptions gmres;              ///< tolerance 1e-8, restart 50, max_iterations 1000.
  int threads = 0;
  ProgressCallback progress;

  void validate() const;
  OptionValues describe() const;
};

struct HSolveResult {
  Eigen::MatrixXd X;
  double relative_residual = 0;  ///< ||(H + shift I) X - B||_F / ||B||_F, with H's own products.
  int iterations = 0;            ///< GMRES iterations over every column.
  /// From the factorization, when there was one (direct, or preconditioner): of H + shift I.
  std::optional<double> log_abs_determinant;
  int determinant_sign = 1;
  std::size_t factor_storage = 0;
  double factor_seconds = 0;
  Summary summary;
};

/// InputError for a B of the wrong size or non-finite, or a matrix H-LU cannot take; a
/// numerical failure (an indefinite Cholesky, GMRES not converging) is the summary's status.
HSolveResult hmatrix_solve(const HMatrix& H, const Eigen::MatrixXd& B, const HSolveOptions& options = {});

}  // namespace aptk
