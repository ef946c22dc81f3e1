// Images: float pixels in memory; PNG (8/16 bit), PFM and OpenEXR on disk;
// colormaps for pictures of factors.
//
// Pixels are row-major, top row first, channels interleaved (1 = gray,
// 3 = RGB, 4 = RGBA). Values for PNG are in [0, 1] and are clamped; PNG
// stores them as given (linear) unless PngOptions::srgb asks for the sRGB curve.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "aptk/core/eigen.h"

namespace aptk {

struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<float> pixels;

  Image() = default;
  Image(int w, int h, int c, float fill = 0.0f)
      : width(w), height(h), channels(c), pixels(std::size_t(w) * h * c, fill) {}
  float& at(int x, int y, int c = 0) { return pixels[(std::size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c = 0) const { return pixels[(std::size_t(y) * width + x) * channels + c]; }
  bool empty() const { return pixels.empty(); }
};

struct PngOptions {
  int bit_depth = 8;   ///< 8 or 16.
  bool srgb = false;   ///< Apply the sRGB transfer curve before quantizing (for linear radiance).
};

/// Writes atomically (temporary + rename). Throws InputError/IoError.
void write_png(const std::string& path, const Image& image, const PngOptions& options = {});
/// The PNG file's bytes, in memory (what a web page is sent).
std::string encode_png(const Image& image, const PngOptions& options = {});
/// Reads 8 or 16-bit gray/gray+alpha/RGB/RGBA PNG into [0, 1] floats (linear
/// code values, no sRGB decoding). `bit_depth`, if given, receives the file's depth.
Image read_png(const std::string& path, int* bit_depth = nullptr);

/// Portable float map (PFM), the simplest HDR format: gray or RGB, float32.
void write_pfm(const std::string& path, const Image& image);
/// The PFM file's bytes, in memory.
std::string encode_pfm(const Image& image);
Image read_pfm(const std::string& path);

/// True when aptk was built with OpenEXR.
bool have_openexr() noexcept;
/// Half-float RGB(A) or Y OpenEXR; throws InputError when built without OpenEXR.
void write_exr(const std::string& path, const Image& image);
Image read_exr(const std::string& path);

/// The sRGB transfer curve (IEC 61966-2-1) and its inverse, on values in [0, 1].
float srgb_encode(float linear) noexcept;
float srgb_decode(float encoded) noexcept;
/// Replaces every colour value (not alpha) by its sRGB decoding: 8-bit camera PNGs to linear radiance.
void decode_srgb(Image& image) noexcept;

/// Picks PNG (8-bit, sRGB for HDR content clamped), PFM or EXR by extension.
void write_image(const std::string& path, const Image& image);
Image read_image(const std::string& path);

// ----------------------------------------------------------------------------
// Colormaps. Values are a height x width matrix (row 0 = top row).

/// Non-negative data as grayscale: lo -> black, hi -> white (hi <= lo: use the data's max).
Image colorize_gray(const Eigen::MatrixXd& values, double lo = 0.0, double hi = -1.0);
/// Signed data as in the monograph's Fig. 3.5: positive green, negative red,
/// zero black; |v| = scale (<= 0: the data's max |v|) is full intensity.
Image colorize_signed(const Eigen::MatrixXd& values, double scale = -1.0);
/// Perceptually ordered map (viridis) of t in [0, 1].
Eigen::Vector3f viridis(double t);
Image colorize_viridis(const Eigen::MatrixXd& values, double lo, double hi);

/// Images side by side in a grid with `pad` pixels of `background` between them.
/// All images are converted to RGB.
Image montage(const std::vector<Image>& tiles, int columns, int pad = 4, float background = 0.15f);
/// Nearest-neighbour enlargement by an integer factor (small factor maps stay crisp).
Image upscale(const Image& image, int factor);
/// The mean over channels of every pixel, row-major (a gray plane).
Eigen::VectorXd channel_mean(const Image& image);
/// Converts gray to RGB (RGB is returned unchanged).
Image to_rgb(const Image& image);

}  // namespace aptk
