// Clustered (local) PCA, the BTF representation of Mueller, Meseth and Klein
// (2003): k-means on the texels' reflectance vectors, then a PCA of each
// cluster. A texel is stored as its cluster and `rank` coefficients; each
// cluster as its mean and `rank` basis vectors:
//   x_t ~ mean_c + coeffs_t B_c,   c = label_t
// Storage: m (labels) + m rank (coefficients) + C (rank + 1) n numbers,
// against m n for the raw data.
#pragma once

#include <vector>

#include "aptk/algorithms/kmeans.h"
#include "aptk/algorithms/svd.h"

namespace aptk {

struct ClusteredPcaOptions {
  int clusters = 8;
  int rank = 4;             ///< Per cluster (clusters smaller than rank + 1 keep what they can).
  KmeansOptions kmeans;     ///< Its `clusters` is overwritten by the field above.
  int threads = 0;
  ProgressCallback progress;

  void validate(const Eigen::MatrixXd& X) const;
  OptionValues describe() const;
};

struct ClusteredPcaResult {
  std::vector<int> labels;
  std::vector<Eigen::RowVectorXd> means;  ///< 1 x n per cluster
  std::vector<Eigen::MatrixXd> bases;     ///< r_c x n per cluster, orthonormal rows
  Eigen::MatrixXd coefficients;           ///< m x rank (zero-padded where r_c < rank)
  double relative_error = 0;              ///< ||X - X_hat|| / ||X||
  std::size_t storage = 0;                ///< numbers stored (see above)
  Summary summary;

  Eigen::MatrixXd reconstruct() const;
};

ClusteredPcaResult clustered_pca(const Eigen::MatrixXd& X, const ClusteredPcaOptions& options);

}  // namespace aptk
