// The result readers of aptk factor and aptk materials / fit: factorizations (W, H and
// their summary), clustered PCA, Lensch materials, BRDF and SVBRDF fits.
#include "aptk/algorithms/brdf_fit_io.h"
#include "aptk/algorithms/clustered_pca_io.h"
#include "aptk/algorithms/factorization_io.h"
#include "aptk/algorithms/materials_io.h"
#include "aptk/core/h5file.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::recipe_file(data, size, "result.h5");
  fuzz::expect_success_or_aptk_error([&] {
    const h5::File f = h5::File::open(path);
    fuzz::expect_success_or_aptk_error([&] {
      const Factorization fac = read_factorization(f, "/");
      if (fac.W.rows() > 0 && fac.H.cols() > 0 && fac.W.cols() == fac.H.rows()) (void)fac.W.row(0).dot(fac.H.col(0));
    });
    fuzz::expect_success_or_aptk_error([&] { (void)read_clustered_pca(f); });
    fuzz::expect_success_or_aptk_error([&] { (void)read_lensch_materials(f); });
    fuzz::expect_success_or_aptk_error([&] { (void)read_brdf_fit(f); });
    fuzz::expect_success_or_aptk_error([&] { (void)read_svbrdf_fit(f); });
  });
  return 0;
}
