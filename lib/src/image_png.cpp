// PNG reading and writing with libpng's classic API. The libpng calls live in
// functions without C++ objects so that its setjmp/longjmp error handling
// never skips a destructor.
#include <png.h>

#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "input_limits.h"

namespace aptk {
namespace {

struct PngErrorBuffer {
  char message[256];
};

void png_error_fn(png_structp png, png_const_charp msg) {
  auto* buf = static_cast<PngErrorBuffer*>(png_get_error_ptr(png));
  std::snprintf(buf->message, sizeof(buf->message), "%s", msg ? msg : "libpng error");
  png_longjmp(png, 1);
}
void png_warning_fn(png_structp, png_const_charp) {}

/// Writes to `fp` and closes it. Returns nullptr on success, else the error text (in `err`).
const char* write_png_raw(FILE* fp, int width, int height, int color_type, int depth,
                          const unsigned char* rows, std::size_t stride, PngErrorBuffer* err) {
  if (!fp) {
    std::snprintf(err->message, sizeof(err->message), "%s", std::strerror(errno));
    return err->message;
  }
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, err, png_error_fn, png_warning_fn);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    if (png) png_destroy_write_struct(&png, nullptr);
    std::fclose(fp);
    std::snprintf(err->message, sizeof(err->message), "out of memory");
    return err->message;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(fp);
    return err->message;
  }
  png_init_io(png, fp);
  png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), depth, color_type, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < height; ++y) png_write_row(png, rows + std::size_t(y) * stride);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(fp) != 0) {
    std::snprintf(err->message, sizeof(err->message), "%s", std::strerror(errno));
    return err->message;
  }
  return nullptr;
}

struct RawPng {
  int width = 0, height = 0, channels = 0, depth = 0;
  unsigned char* data = nullptr;  // malloc'ed, rows top first; 16-bit samples little-endian
};

const char* read_png_raw(const char* path, RawPng* out, PngErrorBuffer* err) {
  FILE* fp = std::fopen(path, "rb");
  if (!fp) {
    std::snprintf(err->message, sizeof(err->message), "%s", std::strerror(errno));
    return err->message;
  }
  unsigned char sig[8];
  if (std::fread(sig, 1, 8, fp) != 8 || png_sig_cmp(sig, 0, 8) != 0) {
    std::fclose(fp);
    std::snprintf(err->message, sizeof(err->message), "not a PNG file");
    return err->message;
  }
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, err, png_error_fn, png_warning_fn);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    if (png) png_destroy_read_struct(&png, nullptr, nullptr);
    std::fclose(fp);
    std::snprintf(err->message, sizeof(err->message), "out of memory");
    return err->message;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    std::fclose(fp);
    std::free(out->data);
    out->data = nullptr;
    return err->message;
  }
  png_init_io(png, fp);
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);
  const int color = png_get_color_type(png, info);
  const int depth = png_get_bit_depth(png, info);
  if (color == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  if (depth == 16) png_set_swap(png);
  png_read_update_info(png, info);
  out->width = int(png_get_image_width(png, info));
  out->height = int(png_get_image_height(png, info));
  out->channels = png_get_channels(png, info);
  out->depth = png_get_bit_depth(png, info);
  const std::size_t stride = png_get_rowbytes(png, info);
  // A header may claim far more pixels than its compressed data can hold: refuse before allocating.
  std::error_code ec;
  const double file_bytes = double(std::filesystem::file_size(path, ec));
  const double decoded = double(stride) * double(out->height);
  const double in_memory = double(out->width) * double(out->height) * double(out->channels) * sizeof(float);
  if (!ec && (!internal::file_can_hold(decoded, file_bytes, /*compressed=*/true) ||
              (internal::physical_memory_bytes() > 0 && in_memory > internal::physical_memory_bytes()))) {
    std::snprintf(err->message, sizeof(err->message), "its header claims %d x %d pixels, more than its %.0f bytes can hold (cut off or corrupt)",
                  out->width, out->height, file_bytes);
    png_destroy_read_struct(&png, &info, nullptr);
    std::fclose(fp);
    return err->message;
  }
  out->data = static_cast<unsigned char*>(std::malloc(stride * std::size_t(out->height)));
  if (!out->data) png_error(png, "out of memory");
  for (int y = 0; y < out->height; ++y) png_read_row(png, out->data + std::size_t(y) * stride, nullptr);
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  std::fclose(fp);
  return nullptr;
}

}  // namespace

float srgb_encode(float v) noexcept {
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

float srgb_decode(float v) noexcept {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

void decode_srgb(Image& image) noexcept {
  const bool alpha = image.channels == 2 || image.channels == 4;
  for (std::size_t i = 0; i < image.pixels.size(); ++i)
    if (!(alpha && int(i % std::size_t(image.channels)) == image.channels - 1)) image.pixels[i] = srgb_decode(image.pixels[i]);
}

namespace {
/// The rows of a PNG of `image` (big-endian 16-bit samples) and its colour type.
struct PngRows {
  std::vector<unsigned char> bytes;
  std::size_t stride = 0;
  int color_type = 0;
};
PngRows png_rows(const Image& image, const PngOptions& options, const std::string& where) {
  if (options.bit_depth != 8 && options.bit_depth != 16)
    throw InputError(detail::concat("PNG bit depth ", options.bit_depth, " for '", where, "', expected 8 or 16"));
  if (image.width <= 0 || image.height <= 0 || image.channels < 1 || image.channels > 4)
    throw InputError(detail::concat("cannot write an image of ", image.width, "x", image.height, "x",
                                    image.channels, " to '", where, "'"));
  const int bytes = options.bit_depth / 8;
  PngRows r;
  r.stride = std::size_t(image.width) * image.channels * bytes;
  r.bytes.resize(r.stride * image.height);
  const float maxv = options.bit_depth == 8 ? 255.0f : 65535.0f;
  for (std::size_t i = 0; i < image.pixels.size(); ++i) {
    float v = image.pixels[i];
    if (!std::isfinite(v)) v = 0;
    v = std::clamp(v, 0.0f, 1.0f);
    const bool alpha = image.channels == 2 || image.channels == 4;
    if (options.srgb && !(alpha && int(i % image.channels) == image.channels - 1)) v = srgb_encode(v);
    const unsigned q = unsigned(std::lround(v * maxv));
    if (bytes == 1) {
      r.bytes[i] = static_cast<unsigned char>(q);
    } else {
      r.bytes[2 * i] = static_cast<unsigned char>(q >> 8);  // PNG stores 16-bit samples big-endian
      r.bytes[2 * i + 1] = static_cast<unsigned char>(q & 0xff);
    }
  }
  r.color_type = image.channels == 1   ? PNG_COLOR_TYPE_GRAY
                 : image.channels == 2 ? PNG_COLOR_TYPE_GRAY_ALPHA
                 : image.channels == 3 ? PNG_COLOR_TYPE_RGB
                                       : PNG_COLOR_TYPE_RGBA;
  return r;
}
}  // namespace

void write_png(const std::string& path, const Image& image, const PngOptions& options) {
  const PngRows rows = png_rows(image, options, path);
  AtomicOutput out(path);
  PngErrorBuffer err{};
  if (const char* e = write_png_raw(std::fopen(out.temporary_string().c_str(), "wb"), image.width, image.height,
                                    rows.color_type, options.bit_depth, rows.bytes.data(), rows.stride, &err))
    throw IoError(detail::concat("cannot write PNG '", path, "': ", e));
  out.commit();
}

std::string encode_png(const Image& image, const PngOptions& options) {
  const PngRows rows = png_rows(image, options, "memory");
  char* buffer = nullptr;
  std::size_t size = 0;
  PngErrorBuffer err{};
  // open_memstream: libpng's stdio writer into a growing buffer, freed below either way.
  const char* e = write_png_raw(open_memstream(&buffer, &size), image.width, image.height, rows.color_type,
                                options.bit_depth, rows.bytes.data(), rows.stride, &err);
  std::string png = e ? std::string() : std::string(buffer, size);
  std::free(buffer);
  if (e) throw IoError(detail::concat("cannot encode PNG: ", e));
  return png;
}

Image read_png(const std::string& path, int* bit_depth) {
  if (!std::filesystem::exists(path)) throw InputError(detail::concat("image '", path, "' does not exist"));
  RawPng raw;
  PngErrorBuffer err{};
  if (const char* e = read_png_raw(path.c_str(), &raw, &err))
    throw InputError(detail::concat("image '", path, "' cannot be read as PNG: ", e));
  Image img(raw.width, raw.height, raw.channels);
  const std::size_t n = img.pixels.size();
  if (raw.depth == 16) {
    for (std::size_t i = 0; i < n; ++i)
      img.pixels[i] = float(unsigned(raw.data[2 * i]) | (unsigned(raw.data[2 * i + 1]) << 8)) / 65535.0f;
  } else {
    for (std::size_t i = 0; i < n; ++i) img.pixels[i] = float(raw.data[i]) / 255.0f;
  }
  std::free(raw.data);
  if (bit_depth) *bit_depth = raw.depth;
  return img;
}

}  // namespace aptk
