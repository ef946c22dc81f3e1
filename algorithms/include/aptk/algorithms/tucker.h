// Tucker decompositions T ~ G x_1 U_1 x_2 U_2 ... x_N U_N (De Lathauwer, De Moor
// and Vandewalle 2000), the N-mode SVD of TensorTextures.
//
//   Hosvd      U_n = leading left singular vectors of each unfolding T_(n) (eigenvectors of
//              its Gram matrix), G = T x_n U_n^T for every n.
//   StHosvd    sequentially truncated HOSVD (Vannieuwenhoven, Vandebril and Meerbergen 2012):
//              modes in `mode_order`, each step computing U_n from the already truncated
//              tensor and contracting it at once: cheaper, and as accurate in practice.
//   Hooi       higher-order orthogonal iteration / Tucker-ALS from the ST-HOSVD start: for each
//              mode, U_n = leading left singular vectors of (T x_{m != n} U_m^T)_(n); the
//              core norm never decreases, so the error never exceeds the start's.
//   Nonnegative  non-negative Tucker by multiplicative updates (Kim and Choi 2007) of the
//              factors and the core for T >= 0, from the absolute ST-HOSVD factors.
//
// Ranks: given per mode, or chosen per mode from `tolerance`: the truncated (ST-)HOSVD
// error obeys ||T - T_hat||^2 <= sum_n sum_{i > r_n} sigma_i^(n)^2, so each mode keeps
// the fewest singular values whose discarded tail is <= tolerance^2 ||T||^2 / N, which
// guarantees ||T - T_hat|| / ||T|| <= tolerance. Orthonormal factors give the error
// exactly as sqrt(||T||^2 - ||G||^2) (computed explicitly when that cancels).
//
// Each mode's leading singular vectors come from the I_n x I_n Gram matrix of the unfolding
// (exact), or, with `mode_svd`, from a truncated SVD of the unfolding as a matrix-free operator:
// the randomized HOSVD and ST-HOSVD of Minster, Saibaba and Kilmer (2020, "Randomized
// algorithms for low-rank tensor decompositions in the Tucker format"). A Gram matrix costs
// I_n^2 J / 2 multiply-adds per mode (J = the other modes' product; a symmetric rank-J update);
// the randomized range finder 2q + 2 thin passes of (r_n + p) I_n J each, bound by reading the
// tensor.
#pragma once

#include <string>
#include <vector>

#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/svd.h"
#include "aptk/core/h5file.h"
#include "aptk/core/tensor.h"

namespace aptk {

enum class TuckerMethod { Hosvd, StHosvd, Hooi, Nonnegative };
std::string_view to_string(TuckerMethod m) noexcept;
TuckerMethod parse_tucker_method(std::string_view s);

struct TuckerModel {
  Tensor<double> core;                  ///< R_1 x ... x R_N
  std::vector<Eigen::MatrixXd> factors; ///< U_n: I_n x R_n
  std::vector<std::string> axes;        ///< Names of the modes (may be empty)

  std::size_t order() const { return factors.size(); }
  Shape shape() const;
  Shape ranks() const { return core.shape(); }
  /// Numbers stored: core plus factors.
  std::size_t storage() const;
  /// The whole approximation (beware of its size).
  Tensor<double> reconstruct() const;
  /// The approximation with some modes fixed: `fixed[n]` = index, or -1 to keep mode n.
  Tensor<double> reconstruct_slice(const std::vector<long>& fixed) const;
  /// One entry, in O(prod R_n) without reconstructing anything else.
  double entry(const std::vector<std::size_t>& index) const;
};

struct TuckerOptions {
  TuckerMethod method = TuckerMethod::StHosvd;
  std::vector<int> ranks;          ///< One per mode; empty = choose from tolerance.
  double tolerance = 0;            ///< Target relative error when ranks is empty (0 < tol < 1).
  std::vector<std::size_t> mode_order;  ///< StHosvd: order of the modes (empty = 0, 1, ..., N-1).
  StoppingRule stop{50, 1e-8, 0};  ///< Hooi / Nonnegative sweeps: relative improvement of the error.
  /// How the leading singular vectors of the (truncated) tensor's unfoldings are found (HOSVD,
  /// ST-HOSVD, and HOOI's and ntucker's start). method Exact (the default): eigenvectors of the
  /// unfolding's Gram matrix, with all I_n singular values. Randomized, BlockKrylov, Lanczos or
  /// Auto: truncated_svd() of the unfolding with these options (rank set per mode; center, threads
  /// and progress ignored; mode n draws seed + n), the leading ranks' singular values only; they
  /// need the ranks, and run in memory on one process. With Randomized, BlockKrylov and Auto, a
  /// mode whose Gram matrix costs less than twice the truncated SVD's thin passes
  /// ((2q + 2) x width > I_n / 4, e.g. a mode of 12 lights) takes the Gram matrix anyway, and so
  /// does any mode (Lanczos too) whose rank exceeds its unfolding's columns at that step; the
  /// summary's message names those modes.
  SvdOptions mode_svd = default_mode_svd();
  int threads = 0;
  ProgressCallback progress;

  /// Throws InputError: ranks of the wrong length, a rank larger than its mode, ...
  void validate(const Shape& shape) const;
  OptionValues describe() const;
  /// Exact, and for the truncated methods one power iteration or Krylov block (q = 1): on a
  /// 200^3 tensor with 10% noise the error then equals the exact HOSVD's to 10 digits.
  static SvdOptions default_mode_svd() {
    SvdOptions o;
    o.method = SvdMethod::Exact;
    o.power_iterations = 1;
    o.krylov_iterations = 1;
    return o;
  }
};

struct TuckerResult {
  TuckerModel model;
  /// Per mode, all of them (from the first Gram of that mode); the leading ranks[n] for a mode
  /// that took a truncated mode_svd.
  std::vector<Eigen::VectorXd> singular_values;
  double relative_error = 0;
  std::vector<IterationRecord> history;
  Summary summary;
};

/// float32 data stay float32: every pass over T reads it as stored, widened to double in
/// registers or in blocks of rows; the truncated tensors, the factors and every sum are double.
TuckerResult tucker(const Tensor<double>& T, const TuckerOptions& options);
TuckerResult tucker(const Tensor<float>& T, const TuckerOptions& options);

/// The mode a distributed ST-HOSVD splits across processes: the last of the mode
/// order (N - 1 by default), so that every other step only sums Gram matrices.
std::size_t distributed_mode(const TuckerOptions& options, std::size_t order);

/// Distributed ST-HOSVD and HOOI (docs/scaling.md), collective over `comm`: T holds this
/// process's slab of the tensor along distributed_mode() (slabs in rank order).
/// Every step but the last sums the I_n x I_n Gram matrix of the (truncated) slabs'
/// mode-n unfoldings across processes, as TuckerMPI does; by the last step the
/// other modes are truncated, so the slabs' small unfoldings are gathered for the
/// split mode's Gram, and the core is summed. Returns the same model on every
/// process, equal to tucker() of the whole tensor up to the order of
/// floating-point sums. HOOI continues alike: each sweep's contractions are summed
/// over the slabs (the split mode's gathered). HOSVD and non-negative Tucker run
/// on one process (InputError otherwise).
TuckerResult tucker(const Tensor<double>& T, const TuckerOptions& options, const Communicator& comm);
TuckerResult tucker(const Tensor<float>& T, const TuckerOptions& options, const Communicator& comm);

/// Ranks meeting a relative tolerance from per-mode singular values (the HOSVD bound).
std::vector<int> ranks_for_tolerance(const std::vector<Eigen::VectorXd>& sigma, double norm2, double tolerance);

/// On disk (docs/file-format.md, "Tucker models"): /core, /factors/<n>, /singular_values/<n>.
void write_tucker(h5::File& file, const TuckerResult& r);
TuckerModel read_tucker(const h5::File& file);
/// The whole result back: the model, singular values, error, history and summary.
TuckerResult read_tucker_result(const h5::File& file);

}  // namespace aptk
