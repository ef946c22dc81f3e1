// The outcome of a numerical algorithm, shared by all of aptk (like Eigen's
// ComputationInfo): whether the results it returned are usable.
#pragma once

#include <string_view>

namespace aptk {

enum class Status {
  Success,         ///< Converged by the stopping rule; results are usable.
  NoConvergence,   ///< Stopped by the iteration or time budget; results are usable but not converged.
  NumericalIssue,  ///< A numerical problem (rank deficiency, NaN, a rising objective) was met; results are suspect.
  Cancelled,       ///< Stopped by the progress callback; results hold the last complete iterate.
  Infeasible,      ///< The constraints cannot all be met (a QP); no result.
};

std::string_view to_string(Status s) noexcept;
/// The names to_string gives; throws InputError for any other.
Status parse_status(std::string_view s);

/// True when results can be used (Success or NoConvergence).
constexpr bool usable(Status s) noexcept { return s == Status::Success || s == Status::NoConvergence; }

}  // namespace aptk
