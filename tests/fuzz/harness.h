// What every harness shares: a scratch file per process and the rule that a reader given
// hostile bytes either succeeds or throws one of aptk's errors. Anything else (another
// exception such as std::bad_alloc or std::length_error, a crash, a sanitizer report, a
// hang) is a finding: libFuzzer stops and keeps the input.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <typeinfo>

#include "aptk/core/error.h"
#include "h5_recipe.h"

namespace aptk::fuzz {

/// A path for scratch files of this process, in memory (/dev/shm) when possible.
inline std::filesystem::path scratch_dir() {
  // Never destroyed, so that the exit handler that removes the folder can still name it.
  static const std::filesystem::path* const dir = [] {
    const std::filesystem::path base = std::filesystem::exists("/dev/shm") ? "/dev/shm" : std::filesystem::temp_directory_path();
    auto* d = new std::filesystem::path(base / ("aptk-fuzz-" + std::to_string(getpid())));
    std::filesystem::create_directories(*d);
    std::atexit([] { std::error_code ec; std::filesystem::remove_all(scratch_dir(), ec); });
    return d;
  }();
  return *dir;
}

inline std::string scratch_file(const std::string& name) { return (scratch_dir() / name).string(); }

inline void write_bytes(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), std::streamsize(size));
}

/// The HDF5 file the fuzzer's bytes describe (h5_recipe.h), written to the scratch file `name`.
inline std::string recipe_file(const std::uint8_t* data, std::size_t size, const std::string& name) {
  const std::string path = scratch_file(name);
  write_h5_recipe(data, size, path);
  return path;
}

/// Runs `body`; aptk's own errors are the expected answer to bad bytes.
template <typename Body>
void expect_success_or_aptk_error(Body&& body) {
  try {
    body();
  } catch (const aptk::Error&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "finding: %s escaped a reader: %s\n", typeid(e).name(), e.what());
    std::abort();
  }
}

}  // namespace aptk::fuzz
