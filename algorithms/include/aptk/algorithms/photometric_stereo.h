// Photometric stereo: normals, albedo and depth of a surface seen by a fixed
// orthographic camera under N distant point lights of known direction
// (Woodham 1980, the seed's [203]), made robust for real captures, and light
// calibration from a mirror sphere.
//
// Per pixel, the gray intensity under light j is i_j = g . l_j with g = rho n
// (Lambertian). Real pixels break this where the light is shadowed (i_j is only
// ambient and noise) or mirrored (a highlight), so each pixel solves a weighted
// least-squares problem over the lights that it trusts:
//  - an observation darker than `shadow_fraction` of the pixel's brightest, or
//    within `shadow_sigmas` noise deviations of black, is a shadow;
//  - the fit is repeated dropping the worst-explained observation while its
//    residual exceeds `outlier_sigmas` noise deviations plus `model_tolerance`
//    of the pixel's brightest (the model's own error on real surfaces), keeping at
//    least `min_lights` (3 determine g; the 4th and later make outliers visible,
//    as in Coleman and Jain 1982 and Barsky and Petrou 2003);
//  - the noise of each observation follows the sensor: read noise, shot noise and
//    the quantization step of its code value (8-bit sRGB codes are coarse in the
//    highlights and fine in the shadows), weighting the least squares.
// Albedo per colour channel is fitted to the same trusted lights with the normal
// fixed. Real lights differ in brightness, and real rigs' lights fall off across the object (a
// near or spot light, its beam): by default each light's irradiance is intensity * exp(g . (u, v)),
// log-linear across the image, fitted with Gauss-Newton steps in which every pixel's normal is
// projected out (variable projection), alternated with the robust per-pixel solves that decide
// which observations are trusted; a flat-field stand-in for near-light models, which would need
// the lights' positions. With intensities alone, each is the median ratio of observed to
// predicted intensity over the pixels that trust it, alternated likewise. Depth integrates the
// normals' gradient field over the mask by sparse least squares (the Poisson equation with
// natural boundary conditions).
//
// Light calibration: on a mirror sphere the brightest spot of each image is where
// the sphere's normal halves the directions to the camera and to the light, so
// l = 2 (n . v) n - v with v = (0, 0, 1) (the sphere's centre and radius from
// its mask).
//
// Frame: x to the image's right, y up, z toward the camera (orthographic view
// along -z); pixels row-major, top row first.
#pragma once

#include "aptk/core/eigen.h"
#include <vector>

#include "aptk/algorithms/image_noise.h"
#include "aptk/algorithms/reflectance_sharing.h"
#include "aptk/core/image.h"
#include "aptk/core/progress.h"
#include "aptk/core/summary.h"

namespace aptk {

struct PhotometricStereoOptions {
  double shadow_fraction = 0.05;  ///< Below this fraction of the pixel's brightest observation: shadow.
  double shadow_sigmas = 3;       ///< Or within this many noise deviations of black: shadow.
  double outlier_sigmas = 3;      ///< A residual beyond this many deviations (plus the tolerance) is an outlier.
  double model_tolerance = 0.05;  ///< Fraction of the pixel's brightest observation the model may miss by.
  int min_lights = 3;             ///< Trusted lights kept at least (>= 3); fewer lit: no normal.
  bool robust = true;             ///< false: plain least squares over every lit observation (Woodham).
  /// Lights of unequal brightness (every real rig): estimate each light's relative intensity
  /// (geometric mean 1) by alternating with the per-pixel solves; needs >= 4 lights.
  bool estimate_intensities = true;
  /// Beyond the intensities (which it needs): each light's irradiance varies across the image as
  /// exp(g . (u, v)), with u = (x + 1/2 - width / 2) / s and v = (height / 2 - y - 1/2) / s for the
  /// pixel in column x and row y, s = max(width, height) (y up, as the lights). Fitted with the
  /// intensities by Gauss-Newton steps with the normals projected out (a few passes). Not
  /// estimated: the gradient all lights share (the albedo's, which the data cannot tell apart) and
  /// gradients that follow each light's direction, g_j = M l_j (which a linear warp of the normals
  /// imitates nearly), i.e. g is kept orthogonal to (1, l_x, l_y, l_z) over the lights. So N lights
  /// leave N - 4 free directions per axis (none with 4), and the inverse-square falloff of near
  /// lights, g_j along (l_x, l_y), is left to the normals. A light whose trusted pixels span less
  /// than min_gradient_span in u or v (units of the image's larger side) keeps a uniform field.
  bool estimate_gradients = true;
  double min_gradient_span = 0.1;
  int intensity_iterations = 30;     ///< At most; stops when a step changes no light's log irradiance by 1e-4.
  /// Over-relaxation of each intensity step (1 = plain alternation), in (0, 2); only with
  /// estimate_gradients off (the gradients' joint steps need none).
  double intensity_relaxation = 1.8;
  int threads = 0;
  ProgressCallback progress;      ///< Per row block; false cancels.

  void validate() const;
  OptionValues describe() const;
};

struct PhotometricStereoResult {
  ShapeGeometry geometry;            ///< normals (unit, the lights' frame), positions (x, y, depth), mask
  Eigen::MatrixX3d albedo;           ///< P x 3: radiance = irradiance / pi * albedo * cos(theta_i)
  Eigen::VectorXd depth;             ///< P, by integrating the normals (0 outside the mask), pixel units
  Eigen::VectorXi lights_used;       ///< P, trusted lights per pixel (0 outside the mask or unsolved)
  Eigen::VectorXd residual;          ///< P, RMS residual of the gray fit over the trusted lights
  std::vector<char> trusted;         ///< P x N row-major, 1 where light j was trusted at pixel p
  Eigen::VectorXd intensities;       ///< N relative light intensities at the image centre (all 1 unless estimated)
  Eigen::MatrixX2d light_gradients;  ///< N x 2 log irradiance gradients (g_u, g_v) per light (0 unless estimated)
  Eigen::Index unsolved_pixels = 0;  ///< masked pixels with fewer than min_lights lit: dropped from the mask
  Eigen::Index rejected_observations = 0;  ///< lit (non-shadow) observations rejected as outliers
  Summary summary;

  /// Light j's irradiance at pixel p relative to a uniform light of intensity 1.
  double light_scale(Eigen::Index j, Eigen::Index p) const;
  /// The images as if every light were uniform with intensity 1 (what the geometry was solved for):
  /// each divided by its light's scale. Lights not estimated (an empty result) are left as they are.
  ShapeImages equalized(const ShapeImages& images) const;
};

/// images: N radiance images (linear, P x 3 each) with their light directions; views are ignored
/// (orthographic along -z). mask: P values (empty: every pixel). Throws InputError for
/// inconsistent input.
PhotometricStereoResult photometric_stereo(const ShapeImages& images, int height, int width,
                                           const std::vector<char>& mask, const PhotometricStereoOptions& options);

/// Depth z (P values, pixel units, mean 0 over each connected part) whose gradient best matches
/// the normals' (-n_x / n_z, -n_y / n_z) over the mask; slopes are limited where n_z < min_nz.
Eigen::VectorXd integrate_normals(const Eigen::Matrix3Xd& normals, const std::vector<char>& mask, int height,
                                  int width, double min_nz = 0.1);

struct LightCalibrationOptions {
  double highlight_fraction = 0.9;  ///< Pixels above this fraction of the image's brightest in the mask form the spot.
  void validate() const;
};

struct LightCalibration {
  Eigen::Matrix3Xd lights;           ///< 3 x N unit directions toward the lights
  Eigen::Vector2d centre;            ///< the sphere's centre (x right, y down, pixels)
  double radius = 0;                 ///< pixels
  std::vector<Eigen::Vector2d> spots;  ///< per image, the highlight's centroid (pixels)
  Summary summary;
};

/// Lights from images of a mirror sphere (gray planes, P each, row-major) and the sphere's mask.
LightCalibration calibrate_lights(const std::vector<Eigen::VectorXd>& images, const std::vector<char>& mask,
                                  int height, int width, const LightCalibrationOptions& options = {});

}  // namespace aptk
