// Truncated SVD and PCA: X ~ U_k S_k V_k^T, returned as W = U_k S_k (m x k,
// the scores) and H = V_k^T (k x n, the components), singular values in
// decreasing order. With centering (PCA) the column means are subtracted first
// and kept in Factorization::mean, so X ~ W H + 1 mean.
//
// Four backends:
//   Exact       LAPACK's dgesdd of the whole matrix: exact to round-off, O(m n min(m, n)).
//   Lanczos     Spectra's implicitly restarted Lanczos on the Gram operator X^T X (or
//               X X^T, whichever is smaller), matrix-free; accurate singular values down
//               to about sqrt(eps) * sigma_1, then U = X V / S.
//   Randomized  Halko, Martinsson and Tropp (2011), Algorithm 4.4 with oversampling p
//               and q power iterations, each re-orthonormalized by a QR factorization.
//   BlockKrylov Musco and Musco (2015), randomized block Krylov iteration: Rayleigh-Ritz on the
//               whole Krylov space of q + 1 blocks of k + krylov_oversampling columns, k wide
//               rather than k + p, and far more accurate for slowly decaying spectra (s_i = 1/i,
//               k = 16: an excess error of about 1e-9 at the defaults against Randomized's 1e-6).
//               Both build their spaces on X's short side (the published spaces mapped by X^T:
//               [G W, ..., G^(q+1) W], G = X^T X, for a tall X), with Rayleigh-Ritz there, so
//               no m-long basis is kept: q + 1 products of G (one read of X each for a dense,
//               CSR or HDF5 operator, LinearOperator::apply_gram; two products for others), one
//               for Rayleigh-Ritz and one for U = X V / S. A wide X is sketched as X^T, through
//               its transposed view where it has one (dense; HDF5: one read per step).
// Auto picks Exact when m n <= 2.5e6 or k > min(m, n) / 4, BlockKrylov otherwise (faster than
// Randomized at its defaults, and more accurate on slowly decaying spectra; at very small k its
// last digits converge more slowly: about 1e-11 of sigma_1 at k = 3, where Randomized reaches
// round-off).
// Signs are fixed so that the largest-magnitude entry of each column of V is positive.
//
// Every backend works on a LinearOperator (aptk/core/linear_operator.h): a dense
// matrix, a CSR or H-matrix transport, a procedural scene, a dataset streamed from
// HDF5 (Exact forms the matrix first). The relative error in the summary and the
// history is exact where the operator knows its norm, else estimated with 16
// Gaussian probes (the message says so). Lanczos that does not converge within its
// restarts ends in Status::NumericalIssue, not an exception.
#pragma once

#include <cstdint>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/linear_operator.h"

namespace aptk {

enum class SvdMethod { Auto, Exact, Lanczos, Randomized, BlockKrylov };
std::string_view to_string(SvdMethod m) noexcept;
SvdMethod parse_svd_method(std::string_view s);

struct SvdOptions {
  int rank = 8;                  ///< k: 1 <= k <= min(m, n).
  SvdMethod method = SvdMethod::Auto;
  bool center = false;           ///< Subtract column means (PCA).
  int oversampling = 10;         ///< Randomized: sketch width k + oversampling.
  int power_iterations = 4;      ///< Randomized: q >= 0.
  int krylov_oversampling = 0;   ///< BlockKrylov: block width k + this (the space's growth does what oversampling does for Randomized).
  int krylov_iterations = 4;     ///< BlockKrylov: q >= 1 blocks after the first (capped where the space fills min(m, n)).
  double lanczos_tolerance = 1e-12;  ///< Lanczos: Spectra's relative eigenvalue tolerance.
  int lanczos_max_iterations = 1000; ///< Lanczos: restarts.
  std::uint64_t seed = 0;        ///< Randomized: seed of the Gaussian test matrix.
  /// Randomized and BlockKrylov: the range finder's products of float32 data summed in float
  /// chunks folded into double (LinearOperator::apply_gram_sketch: up to twice as fast, an error
  /// of the order of the data's own float rounding); the final projection and U = A V / sigma
  /// stay in double sums. false: every sum in double, so that a float32 matrix gives its float64
  /// copy's result bit for bit. No effect on float64 data.
  bool float_sketches = true;
  int threads = 0;               ///< 0 = OpenMP default.
  ProgressCallback progress;

  /// Throws InputError "SvdOptions::rank = 0: must be in 1..64 ..." and the like, for a rows x cols matrix.
  void validate(Eigen::Index rows, Eigen::Index cols) const;
  void validate(const Eigen::MatrixXd& X) const { validate(X.rows(), X.cols()); }
  OptionValues describe() const;
};

/// Throws InputError on invalid options or non-finite data.
Factorization truncated_svd(const Eigen::MatrixXd& X, const SvdOptions& options);
/// truncated_svd with center = true, plus explained_variance_ratio.
Factorization pca(const Eigen::MatrixXd& X, SvdOptions options);
/// The same of any operator (PCA subtracts the column means A^T 1 / m without forming A - 1 mean).
Factorization truncated_svd(const LinearOperator& A, const SvdOptions& options);
Factorization pca(const LinearOperator& A, SvdOptions options);

/// Row-distributed SVD / PCA (docs/scaling.md), collective over `comm`: X holds this
/// process's block of rows (blocks in rank order); returns this block's rows of W
/// and all of H, the same on every process. Randomized and BlockKrylov: one allreduce of
/// n x b (b = the block's width) per product of G, and one of b x b for Rayleigh-Ritz; the
/// bases (n rows) are the same on every process. Lanczos: one allreduce of n numbers
/// per Gram product (needs rows >= columns). Exact, meant for small matrices: the
/// processes gather X and each computes the SVD. Equal to truncated_svd() of the
/// stacked matrix up to the order of floating-point sums (for float32 data with
/// float_sketches, up to the float sums' rounding: their chunks follow each block's rows).
Factorization truncated_svd(const Eigen::MatrixXd& X, const SvdOptions& options, const Communicator& comm);
Factorization pca(const Eigen::MatrixXd& X, SvdOptions options, const Communicator& comm);
/// Row-distributed over an operator: A is this process's block of rows.
Factorization truncated_svd(const LinearOperator& A, const SvdOptions& options, const Communicator& comm);
Factorization pca(const LinearOperator& A, SvdOptions options, const Communicator& comm);

}  // namespace aptk
