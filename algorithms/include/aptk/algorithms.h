// Umbrella header of aptk::algorithms.
#pragma once

#include "aptk/algorithms/brdf_fit.h"
#include "aptk/algorithms/clustered_pca.h"
#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/factorization_io.h"
#include "aptk/algorithms/hmatrix.h"
#include "aptk/algorithms/kmeans.h"
#include "aptk/algorithms/matching.h"
#include "aptk/algorithms/multilinear.h"
#include "aptk/algorithms/materials.h"
#include "aptk/algorithms/nmf.h"
#include "aptk/algorithms/nnls.h"
#include "aptk/algorithms/svd.h"
#include "aptk/algorithms/tucker.h"
#include "aptk/algorithms/tucker_out_of_core.h"
