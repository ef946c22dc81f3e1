// Separating an image into its diffuse (body) and specular (interface) reflection
// (the seed's section 2.5.1), by polarization or by colour.
//
// Polarization: with linear polarizers on the source and the camera, the camera's filter
// parallel to the specular reflection's polarization sees I_1 = I_d / 2 + I_s and crossed
// sees I_2 = I_d / 2, so I_d = 2 I_2 and I_s = I_1 - I_2. Caveats: near occluding contours
// diffuse reflection is itself partially polarized (Wolff 1991), so there I_s holds some
// diffuse light; metals and semiconductors reflect elliptically polarized light and do not
// separate this way.
//
// Colour: the dichromatic model (Shafer 1985) writes a dielectric's colour as
// I = m_d D + m_s S with S the source's colour. Dividing by S makes the source white; then
// every pixel's colour lies on a line and the separation is a one-parameter family, fixed
// by each pixel's maximum diffuse chromaticity Lambda = max_c D_c / sum_c D_c. Yang, Wang
// and Ahuja (2010, "Real-time specular highlight removal using bilateral filtering")
// estimate Lambda from spatial coherence: the specular-free chromaticity
// lambda = (sigma_max - sigma_min) / (1 - 3 sigma_min) (sigma the pixel's chromaticity) is
// the same for pixels of one diffuse colour whatever their highlight, so a joint bilateral
// filter of sigma_max guided by lambda, keeping the larger of filtered and unfiltered value
// and iterated until it stops changing, spreads each diffuse colour's chromaticity into its
// highlights. (Departure: the filter's range kernel compares the whole lambda vector, not
// only its maximum, so that two hues of equal lambda_max do not pass for one colour.) Then m_s = sum I - (3 max I - sum I) / (3 Lambda - 1) and I_d = I - m_s / 3.
// For a stack of images from one camera (photometric stereo's inputs) the diffuse
// chromaticity is also the same in every image of a pixel: a quantile of sigma_max over the
// images in which it is lit well (angular coherence; the median by default) estimates it
// without the filter. Achromatic pixels (Lambda = 1/3) cannot be separated by colour and stay diffuse.
//
// The source colour, when not known, is estimated after Lee (1986): the colours a pixel
// takes over the images (or a small window of one image takes) lie in its dichromatic
// plane spanned by D and S; S is the direction nearest to all planes that are planes.
#pragma once

#include "aptk/core/eigen.h"
#include <vector>

#include "aptk/core/summary.h"

namespace aptk {

struct PolarizationSeparation {
  Eigen::MatrixX3d diffuse, specular;  ///< P x 3: 2 I_2 and I_1 - I_2 (clamped at 0)
  Eigen::Index negative_pixels = 0;    ///< pixels where I_1 < I_2 by more than the noise (misaligned filters?)
  double most_negative = 0;            ///< the smallest I_1 - I_2 before clamping
};

/// parallel (I_1) and crossed (I_2) images, P x 3 each, linear. noise: differences down to
/// -noise count as zero, not as negative.
PolarizationSeparation separate_polarization(const Eigen::MatrixX3d& parallel, const Eigen::MatrixX3d& crossed,
                                             double noise = 0);

struct DichromaticOptions {
  /// The source's colour (any positive scale); zero: estimated (estimate_source_colour).
  Eigen::Vector3d source_colour = Eigen::Vector3d::Zero();
  double spatial_sigma = 3;    ///< Gaussian of the bilateral filter, pixels (window radius 2 sigma)
  double range_sigma = 0.04;   ///< on the specular-free chromaticity (Yang et al.'s value)
  /// Stop when no pixel's Lambda rises by more than this in an iteration (Yang et al. stop at
  /// 0.03, which leaves the middle of large highlights short of their colour).
  double tolerance = 1e-3;
  int max_iterations = 100;
  /// Pixels darker than this fraction of the image's 99th-percentile brightness are left
  /// diffuse (their chromaticity is noise).
  double dark_fraction = 0.02;
  /// Colour cannot tell a highlight from a diffuse colour close to the source's: pixels whose
  /// Lambda exceeds 1/3 (the source's, after whitening) by less than this are left whole
  /// rather than have their noise called specular (8-bit captures of white objects).
  double min_saturation = 0.03;
  bool share_across_images = true;  ///< a stack: one diffuse chromaticity per pixel over its images
  /// A shared stack's Lambda per pixel: this quantile of sigma_max over the views in which it
  /// is lit well. 1 takes the least specular view (exact without noise, but the largest of
  /// noisy values is biased up, which calls noise specular in every other view); the median
  /// is unbiased and holds while fewer than half the views show a highlight.
  double view_quantile = 0.5;
  /// A shared stack's chromaticity comes from each pixel's views (view_quantile); the spatial
  /// filter then only helps pixels with a highlight in every image, and it can carry a
  /// saturated grain's chromaticity into a paler one of the same hue (a textured stone), so
  /// it is off for stacks unless asked for.
  bool filter_shared = false;
  int threads = 0;
  void validate() const;
  OptionValues describe() const;
};

struct DichromaticSeparation {
  std::vector<Eigen::MatrixX3d> diffuse, specular;  ///< per image, P x 3; specular = m_s S
  Eigen::Vector3d source_colour;                    ///< as used, scaled to mean 1
  bool source_estimated = false;
  Eigen::MatrixXd max_chromaticity;  ///< P x (1 when shared, else N): Lambda used (1/3: not separated)
  Summary summary;
};

/// images: N >= 1 images of one view, P x 3 each, linear radiance. mask: P (empty: all).
DichromaticSeparation separate_dichromatic(const std::vector<Eigen::MatrixX3d>& images, int height, int width,
                                           const std::vector<char>& mask, const DichromaticOptions& options = {});

/// The source colour (unit length, positive) from a stack (each pixel's colours over the
/// images) or, for one image, from windows of `window` x `window` pixels. InputError when no
/// pixel shows a highlight's change of colour (then give the colour).
Eigen::Vector3d estimate_source_colour(const std::vector<Eigen::MatrixX3d>& images, int height, int width,
                                       const std::vector<char>& mask, int window = 5);

/// How far a view's images are from Lambertian: energy_beyond_rank of the N x P matrix of
/// their gray values (channel means) over the masked pixels that are lit in every image
/// (brighter than `dark_fraction` of each image's 99th percentile), rank 3. `pixels`, when
/// given, receives how many pixels were used. Shadows and highlights both raise it.
double rank3_residual(const std::vector<Eigen::MatrixX3d>& images, const std::vector<char>& mask,
                      double dark_fraction = 0.05, Eigen::Index* pixels = nullptr);

/// The fraction of M's squared Frobenius norm beyond its best rank-`rank` approximation:
/// how far the N x P matrix of a view's images is from rank 3 (Lambertian, unshadowed).
double energy_beyond_rank(const Eigen::MatrixXd& M, int rank);

}  // namespace aptk
