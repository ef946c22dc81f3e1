// Analytic BRDF models (the monograph's equations 1.10-1.18) as sums of terms.
//
// A model is a '+'-joined list of terms, taken literally (no implicit diffuse
// term): "lambertian+ward" is Ward's full model, "lambertian+lafortune:3" a
// diffuse term plus three Lafortune lobes. Parameters of all terms are
// concatenated in order; each term's layout is below. Colours are per RGB
// channel; shape parameters are shared by the channels.
//
//   lambertian              rho_r rho_g rho_b          f = rho / pi                               (1.10)
//   phong                   ks_rgb, n                  f = ks (r.v)^n / cos(theta_i)              (1.11)
//                           the graphics shading model written as a BRDF, with the incident
//                           cosine divided out; neither reciprocal nor energy conserving.
//   blinn-phong             ks_rgb, n                  f = ks (n.h)^n                             (1.12)
//   blinn-phong-normalized  ks_rgb, n                  f = ks (n + 8) / (8 pi) (n.h)^n
//                           (the usual energy normalization of Blinn-Phong; Lewis 1994 style)
//   lafortune               rho_rgb, c_xy, n           f = rho (c_xy (x_i x_o + y_i y_o) + z_i z_o)^n (1.13)
//   lafortune-aniso         rho_rgb, c_x, c_y, n       f = rho (c_x x_i x_o + c_y y_i y_o + z_i z_o)^n
//                           C_z is normalized to 1 and the lobe's magnitude carried by rho, so the
//                           parameters are identifiable; this covers every lobe with C_z > 0
//                           (specular c_xy < 0, retro-reflective c_xy > 0, non-Lambertian diffuse).
//                           Valid ranges: |c| <= 1e3, n in [1e-3, 1e5] (published fits of metals
//                           and near-grazing lobes); the lobe saturates at 1e30, so that a zero
//                           colour times a lobe past double's range stays 0, not NaN.
//   ward                    rho_s_rgb, alpha           isotropic Ward lobe                         (1.14)
//   ward-aniso              rho_s_rgb, alpha_x, alpha_y
//                           f = rho_s exp(-tan^2 th (cos^2 ph / ax^2 + sin^2 ph / ay^2))
//                               / (4 pi ax ay sqrt(cos th_i cos th_o))
//   cook-torrance           ks_rgb, m, eta             f = ks D G F / (pi cos th_i cos th_o)      (1.15)
//                           D Beckmann (1.16), G V-groove (1.17), F exact dielectric Fresnel (1.18).
//
// A term suffix ":N" repeats it N times ("lafortune:3"). Lobes are zero where
// their base is non-positive and for directions below the horizon.
//
// eval<T> is a template so that Ceres can differentiate it with Jets.
#pragma once

#include <cmath>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "aptk/core/brdf.h"

namespace aptk {

enum class BrdfTerm {
  Lambertian,
  Phong,
  BlinnPhong,
  BlinnPhongNormalized,
  Lafortune,
  LafortuneAniso,
  Ward,
  WardAniso,
  CookTorrance,
};

std::string_view to_string(BrdfTerm term) noexcept;
/// Parameters per term (see the table above).
int parameter_count(BrdfTerm term) noexcept;
/// False only for phong.
bool reciprocal(BrdfTerm term) noexcept;

struct ParameterInfo {
  std::string name;   ///< e.g. "ward.alpha" or "lafortune2.n"
  double lower = 0;   ///< Valid range [lower, upper]; the fit's bounds.
  double upper = 0;
  double typical = 0; ///< A sensible starting value.
  bool colour = false;    ///< An RGB amplitude: the model is linear in it.
  bool log_scale = false; ///< A positive scale (exponent, roughness): fits work on its logarithm.
};

class BrdfModel {
 public:
  BrdfModel() = default;
  explicit BrdfModel(std::vector<BrdfTerm> terms);
  /// Parses "lambertian+ward", "cook-torrance", "lambertian+lafortune:3"; throws
  /// InputError naming the unknown term and listing the known ones.
  static BrdfModel parse(std::string_view spec);

  const std::vector<BrdfTerm>& terms() const { return terms_; }
  std::string spec() const;
  int parameter_count() const { return parameter_count_; }
  std::vector<ParameterInfo> parameters() const;
  std::vector<double> typical_parameters() const;
  /// Reciprocal iff every term is.
  bool reciprocal() const;
  /// Throws InputError naming the first parameter outside its valid range.
  void validate(std::span<const double> params) const;

  /// f_r(w_i, w_o) for local unit directions; rgb receives 3 values.
  template <typename T>
  void eval(const T* params, const T* wi, const T* wo, T* rgb) const;

 private:
  std::vector<BrdfTerm> terms_;
  int parameter_count_ = 0;
};

/// A model with fixed parameter values, usable wherever a Brdf is.
class AnalyticBrdf final : public Brdf {
 public:
  AnalyticBrdf(BrdfModel model, std::vector<double> params);
  std::string name() const override { return model_.spec(); }
  Eigen::Vector3d eval(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const override;
  using Brdf::eval;
  bool reciprocal() const override { return model_.reciprocal(); }
  const BrdfModel& model() const { return model_; }
  const std::vector<double>& params() const { return params_; }

 private:
  BrdfModel model_;
  std::vector<double> params_;
};

// ----------------------------------------------------------------------------
// Term kernels. Each adds its value to rgb[0..2]. wi, wo: local unit vectors.

namespace brdf_kernels {

constexpr double kPi = 3.14159265358979323846;

template <typename T>
void lambertian(const T* p, const T* /*wi*/, const T* /*wo*/, T* rgb) {
  for (int c = 0; c < 3; ++c) rgb[c] += p[c] / T(kPi);
}

template <typename T>
void phong(const T* p, const T* wi, const T* wo, T* rgb) {
  using std::pow;
  // r.v with r the mirror of w_i about the normal: 2 z_i z_o - w_i.w_o.
  const T rv = T(2) * wi[2] * wo[2] - (wi[0] * wo[0] + wi[1] * wo[1] + wi[2] * wo[2]);
  if (!(rv > T(0))) return;
  const T shape = pow(rv, p[3]) / wi[2];
  for (int c = 0; c < 3; ++c) rgb[c] += p[c] * shape;
}

template <typename T>
T cos_theta_h(const T* wi, const T* wo) {
  using std::sqrt;
  const T hx = wi[0] + wo[0], hy = wi[1] + wo[1], hz = wi[2] + wo[2];
  return hz / sqrt(hx * hx + hy * hy + hz * hz);
}

template <typename T>
void blinn_phong(const T* p, const T* wi, const T* wo, T* rgb, bool normalized) {
  using std::pow;
  const T nh = cos_theta_h(wi, wo);
  if (!(nh > T(0))) return;
  T shape = pow(nh, p[3]);
  if (normalized) shape *= (p[3] + T(8)) / T(8 * kPi);
  for (int c = 0; c < 3; ++c) rgb[c] += p[c] * shape;
}

template <typename T>
void lafortune(const T* p, const T* wi, const T* wo, T* rgb, bool anisotropic) {
  using std::pow;
  const T cx = p[3];
  const T cy = anisotropic ? p[4] : p[3];
  const T n = anisotropic ? p[5] : p[4];
  const T base = cx * wi[0] * wo[0] + cy * wi[1] * wo[1] + wi[2] * wo[2];
  if (!(base > T(0))) return;
  using std::log;
  using std::exp;
  T e = n * log(base);
  if (e > T(69)) e = T(69);  // e^69, about 1e30
  const T shape = exp(e);
  for (int c = 0; c < 3; ++c) rgb[c] += p[c] * shape;
}

template <typename T>
void ward(const T* p, const T* wi, const T* wo, T* rgb, bool anisotropic) {
  using std::exp;
  using std::sqrt;
  const T ax = p[3];
  const T ay = anisotropic ? p[4] : p[3];
  const T hx = wi[0] + wo[0], hy = wi[1] + wo[1], hz = wi[2] + wo[2];
  // tan^2(theta_h) cos^2(phi_h) = hx^2 / hz^2 and likewise for y.
  const T e = -(hx * hx / (ax * ax) + hy * hy / (ay * ay)) / (hz * hz);
  const T shape = exp(e) / (T(4 * kPi) * ax * ay * sqrt(wi[2] * wo[2]));
  for (int c = 0; c < 3; ++c) rgb[c] += p[c] * shape;
}

/// Exact unpolarized Fresnel reflectance of a dielectric (eq. 1.18) in the
/// cosine form of Cook and Torrance, well defined at normal incidence.
template <typename T>
T fresnel_dielectric(const T& cos_d, const T& eta) {
  using std::sqrt;
  const T c = cos_d;
  const T g = sqrt(eta * eta - T(1) + c * c);
  const T a = (g - c) / (g + c);
  const T b = (c * (g + c) - T(1)) / (c * (g - c) + T(1));
  return T(0.5) * a * a * (T(1) + b * b);
}

template <typename T>
void cook_torrance(const T* p, const T* wi, const T* wo, T* rgb) {
  using std::exp;
  using std::sqrt;
  const T m = p[3], eta = p[4];
  T hx = wi[0] + wo[0], hy = wi[1] + wo[1], hz = wi[2] + wo[2];
  const T len = sqrt(hx * hx + hy * hy + hz * hz);
  hx /= len; hy /= len; hz /= len;
  const T ch = hz;
  if (!(ch > T(0))) return;
  const T cd = wi[0] * hx + wi[1] * hy + wi[2] * hz;
  const T ch2 = ch * ch;
  const T tan2 = (T(1) - ch2) / ch2;
  const T D = exp(-tan2 / (m * m)) / (T(4) * m * m * ch2 * ch2);
  T G = T(1);
  const T gi = T(2) * ch * wi[2] / cd;
  const T go = T(2) * ch * wo[2] / cd;
  if (gi < G) G = gi;
  if (go < G) G = go;
  const T F = fresnel_dielectric(cd, eta);
  const T shape = D * G * F / (T(kPi) * wi[2] * wo[2]);
  for (int c = 0; c < 3; ++c) rgb[c] += p[c] * shape;
}

}  // namespace brdf_kernels

/// Adds one term's value at `params` (that term's own parameters) to rgb[0..2].
template <typename T>
void eval_term(BrdfTerm term, const T* params, const T* wi, const T* wo, T* rgb) {
  switch (term) {
    case BrdfTerm::Lambertian: brdf_kernels::lambertian(params, wi, wo, rgb); break;
    case BrdfTerm::Phong: brdf_kernels::phong(params, wi, wo, rgb); break;
    case BrdfTerm::BlinnPhong: brdf_kernels::blinn_phong(params, wi, wo, rgb, false); break;
    case BrdfTerm::BlinnPhongNormalized: brdf_kernels::blinn_phong(params, wi, wo, rgb, true); break;
    case BrdfTerm::Lafortune: brdf_kernels::lafortune(params, wi, wo, rgb, false); break;
    case BrdfTerm::LafortuneAniso: brdf_kernels::lafortune(params, wi, wo, rgb, true); break;
    case BrdfTerm::Ward: brdf_kernels::ward(params, wi, wo, rgb, false); break;
    case BrdfTerm::WardAniso: brdf_kernels::ward(params, wi, wo, rgb, true); break;
    case BrdfTerm::CookTorrance: brdf_kernels::cook_torrance(params, wi, wo, rgb); break;
  }
}

template <typename T>
void BrdfModel::eval(const T* params, const T* wi, const T* wo, T* rgb) const {
  rgb[0] = rgb[1] = rgb[2] = T(0);
  if (!(wi[2] > T(0)) || !(wo[2] > T(0))) return;
  const T* p = params;
  for (BrdfTerm term : terms_) {
    eval_term(term, p, wi, wo, rgb);
    p += aptk::parameter_count(term);
  }
}

}  // namespace aptk
