#include "aptk/datasets/transport_scene.h"

#include <cmath>
#include <vector>

#include "aptk/core/error.h"

namespace aptk::datasets {

using detail::concat;
using Eigen::Index;

void TransportSceneOptions::validate() const {
  for (int v : {projector_width, projector_height, camera_width, camera_height})
    if (v < 8 || v > 2048) throw InputError(concat("transport scene: sizes must be in 8..2048, got ", v));
  if (!(blur > 0 && blur <= 4)) throw InputError(concat("transport scene: blur = ", blur, ", must be in (0, 4]"));
  if (channels != 1 && channels != 3)
    throw InputError(concat("transport scene: channels = ", channels, ", must be 1 or 3"));
}

TransportScene parse_transport_scene(const std::string& name) {
  if (name == "direct") return TransportScene::Direct;
  if (name == "refractive") return TransportScene::Refractive;
  throw InputError("scene '" + name + "' is unknown; expected direct or refractive");
}

Eigen::SparseMatrix<double> make_transport_scene(const TransportSceneOptions& o) {
  o.validate();
  const int pw = o.projector_width, ph = o.projector_height, cw = o.camera_width, chh = o.camera_height;
  std::vector<Eigen::Triplet<double>> t;
  const int radius = int(std::ceil(2.5 * o.blur));
  for (int y = 0; y < chh; ++y)
    for (int x = 0; x < cw; ++x) {
      const double u = (x + 0.5) / cw, v = (y + 0.5) / chh;  // camera coordinates in [0, 1]
      // Shadow of a disk occluder: no projector light reaches these points.
      if ((u - 0.3) * (u - 0.3) + (v - 0.35) * (v - 0.35) < 0.012) continue;
      // The plane seen through a mild perspective: projector coordinates of the surface point.
      double px = (0.05 + 0.9 * u + 0.04 * u * v) * pw, py = (0.08 + 0.85 * v + 0.03 * u * u) * ph;
      const bool light_square = ((x / 4) + (y / 4)) % 2;
      double albedo = 0.35 + 0.25 * light_square + 0.1 * std::sin(9 * u) * std::cos(7 * v);
      Eigen::Array3d tint = light_square ? Eigen::Array3d(1.0, 0.8, 0.55) : Eigen::Array3d(0.6, 0.85, 1.0);
      const double cosine = 0.8 + 0.15 * v;
      // A nearer strip (occlusion boundary): it sees the projector shifted.
      if (v > 0.62 && v < 0.72) {
        px += 0.12 * pw;
        albedo = 0.8;
        tint = {0.35, 1.0, 0.45};
      }
      // Refractive region: a displaced, folded map.
      if (o.scene == TransportScene::Refractive && u > 0.55 && u < 0.9 && v > 0.15 && v < 0.5) {
        const double s = (u - 0.55) / 0.35, r = (v - 0.15) / 0.35;
        px = (0.6 + 0.3 * std::sin(3.1 * r + 1.3 * s)) * pw;
        py = (0.2 + 0.3 * std::fabs(std::cos(2.3 * s - r))) * ph;
        albedo = 0.9;
        tint = {0.8, 0.9, 1.0};
      }
      if (px < 0 || py < 0 || px >= pw || py >= ph) continue;
      const Index cam = Index(y) * cw + x;
      const int cx = int(px), cy = int(py);
      std::vector<std::pair<Index, double>> w;
      double total = 0;
      for (int dy = -radius; dy <= radius; ++dy)
        for (int dx = -radius; dx <= radius; ++dx) {
          const int qx = cx + dx, qy = cy + dy;
          if (qx < 0 || qy < 0 || qx >= pw || qy >= ph) continue;
          const double d2 = (qx + 0.5 - px) * (qx + 0.5 - px) + (qy + 0.5 - py) * (qy + 0.5 - py);
          const double g = std::exp(-d2 / (2 * o.blur * o.blur));
          if (g < 1e-3) continue;
          w.emplace_back(Index(qy) * pw + qx, g);
          total += g;
        }
      const Index plane = Index(cw) * chh;
      for (int c = 0; c < o.channels; ++c)
        for (auto [j, g] : w)
          t.emplace_back(c * plane + cam, j, (o.channels == 1 ? 1.0 : tint(c)) * albedo * cosine * g / total);
    }
  Eigen::SparseMatrix<double> T(Index(cw) * chh * o.channels, Index(pw) * ph);
  T.setFromTriplets(t.begin(), t.end());
  return T;
}

}  // namespace aptk::datasets
