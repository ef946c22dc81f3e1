#include "block_picture.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/plot.h"

namespace aptk::detail {

using Eigen::Index;

Image block_picture(const ClusterTree& rows_, const ClusterTree& cols_, const std::vector<PictureBlock>& blocks, int size) {
  const Index m = rows_.size(), n = cols_.size();
  const double scale = double(size) / double(std::max<Index>(1, std::max(m, n)));
  const int W = std::max(1, int(std::lround(double(n) * scale))), H = std::max(1, int(std::lround(double(m) * scale)));
  Image img(W, H, 3, 1.0f);
  double kmax = 1;
  for (const PictureBlock& b : blocks) kmax = std::max(kmax, b.shade_rank);
  auto px = [&](Index v) { return int(std::lround(double(v) * scale)); };
  for (const PictureBlock& b : blocks) {
    const ClusterNode& r = rows_.node(b.row_node);
    const ClusterNode& c = cols_.node(b.col_node);
    const int x0 = px(c.begin), x1 = std::max(x0 + 1, px(c.end)), y0 = px(r.begin), y1 = std::max(y0 + 1, px(r.end));
    Color fill;
    if (b.low_rank) {  // white (rank 0) to dark green (the largest rank)
      const float t = 0.15f + 0.85f * float(b.shade_rank / kmax);
      fill = {1.0f - 0.85f * t, 1.0f - 0.45f * t, 1.0f - 0.80f * t};
    } else {
      fill = {0.85f, 0.18f, 0.15f};
    }
    for (int y = y0; y < std::min(y1, H); ++y)
      for (int x = x0; x < std::min(x1, W); ++x) {
        const bool edge = x == x0 || y == y0 || x == x1 - 1 || y == y1 - 1;
        const Color c2 = edge && (x1 - x0 > 3) ? Color{0, 0, 0} : fill;
        img.at(x, y, 0) = c2.r;
        img.at(x, y, 1) = c2.g;
        img.at(x, y, 2) = c2.b;
      }
    const std::string& label = b.label;
    if (!label.empty() && x1 - x0 > text_width(label) + 6 && y1 - y0 > kTextHeight + 4)
      draw_text(img, (x0 + x1 - text_width(label)) / 2, (y0 + y1 - kTextHeight) / 2, label, Color{0, 0, 0});
  }
  return img;
}

}  // namespace aptk::detail
