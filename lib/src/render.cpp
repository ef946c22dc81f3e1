#include "aptk/core/render.h"

#include <cmath>
#include <numbers>

#include "aptk/core/error.h"
#include "aptk/core/frame.h"

namespace aptk {

Image render_sphere(const Brdf& brdf, const SphereOptions& o) {
  if (o.size < 4 || o.size > 8192) throw InputError(detail::concat("sphere size ", o.size, ", expected 4..8192"));
  if (!(o.light.norm() > 0) || !(o.view.norm() > 0)) throw InputError("sphere: light and view directions must be nonzero");
  const Eigen::Vector3d L = o.light.normalized(), V = o.view.normalized();
  // Orthographic camera looking along -V; image axes from a frame around V.
  const Frame cam = Frame::from_normal(V);
  Image img(o.size, o.size, 3, o.background);
#pragma omp parallel for schedule(dynamic, 8)
  for (int y = 0; y < o.size; ++y)
    for (int x = 0; x < o.size; ++x) {
      const double u = (x + 0.5) / o.size * 2 - 1, v = 1 - (y + 0.5) / o.size * 2;
      const double r2 = u * u + v * v;
      if (r2 >= 1) continue;
      const Eigen::Vector3d n = u * cam.t + v * cam.b + std::sqrt(1 - r2) * cam.n;
      const Frame f = Frame::from_normal(n);
      const Eigen::Vector3d wi = f.to_local(L), wo = f.to_local(V);
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      if (wi.z() > 0 && wo.z() > 0) c = brdf.eval(wi, wo) * (wi.z() * std::numbers::pi * o.exposure);
      for (int k = 0; k < 3; ++k) img.at(x, y, k) = float(c[k]);
    }
  return img;
}

}  // namespace aptk
