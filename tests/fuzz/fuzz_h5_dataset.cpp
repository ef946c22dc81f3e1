// The HDF5 dataset reader (aptk::h5::File) and the dataset-spec loader on files whose
// names, types, shapes, layouts and attributes are the fuzzer's.
#include "aptk/core/data_matrix.h"
#include "aptk/core/h5file.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::recipe_file(data, size, "dataset.h5");
  fuzz::expect_success_or_aptk_error([&] {
    const h5::File f = h5::File::open(path);
    for (const h5::ObjectInfo& o : f.list()) {
      for (const h5::AttributeInfo& a : o.attributes) {
        fuzz::expect_success_or_aptk_error([&] { (void)f.string_attribute(o.path, a.name); });
        fuzz::expect_success_or_aptk_error([&] { (void)f.number_attribute(o.path, a.name); });
        fuzz::expect_success_or_aptk_error([&] { (void)f.numbers_attribute(o.path, a.name); });
      }
      if (o.is_group) continue;
      if (o.type == "string") {
        fuzz::expect_success_or_aptk_error([&] { (void)f.read_strings(o.path); });
        continue;
      }
      fuzz::expect_success_or_aptk_error([&] { (void)f.read<double>(o.path); });
      fuzz::expect_success_or_aptk_error([&] { (void)f.read<float>(o.path); });
      fuzz::expect_success_or_aptk_error([&] { (void)f.read<std::int64_t>(o.path); });
      fuzz::expect_success_or_aptk_error([&] { (void)f.read_matrix(o.path); });
      fuzz::expect_success_or_aptk_error([&] { (void)f.read_vector(o.path); });
      fuzz::expect_success_or_aptk_error([&] { (void)f.read_rows<double>(o.path, 1, 2); });
      fuzz::expect_success_or_aptk_error([&] { (void)f.read_slab<float>(o.path, o.shape.size() ? o.shape.size() - 1 : 0, 0, 1); });
      fuzz::expect_success_or_aptk_error([&] { (void)load_data_matrix(path + ":" + o.path); });
    }
  });
  return 0;
}
