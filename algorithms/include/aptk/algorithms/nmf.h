// Non-negative matrix factorization X ~ W H, W >= 0, H >= 0, minimizing
//   f(W, H) = 1/2 ||X - W H||_F^2 + l1_w sum(W) + l2_w/2 ||W||_F^2 + l1_h sum(H) + l2_h/2 ||H||_F^2
// (the Frobenius loss; f is IterationRecord::objective).
//
// Solvers:
//   MultiplicativeUpdate  Lee and Seung (2001): H <- H .* (W^T X) ./ (W^T W H + l1_h + l2_h H),
//                         then W likewise; f never increases. Entries that reach zero stay zero.
//   Hals                  Hierarchical ALS / exact coordinate descent on the columns of W and
//                         the rows of H (Cichocki and Phan 2009), with the accelerated inner
//                         loop of Gillis and Glineur (2012): after each X H^T (the expensive
//                         part) the cheap column sweeps repeat while they still improve by more
//                         than hals_inner_ratio of the first sweep, up to hals_inner_max sweeps.
// Initializations: Random (sqrt(mean(X) / k) |N(0,1)|, as scikit-learn), Nndsvd
// (Boutsidis and Gallopoulos 2008), Nndsvda (NNDSVD with zeros set to mean(X)),
// Custom (initial_w, initial_h). Rows run in parallel with OpenMP; results do
// not depend on the thread count.
#pragma once

#include <cstdint>
#include <optional>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/linear_operator.h"

namespace aptk {

enum class NmfSolver { MultiplicativeUpdate, Hals };
enum class NmfInit { Random, Nndsvd, Nndsvda, Custom };
std::string_view to_string(NmfSolver s) noexcept;
std::string_view to_string(NmfInit i) noexcept;
NmfSolver parse_nmf_solver(std::string_view s);
NmfInit parse_nmf_init(std::string_view s);

struct NmfOptions {
  int rank = 8;
  NmfSolver solver = NmfSolver::Hals;
  NmfInit init = NmfInit::Nndsvda;
  StoppingRule stop{200, 1e-4, 0};
  double l1_w = 0, l1_h = 0;   ///< L1 penalties (>= 0).
  double l2_w = 0, l2_h = 0;   ///< L2 penalties (>= 0).
  int hals_inner_max = 10;     ///< HALS: most column sweeps per outer iteration (1 = plain HALS).
  double hals_inner_ratio = 0.1; ///< HALS: stop sweeping when ||dW|| < ratio * ||dW of the first sweep||.
  std::uint64_t seed = 0;
  int threads = 0;
  std::optional<Eigen::MatrixXd> initial_w;  ///< Custom init: m x k, >= 0.
  std::optional<Eigen::MatrixXd> initial_h;  ///< Custom init: k x n, >= 0.
  ProgressCallback progress;

  void validate(const Eigen::MatrixXd& X) const;
  /// For a block of rows of a matrix with `total_rows` rows (initial_w: the block's rows).
  void validate(const Eigen::MatrixXd& X, Eigen::Index total_rows) const;
  /// For a rows x cols block of a matrix with `total_rows` rows.
  void validate(Eigen::Index rows, Eigen::Index cols, Eigen::Index total_rows) const;
  OptionValues describe() const;
};

/// Throws InputError on invalid options, non-finite or negative data.
Factorization nmf(const Eigen::MatrixXd& X, const NmfOptions& options);
/// NMF of any operator that holds its entries (LinearOperator::smallest_entry and
/// squared_norm): float32 data in memory (DenseOperator<float>, products summed in double),
/// a dataset streamed from HDF5 (H5MatrixOperator: two passes over the file per iteration,
/// and memory for the factors only), a CSR transport. Equal to nmf() of the same matrix in
/// double up to the rounding of its entries and the order of floating-point sums.
Factorization nmf(const LinearOperator& X, const NmfOptions& options);

/// The initializations on their own (W m x k, H k x n).
std::pair<Eigen::MatrixXd, Eigen::MatrixXd> nmf_initialize(const Eigen::MatrixXd& X, int rank, NmfInit init,
                                                           std::uint64_t seed);

/// Row-distributed NMF (docs/scaling.md), collective over `comm`: X holds this
/// process's block of rows (blocks in rank order; with init = custom, initial_w
/// holds the same rows of W). Returns this block's rows of W and all of H, the
/// same on every process. Per iteration one allreduce of W^T X and W^T W
/// (k (n + k) + 2 numbers); HALS adds one number per column sweep of W. Equal to
/// nmf() of the stacked matrix up to the order of floating-point sums, for any
/// number of processes.
Factorization nmf(const Eigen::MatrixXd& X, const NmfOptions& options, const Communicator& comm);
Factorization nmf(const LinearOperator& X, const NmfOptions& options, const Communicator& comm);
/// The initializations of a row-distributed X: this block's rows of W, and H.
std::pair<Eigen::MatrixXd, Eigen::MatrixXd> nmf_initialize(const Eigen::MatrixXd& X, int rank, NmfInit init,
                                                           std::uint64_t seed, const Communicator& comm);
std::pair<Eigen::MatrixXd, Eigen::MatrixXd> nmf_initialize(const LinearOperator& X, int rank, NmfInit init,
                                                           std::uint64_t seed, const Communicator& comm);

}  // namespace aptk
