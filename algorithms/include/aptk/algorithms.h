// Umbrella header of aptk::algorithms.
#pragma once

#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/factorization_io.h"
#include "aptk/algorithms/kmeans.h"
#include "aptk/algorithms/nmf.h"
#include "aptk/algorithms/svd.h"
