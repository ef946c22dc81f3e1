// Umbrella header of aptk::datasets.
#pragma once

#include "aptk/datasets/svbrdf.h"
#include "aptk/datasets/tensor.h"
