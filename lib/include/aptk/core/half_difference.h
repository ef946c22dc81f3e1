// The half/difference parameterization of Rusinkiewicz (1998), monograph Fig. 1.7.
//
// h = normalize(w_i + w_o) has angles (theta_h, phi_h) in the local frame; the
// difference vector d is w_i expressed in the frame where h is the pole:
// d = R_b(-theta_h) R_n(-phi_h) w_i, with angles (theta_d, phi_d).
// Ranges: theta_h, theta_d in [0, pi/2] for directions above the horizon;
// phi_h, phi_d in (-pi, pi] as computed (normalize with the reductions below).
//
// Reductions: Helmholtz reciprocity (swapping w_i and w_o) maps
// phi_d -> phi_d + pi, so a reciprocal BRDF needs phi_d only in [0, pi);
// isotropy makes the BRDF independent of phi_h.
#pragma once

#include <utility>

#include "aptk/core/eigen.h"

namespace aptk {

struct HalfDiff {
  double theta_h = 0;
  double phi_h = 0;
  double theta_d = 0;
  double phi_d = 0;
};

/// Local unit directions -> half/difference angles. w_i = -w_o (no half
/// vector) is rejected with InputError.
HalfDiff to_half_diff(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo);
/// Inverse of to_half_diff: returns {w_i, w_o}.
std::pair<Eigen::Vector3d, Eigen::Vector3d> from_half_diff(const HalfDiff& hd);

/// phi in [0, 2 pi).
double wrap_two_pi(double phi);
/// Reciprocity reduction: phi_d mapped into [0, pi).
HalfDiff reduce_reciprocal(HalfDiff hd);
/// Isotropy reduction: phi_h set to 0 (and reciprocity applied).
HalfDiff reduce_isotropic(HalfDiff hd);

}  // namespace aptk
