// The block structure of an H- or H²-matrix as a picture (internal): low-rank (or coupling)
// blocks shaded by rank from white to dark green and labelled where the label fits, dense
// blocks red, each block outlined.
#pragma once

#include <string>
#include <vector>

#include "aptk/algorithms/hmatrix/cluster_tree.h"
#include "aptk/core/image.h"

namespace aptk::detail {

struct PictureBlock {
  int row_node = 0, col_node = 0;
  bool low_rank = false;
  double shade_rank = 0;  ///< what the shade measures (the rank; for H², the coupling's geometric mean)
  std::string label;      ///< drawn in the block where it fits
};

/// size: pixels along the longer side.
Image block_picture(const ClusterTree& rows, const ClusterTree& cols, const std::vector<PictureBlock>& blocks, int size);

}  // namespace aptk::detail
