// The one result shape of aptk (after Ceres' Solver::Summary): every algorithm
// returns its result with a Summary that says how the call ended (a Status: is the
// result usable?), why, at what cost, and with which options, those given and
// those used once defaults such as "auto" or "0 threads" were resolved.
//
// Numerical failure is a status, not an exception: an algorithm that meets a
// singular system, a non-finite iterate or a solver that does not converge returns
// Status::NumericalIssue (or NoConvergence) and says so in `message`. Exceptions
// are for bad input (InputError), the file system (IoError) and devices.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "aptk/core/status.h"

namespace aptk {

namespace h5 {
class File;
}

/// Options rendered as (name, value) text, stored as attributes of results.
using OptionValues = std::vector<std::pair<std::string, std::string>>;

struct Summary {
  std::string method;           ///< e.g. "nmf-hals", "svd-randomized", "rbf-global".
  Status status = Status::Success;
  std::string message;          ///< Why it stopped, e.g. "relative improvement 8.1e-05 < tolerance 1e-04".
  int iterations = 0;
  double init_seconds = 0;
  double total_seconds = 0;
  int threads_requested = 0;    ///< 0 = the OpenMP default.
  int threads_used = 0;
  OptionValues options;         ///< The options as given (describe()).
  OptionValues options_used;    ///< Those whose value was resolved differently (auto -> randomized, ...).

  bool usable() const noexcept { return aptk::usable(status); }
  /// The value of option `name` as used: options_used when it is there, else options ("" if neither).
  std::string option(std::string_view name) const;
  /// Records that option `name` was used with `value` (replacing an earlier record).
  void set_used(std::string name, std::string value);

  /// One line for the CLI: "nmf-hals: success after 87 iterations, 2.31 s (relative improvement ...)".
  std::string brief() const;
  /// Several lines: everything above, options included.
  std::string report() const;
};

/// Attributes of `object`: method, status, message, iterations, init_seconds, total_seconds,
/// threads_used, option.<name> for every option given and used.<name> for those resolved.
void write_summary(h5::File& file, std::string_view object, const Summary& s);
/// The same attributes back (absent ones keep their defaults).
Summary read_summary(const h5::File& file, std::string_view object);

}  // namespace aptk
