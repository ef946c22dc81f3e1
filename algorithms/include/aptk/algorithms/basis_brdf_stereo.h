// Photometric stereo for non-Lambertian surfaces with basis BRDFs (Goldman,
// Curless, Hertzmann and Seitz 2005, "Shape and spatially-varying BRDFs from
// photometric stereo"; the seed's section on photometric stereo).
//
// Every pixel's BRDF is a non-negative combination of K fundamental materials,
// each an analytic BRDF (Goldman et al.: isotropic Ward, here any BrdfModel):
//
//   I_pjc = E s_j c_c ( sum_k w_pkc f_kc(n_p; l_j, v_j) + a_pc / pi ) (n_p . l_j)
//
// with E the irradiance, s_j light j's relative intensity, c the light's colour
// and a_p the pixel's own Lambertian albedo.
// Normals n_p, weights w_pkc >= 0 and the materials' parameters are found by
// alternating, as in the paper, from the robust Lambertian solution:
//   1. weights: per pixel and channel, non-negative least squares, over the best
//      choice of at most `materials_per_pixel` of the K materials (the paper's
//      limit of two: a surface point is a blend of few materials, so the basis
//      stays interpretable and its weights sparse);
//   2. normals: per pixel, Levenberg-Marquardt on two tangent-plane coordinates
//      (the weights held: eliminated as for the materials, the normals overfit);
//   3. materials: one Levenberg-Marquardt over every material's shape parameters
//      (within their ranges, log scales as in brdf_fit.h) on a random sample of
//      pixels (material_pixels), the normals fixed and the weights eliminated
//      (variable projection, Golub and Pereyra 1973: each evaluation re-solves a
//      pixel's weights by NNLS on its active materials);
// until the objective falls by less than `tolerance` in an iteration.
// Highlights are part of the model, so only shadows are left out: observations
// darker than shadow_fraction of the pixel's upper-quartile observation (cast or
// attached shadows; the brightest may be a highlight). Normals stay facing the camera.
//
// Materials start as the model's typical lobe at K roughnesses a factor of 3
// apart. Eliminating the weights matters: alternating them with the materials
// crawls, and a joint fit with the weights bounded at 0 stalls where most sit on
// the bound (on the real captures it left the lobes at their starts). A
// material's colours are held: per-channel weights carry its colour, and each
// pixel's albedo the diffuse part.
//
// Departures, named: weights are per colour channel (the paper has one weight
// per material and lets the materials carry colour; per-channel weights let a
// textured albedo vary within a material); every pixel has its own Lambertian
// term besides the K materials, so the fit starts at the Lambertian solution's
// error and only improves on it (the basis alone cannot switch a lobe off); the
// paper's regularisation of normals is not used.
#pragma once

#include <cstdint>
#include <vector>

#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/photometric_stereo.h"
#include "aptk/core/brdf_model.h"

namespace aptk {

struct BasisBrdfStereoOptions {
  int materials = 2;                                   ///< K fundamental materials (1..16).
  BrdfModel model = BrdfModel::parse("lambertian+ward");  ///< Each material's BRDF.
  int iterations = 8;                                  ///< Alternations at most.
  double tolerance = 1e-3;                             ///< Stop when the objective falls by less (relative).
  double shadow_fraction = 0.1;                        ///< Darker than this fraction of the pixel's upper quartile: shadow.
  int material_pixels = 3000;                          ///< Pixels sampled for the materials' fit.
  /// At most this many of the K materials blend at any one pixel (Goldman et al.: 2), chosen
  /// per pixel as the subset that fits it best; 0 = no limit. The pixel's own Lambertian term
  /// is always there. With K <= this, every material may blend everywhere.
  int materials_per_pixel = 2;
  std::uint64_t seed = 0;
  int threads = 0;
  ProgressCallback progress;  ///< After each alternation; false cancels.

  void validate() const;
  OptionValues describe() const;
};

struct BasisBrdfStereoResult {
  Eigen::Matrix3Xd normals;                     ///< 3 x P unit normals (the lights' frame); the initial ones off the mask
  Eigen::VectorXd depth;                        ///< P, the normals integrated (photometric_stereo.h)
  BrdfModel model;
  std::vector<std::vector<double>> materials;   ///< K parameter vectors of `model`
  Eigen::MatrixXd weights;                      ///< P x 3(K+1): w_pkc at column 3k + c, the albedo a_pc at 3K + c (0 off the mask)
  std::vector<std::uint32_t> active;            ///< P: bit k set where material k may blend (0 off the mask)
  Eigen::VectorXd residual;                     ///< P, RMS over lit observations and channels
  Eigen::VectorXd lambertian_residual;          ///< P, the same for the initial Lambertian solution
  std::vector<IterationRecord> history;         ///< objective = sum of squared residuals after each alternation
  Summary summary;
};

/// images: the radiance images photometric_stereo solved (not equalized);
/// initial: its result (normals, albedo, mask, light intensities and gradients).
BasisBrdfStereoResult basis_brdf_stereo(const ShapeImages& images, const PhotometricStereoResult& initial,
                                        const BasisBrdfStereoOptions& options);

}  // namespace aptk
