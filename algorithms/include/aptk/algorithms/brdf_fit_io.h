// BRDF fits on disk (docs/file-format.md, "BRDF fits"): one fit's parameters, or
// every texel's with its RMS and status, with the model and the summary.
#pragma once

#include "aptk/algorithms/brdf_fit.h"
#include "aptk/core/h5file.h"

namespace aptk {

/// /params (P, attribute model), /parameter_names, root attributes rms, cost and the summary.
void write_brdf_fit(h5::File& file, const BrdfFit& fit);
BrdfFit read_brdf_fit(const h5::File& file);

/// /params (H x W x P, axes y,x,parameter, attribute model), /rms (H x W), /status (H x W int64:
/// 0 success, 1 no-convergence, 2 numerical-issue, 3 cancelled), /parameter_names and the
/// summary at the root. Needs fit.height x fit.width = texels (InputError otherwise).
void write_svbrdf_fit(h5::File& file, const SvbrdfFit& fit);
SvbrdfFit read_svbrdf_fit(const h5::File& file);

}  // namespace aptk
