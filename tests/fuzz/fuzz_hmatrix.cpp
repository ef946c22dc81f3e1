// H-matrix files (aptk hmatrix build/info/apply): cluster trees, block kinds, ranks and
// their data; an H-matrix that reads is multiplied both ways.
#include "aptk/algorithms/hmatrix/hmatrix_io.h"
#include "aptk/core/h5file.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::recipe_file(data, size, "hmatrix.h5");
  fuzz::expect_success_or_aptk_error([&] {
    const HMatrix H = read_hmatrix(h5::File::open(path));
    Eigen::MatrixXd y;
    H.apply(Eigen::MatrixXd::Ones(H.cols(), 2), y);
    H.apply_transpose(Eigen::MatrixXd::Ones(H.rows(), 1), y);
  });
  return 0;
}
