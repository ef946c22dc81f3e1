// Write-to-temporary-then-rename, so an interrupted run never leaves a
// half-written output file at the final path.
#pragma once

#include <filesystem>
#include <functional>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

namespace aptk {

class AtomicOutput {
 public:
  /// Checks that the destination folder exists and is writable (InputError
  /// naming it otherwise) and picks a temporary name beside the destination. A
  /// destination that is itself another AtomicOutput's temporary is written directly:
  /// that one renames it.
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
  /// The file a user knows `path` as: the final destination when `path` is a live
  /// temporary (for messages), else `path` itself.
  static std::string name_for_messages(const std::filesystem::path& path);

 private:
  std::filesystem::path destination_;
  std::filesystem::path temporary_;
  bool committed_ = false;
  bool nested_ = false;  ///< destination_ is an outer AtomicOutput's temporary
};

/// Writes `path` through a temporary: `body` fills the (binary) stream, which is then closed
/// and checked (a full disk shows at the last flush) before the rename. IoError names `path`.
void write_file_atomically(const std::filesystem::path& path, const std::function<void(std::ostream&)>& body);

/// Throws InputError if `path` cannot be created as an output file (missing
/// folder, no permission, is a directory). Used to fail before long work.
void check_writable_output(const std::filesystem::path& path);
/// The same, and InputError when `path` names one of the `inputs` (files or FILE:/dataset
/// specs), whatever the spelling (links, ./, ..): an input is never replaced by a result.
void check_writable_output(const std::filesystem::path& path, const std::vector<std::string>& inputs);

/// Outputs that appear together or not at all: a result file and the pictures beside it.
/// Each is written to its own temporary; commit() renames them into place (the first added
/// last, so a result is never there without its siblings); destroyed uncommitted, it
/// leaves nothing. The inputs given are refused as outputs.
class OutputSet {
 public:
  explicit OutputSet(std::vector<std::string> inputs = {});
  /// Checks `path` (check_writable_output, distinct from the inputs and from the outputs
  /// added before) and returns the temporary to write it to.
  std::string add(const std::filesystem::path& path);
  void commit();
  /// The final paths, in the order added.
  std::vector<std::string> paths() const;

 private:
  std::vector<std::string> inputs_;
  std::vector<std::unique_ptr<AtomicOutput>> outputs_;
};

}  // namespace aptk
