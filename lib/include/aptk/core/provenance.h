// Provenance attributes carried by every result file: what made it, from
// what, with which options, when.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace aptk {
namespace h5 {
class File;
}

struct Provenance {
  std::string tool_version;        ///< aptk's version.
  std::string command;             ///< The command line or library call that produced the result.
  std::string created_utc;         ///< ISO 8601 time of creation.
  std::vector<std::string> inputs; ///< Input files.
  std::vector<std::string> input_hashes;  ///< XXH64 of each input file's bytes, hex.
};

/// Fills version and time, and hashes the inputs.
Provenance make_provenance(std::string command, const std::vector<std::string>& inputs = {});
/// Incremental XXH64 (seed 0): the hash aptk uses for inputs and journals.
class Xxh64 {
 public:
  Xxh64();
  ~Xxh64();
  Xxh64(const Xxh64&) = delete;
  Xxh64& operator=(const Xxh64&) = delete;
  void update(const void* data, std::size_t bytes);
  /// The digest so far as 16 hex digits.
  std::string hex() const;

 private:
  void* state_;
};

/// XXH64 (seed 0) of a file's contents as 16 hex digits; throws InputError if unreadable.
std::string file_xxh64(const std::string& path);
std::string utc_timestamp();
/// Writes the fields as attributes "aptk_version", "command", "created_utc",
/// "inputs", "input_xxh64" on `object`.
void write_provenance(h5::File& file, std::string_view object, const Provenance& p);

}  // namespace aptk
