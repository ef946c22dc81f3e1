// Alternating constrained least squares (ACLS), the factorization of the
// Inverse Shade Tree (Lawrence et al. 2006): V ~ W H minimizing
//
//   f(W, H) = 1/2 sum_ij C_ij (V_ij - (W H)_ij)^2 + lambda sum_i s(W_i,:)
//
// subject to linear equality and inequality constraints on every row of W and
// every column of H, by alternating exact minimizations: each row of W (each
// column of H) is a small convex QP, solved by Lawson-Hanson NNLS when only
// non-negativity applies and by the Goldfarb-Idnani active-set method
// otherwise, rows in parallel. Q = H diag(C_i) H^T and q = H diag(C_i) V_i are
// formed directly (one GEMM for all rows when C is uniform). C_ij = 0 drops an
// entry exactly (missing data); a row or column with no observed entry at all
// gets the minimum-norm vector that meets its constraints (0, or 1/K under
// sum = 1) and is counted in the summary's message. Every sub-step is an exact minimization, so f
// never increases (with the L1 sparsity form; see below).
//
// Sparsity (a texel should be made of few materials):
//   L1                s(w) = sum_k w_k, linear for w >= 0. Meaningless under sum_k w_k = 1
//                     (the notes' pitfall: it is constant there), so it is meant for
//                     sum_k w_k <= 1 with the scale of H fixed by energy conservation.
//   PairwiseProducts  s(w) = sum_{k != l} w_k w_l, which penalizes mixing even under
//                     sum_k w_k = 1. It is non-convex; each row's lambda is capped at
//                     0.45 lambda_min(Q_i) to keep its QP convex, so f is monitored but
//                     not guaranteed monotone with this form.
//
// Energy conservation of the basis BRDFs (rows of H): for each group G of columns
// sharing a direction and channel, sum_{j in G} H_kj w_j <= bound (w_j: cosine times
// solid angle of the other direction). It couples the columns of a group, so the
// H-step is solved jointly per group: exact block coordinate descent over the rows
// k, each row's sub-problem a continuous quadratic knapsack solved exactly,
// repeated until the sweep moves H by less than 1e-12 relative.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/qp.h"

namespace aptk {

enum class SumConstraint { None, AtMost, Equal };

/// Constraints on each K-vector (a row of W or a column of H).
struct FactorConstraints {
  bool nonnegative = true;
  double upper = std::numeric_limits<double>::infinity();  ///< x_k <= upper
  SumConstraint sum = SumConstraint::None;
  double sum_value = 1.0;
  std::vector<std::pair<int, double>> fixed;  ///< x_k = value
  Eigen::MatrixXd A;  ///< further A x <= b (K columns)
  Eigen::VectorXd b;
  Eigen::MatrixXd E;  ///< further E x = f
  Eigen::VectorXd f;

  /// Only x >= 0: the NNLS fast path applies.
  bool only_nonnegative() const;
  QpConstraints build(int K) const;
  void validate(int K, std::string_view owner) const;
  std::string describe() const;
};

enum class SparsityForm { L1, PairwiseProducts };
enum class AclsInit { KMeans, Nndsvd, Random, Custom };
std::string_view to_string(AclsInit i) noexcept;
AclsInit parse_acls_init(std::string_view s);

struct EnergyConservation {
  std::vector<std::vector<Eigen::Index>> groups;  ///< Column groups sharing a direction and channel.
  Eigen::VectorXd weights;                        ///< Per column (cos theta x solid angle).
  double bound = 1.0;
};

struct AclsOptions {
  int rank = 4;
  FactorConstraints w;  ///< Default: W >= 0.
  FactorConstraints h;  ///< Default: H >= 0.
  double sparsity = 0;  ///< lambda >= 0
  SparsityForm sparsity_form = SparsityForm::L1;
  std::optional<EnergyConservation> energy;
  std::optional<Eigen::MatrixXd> confidence;  ///< m x n, >= 0; empty = all 1.
  AclsInit init = AclsInit::KMeans;
  int restarts = 1;  ///< Restarts from seed streams; the lowest objective wins.
  std::optional<Eigen::MatrixXd> initial_w, initial_h;
  StoppingRule stop{100, 1e-6, 0};
  /// Rescale W's columns to unit maximum (compensating H) when no constraint fixes the scale.
  bool renormalize = true;
  std::uint64_t seed = 0;
  int threads = 0;
  ProgressCallback progress;

  void validate(const Eigen::MatrixXd& V) const;
  /// For a block of rows of a matrix with `total_rows` rows (confidence and initial_w: the block's rows).
  void validate(const Eigen::MatrixXd& V, Eigen::Index total_rows) const;
  /// The same for data of rows x cols (of total_rows in all).
  void validate(Eigen::Index rows, Eigen::Index cols, Eigen::Index total_rows) const;
  OptionValues describe() const;
};

/// Throws InputError for invalid options, non-finite data, or infeasible
/// constraints (naming the constraint that cannot be met).
Factorization acls(const Eigen::MatrixXd& V, const AclsOptions& options);
/// float32 data stay float32 (one process): products read V as stored, widened in registers
/// (the skinny kernels, rank <= 32) or a block of rows at a time; every sum is double, so the
/// result is acls() of the double copy up to the order of sums. init = nndsvd on data with
/// negative entries clips a double copy. A template so that only an Eigen::MatrixXf binds here
/// (a double expression such as 4 * V still takes the overload above).
namespace detail {
Factorization acls_float32(const Eigen::MatrixXf& V, const AclsOptions& options);
}
template <class Matrix, std::enable_if_t<std::is_same_v<Matrix, Eigen::MatrixXf>, int> = 0>
Factorization acls(const Matrix& V, const AclsOptions& options) {
  return detail::acls_float32(V, options);
}

/// Row-distributed ACLS (docs/scaling.md), collective over `comm`: V holds this
/// process's block of rows (and so do confidence and, with init = custom,
/// initial_w). Each process solves its rows' problems for W; H's problems are
/// summed (W^T W and W^T V: k (k + n) numbers per iteration, or k (k + 1) n with a
/// confidence matrix) and solved alike on every process. Returns this block's rows
/// of W and all of H; equal to acls() of the stacked matrix up to the order of
/// floating-point sums (the k-means initialization runs distributed too).
Factorization acls(const Eigen::MatrixXd& V, const AclsOptions& options, const Communicator& comm);

/// The energy-conservation groups of an SVBRDF unfolded as (light, view, channel):
/// one group per (view, channel) over the lights, weights cos(theta_l) times the
/// lights' solid angle (equal-area sampling of a cone of half-angle max_theta; < 0:
/// the cone the lights span, their largest theta plus 2%).
EnergyConservation svbrdf_energy_groups(const Eigen::Matrix3Xd& lights, const Eigen::Matrix3Xd& views,
                                        double max_theta = -1);

/// How many (row of H, group) energy bounds H meets with equality (within 1e-6
/// relative). Many active bounds on well-exposed data usually mean the light
/// quadrature is too coarse for a glossy lobe rather than a physical limit.
Eigen::Index active_energy_bounds(const Eigen::MatrixXd& H, const EnergyConservation& energy);

}  // namespace aptk
