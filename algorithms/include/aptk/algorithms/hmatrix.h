// H-matrices: cluster trees, low-rank blocks (ACA, ACA+, SVD, randomized), products, files,
// truncated sums and products, H-LU and H-Cholesky;
// H²-matrices (nested bases) from them.
#pragma once

#include "aptk/algorithms/hmatrix/cluster_tree.h"
#include "aptk/algorithms/hmatrix/h2matrix.h"
#include "aptk/algorithms/hmatrix/h2matrix_io.h"
#include "aptk/algorithms/hmatrix/hmatrix.h"
#include "aptk/algorithms/hmatrix/hmatrix_arithmetic.h"
#include "aptk/algorithms/hmatrix/hmatrix_io.h"
#include "aptk/algorithms/hmatrix/hmatrix_lu.h"
#include "aptk/algorithms/hmatrix/hmatrix_solve.h"
#include "aptk/algorithms/hmatrix/kernels.h"
#include "aptk/algorithms/hmatrix/low_rank.h"
