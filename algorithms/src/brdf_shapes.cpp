#include "brdf_shapes.h"

#include <ceres/jet.h>

#include <algorithm>
#include <cmath>

namespace aptk::detail {

using Eigen::Index;

namespace {
constexpr double kPi = brdf_kernels::kPi;
constexpr int kMaxShape = 3;  // lafortune-aniso: c_x, c_y, n
}  // namespace

BrdfShapes::BrdfShapes(const BrdfModel& model, const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, bool generic)
    : wi_(wi), wo_(wo), cos_incident_(wi.row(2).transpose()) {
  const std::vector<ParameterInfo> info = model.parameters();
  int offset = 0;
  bool need_ward = false, need_ct = false;
  for (BrdfTerm term : model.terms()) {
    Term t{term, int(shape_index_.size()), parameter_count(term) - 3, generic};
    if (!generic) t.generic = term != BrdfTerm::Lambertian && term != BrdfTerm::Ward && term != BrdfTerm::CookTorrance;
    need_ward |= !t.generic && term == BrdfTerm::Ward;
    need_ct |= !t.generic && term == BrdfTerm::CookTorrance;
    colour_index_.push_back(offset);
    for (int k = 0; k < t.shape_count; ++k) {
      shape_index_.push_back(offset + 3 + k);
      shape_term_.push_back(int(terms_.size()));
      log_scale_.push_back(info[std::size_t(offset + 3 + k)].log_scale);
    }
    terms_.push_back(t);
    offset += parameter_count(term);
  }
  const Index S = wi.cols();
  // The model is 0 where either direction is on (or, within validation's tolerance, below)
  // the horizon; the shapes are zeroed there, as BrdfModel::eval does.
  visible_.resize(S);
  for (Index s = 0; s < S; ++s) visible_(s) = wi(2, s) > 0 && wo(2, s) > 0;
  if (need_ward) {
    tan2_h_.resize(S);
    ward_scale_.resize(S);
    for (Index s = 0; s < S; ++s) {
      if (!visible_(s)) {
        tan2_h_(s) = ward_scale_(s) = 0;
        continue;
      }
      const Eigen::Vector3d h = wi.col(s) + wo.col(s);
      tan2_h_(s) = (h.x() * h.x() + h.y() * h.y()) / (h.z() * h.z());
      ward_scale_(s) = 1.0 / (4 * kPi * std::sqrt(wi(2, s) * wo(2, s)));
    }
  }
  if (need_ct) {
    if (!need_ward) tan2_h_.resize(S);
    cos_d_.resize(S);
    ct_scale_.resize(S);
    for (Index s = 0; s < S; ++s) {
      if (!visible_(s)) {  // a zero shape with finite factors (the half vector may not exist)
        tan2_h_(s) = 0;
        cos_d_(s) = 1;
        ct_scale_(s) = 0;
        continue;
      }
      const Eigen::Vector3d h = (wi.col(s) + wo.col(s)).normalized();
      const double ch = h.z(), cd = wi.col(s).dot(h), ci = wi(2, s), co = wo(2, s);
      tan2_h_(s) = ch > 0 ? (1 - ch * ch) / (ch * ch) : 0.0;
      cos_d_(s) = cd;
      const double G = std::min({1.0, 2 * ch * ci / cd, 2 * ch * co / cd});
      ct_scale_(s) = ch > 0 ? G / (4 * kPi * ci * co * ch * ch * ch * ch) : 0.0;
    }
  }
}

void BrdfShapes::evaluate(const double* q, Eigen::MatrixXd& M, bool derivatives) const {
  const int T = terms(), K = shape_parameters();
  M.resize(samples(), derivatives ? T + K : T);
  for (int t = 0; t < T; ++t) {
    const Term& term = terms_[std::size_t(t)];
    if (term.generic)
      evaluate_generic(term, t, q, M, derivatives);
    else if (term.term == BrdfTerm::Lambertian)
      M.col(t) = visible_.cast<double>() / kPi;
    else if (term.term == BrdfTerm::Ward)
      evaluate_ward(term, t, q, M, derivatives);
    else
      evaluate_cook_torrance(term, t, q, M, derivatives);
  }
}

void BrdfShapes::evaluate_generic(const Term& t, int column, const double* q, Eigen::MatrixXd& M,
                                  bool derivatives) const {
  using Jet = ceres::Jet<double, kMaxShape>;
  Jet p[3 + kMaxShape];
  p[0] = Jet(1.0);
  p[1] = p[2] = Jet(0.0);
  for (int k = 0; k < t.shape_count; ++k) {
    const int j = t.first_shape + k;
    const Jet qk(q[j], k);
    p[3 + k] = log_scale_[std::size_t(j)] ? exp(qk) : qk;
  }
  const int T = terms();
  for (Index s = 0; s < samples(); ++s) {
    if (!visible_(s)) {
      M(s, column) = 0;
      if (derivatives)
        for (int k = 0; k < t.shape_count; ++k) M(s, T + t.first_shape + k) = 0;
      continue;
    }
    const Jet wi[3] = {Jet(wi_(0, s)), Jet(wi_(1, s)), Jet(wi_(2, s))};
    const Jet wo[3] = {Jet(wo_(0, s)), Jet(wo_(1, s)), Jet(wo_(2, s))};
    Jet rgb[3] = {Jet(0.0), Jet(0.0), Jet(0.0)};
    eval_term(t.term, p, wi, wo, rgb);
    M(s, column) = rgb[0].a;
    if (derivatives)
      for (int k = 0; k < t.shape_count; ++k) M(s, T + t.first_shape + k) = rgb[0].v[k];
  }
}

// g = A exp(-tan2 / alpha^2) / alpha^2 with q = log alpha: dg/dq = g (2 tan2 / alpha^2 - 2).
void BrdfShapes::evaluate_ward(const Term& t, int column, const double* q, Eigen::MatrixXd& M, bool derivatives) const {
  const double alpha = std::exp(q[t.first_shape]), inv_a2 = 1.0 / (alpha * alpha);
  const int dcol = terms() + t.first_shape;
  for (Index s = 0; s < samples(); ++s) {
    const double g = ward_scale_(s) * inv_a2 * std::exp(-tan2_h_(s) * inv_a2);
    M(s, column) = g;
    if (derivatives) M(s, dcol) = g * (2 * tan2_h_(s) * inv_a2 - 2);
  }
}

// g = C exp(-tan2 / m^2) / m^2 F(cos_d, eta) with q = (log m, eta).
void BrdfShapes::evaluate_cook_torrance(const Term& t, int column, const double* q, Eigen::MatrixXd& M,
                                        bool derivatives) const {
  const double m = std::exp(q[t.first_shape]), eta = q[t.first_shape + 1], inv_m2 = 1.0 / (m * m);
  const int dm = terms() + t.first_shape, deta = dm + 1;
  for (Index s = 0; s < samples(); ++s) {
    const double c = cos_d_(s);
    const double beckmann = ct_scale_(s) * inv_m2 * std::exp(-tan2_h_(s) * inv_m2);
    // Exact dielectric Fresnel (brdf_kernels::fresnel_dielectric) and its derivative in eta.
    const double gf = std::sqrt(eta * eta - 1 + c * c);
    const double a = (gf - c) / (gf + c);
    const double den = c * (gf - c) + 1;
    const double b = (c * (gf + c) - 1) / den;
    const double F = 0.5 * a * a * (1 + b * b);
    const double g = beckmann * F;
    M(s, column) = g;
    if (!derivatives) continue;
    const double da = 2 * c / ((gf + c) * (gf + c));
    const double db = 2 * c * (1 - c * c) / (den * den);
    const double dF = (a * (1 + b * b) * da + a * a * b * db) * eta / gf;
    M(s, dm) = g * (2 * tan2_h_(s) * inv_m2 - 2);
    M(s, deta) = beckmann * dF;
  }
}

}  // namespace aptk::detail
