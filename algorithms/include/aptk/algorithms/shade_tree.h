// The Inverse Shade Tree (Lawrence et al. 2006): a measured SVBRDF as a tree
// of sampled, editable functions.
//
//   level 1  SVBRDF (texels x direction pairs) ~ W H by ACLS: K blending-weight maps and K
//            basis BRDFs (W >= 0 with sum_k w_k = 1 and pairwise sparsity, H >= 0 with energy
//            conservation by default).
//   level 2  each basis BRDF resampled into the isotropic half/difference domain: a
//            theta_h x (theta_d, phi_d, channel) table whose unsampled cells get confidence 0,
//            factored into J terms f_j(theta_h) g_j(theta_d, phi_d, channel); f_j is non-negative
//            and non-increasing when `monotone_theta_h` (a highlight falls off away from the
//            half-vector peak), by writing f_j as suffix sums of non-negative increments and
//            solving that step jointly (NNLS over all increments).
//   level 3  each g_j reshaped to theta_d x (phi_d, channel) and factored by ACLS into L terms
//            a_jl(theta_d) b_jl(phi_d, channel).
// So rho_k(w_i, w_o)_c = sum_j f_kj(theta_h) sum_l a_kjl(theta_d) b_kjl(phi_d, c), each curve
// sampled at bin centres (theta_h on MERL's square-root axis) and interpolated linearly.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "aptk/core/eigen.h"

#include "aptk/algorithms/acls.h"
#include "aptk/core/brdf.h"
#include "aptk/core/h5file.h"
#include "aptk/core/half_difference.h"
#include "aptk/core/image.h"
#include "aptk/core/progress.h"

namespace aptk {

struct TreeShape {
  int materials = 4;        ///< K basis BRDFs
  int terms = 6;            ///< J 2D factors per basis BRDF
  int curve_terms = 2;      ///< L 1D terms per 2D factor
  int theta_h_bins = 64;    ///< on MERL's square-root axis: fine near the highlight
  int theta_d_bins = 32;
  /// 1 (isotropic in phi_d) by default: a few hundred direction pairs per texel leave
  /// most (theta_d, phi_d) cells empty; raise it for dense gonioreflectometer data.
  int phi_d_bins = 1;
  bool monotone_theta_h = true;
  SumConstraint weight_sum = SumConstraint::Equal;
  /// Level-1 sparsity relative to the data: lambda = sparsity x mean squared row norm of V
  /// (pairwise products under sum = 1, L1 otherwise).
  double sparsity = 0.004;
  bool energy_conservation = true;
  int iterations = 100;      ///< ACLS iterations per level
  /// Tikhonov weight of level 2, relative to the other factor's mean squared column norm:
  /// sparse light sets leave (theta_h, theta_d) cells that only a factor's tail explains, and
  /// without it their values can grow without bound between bins. 0: an exact fit.
  double curve_ridge = 1e-3;

  /// From the JSON of docs (keys as the fields); unknown keys are errors.
  static TreeShape from_json(const std::string& text, const std::string& where);
  std::string to_json() const;
  void validate() const;
};

/// What build_shade_tree runs with: the tree's shape (what is stored with the tree) and how to run.
struct ShadeTreeOptions {
  ShadeTreeOptions(TreeShape s = {}) : shape(std::move(s)) {}  // NOLINT: a shape alone is a complete request
  TreeShape shape;
  int threads = 0;            ///< 0 = the OpenMP default.
  ProgressCallback progress;  ///< After each level-1 iteration and each material's curves; false cancels.
};

struct TreeTerm {
  Eigen::VectorXd theta_h;                 ///< f_kj, theta_h_bins
  std::vector<Eigen::VectorXd> theta_d;    ///< a_kjl, theta_d_bins each
  std::vector<Eigen::MatrixXd> phi_d;      ///< b_kjl, phi_d_bins x 3
};

struct ShadeTree {
  TreeShape shape;
  int height = 0, width = 0;               ///< texel grid
  Eigen::MatrixXd weights;                 ///< texels x K
  std::vector<std::vector<TreeTerm>> basis;  ///< K x J
  /// Relative error against the data after level 1 (W H) and of the whole tree (curves).
  std::vector<double> level_errors;
  Summary summary;

  /// rho_k(w_i, w_o) per channel, from the curves.
  Eigen::Vector3d eval_basis(int k, const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const;
  /// The SVBRDF at a texel.
  Eigen::Vector3d eval(Eigen::Index texel, const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const;
  /// The sample under a directional light seen from a view: radiance f cos(theta_i) pi.
  Image render(const Eigen::Vector3d& light, const Eigen::Vector3d& view) const;
  /// A Brdf view of basis k (for lit spheres).
  BrdfPtr basis_brdf(int k) const;

  // Edits
  /// Replaces curve `which` (theta_h | theta_d) of term j of material k; the size must match.
  void set_curve(int k, int j, int l, const std::string& which, const Eigen::VectorXd& values);
  /// Makes material k shinier (factor > 1) or duller: f(theta_h) -> f(theta_h * factor),
  /// rescaled to keep the energy of the lobe above its floor (a sharper highlight is brighter).
  void warp_highlight(int k, double factor);
  /// Replaces the weight map of material k (texels), keeping weights >= 0.
  void set_weights(int k, const Eigen::VectorXd& map);
  /// Exchanges the weight maps of materials k1 and k2.
  void swap_weights(int k1, int k2);
};

/// The level-1 ACLS problem of a shape on SVBRDF data V: W >= 0 with the shape's weight
/// sum, sparsity lambda = shape.sparsity x mean squared row norm of V (pairwise products
/// under sum = 1, L1 otherwise), H >= 0 with `energy` when the shape asks for it.
/// `aptk compare` runs exactly this as "ACLS".
AclsOptions shade_tree_level1_options(const Eigen::MatrixXd& values, const TreeShape& shape,
                                      const std::optional<EnergyConservation>& energy);

/// values: texels x 3S, the S direction pairs (wi, wo: 3 x S, local frame) with RGB each,
/// texels in row-major order of a height x width grid. `energy` is required when the shape
/// asks for energy conservation.
/// The summary's status is level 1's: a cancelled or numerically failed level 1 returns the tree
/// without curves.
ShadeTree build_shade_tree(const Eigen::MatrixXd& values, const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo,
                           int height, int width, const ShadeTreeOptions& options,
                           const std::optional<EnergyConservation>& energy);
/// An SVBRDF captured on a lights x views grid (texels x (L V 3), as aptk's SVBRDF files):
/// energy conservation per (view, channel) over the cone the lights span.
ShadeTree build_shade_tree(const Eigen::MatrixXd& values, const Eigen::Matrix3Xd& lights,
                           const Eigen::Matrix3Xd& views, int height, int width, const ShadeTreeOptions& options);

/// Evaluates the tree at every texel and direction pair (texels x 3S).
Eigen::MatrixXd reconstruct_svbrdf(const ShadeTree& tree, const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo);

void write_shade_tree(h5::File& file, const ShadeTree& tree);
ShadeTree read_shade_tree(const h5::File& file);

}  // namespace aptk
