// Umbrella header of aptk::datasets.
#pragma once

#include "aptk/datasets/known_shape.h"
#include "aptk/datasets/svbrdf.h"
#include "aptk/datasets/symmetric_scene.h"
#include "aptk/datasets/tensor.h"
#include "aptk/datasets/transport_scene.h"
