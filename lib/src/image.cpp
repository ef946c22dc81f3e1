#include "aptk/core/image.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;

namespace {
void put_pfm(std::ostream& f, const Image& image, const std::string& where) {
  if (image.channels != 1 && image.channels != 3)
    throw InputError(concat("PFM '", where, "' needs 1 or 3 channels, the image has ", image.channels));
  f << (image.channels == 3 ? "PF\n" : "Pf\n") << image.width << " " << image.height << "\n-1.0\n";
  const std::size_t row = std::size_t(image.width) * image.channels;
  for (int y = image.height - 1; y >= 0; --y)  // PFM stores the bottom row first
    f.write(reinterpret_cast<const char*>(image.pixels.data() + y * row), std::streamsize(row * sizeof(float)));
}
}  // namespace

void write_pfm(const std::string& path, const Image& image) {
  if (image.channels != 1 && image.channels != 3)
    throw InputError(concat("PFM '", path, "' needs 1 or 3 channels, the image has ", image.channels));
  write_file_atomically(path, [&](std::ostream& f) { put_pfm(f, image, path); });
}

std::string encode_pfm(const Image& image) {
  std::ostringstream f;
  put_pfm(f, image, "memory");
  return f.str();
}

Image read_pfm(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(concat("image '", path, "' does not exist or cannot be read"));
  std::string magic;
  int w = 0, h = 0;
  double scale = 0;
  f >> magic >> w >> h >> scale;
  f.get();
  if ((magic != "PF" && magic != "Pf") || w <= 0 || h <= 0 || scale == 0)
    throw InputError(concat("image '", path, "' is not a valid PFM file (bad header)"));
  if (scale > 0) throw InputError(concat("image '", path, "' is a big-endian PFM; only little-endian is supported"));
  Image img(w, h, magic == "PF" ? 3 : 1);
  const std::size_t row = std::size_t(w) * img.channels;
  for (int y = h - 1; y >= 0; --y)
    f.read(reinterpret_cast<char*>(img.pixels.data() + y * row), std::streamsize(row * sizeof(float)));
  if (!f) throw InputError(concat("image '", path, "' is truncated: expected ", w, "x", h, "x", img.channels,
                                  " float32 values"));
  return img;
}

namespace {
std::string extension(const std::string& path) {
  const auto dot = path.rfind('.');
  if (dot == std::string::npos) return "";
  std::string e = path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}
}  // namespace

void write_image(const std::string& path, const Image& image) {
  const std::string e = extension(path);
  if (e == "png") return write_png(path, image);
  if (e == "pfm") return write_pfm(path, image);
  if (e == "exr") return write_exr(path, image);
  throw InputError(concat("output image '", path, "': unknown extension '.", e, "', expected .png, .pfm or .exr"));
}

Image read_image(const std::string& path) {
  const std::string e = extension(path);
  if (e == "png") return read_png(path);
  if (e == "pfm") return read_pfm(path);
  if (e == "exr") return read_exr(path);
  throw InputError(concat("image '", path, "': unknown extension '.", e, "', expected .png, .pfm or .exr"));
}

// ----------------------------------------------------------------------------

Image colorize_gray(const Eigen::MatrixXd& values, double lo, double hi) {
  if (!(hi > lo)) {
    hi = values.size() ? values.maxCoeff() : 1.0;
    if (!(hi > lo)) hi = lo + 1.0;
  }
  Image img(int(values.cols()), int(values.rows()), 1);
  for (Eigen::Index y = 0; y < values.rows(); ++y)
    for (Eigen::Index x = 0; x < values.cols(); ++x)
      img.at(int(x), int(y)) = float(std::clamp((values(y, x) - lo) / (hi - lo), 0.0, 1.0));
  return img;
}

Image colorize_signed(const Eigen::MatrixXd& values, double scale) {
  if (!(scale > 0)) {
    scale = values.size() ? values.cwiseAbs().maxCoeff() : 1.0;
    if (!(scale > 0)) scale = 1.0;
  }
  Image img(int(values.cols()), int(values.rows()), 3);
  for (Eigen::Index y = 0; y < values.rows(); ++y)
    for (Eigen::Index x = 0; x < values.cols(); ++x) {
      const double v = std::clamp(values(y, x) / scale, -1.0, 1.0);
      img.at(int(x), int(y), 0) = v < 0 ? float(-v) : 0.0f;
      img.at(int(x), int(y), 1) = v > 0 ? float(v) : 0.0f;
    }
  return img;
}

Eigen::Vector3f viridis(double t) {
  // Samples of matplotlib's viridis, linearly interpolated.
  static constexpr std::array<std::array<float, 3>, 10> kMap = {{{0.267f, 0.005f, 0.329f},
                                                                  {0.283f, 0.141f, 0.458f},
                                                                  {0.254f, 0.265f, 0.530f},
                                                                  {0.207f, 0.372f, 0.553f},
                                                                  {0.164f, 0.471f, 0.558f},
                                                                  {0.128f, 0.567f, 0.551f},
                                                                  {0.135f, 0.659f, 0.518f},
                                                                  {0.267f, 0.749f, 0.441f},
                                                                  {0.478f, 0.821f, 0.318f},
                                                                  {0.993f, 0.906f, 0.144f}}};
  static constexpr std::array<float, 10> kAt = {0.0f, 0.125f, 0.25f, 0.375f, 0.5f,
                                                0.625f, 0.75f, 0.875f, 0.9375f, 1.0f};
  const float x = std::isfinite(t) ? float(std::clamp(t, 0.0, 1.0)) : 0.0f;
  std::size_t i = 0;
  while (i + 2 < kAt.size() && x > kAt[i + 1]) ++i;
  const float f = (x - kAt[i]) / (kAt[i + 1] - kAt[i]);
  Eigen::Vector3f c;
  for (int k = 0; k < 3; ++k) c[k] = kMap[i][k] + f * (kMap[i + 1][k] - kMap[i][k]);
  return c;
}

Image colorize_viridis(const Eigen::MatrixXd& values, double lo, double hi) {
  Image img(int(values.cols()), int(values.rows()), 3);
  const double span = hi > lo ? hi - lo : 1.0;
  for (Eigen::Index y = 0; y < values.rows(); ++y)
    for (Eigen::Index x = 0; x < values.cols(); ++x) {
      const Eigen::Vector3f c = viridis((values(y, x) - lo) / span);
      for (int k = 0; k < 3; ++k) img.at(int(x), int(y), k) = c[k];
    }
  return img;
}

Image to_rgb(const Image& image) {
  if (image.channels == 3) return image;
  Image out(image.width, image.height, 3);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      for (int k = 0; k < 3; ++k)
        out.at(x, y, k) = image.channels >= 3 ? image.at(x, y, k) : image.at(x, y, 0);
  return out;
}

Eigen::VectorXd channel_mean(const Image& image) {
  Eigen::VectorXd v = Eigen::VectorXd::Zero(Eigen::Index(image.width) * image.height);
  if (image.channels < 1) return v;
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    double s = 0;
    for (int c = 0; c < image.channels; ++c) s += image.pixels[std::size_t(i) * std::size_t(image.channels) + std::size_t(c)];
    v(i) = s / image.channels;
  }
  return v;
}

Image upscale(const Image& image, int factor) {
  if (factor <= 1) return image;
  Image out(image.width * factor, image.height * factor, image.channels);
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x)
      for (int c = 0; c < image.channels; ++c) out.at(x, y, c) = image.at(x / factor, y / factor, c);
  return out;
}

Image montage(const std::vector<Image>& tiles, int columns, int pad, float background) {
  if (tiles.empty()) return Image();
  columns = std::max(1, std::min<int>(columns, int(tiles.size())));
  const int rows = int((tiles.size() + columns - 1) / columns);
  std::vector<int> col_w(columns, 0), row_h(rows, 0);
  for (std::size_t i = 0; i < tiles.size(); ++i) {
    col_w[i % columns] = std::max(col_w[i % columns], tiles[i].width);
    row_h[i / columns] = std::max(row_h[i / columns], tiles[i].height);
  }
  int W = pad, H = pad;
  for (int w : col_w) W += w + pad;
  for (int h : row_h) H += h + pad;
  Image out(W, H, 3, background);
  int y0 = pad;
  for (int r = 0; r < rows; ++r) {
    int x0 = pad;
    for (int c = 0; c < columns; ++c) {
      const std::size_t i = std::size_t(r) * columns + c;
      if (i < tiles.size()) {
        const Image t = to_rgb(tiles[i]);
        for (int y = 0; y < t.height; ++y)
          for (int x = 0; x < t.width; ++x)
            for (int k = 0; k < 3; ++k) out.at(x0 + x, y0 + y, k) = t.at(x, y, k);
      }
      x0 += col_w[c] + pad;
    }
    y0 += row_h[r] + pad;
  }
  return out;
}

}  // namespace aptk
