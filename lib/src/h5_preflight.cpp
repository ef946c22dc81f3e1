#include "h5_preflight.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "aptk/core/error.h"

namespace aptk::h5::internal {
namespace {

using aptk::detail::concat;

/// A file descriptor closed on every way out (closing also drops our test lock).
struct Descriptor {
  int fd = -1;
  ~Descriptor() {
    if (fd >= 0) ::close(fd);
  }
};

constexpr std::array<unsigned char, 8> kSignature = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};

std::uint64_t little_endian(const unsigned char* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

/// The superblock's offset, or -1: HDF5 looks at 0, 512, 1024, 2048, ... (a user block
/// may precede it).
std::int64_t find_signature(int fd, std::uint64_t size) {
  unsigned char b[8];
  for (std::uint64_t at = 0; at + 8 <= size; at = at == 0 ? 512 : at * 2) {
    if (::pread(fd, b, 8, off_t(at)) != 8) return -1;
    if (std::memcmp(b, kSignature.data(), 8) == 0) return std::int64_t(at);
  }
  return -1;
}

/// What a file that is not HDF5 probably is, for the message.
std::string looks_like(int fd) {
  unsigned char b[8] = {0};
  const ssize_t n = ::pread(fd, b, 8, 0);
  if (n >= 8 && std::memcmp(b, "\x89PNG\r\n\x1a\n", 8) == 0) return " (it is a PNG image)";
  if (n >= 2 && b[0] == 'P' && (b[1] == 'f' || b[1] == 'F')) return " (it is a PFM image)";
  if (n >= 4 && little_endian(b, 4) == 20000630) return " (it is an OpenEXR image)";
  if (n >= 4 && std::memcmp(b, "CDF", 3) == 0) return " (it is a netCDF-3 file)";
  return "";
}

/// HDF5's environment switch for file locking (HDF5 1.10.7 and later read it).
bool locking_disabled() {
  const char* v = std::getenv("HDF5_USE_FILE_LOCKING");
  return v && (std::strcmp(v, "FALSE") == 0 || std::strcmp(v, "BEST_EFFORT") == 0);
}

const char* const kLockAdvice =
    "wait for it to finish; if no program has it open, the file system keeps stale locks: set "
    "HDF5_USE_FILE_LOCKING=FALSE";

}  // namespace

std::uint64_t preflight(const std::string& path, bool for_writing) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR) {
      // FILE.h5:/dataset where a whole file is read: say which part is wrong.
      const auto colon = path.rfind(':');
      struct stat whole {};
      if (colon != std::string::npos && colon > 0 && ::stat(path.substr(0, colon).c_str(), &whole) == 0)
        throw InputError(concat("file '", path, "' does not exist; '", path.substr(0, colon),
                                "' does, but this reads a whole file, not FILE.h5:/dataset"));
      throw InputError(concat("file '", path, "' does not exist"));
    }
    throw IoError(concat("file '", path, "' cannot be examined: ", std::strerror(errno)));
  }
  if (S_ISDIR(st.st_mode)) throw InputError(concat("file '", path, "' is a directory, expected an HDF5 file"));
  if (!S_ISREG(st.st_mode)) throw InputError(concat("file '", path, "' is not a regular file, expected an HDF5 file"));
  const auto size = std::uint64_t(st.st_size);
  if (size == 0) throw InputError(concat("file '", path, "' is empty, expected an HDF5 file"));
  Descriptor d;
  d.fd = ::open(path.c_str(), for_writing ? O_RDWR : O_RDONLY);
  if (d.fd < 0) {
    if (errno == EACCES || errno == EPERM)
      throw IoError(concat("file '", path, "' cannot be ", for_writing ? "written" : "read", ": permission denied"));
    throw IoError(concat("file '", path, "' cannot be opened: ", std::strerror(errno)));
  }
  const std::int64_t at = find_signature(d.fd, size);
  if (at < 0) throw InputError(concat("file '", path, "' is not an HDF5 file", looks_like(d.fd)));
  // The superblock records where the file ends; a shorter file was cut off.
  unsigned char sb[64] = {0};
  const ssize_t got = ::pread(d.fd, sb, sizeof sb, off_t(at));
  const int version = got > 8 ? sb[8] : -1;
  int offset_bytes = 0;
  std::size_t eof_at = 0;
  if (version == 0 || version == 1) {
    offset_bytes = sb[13];
    eof_at = std::size_t(24 + (version == 1 ? 4 : 0) + 2 * offset_bytes);
  } else if (version == 2 || version == 3) {
    offset_bytes = sb[9];
    eof_at = std::size_t(12 + 2 * offset_bytes);
  }
  if (version >= 0 && version <= 3) {
    if (offset_bytes != 2 && offset_bytes != 4 && offset_bytes != 8)
      throw InputError(concat("file '", path, "' is corrupt: its HDF5 header gives ", offset_bytes,
                              "-byte addresses (2, 4 or 8 expected)"));
    if (got < 0 || eof_at + std::size_t(offset_bytes) > std::size_t(got))
      throw InputError(concat("file '", path, "' is cut off inside its HDF5 header (", size, " bytes)"));
    const std::uint64_t stored_eof = little_endian(sb + eof_at, offset_bytes);
    const bool undefined = offset_bytes == 8 ? stored_eof == ~std::uint64_t(0)
                                             : stored_eof == (std::uint64_t(1) << (8 * offset_bytes)) - 1;
    if (!undefined && size < stored_eof)
      throw InputError(concat("file '", path, "' is cut off: it has ", size, " bytes where its HDF5 header says ",
                              stored_eof, " (an interrupted copy or download?)"));
  }
  if (!locking_disabled() && ::flock(d.fd, (for_writing ? LOCK_EX : LOCK_SH) | LOCK_NB) != 0 && errno == EWOULDBLOCK)
    throw IoError(concat("file '", path, "' is locked by another program that has it open for ",
                         for_writing ? "reading or writing" : "writing", "; ", kLockAdvice));
  return size;
}

std::string plain_reason(const std::string& message) {
  if (message.find("unable to lock file") != std::string::npos)
    return concat("the file is locked by another program; ", kLockAdvice);
  if (message.find("truncated file") != std::string::npos) return "the file is cut off (shorter than its header says)";
  // HDF5's low-level I/O failures quote the system's reason: "..., error message = 'No space left on device', ...".
  const std::string quoted = "error message = '";
  if (const auto at = message.find(quoted); at != std::string::npos) {
    const auto end = message.find('\'', at + quoted.size());
    if (end != std::string::npos) return message.substr(at + quoted.size(), end - at - quoted.size());
  }
  if (const auto at = message.find("errno = "); at != std::string::npos) {
    const int e = std::atoi(message.c_str() + at + 8);
    if (e > 0) return std::strerror(e);
  }
  return message;
}

}  // namespace aptk::h5::internal
