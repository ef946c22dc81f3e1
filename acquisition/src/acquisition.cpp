#include "aptk/acquisition.h"

namespace aptk::acquisition {
int protocol_version() noexcept { return 1; }
}  // namespace aptk::acquisition
