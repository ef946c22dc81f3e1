// Reflectance sharing's files (aptk share, aptk rbf): RBF interpolators, shape geometry
// and images, and a shared reflectance model; what reads is evaluated once.
#include "aptk/algorithms/rbf_io.h"
#include "aptk/algorithms/reflectance_sharing_io.h"
#include "aptk/core/h5file.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::recipe_file(data, size, "sharing.h5");
  fuzz::expect_success_or_aptk_error([&] {
    const h5::File f = h5::File::open(path);
    fuzz::expect_success_or_aptk_error([&] {
      const RbfInterpolator rbf = read_rbf(f);
      if (rbf.centers().rows() > 0) (void)rbf(rbf.centers().topRows(1));
    });
    fuzz::expect_success_or_aptk_error([&] {
      const ShapeGeometry g = read_shape_geometry(f);
      fuzz::expect_success_or_aptk_error([&] { read_shape_images(f).validate(g); });
    });
    fuzz::expect_success_or_aptk_error([&] {
      const SharedReflectance s = read_shared_reflectance(f);
      const Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.2, 0.9).normalized(), view(0, 0, 1);
      if (s.geometry.pixels() > 0) (void)s.eval(0, light, view);
    });
  });
  return 0;
}
