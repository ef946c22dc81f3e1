// Lensch material clusterings on disk (docs/file-format.md, "Material clustering").
#pragma once

#include <vector>

#include "aptk/algorithms/materials.h"
#include "aptk/core/h5file.h"

namespace aptk {

/// /labels (H x W int64), /weights (H x W x K), /materials/<k> (parameters, attribute model),
/// /parameter_names, /cluster_error, /projection_rms (H x W), /history and the summary; with
/// `kmeans_labels` (texels) also /kmeans/labels, plain k-means for comparison. Needs
/// r.height x r.width = texels.
void write_lensch_materials(h5::File& file, const LenschResult& r, const std::vector<int>& kmeans_labels = {});
LenschResult read_lensch_materials(const h5::File& file);

}  // namespace aptk
