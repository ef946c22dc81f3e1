// Tabulated BRDFs (aptk brdf convert/resample): MERL .binary files (the header's
// dimensions against the bytes that follow) and tables in HDF5; a table that reads is
// evaluated once.
#include "aptk/core/brdf_table.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  // The first byte's low bit picks the form: a MERL .binary, or a recipe of a table in HDF5.
  const bool binary = !(data[0] & 1);
  const std::string path = fuzz::scratch_file(binary ? "brdf.binary" : "brdf.h5");
  if (binary)
    fuzz::write_bytes(path, data + 1, size - 1);
  else
    fuzz::write_h5_recipe(data + 1, size - 1, path);
  fuzz::expect_success_or_aptk_error([&] {
    const BrdfTable table = binary ? read_merl(path) : read_brdf_table(path);
    (void)table.eval(Eigen::Vector3d(0.3, 0.2, 0.9).normalized(), Eigen::Vector3d(0, 0, 1));
  });
  return 0;
}
