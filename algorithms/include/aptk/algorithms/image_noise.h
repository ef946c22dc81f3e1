// The noise of a captured image's values: read noise, shot noise and the
// quantization of its code values (8-bit sRGB codes are coarse in the highlights
// and fine in the shadows). Photometric stereo and reflectance sharing weigh and
// threshold observations with it.
#pragma once

namespace aptk {

/// How the values of an image were coded (to model their quantization noise).
struct ImageNoise {
  int code_bits = 0;        ///< Bits per code value (8, 16); 0 = floating point, no quantization.
  bool srgb = false;        ///< Codes are sRGB-encoded (the values given are already decoded to linear).
  double read_noise = 0.002;  ///< Standard deviation of the noise at black, in linear units of the data.
  double shot_noise = 1e-4;   ///< Variance per unit of signal (Poisson noise times the gain).

  /// The standard deviation of an observation of linear value v.
  double sigma(double v) const noexcept;
  void validate() const;
};

}  // namespace aptk
