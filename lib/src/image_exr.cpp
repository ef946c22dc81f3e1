// OpenEXR support, compiled only when OpenEXR was found (APTK_HAVE_OPENEXR).
#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "input_limits.h"

#include <cstdint>
#include <filesystem>
#include <fstream>

#ifdef APTK_HAVE_OPENEXR
#include <ImfArray.h>
#include <ImfRgbaFile.h>
#endif

namespace aptk {

#ifdef APTK_HAVE_OPENEXR
bool have_openexr() noexcept { return true; }

void write_exr(const std::string& path, const Image& image) {
  if (image.channels < 1 || image.channels > 4)
    throw InputError(detail::concat("cannot write ", image.channels, "-channel image to '", path, "'"));
  AtomicOutput out(path);
  try {
    std::vector<Imf::Rgba> px(std::size_t(image.width) * image.height);
    for (int y = 0; y < image.height; ++y)
      for (int x = 0; x < image.width; ++x) {
        Imf::Rgba& p = px[std::size_t(y) * image.width + x];
        const float r = image.at(x, y, 0);
        const float g = image.channels >= 3 ? image.at(x, y, 1) : r;
        const float b = image.channels >= 3 ? image.at(x, y, 2) : r;
        const float a = image.channels == 4 ? image.at(x, y, 3) : image.channels == 2 ? image.at(x, y, 1) : 1.0f;
        p = Imf::Rgba(r, g, b, a);
      }
    Imf::RgbaOutputFile file(out.temporary_string().c_str(), image.width, image.height,
                             image.channels == 4 || image.channels == 2 ? Imf::WRITE_RGBA : Imf::WRITE_RGB);
    file.setFrameBuffer(px.data(), 1, std::size_t(image.width));
    file.writePixels(image.height);
  } catch (const std::exception& e) {
    throw IoError(detail::concat("cannot write OpenEXR '", path, "': ", e.what()));
  }
  // The line offsets go out when the file closes, where OpenEXR swallows errors: read it back.
  try {
    if (!Imf::RgbaInputFile(out.temporary_string().c_str()).isComplete())
      throw IoError(detail::concat("cannot write OpenEXR '", path, "': the file is incomplete (a full disk?)"));
  } catch (const IoError&) {
    throw;
  } catch (const std::exception& e) {
    throw IoError(detail::concat("cannot write OpenEXR '", path, "': ", e.what()));
  }
  out.commit();
}

namespace {

/// Walks an OpenEXR header (magic, version, then name/type/size/value attributes) before
/// OpenEXR does, because OpenEXR allocates what a header claims: an attribute larger than
/// the file, or a data window of more pixels than the file can hold, is refused here.
void check_exr_header(const std::string& path) {
  auto bad = [&](const auto&... what) { return InputError(detail::concat("image '", path, "' ", what...)); };
  std::error_code ec;
  const std::uintmax_t file_bytes = std::filesystem::file_size(path, ec);
  if (ec) throw bad("cannot be read: ", ec.message());
  std::ifstream in(path, std::ios::binary);
  std::uint32_t magic = 0, version = 0;
  in.read(reinterpret_cast<char*>(&magic), 4).read(reinterpret_cast<char*>(&version), 4);
  if (!in || magic != 20000630u) throw bad("is not an OpenEXR file (no OpenEXR signature)");
  if (version & (0x800u | 0x1000u))
    throw bad("is a deep or multi-part OpenEXR file; aptk reads single-part scanline or tiled images");
  const std::size_t max_name = (version & 0x400u) ? 255 : 31;
  auto read_name = [&]() {
    std::string name;
    for (char c; in.get(c) && c != '\0';) {
      if (name.size() == max_name) throw bad("has an attribute name longer than ", max_name, " characters (corrupt)");
      name += c;
    }
    if (!in) throw bad("is cut off inside its header");
    return name;
  };
  std::int64_t xmin = 0, ymin = 0, xmax = -1, ymax = -1;
  int compression = -1;
  bool have_window = false;
  for (int attributes = 0;; ++attributes) {
    const std::string name = read_name();
    if (name.empty()) break;
    const std::string type = read_name();
    std::int32_t size = 0;
    in.read(reinterpret_cast<char*>(&size), 4);
    const std::uintmax_t left = in ? file_bytes - std::uintmax_t(in.tellg()) : 0;
    if (!in || size < 0 || std::uintmax_t(size) > left)
      throw bad("is cut off or corrupt: its attribute '", name, "' claims ", size, " bytes where the file has ", left,
                " left");
    if (name == "dataWindow" && type == "box2i" && size == 16) {
      std::int32_t box[4];
      in.read(reinterpret_cast<char*>(box), 16);
      xmin = box[0], ymin = box[1], xmax = box[2], ymax = box[3];
      have_window = true;
    } else if (name == "compression" && size == 1) {
      compression = in.get();
    } else {
      in.seekg(size, std::ios::cur);
    }
  }
  if (!have_window) throw bad("has no dataWindow attribute (corrupt OpenEXR header)");
  const std::int64_t w = xmax - xmin + 1, h = ymax - ymin + 1;
  if (w < 1 || h < 1 || w > (1 << 24) || h > (1 << 24))
    throw bad("has a data window of ", w, " x ", h, " pixels, expected 1 .. 16777216 on each side");
  // At least 2 bytes (half) per pixel and channel, plus an 8-byte offset per line block.
  const double least = 2.0 * double(w) * double(h);
  if (!internal::file_can_hold(least, double(file_bytes), compression != 0) ||
      !internal::file_can_hold(8.0 * double(h) / 256.0, double(file_bytes), false))
    throw bad("claims ", w, " x ", h, " pixels, more than its ", file_bytes, " bytes can hold (cut off or corrupt)");
  const double memory = internal::physical_memory_bytes();
  if (memory > 0 && double(w) * double(h) * (sizeof(Imf::Rgba) + 3 * sizeof(float)) > memory)
    throw bad("has ", w, " x ", h, " pixels, more than this machine's memory holds");
}

}  // namespace

Image read_exr(const std::string& path) {
  check_exr_header(path);
  try {
    Imf::RgbaInputFile file(path.c_str());
    const Imath::Box2i dw = file.dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    Imf::Array2D<Imf::Rgba> px(h, w);
    // OpenEXR addresses pixel (x, y) as base + x + y * w, so base lies outside the buffer when
    // the window does not start at 0: computed as an integer, where wrapping is defined.
    const std::int64_t origin = std::int64_t(dw.min.x) + std::int64_t(dw.min.y) * w;
    const auto base = reinterpret_cast<Imf::Rgba*>(reinterpret_cast<std::uintptr_t>(&px[0][0]) -
                                                    std::uintptr_t(origin) * sizeof(Imf::Rgba));
    file.setFrameBuffer(base, 1, std::size_t(w));
    file.readPixels(dw.min.y, dw.max.y);
    Image img(w, h, 3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        img.at(x, y, 0) = px[y][x].r;
        img.at(x, y, 1) = px[y][x].g;
        img.at(x, y, 2) = px[y][x].b;
      }
    return img;
  } catch (const std::exception& e) {
    throw InputError(detail::concat("image '", path, "' cannot be read as OpenEXR: ", e.what()));
  }
}
#else
bool have_openexr() noexcept { return false; }
void write_exr(const std::string& path, const Image&) {
  throw InputError(detail::concat("cannot write '", path, "': aptk was built without OpenEXR; use .pfm"));
}
Image read_exr(const std::string& path) {
  throw InputError(detail::concat("cannot read '", path, "': aptk was built without OpenEXR; use .pfm"));
}
#endif

}  // namespace aptk
