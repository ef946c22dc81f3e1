// Internals of the inverse shade tree: curve interpolation and the level-2 fit.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "aptk/algorithms/shade_tree.h"

namespace aptk::detail {

/// The two bin centres around a continuous bin coordinate u and their linear
/// interpolation weights (clamped at the ends; one node for a single bin).
struct CurveNodes {
  Eigen::Index index[2] = {0, 0};
  double weight[2] = {1, 0};
};
CurveNodes curve_nodes(double u, Eigen::Index bins);
double interp(const Eigen::VectorXd& v, double u);

/// Continuous bin coordinates of a direction pair (theta_h on the square-root axis).
struct TreeCoordinates {
  double h, d, p;
};
TreeCoordinates tree_coordinates(const TreeShape& s, const Eigen::Vector3d& wi, const Eigen::Vector3d& wo);

/// Level 2 of one basis BRDF: rho(sample, channel) ~ sum_j f_j(theta_h) g_j(theta_d, phi_d, channel),
/// f and g sampled at bin centres and evaluated by the same linear interpolation as the tree, so the
/// fit is to the samples themselves, not to bin averages.
struct Level2Fit {
  Eigen::MatrixXd F;               ///< theta_h_bins x J (non-increasing columns when monotone)
  Eigen::MatrixXd G;               ///< J x (theta_d_bins phi_d_bins 3), columns (d, p, channel)
  std::vector<char> seen_h, seen_d, seen_p;  ///< bins that some sample's interpolation touches
  double relative_error = 0;
};
Level2Fit fit_level2(const std::vector<TreeCoordinates>& coords, const Eigen::MatrixXd& values, const TreeShape& s);

/// Bins no sample touched take linear interpolation between the nearest touched bins
/// (constant beyond the last), so that evaluation interpolates only fitted values.
void fill_unobserved(Eigen::VectorXd& v, const std::vector<char>& observed);

}  // namespace aptk::detail
