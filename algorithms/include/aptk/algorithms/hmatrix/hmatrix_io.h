// H-matrices on disk (docs/file-format.md, "H-matrices"):
//   /row_tree/nodes, /row_tree/lo, /row_tree/hi, /row_tree/perm and the same for /col_tree,
//   /blocks (B x 4 int64: row node, column node, kind (0 dense, 1 low rank), rank),
//   /offsets (B int64) into /data (float64: dense blocks row-major, low-rank U then V column-major).
#pragma once

#include "aptk/algorithms/hmatrix/hmatrix.h"
#include "aptk/core/h5file.h"

namespace aptk {

void write_hmatrix(h5::File& file, const HMatrix& H);
/// Validates every size and index: a corrupt file gives InputError naming what is wrong.
HMatrix read_hmatrix(const h5::File& file);

}  // namespace aptk
