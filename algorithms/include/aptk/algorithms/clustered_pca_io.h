// Clustered PCA models on disk (docs/file-format.md, "Clustered PCA").
#pragma once

#include "aptk/algorithms/clustered_pca.h"
#include "aptk/core/h5file.h"

namespace aptk {

/// /labels (m int64), /coefficients (m x r), /means (C x n), /bases/<c> (r_c x n), root
/// attributes method, relative_error, storage, compression_ratio and the summary.
void write_clustered_pca(h5::File& file, const ClusteredPcaResult& r);
/// Checks every size against the others (InputError naming the first that disagrees).
ClusteredPcaResult read_clustered_pca(const h5::File& file);

}  // namespace aptk
