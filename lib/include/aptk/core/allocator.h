// Heap reuse for large numerical buffers. glibc maps every allocation above its mmap
// threshold (at most 32 MiB) afresh and unmaps it on free, so a pass that allocates a
// 40 MiB sketch or product pays a page fault per 4 KiB each time (about 10 us apiece on a
// virtual machine: half of a randomized SVD's time on a 200000 x 500 matrix). Raising the
// threshold keeps such buffers on the heap, where the next pass reuses them.
//
// A process-wide setting, so the library never calls it: programs do (the aptk command line,
// the benchmarks). A no-op where the C library is not glibc.
#pragma once

#include <cstddef>

namespace aptk {

/// Serves allocations up to `up_to_bytes` from the heap (at most 32 MiB with glibc before
/// 2.35, which refuses more) and keeps up to twice that freed before returning it to the
/// system. Call once, early in main().
void reuse_large_allocations(std::size_t up_to_bytes = std::size_t(256) << 20);

}  // namespace aptk
