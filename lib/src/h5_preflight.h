// What aptk checks about a file before handing it to HDF5, and how HDF5's own failure
// reasons are put in plain words. Internal to aptk_core.
#pragma once

#include <cstdint>
#include <string>

namespace aptk::h5::internal {

/// Checks `path` as an HDF5 file to open for reading (`for_writing` false) or writing:
/// it exists, is a readable regular file, carries the HDF5 signature, is not shorter than
/// its superblock says (a cut-off copy) and is not locked by another program. Throws
/// InputError or IoError with one plain line naming the file; returns its size in bytes.
std::uint64_t preflight(const std::string& path, bool for_writing);

/// HDF5's innermost error description in plain words: the system's reason where HDF5
/// quotes one ("No space left on device"), a lock explained, otherwise `message` itself.
std::string plain_reason(const std::string& message);

}  // namespace aptk::h5::internal
