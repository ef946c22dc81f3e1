// HDF5 layout of an RBF interpolator (docs/file-format.md): its centres, values,
// options and, for a global solve, its coefficients.
#pragma once

#include "aptk/algorithms/rbf.h"
#include "aptk/core/h5file.h"

namespace aptk {

void write_rbf(h5::File& file, const RbfInterpolator& rbf);
/// Rebuilds the interpolator (the global system is solved again, as it was written).
RbfInterpolator read_rbf(const h5::File& file);

}  // namespace aptk
