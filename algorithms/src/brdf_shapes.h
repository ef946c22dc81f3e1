// The shapes of a BRDF model's terms on one fixed set of direction pairs, with their
// derivatives in the fit's internal coordinates.
//
// Every term of aptk's models is a colour times a shape (aptk/core/brdf_model.h):
//   f_c(s) = sum_t rho_{t,c} g_t(s; theta_t),
// so a per-texel fit over directions shared by all texels needs only the shapes g_t and
// their derivatives, and the geometry of each direction pair (half vector, tan^2 of its angle,
// the shadowing term) is computed once for all texels. Ward and Cook-Torrance shapes have
// hand-written derivatives on that geometry; the other terms are differentiated by forward
// mode (Ceres jets) through the model's own kernels.
#pragma once

#include <vector>

#include "aptk/core/brdf_model.h"
#include "aptk/core/eigen.h"

namespace aptk::detail {

class BrdfShapes {
 public:
  /// wi, wo: unit directions above the horizon (validated by the caller). `generic` forces
  /// the jet path for every term (tests compare it with the hand-written derivatives).
  BrdfShapes(const BrdfModel& model, const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, bool generic = false);

  int terms() const { return int(terms_.size()); }
  int shape_parameters() const { return int(shape_index_.size()); }
  Eigen::Index samples() const { return wi_.cols(); }
  /// Index in the model's parameter vector of term t's red colour (green, blue follow).
  int colour_index(int t) const { return colour_index_[std::size_t(t)]; }
  /// Index in the model's parameter vector of shape parameter k, and the term it belongs to.
  int shape_index(int k) const { return shape_index_[std::size_t(k)]; }
  int shape_term(int k) const { return shape_term_[std::size_t(k)]; }
  const Eigen::VectorXd& cos_incident() const { return cos_incident_; }

  /// M (samples x (T + K)): column t < T is g_t; column T + k is d g_{shape_term(k)} / d q_k,
  /// q the K internal shape coordinates (logarithms of the log-scale parameters), written
  /// only when `derivatives`.
  void evaluate(const double* q, Eigen::MatrixXd& M, bool derivatives) const;

 private:
  struct Term {
    BrdfTerm term;
    int first_shape = 0;  ///< Its first shape parameter among the K.
    int shape_count = 0;
    bool generic = true;
  };
  void evaluate_generic(const Term& t, int column, const double* q, Eigen::MatrixXd& M, bool derivatives) const;
  void evaluate_ward(const Term& t, int column, const double* q, Eigen::MatrixXd& M, bool derivatives) const;
  void evaluate_cook_torrance(const Term& t, int column, const double* q, Eigen::MatrixXd& M, bool derivatives) const;

  std::vector<Term> terms_;
  std::vector<int> colour_index_, shape_index_, shape_term_;
  std::vector<bool> log_scale_;  ///< per shape parameter
  Eigen::Matrix3Xd wi_, wo_;
  Eigen::VectorXd cos_incident_;
  Eigen::Array<bool, Eigen::Dynamic, 1> visible_;  ///< both directions above the horizon
  // Ward: tan^2 of the half vector's angle, and 1 / (4 pi sqrt(cos_i cos_o)).
  Eigen::VectorXd tan2_h_, ward_scale_;
  // Cook-Torrance: cos of the difference angle, and G / (4 pi cos_i cos_o cos^4 theta_h)
  // (0 where the half vector is below the horizon).
  Eigen::VectorXd cos_d_, ct_scale_;
};

}  // namespace aptk::detail
