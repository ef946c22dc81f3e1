#include "aptk/core/brdf_model.h"

#include <limits>
#include <omp.h>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;

Eigen::Matrix3Xd Brdf::eval(const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo) const {
  APTK_CHECK_EQ(wi.cols(), wo.cols());
  Eigen::Matrix3Xd out(3, wi.cols());
#pragma omp parallel for schedule(static) if (wi.cols() > 4096)
  for (Eigen::Index j = 0; j < wi.cols(); ++j) out.col(j) = eval(Eigen::Vector3d(wi.col(j)), Eigen::Vector3d(wo.col(j)));
  return out;
}

namespace {
struct TermName {
  BrdfTerm term;
  std::string_view name;
};
constexpr TermName kTerms[] = {
    {BrdfTerm::Lambertian, "lambertian"},
    {BrdfTerm::Phong, "phong"},
    {BrdfTerm::BlinnPhong, "blinn-phong"},
    {BrdfTerm::BlinnPhongNormalized, "blinn-phong-normalized"},
    {BrdfTerm::Lafortune, "lafortune"},
    {BrdfTerm::LafortuneAniso, "lafortune-aniso"},
    {BrdfTerm::Ward, "ward"},
    {BrdfTerm::WardAniso, "ward-aniso"},
    {BrdfTerm::CookTorrance, "cook-torrance"},
};
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

std::string_view to_string(BrdfTerm term) noexcept {
  for (const auto& t : kTerms)
    if (t.term == term) return t.name;
  return "?";
}

int parameter_count(BrdfTerm term) noexcept {
  switch (term) {
    case BrdfTerm::Lambertian: return 3;
    case BrdfTerm::Phong:
    case BrdfTerm::BlinnPhong:
    case BrdfTerm::BlinnPhongNormalized:
    case BrdfTerm::Ward: return 4;
    case BrdfTerm::Lafortune:
    case BrdfTerm::WardAniso:
    case BrdfTerm::CookTorrance: return 5;
    case BrdfTerm::LafortuneAniso: return 6;
  }
  return 0;
}

bool reciprocal(BrdfTerm term) noexcept { return term != BrdfTerm::Phong; }

BrdfModel::BrdfModel(std::vector<BrdfTerm> terms) : terms_(std::move(terms)) {
  for (BrdfTerm t : terms_) parameter_count_ += aptk::parameter_count(t);
}

BrdfModel BrdfModel::parse(std::string_view spec) {
  std::vector<BrdfTerm> terms;
  std::size_t start = 0;
  if (spec.empty()) throw InputError("empty BRDF model; expected e.g. 'lambertian+ward'");
  while (start <= spec.size()) {
    std::size_t plus = spec.find('+', start);
    if (plus == std::string_view::npos) plus = spec.size();
    std::string_view part = spec.substr(start, plus - start);
    int count = 1;
    if (const auto colon = part.find(':'); colon != std::string_view::npos) {
      const std::string n(part.substr(colon + 1));
      char* end = nullptr;
      const long v = std::strtol(n.c_str(), &end, 10);
      if (n.empty() || *end != '\0' || v < 1 || v > 16)
        throw InputError(concat("BRDF model '", spec, "': repeat count '", n, "' must be an integer in 1..16"));
      count = int(v);
      part = part.substr(0, colon);
    }
    bool found = false;
    for (const auto& t : kTerms)
      if (t.name == part) {
        for (int i = 0; i < count; ++i) terms.push_back(t.term);
        found = true;
      }
    if (!found) {
      std::string known;
      for (const auto& t : kTerms) known += (known.empty() ? "" : ", ") + std::string(t.name);
      throw InputError(concat("BRDF model '", spec, "': unknown term '", part, "'; known terms: ", known));
    }
    start = plus + 1;
  }
  return BrdfModel(std::move(terms));
}

std::string BrdfModel::spec() const {
  std::string s;
  for (std::size_t i = 0; i < terms_.size();) {
    std::size_t j = i;
    while (j < terms_.size() && terms_[j] == terms_[i]) ++j;
    if (!s.empty()) s += '+';
    s += to_string(terms_[i]);
    if (j - i > 1) s += ":" + std::to_string(j - i);
    i = j;
  }
  return s;
}

bool BrdfModel::reciprocal() const {
  for (BrdfTerm t : terms_)
    if (!aptk::reciprocal(t)) return false;
  return true;
}

std::vector<ParameterInfo> BrdfModel::parameters() const {
  std::vector<ParameterInfo> out;
  int index[16] = {0};
  for (BrdfTerm t : terms_) {
    const int k = ++index[int(t)];
    std::string prefix(to_string(t));
    int same = 0;
    for (BrdfTerm u : terms_) same += u == t;
    if (same > 1) prefix += std::to_string(k);
    prefix += ".";
    auto colour = [&](const char* base, double upper, double typical) {
      for (const char* ch : {"r", "g", "b"}) out.push_back({prefix + base + "_" + ch, 0.0, upper, typical, true, false});
    };
    switch (t) {
      case BrdfTerm::Lambertian: colour("rho", 1.0, 0.5); break;
      case BrdfTerm::Phong:
      case BrdfTerm::BlinnPhong:
      case BrdfTerm::BlinnPhongNormalized:
        colour("ks", kInf, 0.2);
        out.push_back({prefix + "n", 1e-3, 1e5, 50.0, false, true});
        break;
      // Ranges hold the published fits of real materials: exponents up to about 2e4 for metals
      // (Lafortune et al. 1997, Ngan et al. 2005), and |C_xy / C_z| far above 1 for lobes
      // near grazing (C_z about 1e-10 in the unnormalized form).
      case BrdfTerm::Lafortune:
        colour("rho", kInf, 0.3);
        out.push_back({prefix + "c_xy", -1e3, 1e3, -1.0});
        out.push_back({prefix + "n", 1e-3, 1e5, 20.0, false, true});
        break;
      case BrdfTerm::LafortuneAniso:
        colour("rho", kInf, 0.3);
        out.push_back({prefix + "c_x", -1e3, 1e3, -1.0});
        out.push_back({prefix + "c_y", -1e3, 1e3, -1.0});
        out.push_back({prefix + "n", 1e-3, 1e5, 20.0, false, true});
        break;
      case BrdfTerm::Ward:
        colour("rho_s", kInf, 0.1);
        out.push_back({prefix + "alpha", 1e-3, 1.0, 0.2, false, true});
        break;
      case BrdfTerm::WardAniso:
        colour("rho_s", kInf, 0.1);
        out.push_back({prefix + "alpha_x", 1e-3, 1.0, 0.2, false, true});
        out.push_back({prefix + "alpha_y", 1e-3, 1.0, 0.2, false, true});
        break;
      case BrdfTerm::CookTorrance:
        colour("ks", kInf, 0.5);
        out.push_back({prefix + "m", 1e-3, 1.0, 0.3, false, true});
        out.push_back({prefix + "eta", 1.0 + 1e-6, 4.0, 1.5});
        break;
    }
  }
  return out;
}

std::vector<double> BrdfModel::typical_parameters() const {
  std::vector<double> p;
  for (const auto& info : parameters()) p.push_back(info.typical);
  return p;
}

void BrdfModel::validate(std::span<const double> params) const {
  if (int(params.size()) != parameter_count_)
    throw InputError(concat("BRDF model '", spec(), "' takes ", parameter_count_, " parameters, got ", params.size()));
  const auto info = parameters();
  for (std::size_t i = 0; i < info.size(); ++i)
    if (!(params[i] >= info[i].lower && params[i] <= info[i].upper))
      throw InputError(concat("BRDF model '", spec(), "': parameter ", info[i].name, " = ", params[i],
                              " is outside its valid range [", info[i].lower, ", ", info[i].upper, "]"));
}

AnalyticBrdf::AnalyticBrdf(BrdfModel model, std::vector<double> params)
    : model_(std::move(model)), params_(std::move(params)) {
  model_.validate(params_);
}

Eigen::Vector3d AnalyticBrdf::eval(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const {
  Eigen::Vector3d rgb;
  model_.eval(params_.data(), wi.data(), wo.data(), rgb.data());
  return rgb;
}

}  // namespace aptk
