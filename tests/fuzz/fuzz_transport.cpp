// Transports as aptk relight, aptk dual and the simulated rig read them (CSR, dense or
// H-matrix, with views and the coaxial flag); a transport that reads is then used: one
// relighting and one dual image, which must stay inside the matrix.
#include "aptk/acquisition/transport_io.h"
#include "aptk/core/h5file.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::recipe_file(data, size, "transport.h5");
  fuzz::expect_success_or_aptk_error([&] {
    const acquisition::TransportFile t = acquisition::read_simulation_source(path);
    t.validate(path);
    (void)t.relight(Eigen::VectorXd::Ones(t.cols()));
    (void)t.dual(Eigen::VectorXd::Ones(t.rows()));
  });
  return 0;
}
