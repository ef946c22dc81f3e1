#include "aptk/algorithms/image_noise.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"
#include "aptk/core/image.h"

namespace aptk {

using detail::concat;

double ImageNoise::sigma(double v) const noexcept {
  v = std::max(0.0, v);
  double step = 0;
  if (code_bits > 0) {
    const double codes = std::ldexp(1.0, code_bits) - 1;
    if (srgb) {
      // d(linear)/d(code) of the sRGB decoding at the code of v.
      const double e = srgb_encode(float(std::min(v, 1.0)));
      step = (e <= 0.04045 ? 1 / 12.92 : 2.4 / 1.055 * std::pow((e + 0.055) / 1.055, 1.4)) / codes;
    } else {
      step = 1 / codes;
    }
  }
  return std::sqrt(read_noise * read_noise + shot_noise * v + step * step / 12);
}

void ImageNoise::validate() const {
  if (code_bits < 0 || code_bits > 32) throw InputError(concat("ImageNoise::code_bits = ", code_bits, ": expected 0 (float) or 1..32"));
  if (!(read_noise >= 0)) throw InputError(concat("ImageNoise::read_noise = ", read_noise, ": must be >= 0"));
  if (!(shot_noise >= 0)) throw InputError(concat("ImageNoise::shot_noise = ", shot_noise, ": must be >= 0"));
}

}  // namespace aptk
