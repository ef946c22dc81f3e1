// H²-matrices on disk (docs/file-format.md, "H²-matrices"), beside the H-matrix format:
//   /row_tree and /col_tree as for H-matrices;
//   /row_basis/ranks (N int64), /row_basis/offsets (N int64) into /row_basis/data (float64: per
//   node its leaf basis, |t| x k_t, for a leaf, then its transfer, k_t x k_parent, unless it is
//   the root; column-major), and the same for /col_basis;
//   /blocks (B x 3 int64: row node, column node, kind (0 dense, 1 coupling)),
//   /offsets (B int64) into /data (float64: dense blocks row-major, couplings k_t x k_s column-major).
#pragma once

#include "aptk/algorithms/hmatrix/h2matrix.h"
#include "aptk/core/h5file.h"

namespace aptk {

void write_h2matrix(h5::File& file, const H2Matrix& A);
/// Validates every size and index: a corrupt file gives InputError naming what is wrong.
H2Matrix read_h2matrix(const h5::File& file);

/// What an H-matrix file holds, from its kind attribute: "hmatrix", "h2matrix", or "" (neither).
std::string hierarchical_matrix_kind(const h5::File& file);

}  // namespace aptk
