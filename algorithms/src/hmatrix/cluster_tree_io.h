// Cluster trees on disk, shared by the H- and H²-matrix files (docs/file-format.md):
//   G/nodes (N x 5 int64: begin, end, left, right, level), G/lo and G/hi (N x d boxes), G/perm.
#pragma once

#include <string>

#include "aptk/algorithms/hmatrix/cluster_tree.h"
#include "aptk/core/h5file.h"

namespace aptk::detail {

void write_cluster_tree(h5::File& f, const std::string& group, const ClusterTree& tree);
/// Validates every index and box: a corrupt tree gives InputError naming the file and group.
ClusterTree read_cluster_tree(const h5::File& f, const std::string& group);

}  // namespace aptk::detail
