// Write-to-temporary-then-rename, so an interrupted run never leaves a
// half-written output file at the final path.
#pragma once

#include <filesystem>
#include <string>

namespace aptk {

class AtomicOutput {
 public:
  /// Checks that the destination folder exists and is writable (InputError
  /// naming it otherwise) and picks a temporary name beside the destination.
  explicit AtomicOutput(std::filesystem::path destination);
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;
  /// Removes the temporary unless commit() succeeded.
  ~AtomicOutput();

  /// Where to write now.
  const std::filesystem::path& temporary() const { return temporary_; }
  std::string temporary_string() const { return temporary_.string(); }
  const std::filesystem::path& destination() const { return destination_; }
  /// Atomically renames the temporary onto the destination.
  void commit();

 private:
  std::filesystem::path destination_;
  std::filesystem::path temporary_;
  bool committed_ = false;
};

/// Throws InputError if `path` cannot be created as an output file (missing
/// folder, no permission, is a directory). Used to fail before long work.
void check_writable_output(const std::filesystem::path& path);

}  // namespace aptk
