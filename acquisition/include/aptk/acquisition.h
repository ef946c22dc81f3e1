// Umbrella header of aptk::acquisition (devices, planners and transports
// arrive with the acquisition issues).
#pragma once

#include "aptk/core.h"

namespace aptk::acquisition {
/// Version of the device protocol documented in docs/devices.md.
int protocol_version() noexcept;
}  // namespace aptk::acquisition
