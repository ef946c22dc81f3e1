// Umbrella header of aptk::core.
#pragma once

#include "aptk/core/atomic_file.h"
#include "aptk/core/brdf.h"
#include "aptk/core/brdf_model.h"
#include "aptk/core/error.h"
#include "aptk/core/frame.h"
#include "aptk/core/h5file.h"
#include "aptk/core/half_difference.h"
#include "aptk/core/image.h"
#include "aptk/core/plot.h"
#include "aptk/core/progress.h"
#include "aptk/core/provenance.h"
#include "aptk/core/rng.h"
#include "aptk/core/status.h"
#include "aptk/core/tensor.h"
#include "aptk/core/version.h"
