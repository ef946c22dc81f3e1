// Tucker models and results (aptk tensor, aptk reconstruct): core, factors, axes, summary;
// a read model is then evaluated at one entry, as a slice reconstruction would.
#include <algorithm>

#include "aptk/algorithms/tucker.h"
#include "aptk/core/h5file.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::recipe_file(data, size, "tucker.h5");
  fuzz::expect_success_or_aptk_error([&] {
    const h5::File f = h5::File::open(path);
    fuzz::expect_success_or_aptk_error([&] {
      const TuckerModel m = read_tucker(f);
      (void)m.storage();
      const Shape shape = m.shape();
      if (m.order() == 0 || std::find(shape.begin(), shape.end(), 0) != shape.end()) return;
      (void)m.entry(std::vector<std::size_t>(m.order(), 0));
      (void)m.reconstruct_slice(std::vector<long>(m.order(), 0));  // every mode fixed: one value
    });
    fuzz::expect_success_or_aptk_error([&] { (void)read_tucker_result(f); });
  });
  return 0;
}
