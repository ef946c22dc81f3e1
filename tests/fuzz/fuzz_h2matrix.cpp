// H²-matrix files (aptk hmatrix h2/info/apply): cluster trees, the bases' ranks, leaf bases and
// transfers, block kinds and their data; an H²-matrix that reads is multiplied both ways.
#include "aptk/algorithms/hmatrix/h2matrix_io.h"
#include "aptk/core/h5file.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::recipe_file(data, size, "h2matrix.h5");
  fuzz::expect_success_or_aptk_error([&] {
    const H2Matrix A = read_h2matrix(h5::File::open(path));
    Eigen::MatrixXd y;
    A.apply(Eigen::MatrixXd::Ones(A.cols(), 2), y);
    A.apply_transpose(Eigen::MatrixXd::Ones(A.rows(), 1), y);
  });
  return 0;
}
