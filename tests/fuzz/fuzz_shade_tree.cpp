// Inverse shade trees (aptk tree render/edit): shape, weights, the K x J terms and their
// curves; a tree that reads is evaluated at a texel and a basis BRDF is looked at.
#include "aptk/algorithms/shade_tree.h"
#include "aptk/core/h5file.h"
#include "harness.h"

using namespace aptk;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fuzz::recipe_file(data, size, "tree.h5");
  fuzz::expect_success_or_aptk_error([&] {
    const ShadeTree tree = read_shade_tree(h5::File::open(path));
    const Eigen::Vector3d wi = Eigen::Vector3d(0.3, 0.2, 0.9).normalized(), wo(0, 0, 1);
    if (tree.weights.rows() > 0) (void)tree.eval(0, wi, wo);
    for (int k = 0; k < int(tree.basis.size()); ++k) (void)tree.eval_basis(k, wi, wo);
    if (tree.weights.rows() <= 4096) (void)tree.render(wi, wo);
  });
  return 0;
}
