// Bounds that a file's header must respect before aptk allocates what it claims: a
// hostile or damaged header (a dataset or image that claims 10^12 values) is refused
// with a plain message instead of exhausting memory.
#pragma once

#include <unistd.h>

#include <cstdint>

namespace aptk::internal {

/// The most a compressed file's data expands: deflate (HDF5, PNG, EXR's ZIP) peaks near
/// 1032:1; other codecs aptk meets compress less.
inline constexpr double kMaxCompressionRatio = 1100.0;

/// This machine's physical memory in bytes, or 0 when the system does not say.
inline double physical_memory_bytes() noexcept {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  return pages > 0 && page > 0 ? double(pages) * double(page) : 0.0;
}

/// Whether `bytes` of decoded data can come from a file of `file_bytes` (compressed or not).
inline bool file_can_hold(double bytes, double file_bytes, bool compressed) noexcept {
  return bytes <= file_bytes * (compressed ? kMaxCompressionRatio : 1.0) + 4096.0;
}

}  // namespace aptk::internal
