// OpenEXR support, compiled only when OpenEXR was found (APTK_HAVE_OPENEXR).
#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"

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

Image read_exr(const std::string& path) {
  try {
    Imf::RgbaInputFile file(path.c_str());
    const Imath::Box2i dw = file.dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    Imf::Array2D<Imf::Rgba> px(h, w);
    file.setFrameBuffer(&px[0][0] - dw.min.x - std::size_t(dw.min.y) * w, 1, std::size_t(w));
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
