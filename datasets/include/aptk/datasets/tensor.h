// Planted Tucker tensors for tests and benchmarks, written row block by row
// block so they can be far larger than memory:
//   T = G x_1 U_1 ... x_N U_N + E,  G ~ N(0, 1), U_n orthonormal (QR of Gaussians),
//   E Gaussian scaled so that ||E||_F ~ noise ||G||_F.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "aptk/core/progress.h"
#include "aptk/core/tensor.h"

namespace aptk::datasets {

struct PlantedTuckerOptions {
  Shape shape{64, 64, 64};
  std::vector<int> ranks{8, 8, 8};
  double noise = 0.0;
  std::uint64_t seed = 0;
  bool float32 = true;                          ///< Store float32 (else float64).
  std::size_t block_bytes = std::size_t(64) << 20;  ///< Generation block size.
  std::vector<std::string> axes;                ///< Optional axis names.

  void validate() const;
};

/// Writes /T (chunked by rows) and /truth/core, /truth/factors/<n>; returns ||E||_F / ||T||_F
/// estimated from the generated blocks.
double write_planted_tucker(const std::string& path, const PlantedTuckerOptions& options,
                            const ProgressCallback& progress = {});

/// The same tensor in memory (small sizes).
Tensor<double> planted_tucker(const PlantedTuckerOptions& options);

}  // namespace aptk::datasets
