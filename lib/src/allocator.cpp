#include "aptk/core/allocator.h"

#include <climits>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace aptk {

void reuse_large_allocations(std::size_t up_to_bytes) {
#if defined(__GLIBC__)
  const std::size_t cap = std::size_t(INT_MAX) / 2;  // mallopt takes an int
  const int threshold = int(up_to_bytes < cap ? up_to_bytes : cap);
  mallopt(M_MMAP_THRESHOLD, threshold);
  mallopt(M_TRIM_THRESHOLD, 2 * threshold);
#else
  (void)up_to_bytes;
#endif
}

}  // namespace aptk
