// Umbrella header of aptk::acquisition: the device interface, the simulated rig,
// pattern generators and decoders, and the use of a measured transport.
#pragma once

#include "aptk/acquisition/acquire_transport.h"
#include "aptk/acquisition/auto_exposure.h"
#include "aptk/acquisition/compensation.h"
#include "aptk/acquisition/device.h"
#include "aptk/acquisition/dual_photography.h"
#include "aptk/acquisition/folder_device.h"
#include "aptk/acquisition/frame_pipeline.h"
#include "aptk/acquisition/interreflections.h"
#include "aptk/acquisition/patterns.h"
#include "aptk/acquisition/planner.h"
#include "aptk/acquisition/simulated_rig.h"
#include "aptk/acquisition/symmetric_photography.h"
#include "aptk/acquisition/journal.h"
#include "aptk/acquisition/transport.h"
#include "aptk/acquisition/transport_io.h"
