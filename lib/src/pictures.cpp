#include "aptk/core/pictures.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"
#include "aptk/core/plot.h"

namespace aptk {

double positive_quantile(const Eigen::VectorXd& v, double q) {
  std::vector<double> positive;
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (v(i) > 0 && std::isfinite(v(i))) positive.push_back(v(i));
  if (positive.empty()) return 0.0;
  const std::size_t k = std::min(positive.size() - 1, std::size_t(q * double(positive.size())));
  std::nth_element(positive.begin(), positive.begin() + std::ptrdiff_t(k), positive.end());
  return positive[k];
}

double display_scale(const Eigen::VectorXd& v) {
  const double white = positive_quantile(v, 0.995);
  return white > 0 ? 1.0 / white : 1.0;
}

Image gray_image(const Eigen::VectorXd& v, int width, int height, double exposure) {
  Image img(width, height, 3);
  for (Eigen::Index i = 0; i < v.size(); ++i)
    for (int c = 0; c < 3; ++c) img.pixels[std::size_t(i) * 3 + std::size_t(c)] = float(v(i) * exposure);
  return img;
}

Image light_image(const Eigen::VectorXd& planes, int width, int height, int channels, double exposure) {
  APTK_CHECK(channels == 1 || channels == 3, "light_image: 1 or 3 channels");
  const std::size_t n = std::size_t(width) * std::size_t(height);
  APTK_CHECK(std::size_t(planes.size()) == n * std::size_t(channels), "light_image: planes of the wrong size");
  if (channels == 1) return gray_image(planes, width, height, exposure);
  Image img(width, height, 3);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t c = 0; c < 3; ++c) img.pixels[i * 3 + c] = float(planes(Eigen::Index(c * n + i)) * exposure);
  return img;
}

Image enlarged(const Image& img) { return upscale(img, std::max(1, 256 / std::max(1, img.width))); }

Image weight_map_montage(const Eigen::MatrixXd& W, int height, int width, bool signed_maps,
                         const std::string& caption_prefix, int columns, const std::vector<std::string>& captions) {
  std::vector<Image> tiles;
  const int factor = std::max(1, 160 / std::max(height, width));
  for (Eigen::Index k = 0; k < W.cols(); ++k) {
    Eigen::MatrixXd map(height, width);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) map(y, x) = W(Eigen::Index(y) * width + x, k);
    Image img = signed_maps ? colorize_signed(map) : colorize_gray(map, 0.0, map.maxCoeff());
    const std::string caption =
        std::size_t(k) < captions.size() ? captions[std::size_t(k)] : caption_prefix + std::to_string(k);
    tiles.push_back(with_caption(upscale(img, factor), caption));
  }
  if (columns <= 0) columns = int(std::min<Eigen::Index>(W.cols(), 4));
  return montage(tiles, columns, 6, 1.0f);
}

Image label_map(const std::vector<int>& labels, int clusters, int height, int width) {
  Eigen::MatrixXd map(height, width);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) map(y, x) = labels[std::size_t(y) * width + x];
  const int factor = std::max(1, 320 / std::max(height, width));
  return upscale(colorize_viridis(map, 0, std::max(1, clusters - 1)), factor);
}

std::string encode_picture_png(const Image& img) {
  PngOptions po;
  po.srgb = true;
  return encode_png(img, po);
}

}  // namespace aptk
