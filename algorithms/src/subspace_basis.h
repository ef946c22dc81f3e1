// Orthonormal bases of growing subspaces, shared by the randomized SVDs (svd.cpp) and the tensor
// unfoldings' short-side Krylov iteration (unfolding_krylov.cpp).
#pragma once

#include "aptk/core/communicator.h"
#include "aptk/core/eigen.h"

namespace aptk::detail {

/// An orthonormal basis of the part of Y (rows distributed) orthogonal to the orthonormal
/// columns of K, without the directions whose norm outside span(K) is below `floor` (round-off:
/// a block the space already holds adds nothing): two rounds of block Gram-Schmidt, each with an
/// SVQB basis (Stathopoulos and Wu 2002: Y V Lambda^-1/2 from the eigenpairs of Y^T Y), the
/// first dropping the small directions, the second restoring orthogonality. May have fewer
/// columns than Y, or none.
Eigen::MatrixXd deflated_complement(const Eigen::Ref<const Eigen::MatrixXd>& K, Eigen::MatrixXd Y, double floor,
                                    const Communicator& comm);

}  // namespace aptk::detail
