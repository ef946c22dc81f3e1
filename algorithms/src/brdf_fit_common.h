// What the Ceres fit (brdf_fit.cpp) and the batched per-texel fit (svbrdf_fit.cpp) share:
// the internal coordinates, the linear RMS, and the bound-limited verdict.
#pragma once

#include <string>
#include <vector>

#include "aptk/algorithms/brdf_fit.h"

namespace aptk::detail {

/// Internal parameters: log of the log_scale ones, the others as they are.
struct FitTransform {
  std::vector<ParameterInfo> info;
  std::vector<double> to_internal(const std::vector<double>& p) const;
  /// exp(log(bound)) can land an ulp outside the bound: the result is clamped (ranges are inclusive).
  std::vector<double> to_model(const std::vector<double>& q) const;
  /// The bounds in internal coordinates.
  double lower(std::size_t i) const;
  double upper(std::size_t i) const;
};

/// sqrt(mean over samples and channels of squared linear residuals), 1/sr.
double linear_rms(const BrdfModel& model, const std::vector<double>& params, const BrdfSamples& samples);

/// "ward.alpha = 0.001 at its lower bound, ..." for the shape parameters that ended on a bound
/// (where the range stopped the fit, not where the data put it); empty if none.
std::string bound_limited(const std::vector<ParameterInfo>& info, const std::vector<double>& params);

/// The fit's status and message once bound-limited parameters are accounted for: a converged
/// fit with one is NoConvergence ("usable, but not a free optimum").
void note_bound_limited(const std::vector<ParameterInfo>& info, const std::vector<double>& params, Summary& summary);

}  // namespace aptk::detail
