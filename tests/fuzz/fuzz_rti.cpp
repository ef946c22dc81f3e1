// Reflectance transformation images and fall-off tables: PTM 1.2 (.ptm), HSH (.rti), aptk's
// RTI.h5 and radial-profile tables. A file that reads is rendered under one light (and a
// table's profile validated).
#include "aptk/algorithms/dipole_fit_io.h"
#include "aptk/algorithms/rti_io.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  // The first byte picks the form.
  const int form = data[0] % 4;
  const char* names[] = {"in.ptm", "in.rti", "in.h5", "profile.txt"};
  const std::string path = fuzz::scratch_file(names[form]);
  if (form == 2)
    fuzz::write_h5_recipe(data + 1, size - 1, path);
  else
    fuzz::write_bytes(path, data + 1, size - 1);
  fuzz::expect_success_or_aptk_error([&] {
    if (form == 3) {
      read_radial_profile(path).validate();
      return;
    }
    const Rti rti = load_rti(path);
    (void)rti.render(Eigen::Vector3d(0.3, 0.2, 0.9));
  });
  return 0;
}
