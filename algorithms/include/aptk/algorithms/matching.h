// Matching recovered components to ground truth (the comparisons of the
// monograph's Fig. 3.5 need "the error after the best matching of components").
#pragma once

#include <vector>

#include "aptk/core/eigen.h"

namespace aptk {

/// Minimum-cost assignment (Hungarian algorithm, O(n^3)) for a rows x cols cost
/// matrix: result[r] is the column assigned to row r, or -1 when rows > cols.
std::vector<int> min_cost_assignment(const Eigen::MatrixXd& cost);

/// Fraction of items whose label equals the truth after the best one-to-one
/// renaming of the labels (labels in 0..k-1, truth in 0..t-1).
double matched_accuracy(const std::vector<int>& labels, int k, const std::vector<int>& truth, int t);

/// Error of recovered weight maps W (n x k) against true maps T (n x t) after the
/// best one-to-one matching of components, each recovered map scaled by its
/// least-squares factor first (factorizations fix no scale; PCA's sign is free):
///   sqrt( sum_b min_s ||s W_:a(b) - T_:b||^2 / ||T||^2 ),
/// true maps left unmatched (k < t) counting in full. 0 is perfect, 1 is no better than zero maps.
double matched_weight_error(const Eigen::MatrixXd& W, const Eigen::MatrixXd& T);

/// W's columns reordered to follow the true maps T they best match (the matching of
/// matched_weight_error), signs flipped so each matched map is positive where its truth is;
/// unmatched columns last. W itself when T is empty.
Eigen::MatrixXd align_components(const Eigen::MatrixXd& W, const Eigen::MatrixXd& T);

}  // namespace aptk
