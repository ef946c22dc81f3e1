// Tucker decompositions of HDF5 tensors larger than memory (after Wang et al.
// 2005: every tensor operation done blockwise). The dataset is streamed in row
// blocks (hyperslabs along axis 0, which is how aptk chunks large datasets):
//
//   Gram matrices of the mode-n unfoldings, n >= 1:  G_n = sum over blocks of B_(n) B_(n)^T  (one pass)
//   the mode-0 Gram:  G_0[i, j] = B_i B_j^T over pairs of blocks       (k(k+1)/2 block reads)
//   contractions T x_{m in S} U_m^T:  per block, and summed over blocks when 0 is in S (one pass)
//
// ST-HOSVD (default order 1, ..., N-1, 0) processes the modes >= 1 first (one Gram pass and one contraction
// pass each) and continues in memory as soon as the truncated tensor fits the
// budget, spilling it to a scratch HDF5 file otherwise; HOSVD pays the pairwise
// mode-0 Gram; HOOI starts from ST-HOSVD and costs one pass per mode and sweep.
// Results equal the in-memory ones up to the order of floating-point sums.
// Peak memory stays under the budget: blocks are sized to a quarter of it.
#pragma once

#include <string>

#include "aptk/algorithms/tucker.h"
#include "aptk/core/h5file.h"

namespace aptk {

struct OutOfCoreOptions {
  std::size_t memory_bytes = std::size_t(2) << 30;  ///< Budget for blocks and intermediates (default 2 GiB).
  std::string scratch_dir;  ///< Where spilled intermediates go (default: the system temp folder).
};

/// Throws InputError when the budget cannot hold one row block (naming both sizes),
/// or for a method that runs in memory only (ntucker).
TuckerResult tucker_out_of_core(const h5::File& file, const std::string& dataset, const TuckerOptions& options,
                                const OutOfCoreOptions& ooc);

/// "2GiB", "512MiB", "1.5G", "800M", "123456" (bytes) -> bytes; throws InputError.
std::size_t parse_byte_size(std::string_view text);

}  // namespace aptk
