// Reflectance transformation imaging: per-pixel functions of the light direction
// fitted to images from a fixed camera under many distant lights.
//
// Polynomial texture maps (Malzbender, Gelb and Wolters 2001, the seed's [116]):
// with (u, v) the light direction's projection on the image plane (x right, y up),
//   L(u, v) = a0 u^2 + a1 v^2 + a2 u v + a3 u + a4 v + a5,
// fitted by least squares to each pixel's values. LRGB PTMs fit one luminance
// polynomial and keep the pixel's colour apart (value_c = colour_c L); RGB PTMs fit
// one polynomial per channel. A PTM's normal is the light direction of its maximum:
// dL/du = dL/dv = 0 gives
//   u0 = (a2 a4 - 2 a1 a3) / (4 a0 a1 - a2^2),  v0 = (a2 a3 - 2 a0 a4) / (4 a0 a1 - a2^2).
//
// Hemispherical harmonics (Gautron, Krivanek, Pattanaik and Bouatouch 2004), as RTI
// tools fit them for shinier objects: the spherical harmonics with cos(theta) mapped
// to 2 cos(theta) - 1, orthonormal over the upper hemisphere; order n has n^2 terms
// (2: 4, 3: 9, 4: 16), ordered within each degree l as cos(l phi) ... cos(phi), m = 0,
// sin(phi) ... sin(l phi), the order and signs of the RTI (.rti) files.
//
// Values are whatever the caller gives: PTM viewers display the fitted values as they
// are, so the CLI fits display-encoded (sRGB) values by default.
#pragma once

#include "aptk/core/eigen.h"
#include <string>
#include <vector>

#include "aptk/core/summary.h"

namespace aptk {

enum class RtiBasis {
  Ptm,  ///< Malzbender's biquadratic in (u, v): 6 terms
  Hsh,  ///< hemispherical harmonics of order 2-4: 4, 9 or 16 terms
};
enum class RtiColour {
  Lrgb,  ///< one luminance function and a colour per pixel (PTM_FORMAT_LRGB)
  Rgb,   ///< one function per channel (PTM_FORMAT_RGB, and the .rti HSH files)
};
RtiBasis parse_rti_basis(const std::string& name);    ///< "ptm" or "hsh"
RtiColour parse_rti_colour(const std::string& name);  ///< "lrgb" or "rgb"
const char* to_string(RtiBasis basis) noexcept;
const char* to_string(RtiColour colour) noexcept;

/// Number of terms: 6 for PTM, order^2 for HSH.
int rti_terms(RtiBasis basis, int order);
/// The basis functions at a unit light direction (z toward the camera); a light below the
/// horizon is evaluated at its projection onto the horizon (what viewers show at the edge).
Eigen::VectorXd rti_basis_values(RtiBasis basis, int order, const Eigen::Vector3d& light);

struct RtiOptions {
  RtiBasis basis = RtiBasis::Ptm;
  int order = 3;  ///< HSH only: 2, 3 or 4 (RTIBuilder's usual choice is 3, 9 terms)
  RtiColour colour = RtiColour::Lrgb;  ///< HSH supports Rgb only (the .rti layout)
  /// Tikhonov damping of the least squares, relative to the normal matrix's largest
  /// eigenvalue: keeps near-degenerate light sets (all lights on a cone) from exploding.
  double ridge = 1e-10;
  void validate() const;
  OptionValues describe() const;
};

/// A fitted reflectance transformation image.
struct Rti {
  RtiBasis basis = RtiBasis::Ptm;
  int order = 0;  ///< HSH order (0 for PTM)
  RtiColour colour = RtiColour::Lrgb;
  int height = 0, width = 0;
  /// P x (planes * T): plane-major columns (plane p, term t at p * T + t); one plane (luminance)
  /// for LRGB, three (R, G, B) for RGB. PTM terms in the order a0 ... a5.
  Eigen::MatrixXd coefficients;
  Eigen::MatrixX3d pixel_colour;  ///< LRGB: P x 3 colour (largest channel 1); empty for RGB
  std::vector<char> mask;         ///< P (all 1 when no mask was given)
  /// The values are display-encoded (sRGB code values / 255), as PTM viewers show them;
  /// false: linear radiance. PTM and .rti files are display-encoded.
  bool srgb_encoded = true;
  /// The fit's light directions (3 x N; empty when unknown, as for a .ptm file): the functions
  /// extrapolate beyond them, so normals() searches only the cap of directions they cover.
  Eigen::Matrix3Xd lights;

  int terms() const { return rti_terms(basis, order); }
  int planes() const { return colour == RtiColour::Lrgb ? 1 : 3; }
  Eigen::Index pixels() const { return Eigen::Index(height) * width; }
  /// Throws InputError when the parts disagree (a damaged file).
  void validate() const;
  /// The image under a light direction: P x 3 (0 outside the mask).
  Eigen::MatrixX3d render(const Eigen::Vector3d& light) const;
  /// Luminance coefficients (P x T): the LRGB plane, or the mean of the RGB planes.
  Eigen::MatrixXd luminance_coefficients() const;
  /// Per-pixel normal: the light direction at which the luminance is largest (3 x P, unit,
  /// z >= 0; (0, 0, 1) outside the mask), within the cap around the lights' mean direction
  /// that holds every light (the whole hemisphere when `lights` is empty). PTM: the closed
  /// form above where it lies in the cap; otherwise (and for HSH) a search over the cap
  /// refined by gradient ascent. With lights in a narrow cone (a small dome, a hand-held
  /// flash) the maximum of a Lambertian pixel lies on the cap's rim: photometric stereo
  /// (aptk ps) then gives better normals.
  Eigen::Matrix3Xd normals() const;
};

struct RtiFit {
  Rti rti;
  Eigen::VectorXd error;  ///< P: RMS over images and channels of the fit's residual (0 outside the mask)
  double rms_error = 0;   ///< over the masked pixels
  Summary summary;
};

/// Fits from N images (P x 3 each, values as given) under unit lights (3 x N) of one view.
/// mask: P values (empty: every pixel). Needs N >= the basis' terms; InputError otherwise.
RtiFit fit_rti(const std::vector<Eigen::MatrixX3d>& images, const Eigen::Matrix3Xd& lights, int height, int width,
               const std::vector<char>& mask, const RtiOptions& options = {});

}  // namespace aptk
