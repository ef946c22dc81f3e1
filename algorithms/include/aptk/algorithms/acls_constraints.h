// The constraints of ACLS as one line of text (what `aptk factor --method acls
// --constraints` and the Python module take), applied to AclsOptions.
#pragma once

#include <optional>
#include <string>

#include "aptk/core/eigen.h"

#include "aptk/algorithms/acls.h"

namespace aptk {

/// Light and view directions of an SVBRDF input (3 x L and 3 x V), needed by `energy`.
struct SampleGrid {
  Eigen::Matrix3Xd lights, views;
};

/// Applies comma-separated items to o (W, H >= 0 stay unless freed):
///   sum=S | sum<=S   every row of W (a texel's blending weights) sums to / at most S
///   w<=U | h<=U      upper bounds on the entries of W / H
///   w-free | h-free  drop non-negativity of W / H
///   fix:K=V          weight K of every texel is V
///   energy[<=B]      basis BRDFs (rows of H) reflect at most B (default 1) of the light
///                    arriving from any view, per channel; needs an SVBRDF with /lights, /views
/// Throws InputError "AclsOptions constraint 'x': ..." naming the item that is malformed or cannot apply.
void apply_acls_constraints(const std::string& spec, AclsOptions& o, const std::optional<SampleGrid>& grid,
                            Eigen::Index columns);

}  // namespace aptk
