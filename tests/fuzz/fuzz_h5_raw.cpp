// Raw bytes as an HDF5 file, through what aptk checks before HDF5 sees a file: missing,
// empty, foreign (and what it is instead), the HDF5 signature at 0, 512, 1024, ...,
// the superblock's end-of-file address against the file's size (a cut-off copy); and the
// plain-words rewriting of HDF5's error messages.
//
// HDF5's own parser is not fuzzed from raw bytes: Debian's libhdf5 1.10.8 crashes on some
// corrupt metadata (tests/fuzz/upstream/ keeps one such file; docs/robustness.md). aptk's
// readers are fuzzed on well-formed HDF5 files with hostile contents (the recipe harnesses).
#include "../../lib/src/h5_preflight.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::scratch_file("raw.h5");
  fuzz::write_bytes(path, data, size);
  fuzz::expect_success_or_aptk_error([&] { (void)h5::internal::preflight(path, /*for_writing=*/false); });
  (void)h5::internal::plain_reason(std::string(reinterpret_cast<const char*>(data), size));
  return 0;
}
