// Matching recovered components to ground truth (the comparisons of the
// monograph's Fig. 3.5 need "the error after the best matching of components").
#pragma once

#include <vector>

#include <Eigen/Core>

namespace aptk {

/// Minimum-cost assignment (Hungarian algorithm, O(n^3)) for a rows x cols cost
/// matrix: result[r] is the column assigned to row r, or -1 when rows > cols.
std::vector<int> min_cost_assignment(const Eigen::MatrixXd& cost);

/// Fraction of items whose label equals the truth after the best one-to-one
/// renaming of the labels (labels in 0..k-1, truth in 0..t-1).
double matched_accuracy(const std::vector<int>& labels, int k, const std::vector<int>& truth, int t);

}  // namespace aptk
