#include "aptk/core/allocator.h"

#include <climits>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace aptk {

void reuse_large_allocations(std::size_t up_to_bytes) {
#if defined(__GLIBC__)
  const std::size_t cap = std::size_t(INT_MAX) / 2;  // mallopt takes an int
  int threshold = int(up_to_bytes < cap ? up_to_bytes : cap);
  // glibc before 2.35 refuses thresholds above its 32 MiB maximum: take that instead. The trim
  // threshold is set only with an accepted one (setting it alone would freeze glibc's
  // dynamic threshold at 128 KiB, slower than the default).
  if (mallopt(M_MMAP_THRESHOLD, threshold) != 1) {
    threshold = int(4 * 1024 * 1024 * sizeof(long));
    if (mallopt(M_MMAP_THRESHOLD, threshold) != 1) return;
  }
  mallopt(M_TRIM_THRESHOLD, 2 * threshold);
#else
  (void)up_to_bytes;
#endif
}

}  // namespace aptk
