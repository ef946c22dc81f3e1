#include "aptk/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>

#include "aptk/core/error.h"

namespace aptk {
namespace fs = std::filesystem;

void check_writable_output(const fs::path& path) {
  std::error_code ec;
  if (path.empty()) throw InputError("output path is empty");
  if (fs::is_directory(path, ec))
    throw InputError(detail::concat("output '", path.string(), "' is a directory, expected a file name"));
  fs::path dir = path.parent_path();
  if (dir.empty()) dir = ".";
  if (!fs::is_directory(dir, ec))
    throw InputError(detail::concat("cannot write output '", path.string(), "': folder '", dir.string(),
                                    "' does not exist"));
  if (::access(dir.c_str(), W_OK) != 0)
    throw InputError(detail::concat("cannot write output '", path.string(), "': folder '", dir.string(),
                                    "' is not writable"));
  if (fs::exists(path, ec) && ::access(path.c_str(), W_OK) != 0)
    throw InputError(detail::concat("cannot write output '", path.string(), "': the file exists and is read-only"));
}

AtomicOutput::AtomicOutput(fs::path destination) : destination_(std::move(destination)) {
  check_writable_output(destination_);
  static std::atomic<unsigned> counter{0};
  fs::path name = destination_.filename();
  name += ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
  temporary_ = destination_.parent_path() / ("." + name.string());
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temporary_, ec);
  }
}

void AtomicOutput::commit() {
  std::error_code ec;
  fs::rename(temporary_, destination_, ec);
  if (ec)
    throw IoError(detail::concat("cannot move finished output into place at '", destination_.string(),
                                 "': ", ec.message()));
  committed_ = true;
}

}  // namespace aptk
