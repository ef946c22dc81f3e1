// Reflectance sharing (Zickler, Enrique, Ramamoorthi and Belhumeur, EGSR 2005 /
// TPAMI 2006): a few images of a known shape under known directional lights,
// every lit pixel a sample of the SVBRDF, interpolated jointly over the surface
// and the angular domain with radial basis functions.
//
// 1. Each pixel's radiance is divided into a diffuse and a specular part. First a
//    robust per-pixel Lambertian fit leaves out the observations it misses by more
//    than the noise (ShapeImages::noise) plus a model tolerance: highlights and cast
//    shadows. Where the pixel's diffuse colour differs from the source colour s by
//    clearly more than the noise (separation_snr), the dichromatic ("SUV")
//    separation of the paper follows: in the rotated colour frame whose first axis
//    is s, U and V are diffuse only, and kappa = S / |UV| of the diffuse colour is
//    the smallest ratio over the images, each lifted by its own noise (the plain
//    minimum is biased low by noise, and the albedo with it). Elsewhere (a white
//    glaze, 8-bit codes) the specular part is the signed radiance above the robust
//    diffuse fit ("plain" split, beyond the paper). The parts can also be given.
// 2. The diffuse part is fitted per pixel (Lambertian albedo, full resolution) and,
//    beyond the paper, pulled toward its neighbourhood's with the weight of
//    albedo_prior frontal observations, which only matters where the pixel's own
//    lights leave it undetermined (lit at grazing angles or by one image).
// 3. The specular part, f_s = m / (E cos theta_i |s|), is interpolated with an
//    RBF over z = (alpha x, theta_h, theta_d[, phi_d]): x the surface position,
//    the angles of the pixel's local frame. alpha trades spatial resolution for
//    angular coverage; it is chosen by leave-one-image-out cross-validation over a
//    grid that widens beyond an edge that wins (the published selection rule is not
//    in aptk's sources, and cross-validation is what they recommend in its place),
//    with a gain in [0, 1] on the specular part fitted to the held-out predictions.
//    Local predictions stay within their neighbours' range (range_margin).
// Prediction: f(x, w_i, w_o) = max(0, albedo(x) / pi + gain f_s(z) s / |s|).
//
// Pitfalls (documented, not hidden): materials whose diffuse colour is the
// source colour cannot be separated by colour (pass the parts instead); novel
// angles far outside the sampled (theta_h, theta_d) range are extrapolated.
#pragma once

#include "aptk/core/eigen.h"
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "aptk/algorithms/image_noise.h"
#include "aptk/algorithms/rbf.h"
#include "aptk/core/progress.h"
#include "aptk/core/summary.h"

namespace aptk {

/// Per-pixel geometry of the known shape, pixels in row-major order of height x width.
struct ShapeGeometry {
  int height = 0, width = 0;
  Eigen::Matrix3Xd positions;  ///< 3 x P, object units
  Eigen::Matrix3Xd normals;    ///< 3 x P, unit
  /// Optional 3 x P tangents orienting each local frame (empty: any frame about the normal).
  /// The isotropic angles used here do not depend on them; they are kept for anisotropic use.
  Eigen::Matrix3Xd tangents;
  std::vector<char> mask;      ///< P, 1 where the shape covers the pixel

  Eigen::Index pixels() const noexcept { return Eigen::Index(height) * width; }
  void validate() const;
};

/// N images of the shape: radiance I = E cos(theta_i) (f_d + f_s) * light colour.
struct ShapeImages {
  std::vector<Eigen::MatrixX3d> radiance;  ///< N, each P x 3
  Eigen::Matrix3Xd lights;                 ///< 3 x N unit directions toward the light (world frame)
  Eigen::Matrix3Xd views;                  ///< 3 x N unit directions toward the camera
  Eigen::Vector3d light_colour = Eigen::Vector3d::Ones();
  double irradiance = 3.141592653589793;   ///< E: pi makes a white Lambertian of albedo 1 image as cos(theta_i)
  ImageNoise noise;                        ///< How the values were coded and how noisy they are.
  /// Optional separated specular radiance (then no colour separation is done).
  std::vector<Eigen::VectorXd> specular;   ///< N, each P (the specular magnitude along the light colour)

  void validate(const ShapeGeometry& g) const;
  /// The images listed (in that order), with their lights, views and specular parts;
  /// InputError for an index out of range or repeated.
  ShapeImages select(const std::vector<Eigen::Index>& indices) const;
  /// The images not listed, in their order.
  ShapeImages others(const std::vector<Eigen::Index>& indices) const;
};

enum class SharingAngles { HalfDiff2, HalfDiff3 };  ///< (theta_h, theta_d) or (theta_h, theta_d, phi_d)

/// How each pixel's radiance is divided into diffuse and specular parts.
enum class SharingSeparation {
  Auto,    ///< colour (SUV) where the diffuse colour differs from the light's beyond the noise, else plain
  Colour,  ///< the dichromatic SUV separation everywhere (Zickler et al.)
  Plain,   ///< the radiance above a robust per-pixel Lambertian fit is specular
};
std::string_view to_string(SharingSeparation s) noexcept;
SharingSeparation parse_sharing_separation(std::string_view name);

struct SharingOptions {
  SharingAngles angles = SharingAngles::HalfDiff2;
  RbfKernel kernel = RbfKernel::Linear;  ///< phi(r) = r with a linear tail (the notes' recollection of the paper)
  int degree = 1;
  double smoothing = 1e-6;               ///< Added to the kernel matrix's diagonal (RbfOptions::smoothing): noise.
  int neighbors = 64;                    ///< Local RBF solves (the sample count is pixels x images).
  /// alpha, the weight of the spatial axes; 0 = choose by leave-one-image-out cross-validation
  /// over `alpha_candidates` (needs >= 2 images; with one image the median candidate is used).
  double alpha = 0;
  /// Times (angular extent / spatial extent): factors of 2 from strong sharing to almost none.
  std::vector<double> alpha_candidates{1.0 / 32, 1.0 / 16, 0.125, 0.25, 0.5, 1, 2, 4, 8, 16};
  double min_cosine = 0.05;              ///< Samples at grazing light or view (cos below this) are masked out.
  SharingSeparation separation = SharingSeparation::Auto;
  /// Auto: colour separation where the diffuse chroma is this many noise deviations (ShapeImages::noise).
  double separation_snr = 20;
  /// The robust diffuse fit leaves out observations it misses by more than outlier_sigmas noise
  /// deviations plus model_tolerance of the pixel's brightest (highlights and cast shadows).
  /// 1 leaves nothing out (least squares), which predicts held-out photographs of a glazed
  /// object with cast shadows 0.4-4% better (docs/performance.md) and a strongly specular one
  /// worse: the highlights then enter the albedo.
  double outlier_sigmas = 3;
  double model_tolerance = 0.05;
  /// Diffuse sharing: each pixel's albedo fit is pulled toward its neighbourhood's (the pixels
  /// within albedo_radius, weighted by how well their lights determine them) with the weight of
  /// albedo_prior fully lit frontal observations, so pixels lit only at grazing angles or by few
  /// images borrow from their surroundings. 0 = per-pixel fits (the published method).
  int albedo_radius = 7;
  /// The factor on the interpolated specular part, in [0, 1]; < 0 = chosen with alpha by the
  /// cross-validation (the least-squares factor on the held-out predictions): where the specular
  /// samples are noise (a matte object) it falls toward 0 and the model toward its diffuse part.
  double specular_gain = -1;
  /// Cross-validation widens alpha's grid by factors of 4 beyond an edge that wins, this many times.
  int cv_widen = 3;
  /// Each local prediction stays within its neighbours' specular range widened by this fraction
  /// (RbfOptions::range_margin; < 0: unbounded).
  double range_margin = 0.5;
  double albedo_prior = 0.02;
  int cv_queries = 1500;                 ///< Held-out samples per image scored in cross-validation (a fixed stride).
  int threads = 0;
  ProgressCallback progress;             ///< After each cross-validation fit; false cancels.

  void validate() const;
  OptionValues describe() const;
};

/// One row of the cross-validation: the candidate and its held-out specular RMS error.
struct AlphaScore {
  double alpha = 0;
  double rms = 0;
};

struct SharedReflectance {
  ShapeGeometry geometry;
  Eigen::MatrixX3d albedo;      ///< P x 3 diffuse albedo (0 outside the mask)
  Eigen::Vector3d light_colour = Eigen::Vector3d::Ones();
  SharingOptions options;       ///< with the chosen alpha
  Eigen::MatrixXd samples;      ///< S x (1 + 3 + angles): pixel index, position, angles (unscaled)
  Eigen::VectorXd specular;     ///< S specular reflectance values f_s
  std::vector<AlphaScore> cross_validation;
  Eigen::Index masked_samples = 0;  ///< covered pixel samples dropped (shadowed or grazing)
  Eigen::Index inseparable_pixels = 0;  ///< lit pixels whose diffuse colour is the light's: taken as diffuse only
  std::optional<RbfInterpolator> rbf;  ///< over the samples, built by build_interpolator()
  /// How it went: status (Cancelled during cross-validation: no interpolator; NumericalIssue when
  /// the final RBF system is singular), message, time, options given and the alpha used.
  Summary summary;

  /// (Re)builds the RBF over the samples with options.alpha.
  void build_interpolator();
  /// The specular reflectance at pixels for directions (world frame), one per pixel given.
  Eigen::VectorXd specular_at(const std::vector<Eigen::Index>& pixels, const Eigen::Vector3d& light,
                              const Eigen::Vector3d& view) const;
  /// The SVBRDF at one pixel for world directions toward the light and the camera (1/sr, RGB).
  Eigen::Vector3d eval(Eigen::Index pixel, const Eigen::Vector3d& light, const Eigen::Vector3d& view) const;
  /// Radiance of every pixel under a directional light (irradiance E, the light colour), P x 3.
  Eigen::MatrixX3d render(const Eigen::Vector3d& light, const Eigen::Vector3d& view, double irradiance) const;
};

/// Throws InputError for inconsistent inputs (naming the image and what was expected).
SharedReflectance share_reflectance(const ShapeGeometry& geometry, const ShapeImages& images,
                                    const SharingOptions& options);

/// The baseline the method is measured against: a Lambertian albedo per pixel fitted
/// to all images (no separation, no sharing); renders P x 3.
Eigen::MatrixX3d lambertian_per_pixel(const ShapeGeometry& geometry, const ShapeImages& images);
Eigen::MatrixX3d render_lambertian(const ShapeGeometry& geometry, const Eigen::MatrixX3d& albedo,
                                   const Eigen::Vector3d& light, const Eigen::Vector3d& light_colour,
                                   double irradiance);

}  // namespace aptk
