#include "aptk/algorithms/reflectance_sharing.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/frame.h"
#include "aptk/core/half_difference.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixX3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

namespace {

Index angle_count(SharingAngles a) { return a == SharingAngles::HalfDiff2 ? 2 : 3; }

/// Local light and view directions of pixel p; false when either is below min_cosine.
bool local_directions(const ShapeGeometry& g, Index p, const Vector3d& light, const Vector3d& view, double min_cos,
                      Vector3d& wi, Vector3d& wo) {
  const Frame f = g.tangents.cols() ? Frame::from_normal_tangent(g.normals.col(p), g.tangents.col(p))
                                    : Frame::from_normal(g.normals.col(p));
  wi = f.to_local(light);
  wo = f.to_local(view);
  return wi.z() >= min_cos && wo.z() >= min_cos;
}

void angles(SharingAngles a, const Vector3d& wi, const Vector3d& wo, double* out) {
  const HalfDiff hd = reduce_isotropic(to_half_diff(wi, wo));
  out[0] = hd.theta_h;
  out[1] = hd.theta_d;
  if (a == SharingAngles::HalfDiff3) out[2] = hd.phi_d;
}

/// The rotation whose first row is the light colour's direction ("SUV").
Eigen::Matrix3d suv_rotation(const Vector3d& colour) {
  const Vector3d s = colour.normalized();
  const Frame f = Frame::from_normal(s);
  Eigen::Matrix3d R;
  R.row(0) = s.transpose();
  R.row(1) = f.t.transpose();
  R.row(2) = f.b.transpose();
  return R;
}

struct PixelSplit {
  Vector3d albedo = Vector3d::Zero();
  Vector3d num = Vector3d::Zero();  // the albedo's normal equations: albedo = num / den
  double den = 0;
  VectorXd specular;  // N
  bool lit = false, by_colour = false;
};

/// Divides one pixel's radiance into a Lambertian diffuse part and a specular part along the
/// light colour. The diffuse albedo is first fitted robustly: observations that the fit misses
/// by more than the noise (plus the model's tolerance) are highlights or shadows and are left
/// out, keeping at least half of the lit ones. Where the diffuse colour differs from the light's
/// by clearly more than the noise, the dichromatic (SUV) separation takes the specular part of
/// every image with the diffuse colour's own S/|UV| ratio; elsewhere the specular part is the
/// radiance above the robust diffuse fit.
PixelSplit split_pixel(const ShapeGeometry& g, const ShapeImages& im, const SharingOptions& o, const Eigen::Matrix3d& R,
                       const Vector3d& s_hat, Index p) {
  const Index N = Index(im.radiance.size());
  PixelSplit out;
  out.specular = VectorXd::Zero(N);
  if (!im.specular.empty()) {  // given parts
    for (Index i = 0; i < N; ++i) out.specular(i) = std::max(0.0, im.specular[std::size_t(i)](p));
  }
  VectorXd shading(N), gray(N);
  std::vector<char> use(static_cast<std::size_t>(N), 0);
  int lit = 0;
  double bright = 0;
  for (Index i = 0; i < N; ++i) {
    const Vector3d rad = im.radiance[std::size_t(i)].row(p).transpose() - out.specular(i) * s_hat;
    shading(i) = im.irradiance * std::max(0.0, g.normals.col(p).dot(im.lights.col(i))) / std::numbers::pi;
    gray(i) = rad.mean();
    use[std::size_t(i)] = shading(i) > 0 && rad.allFinite();
    lit += use[std::size_t(i)];
    if (use[std::size_t(i)]) bright = std::max(bright, gray(i));
  }
  out.lit = lit > 0 && bright > 0;
  if (!out.lit) return out;
  const Vector3d lc = im.light_colour;
  auto fit = [&](const std::vector<char>& u, const VectorXd& spec) {
    out.num.setZero();
    out.den = 0;
    for (Index i = 0; i < N; ++i)
      if (u[std::size_t(i)]) {
        out.num += shading(i) * (im.radiance[std::size_t(i)].row(p).transpose() - spec(i) * s_hat).cwiseQuotient(lc);
        out.den += shading(i) * shading(i);
      }
    return out.den > 0 ? Vector3d(out.num / out.den) : Vector3d::Zero();
  };
  Vector3d rho = fit(use, out.specular);
  if (!im.specular.empty()) {
    out.albedo = rho.cwiseMax(0.0);
    return out;
  }
  const int keep = std::max(1, (lit + 1) / 2);
  for (int count = lit; count > keep; --count) {
    const double rho_gray = rho.cwiseProduct(lc).mean();
    Index worst = -1;
    double worst_ratio = 1;
    for (Index i = 0; i < N; ++i) {
      if (!use[std::size_t(i)]) continue;
      const double tol = o.outlier_sigmas * im.noise.sigma(gray(i)) + o.model_tolerance * bright;
      const double ratio = std::fabs(gray(i) - shading(i) * rho_gray) / std::max(tol, 1e-300);
      if (ratio > worst_ratio) {
        worst_ratio = ratio;
        worst = i;
      }
    }
    if (worst < 0) break;
    use[std::size_t(worst)] = 0;
    rho = fit(use, out.specular);
  }
  // Colour separation where the diffuse chroma stands clear of the noise.
  const Vector3d d_suv = R * rho.cwiseProduct(lc);
  const double uv = d_suv.tail(2).norm();
  Index top = 0;
  for (Index i = 1; i < N; ++i)
    if (shading(i) > shading(top)) top = i;
  const double snr = shading(top) * uv / im.noise.sigma(shading(top) * rho.cwiseProduct(lc).mean());
  out.by_colour = o.separation == SharingSeparation::Colour ||
                  (o.separation == SharingSeparation::Auto && uv > 0 && snr >= o.separation_snr);
  if (out.by_colour && uv > 0) {
    // kappa = S / |UV| of the diffuse colour. An image without a highlight at the pixel gives it
    // exactly, so the smallest ratio over the images would do without noise; noise biases that
    // minimum low (the albedo with it), so each image's ratio is lifted by its own standard
    // deviation, and kappa never exceeds the robust diffuse fit's own ratio.
    double kappa = std::max(0.0, d_suv(0)) / uv;
    for (Index i = 0; i < N; ++i) {
      if (shading(i) <= 0) continue;
      const Vector3d suv = R * im.radiance[std::size_t(i)].row(p).transpose();
      const double u = suv.tail(2).norm();
      if (!(u > 0)) continue;
      const double ratio = suv(0) / u;
      kappa = std::min(kappa, ratio + im.noise.sigma(gray(i)) * std::sqrt(1 + ratio * ratio) / u);
    }
    kappa = std::max(0.0, kappa);
    for (Index i = 0; i < N; ++i) {
      if (shading(i) <= 0) continue;
      const Vector3d suv = R * im.radiance[std::size_t(i)].row(p).transpose();
      out.specular(i) = std::max(0.0, suv(0) - kappa * suv.tail(2).norm());
    }
    std::vector<char> all(static_cast<std::size_t>(N));
    for (Index i = 0; i < N; ++i) all[std::size_t(i)] = shading(i) > 0;
    rho = fit(all, out.specular);
  } else {
    out.by_colour = false;
  }
  out.albedo = rho.cwiseMax(0.0);
  return out;
}

/// The plain split's specular part: the radiance above (or below) the diffuse prediction, along
/// the light colour.
VectorXd plain_specular(const ShapeGeometry& g, const ShapeImages& im, const Vector3d& s_hat, Index p,
                        const Vector3d& albedo) {
  VectorXd specular(Index(im.radiance.size()));
  for (Index i = 0; i < Index(im.radiance.size()); ++i) {
    const double shading = im.irradiance * std::max(0.0, g.normals.col(p).dot(im.lights.col(i))) / std::numbers::pi;
    // Signed: clamping at 0 would give the noise of a matte pixel a positive mean, which the
    // interpolation would then predict everywhere as a faint sheen.
    specular(i) = shading > 0 ? (im.radiance[std::size_t(i)].row(p).transpose() -
                                 shading * albedo.cwiseProduct(im.light_colour)).dot(s_hat)
                              : 0.0;
  }
  return specular;
}

/// Albedo where a pixel's own lights determine it poorly (lit only at grazing angles, or
/// by few images) borrows from its neighbourhood: the normal equations of the pixels
/// within `radius` (box sums, each pixel weighted by how well its lights determine it)
/// act as a prior of weight `prior` fully lit frontal observations.
Eigen::MatrixX3d share_albedo(const ShapeGeometry& g, const std::vector<PixelSplit>& split, int radius, double prior,
                              double unit) {
  const int H = g.height, W = g.width;
  const Index P = g.pixels();
  Eigen::MatrixX3d out = Eigen::MatrixX3d::Zero(P, 3);
  for (Index p = 0; p < P; ++p) out.row(p) = split[std::size_t(p)].albedo.transpose();
  if (!(prior > 0) || radius < 1) return out;
  // Summed-area tables of num and den over the mask.
  Eigen::MatrixXd sum((H + 1) * (W + 1), 4);
  sum.setZero();
  auto at = [&](int y, int x) { return Index(y) * (W + 1) + x; };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const Index p = Index(y) * W + x;
      Eigen::RowVector4d v = Eigen::RowVector4d::Zero();
      if (g.mask[std::size_t(p)]) v << split[std::size_t(p)].num.transpose(), split[std::size_t(p)].den;
      sum.row(at(y + 1, x + 1)) = v + sum.row(at(y, x + 1)) + sum.row(at(y + 1, x)) - sum.row(at(y, x));
    }
  const double weight = prior * unit * unit;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const Index p = Index(y) * W + x;
      if (!g.mask[std::size_t(p)]) continue;
      const int y0 = std::max(0, y - radius), y1 = std::min(H, y + radius + 1), x0 = std::max(0, x - radius),
                x1 = std::min(W, x + radius + 1);
      const Eigen::RowVector4d box = sum.row(at(y1, x1)) - sum.row(at(y0, x1)) - sum.row(at(y1, x0)) + sum.row(at(y0, x0));
      if (!(box(3) > 0)) continue;
      const Vector3d neighbourhood = box.head(3).transpose() / box(3);
      const PixelSplit& s = split[std::size_t(p)];
      out.row(p) = ((s.num + weight * neighbourhood) / (s.den + weight)).cwiseMax(0.0).transpose();
    }
  return out;
}

}  // namespace

void ShapeGeometry::validate() const {
  const Index p = pixels();
  if (height <= 0 || width <= 0) throw InputError(concat("geometry: the image grid is ", height, " x ", width));
  if (tangents.cols() != 0 && tangents.cols() != p)
    throw InputError(concat("geometry: ", tangents.cols(), " tangents for ", p, " pixels; give one per pixel or none"));
  if (positions.cols() != p || normals.cols() != p || Index(mask.size()) != p)
    throw InputError(concat("geometry: positions, normals and mask must have ", p, " pixels (", height, " x ", width,
                            "); got ", positions.cols(), ", ", normals.cols(), ", ", mask.size()));
  for (Index i = 0; i < p; ++i) {
    if (!mask[std::size_t(i)]) continue;
    if (!positions.col(i).allFinite()) throw InputError(concat("geometry: pixel ", i, " has a non-finite position"));
    if (!(std::fabs(normals.col(i).norm() - 1) < 1e-3))
      throw InputError(concat("geometry: the normal of pixel ", i, " has length ", normals.col(i).norm(), ", expected 1"));
  }
}

void ShapeImages::validate(const ShapeGeometry& g) const {
  const Index n = Index(radiance.size());
  if (n == 0) throw InputError("images: none given");
  if (lights.cols() != n || views.cols() != n)
    throw InputError(concat("images: ", n, " images but ", lights.cols(), " lights and ", views.cols(), " views"));
  for (Index i = 0; i < n; ++i) {
    if (radiance[std::size_t(i)].rows() != g.pixels())
      throw InputError(concat("images: image ", i, " has ", radiance[std::size_t(i)].rows(), " pixels, the geometry ",
                              g.pixels()));
    for (const auto* d : {&lights, &views})
      if (!(std::fabs(d->col(i).norm() - 1) < 1e-3))
        throw InputError(concat("images: the ", d == &lights ? "light" : "view", " direction of image ", i,
                                " has length ", d->col(i).norm(), ", expected a unit vector"));
  }
  if (!specular.empty() && Index(specular.size()) != n)
    throw InputError(concat("images: ", specular.size(), " specular parts for ", n, " images"));
  for (std::size_t i = 0; i < specular.size(); ++i)
    if (specular[i].size() != g.pixels())
      throw InputError(concat("images: specular part ", i, " has ", specular[i].size(), " pixels, the geometry ",
                              g.pixels()));
  if (!(light_colour.minCoeff() > 0)) throw InputError("images: the light colour must be positive in every channel");
  if (!(irradiance > 0)) throw InputError(concat("images: irradiance = ", irradiance, ", must be > 0"));
}

std::string_view to_string(SharingSeparation s) noexcept {
  switch (s) {
    case SharingSeparation::Auto: return "auto";
    case SharingSeparation::Colour: return "colour";
    case SharingSeparation::Plain: return "plain";
  }
  return "?";
}

SharingSeparation parse_sharing_separation(std::string_view name) {
  if (name == "auto") return SharingSeparation::Auto;
  if (name == "colour" || name == "color") return SharingSeparation::Colour;
  if (name == "plain") return SharingSeparation::Plain;
  throw InputError(concat("separation '", name, "': expected auto, colour or plain"));
}

ShapeImages ShapeImages::select(const std::vector<Index>& indices) const {
  const Index n = Index(radiance.size());
  if (lights.cols() != n || views.cols() != n)  // the columns are read below
    throw InputError(concat("images: ", n, " images but ", lights.cols(), " lights and ", views.cols(), " views"));
  std::vector<char> seen(static_cast<std::size_t>(n), 0);
  ShapeImages out;
  out.light_colour = light_colour;
  out.irradiance = irradiance;
  out.lights.resize(3, Index(indices.size()));
  out.views.resize(3, Index(indices.size()));
  for (std::size_t k = 0; k < indices.size(); ++k) {
    const Index i = indices[k];
    if (i < 0 || i >= n) throw InputError(concat("images: index ", i, " is outside 0..", n - 1));
    if (seen[std::size_t(i)]++) throw InputError(concat("images: index ", i, " is listed twice"));
    out.radiance.push_back(radiance[std::size_t(i)]);
    out.lights.col(Index(k)) = lights.col(i);
    out.views.col(Index(k)) = views.col(i);
    if (!specular.empty()) out.specular.push_back(specular[std::size_t(i)]);
  }
  return out;
}

ShapeImages ShapeImages::others(const std::vector<Index>& indices) const {
  select(indices);  // checks them
  std::vector<Index> rest;
  for (Index i = 0; i < Index(radiance.size()); ++i)
    if (std::find(indices.begin(), indices.end(), i) == indices.end()) rest.push_back(i);
  return select(rest);
}

void SharingOptions::validate() const {
  if (neighbors < 1) throw InputError(concat("SharingOptions::neighbors = ", neighbors, ": must be >= 1"));
  if (!(alpha >= 0)) throw InputError(concat("SharingOptions::alpha = ", alpha, ": must be >= 0 (0 = cross-validate)"));
  if (alpha == 0 && alpha_candidates.empty()) throw InputError("SharingOptions::alpha_candidates is empty");
  for (double a : alpha_candidates)
    if (!(a > 0)) throw InputError(concat("SharingOptions::alpha_candidates holds ", a, ", every candidate must be > 0"));
  if (!(min_cosine > 0 && min_cosine < 1))
    throw InputError(concat("SharingOptions::min_cosine = ", min_cosine, ": must be in (0, 1)"));
  if (cv_queries < 1) throw InputError(concat("SharingOptions::cv_queries = ", cv_queries, ": must be >= 1"));
  if (!(specular_gain <= 1)) throw InputError(concat("SharingOptions::specular_gain = ", specular_gain, ": must be <= 1 (< 0: cross-validate)"));
  if (cv_widen < 0) throw InputError(concat("SharingOptions::cv_widen = ", cv_widen, ": must be >= 0"));
  if (albedo_radius < 0) throw InputError(concat("SharingOptions::albedo_radius = ", albedo_radius, ": must be >= 0"));
  for (auto [name, v] : {std::pair{"separation_snr", separation_snr}, {"outlier_sigmas", outlier_sigmas},
                         {"model_tolerance", model_tolerance}, {"albedo_prior", albedo_prior}})
    if (!(v >= 0 && std::isfinite(v))) throw InputError(concat("SharingOptions::", name, " = ", v, ": must be finite and >= 0"));
  RbfOptions r;
  r.kernel = kernel;
  r.degree = degree;
  r.smoothing = smoothing;
  r.validate(3 + angle_count(angles));
}

OptionValues SharingOptions::describe() const {
  std::string candidates;
  for (double a : alpha_candidates) candidates += (candidates.empty() ? "" : ",") + concat(a);
  return {{"angles", angles == SharingAngles::HalfDiff2 ? "2" : "3"},
          {"kernel", std::string(to_string(kernel))},
          {"degree", std::to_string(degree)},
          {"smoothing", concat(smoothing)},
          {"neighbors", std::to_string(neighbors)},
          {"alpha", concat(alpha)},
          {"alpha_candidates", candidates},
          {"min_cosine", concat(min_cosine)},
          {"cv_queries", std::to_string(cv_queries)},
          {"separation", std::string(to_string(separation))},
          {"separation_snr", concat(separation_snr)},
          {"outlier_sigmas", concat(outlier_sigmas)},
          {"model_tolerance", concat(model_tolerance)},
          {"albedo_radius", std::to_string(albedo_radius)},
          {"albedo_prior", concat(albedo_prior)},
          {"specular_gain", concat(specular_gain)},
          {"cv_widen", std::to_string(cv_widen)},
          {"range_margin", concat(range_margin)},
          {"threads", std::to_string(threads)}};
}

namespace {

RbfOptions rbf_options(const SharingOptions& o, double alpha) {
  RbfOptions r;
  r.kernel = o.kernel;
  r.degree = o.degree;
  r.smoothing = o.smoothing;
  r.neighbors = o.neighbors;
  r.range_margin = o.range_margin;
  r.threads = o.threads;
  r.axis_scale = VectorXd::Ones(3 + angle_count(o.angles));
  r.axis_scale.head(3).setConstant(alpha);
  return r;
}

}  // namespace

void SharedReflectance::build_interpolator() {
  rbf.emplace(samples.rightCols(samples.cols() - 1), specular, rbf_options(options, options.alpha));
}

VectorXd SharedReflectance::specular_at(const std::vector<Index>& pixels, const Vector3d& light,
                                        const Vector3d& view) const {
  APTK_CHECK(rbf.has_value(), "build_interpolator() first");
  const Index A = angle_count(options.angles);
  MatrixXd Z = MatrixXd::Zero(Index(pixels.size()), 3 + A);
  std::vector<char> valid(pixels.size(), 0);
  for (std::size_t k = 0; k < pixels.size(); ++k) {
    const Index p = pixels[k];
    Z.row(Index(k)).head(3) = geometry.positions.col(p).transpose();
    Vector3d wi, wo;
    valid[k] = local_directions(geometry, p, light, view, 1e-6, wi, wo);
    if (!valid[k]) continue;
    double a[3];
    angles(options.angles, wi, wo, a);
    for (Index j = 0; j < A; ++j) Z(Index(k), 3 + j) = a[j];
  }
  VectorXd v = (*rbf)(Z).col(0);
  // A query whose local RBF system was singular (NaN) predicts no specular part. The part is
  // signed (the plain split's residuals are); eval() and render() keep the total at >= 0.
  const double gain = options.specular_gain < 0 ? 1.0 : options.specular_gain;
  for (std::size_t k = 0; k < pixels.size(); ++k)
    v(Index(k)) = valid[k] && std::isfinite(v(Index(k))) ? gain * v(Index(k)) : 0.0;
  return v;
}

Vector3d SharedReflectance::eval(Index pixel, const Vector3d& light, const Vector3d& view) const {
  APTK_CHECK(pixel >= 0 && pixel < geometry.pixels(), "pixel ", pixel, " outside 0..", geometry.pixels() - 1);
  const double fs = specular_at({pixel}, light, view)(0);
  return (albedo.row(pixel).transpose() / std::numbers::pi + Vector3d::Constant(fs)).cwiseMax(0.0);
}

MatrixX3d SharedReflectance::render(const Vector3d& light, const Vector3d& view, double irradiance) const {
  std::vector<Index> lit;
  for (Index p = 0; p < geometry.pixels(); ++p) {
    Vector3d wi, wo;
    if (geometry.mask[std::size_t(p)] && local_directions(geometry, p, light, view, 1e-6, wi, wo))
      lit.push_back(p);
  }
  MatrixX3d out = render_lambertian(geometry, albedo, light, light_colour, irradiance);
  const VectorXd fs = specular_at(lit, light, view);
  for (std::size_t k = 0; k < lit.size(); ++k) {
    const Index p = lit[k];
    const double cos_i = geometry.normals.col(p).dot(light);
    out.row(p) = (out.row(p) + (irradiance * cos_i * fs(Index(k))) * light_colour.transpose()).cwiseMax(0.0);
  }
  return out;
}

MatrixX3d render_lambertian(const ShapeGeometry& g, const MatrixX3d& albedo, const Vector3d& light,
                            const Vector3d& light_colour, double irradiance) {
  MatrixX3d out = MatrixX3d::Zero(g.pixels(), 3);
  for (Index p = 0; p < g.pixels(); ++p) {
    if (!g.mask[std::size_t(p)]) continue;
    const double c = g.normals.col(p).dot(light);
    if (c > 0) out.row(p) = (irradiance * c / std::numbers::pi) * albedo.row(p).cwiseProduct(light_colour.transpose());
  }
  return out;
}

MatrixX3d lambertian_per_pixel(const ShapeGeometry& g, const ShapeImages& im) {
  g.validate();
  im.validate(g);
  MatrixX3d albedo = MatrixX3d::Zero(g.pixels(), 3);
  for (Index p = 0; p < g.pixels(); ++p) {
    if (!g.mask[std::size_t(p)]) continue;
    Vector3d num = Vector3d::Zero();
    double den = 0;
    for (std::size_t i = 0; i < im.radiance.size(); ++i) {
      const double a = im.irradiance * std::max(0.0, g.normals.col(p).dot(im.lights.col(Index(i)))) / std::numbers::pi;
      num += a * im.radiance[i].row(p).transpose();
      den += a * a;
    }
    if (den > 0) albedo.row(p) = (num / den).cwiseQuotient(im.light_colour).transpose();
  }
  return albedo;
}

SharedReflectance share_reflectance(const ShapeGeometry& g, const ShapeImages& im, const SharingOptions& o) {
  Stopwatch clock;
  ThreadScope threads(o.threads);
  const ProgressCallback& progress = o.progress;
  g.validate();
  im.validate(g);
  o.validate();
  const Index N = Index(im.radiance.size()), P = g.pixels(), A = angle_count(o.angles);
  const Eigen::Matrix3d R = suv_rotation(im.light_colour);
  const double colour_norm = im.light_colour.norm();
  const Vector3d s_hat = im.light_colour / colour_norm;

  SharedReflectance out;
  out.geometry = g;
  out.light_colour = im.light_colour;
  out.options = o;
  out.options.progress = nullptr;  // the model keeps its parameters, not the caller's callback
  out.summary.method = "reflectance-sharing";
  out.summary.options = o.describe();
  out.summary.threads_requested = o.threads;
  out.summary.threads_used = ThreadScope::current();

  // 1-2. Diffuse albedo and the specular magnitude m along the light colour, per pixel and image.
  MatrixXd m = MatrixXd::Zero(P, N);  // P x N
  std::vector<PixelSplit> split(static_cast<std::size_t>(P));
  for (Index p = 0; p < P; ++p) {
    if (!g.mask[std::size_t(p)]) continue;
    split[std::size_t(p)] = split_pixel(g, im, o, R, s_hat, p);
    if (split[std::size_t(p)].lit && !split[std::size_t(p)].by_colour && im.specular.empty()) ++out.inseparable_pixels;
  }
  out.albedo = share_albedo(g, split, o.albedo_radius, o.albedo_prior, im.irradiance / std::numbers::pi);
  for (Index p = 0; p < P; ++p) {
    if (!g.mask[std::size_t(p)]) continue;
    const PixelSplit& sp = split[std::size_t(p)];
    if (!im.specular.empty() || sp.by_colour) m.row(p) = sp.specular.transpose();
    else if (sp.lit) m.row(p) = plain_specular(g, im, s_hat, p, out.albedo.row(p).transpose()).transpose();
  }

  // 3. Specular samples in the joint domain.
  std::vector<double> rows;
  std::vector<double> values;
  std::vector<Index> image_of;
  for (Index i = 0; i < N; ++i)
    for (Index p = 0; p < P; ++p) {
      if (!g.mask[std::size_t(p)]) continue;
      Vector3d wi, wo;
      if (!local_directions(g, p, im.lights.col(i), im.views.col(i), o.min_cosine, wi, wo)) {
        ++out.masked_samples;
        continue;
      }
      if (!im.radiance[std::size_t(i)].row(p).allFinite()) {
        ++out.masked_samples;
        continue;
      }
      rows.push_back(double(p));
      for (int k = 0; k < 3; ++k) rows.push_back(g.positions(k, p));
      double a[3];
      angles(o.angles, wi, wo, a);
      for (Index k = 0; k < A; ++k) rows.push_back(a[k]);
      values.push_back(m(p, i) / (im.irradiance * wi.z() * colour_norm));
      image_of.push_back(i);
    }
  const Index S = Index(values.size()), cols = 1 + 3 + A;
  if (S < o.neighbors + 1)
    throw InputError(concat("reflectance sharing: only ", S, " lit samples for SharingOptions::neighbors = ", o.neighbors,
                            ": use more images or fewer neighbours"));
  out.samples = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(rows.data(), S,
                                                                                                           cols);
  out.specular = Eigen::Map<const VectorXd>(values.data(), S);

  // 4. alpha: extents put spatial and angular axes on one footing, cross-validation picks the factor.
  const MatrixXd Z = out.samples.rightCols(cols - 1);
  const double spatial = (Z.leftCols(3).colwise().maxCoeff() - Z.leftCols(3).colwise().minCoeff()).maxCoeff();
  const double angular = (Z.rightCols(A).colwise().maxCoeff() - Z.rightCols(A).colwise().minCoeff()).maxCoeff();
  const double unit = spatial > 0 && angular > 0 ? angular / spatial : 1.0;
  if (o.alpha > 0) {
    out.options.alpha = o.alpha;
  } else if (N < 2) {
    std::vector<double> c = o.alpha_candidates;
    std::sort(c.begin(), c.end());
    out.options.alpha = c[c.size() / 2] * unit;
  } else {
    // The held-out splits do not depend on alpha: build them once.
    struct Fold {
      MatrixXd train_points, test_points;
      VectorXd train_values, test_values;
    };
    std::vector<Fold> folds;
    for (Index held = 0; held < N; ++held) {
      std::vector<Index> train, test;
      for (Index s = 0; s < S; ++s) (image_of[std::size_t(s)] == held ? test : train).push_back(s);
      if (test.empty() || Index(train.size()) <= o.neighbors) continue;
      const Index stride = std::max<Index>(1, Index(test.size()) / o.cv_queries);
      Fold f{MatrixXd(Index(train.size()), cols - 1), MatrixXd((Index(test.size()) + stride - 1) / stride, cols - 1),
             VectorXd(Index(train.size())), VectorXd()};
      f.test_values.resize(f.test_points.rows());
      for (std::size_t k = 0; k < train.size(); ++k) {
        f.train_points.row(Index(k)) = Z.row(train[k]);
        f.train_values(Index(k)) = out.specular(train[k]);
      }
      for (Index k = 0; k < f.test_points.rows(); ++k) {
        f.test_points.row(k) = Z.row(test[std::size_t(k * stride)]);
        f.test_values(k) = out.specular(test[std::size_t(k * stride)]);
      }
      folds.push_back(std::move(f));
    }
    std::vector<double> grid = o.alpha_candidates;
    std::sort(grid.begin(), grid.end());
    ProgressReporter bar(progress, "cross-validation", (grid.size() + std::size_t(o.cv_widen)) * folds.size());
    std::size_t step = 0;
    Index singular = 0;  // held-out queries whose local system was singular, over all candidates
    struct Score {
      double rms = std::numeric_limits<double>::infinity(), gain = 1;
    };
    // One candidate: held-out RMS of the (clamped) predictions and the least-squares gain on them.
    auto score = [&](double alpha) -> std::optional<Score> {
      double pt = 0, pp = 0, tt = 0;
      Index count = 0;
      for (const Fold& f : folds) {
        const RbfInterpolator r(f.train_points, f.train_values, rbf_options(o, alpha));
        Summary rs;
        const VectorXd predicted = r.evaluate(f.test_points, &rs).col(0);
        for (Index k = 0; k < predicted.size(); ++k) {
          if (!std::isfinite(predicted(k))) {
            ++singular;
            continue;
          }
          const double v = predicted(k), t = f.test_values(k);
          pt += v * t;
          pp += v * v;
          tt += t * t;
          ++count;
        }
        if (!bar.update(++step, concat("alpha ", alpha))) return std::nullopt;
      }
      Score sc;
      if (count == 0) return sc;
      sc.gain = o.specular_gain >= 0 ? o.specular_gain : (pp > 0 ? std::clamp(pt / pp, 0.0, 1.0) : 0.0);
      sc.rms = std::sqrt(std::max(0.0, tt - 2 * sc.gain * pt + sc.gain * sc.gain * pp) / double(count));
      return sc;
    };
    auto cancelled = [&] {
      out.summary.status = Status::Cancelled;
      out.summary.message = "cancelled by the progress callback during cross-validation";
      out.summary.total_seconds = clock.seconds();
      return out;
    };
    std::vector<std::pair<double, Score>> scored;
    for (double c : grid) {
      const auto sc = score(c * unit);
      if (!sc) return cancelled();
      scored.emplace_back(c * unit, *sc);
    }
    auto best_index = [&] {
      std::size_t b = 0;
      for (std::size_t i = 1; i < scored.size(); ++i)
        if (scored[i].second.rms < scored[b].second.rms) b = i;
      return b;
    };
    // A winner at the grid's edge may not be the optimum: widen the grid beyond it.
    int widened = 0;
    for (; widened < o.cv_widen && scored.size() > 1; ++widened) {
      const std::size_t b = best_index();
      if (b != 0 && b != scored.size() - 1) break;
      const double alpha = b == 0 ? scored.front().first / 4 : scored.back().first * 4;
      const auto sc = score(alpha);
      if (!sc) return cancelled();
      if (b == 0) scored.insert(scored.begin(), {alpha, *sc});
      else scored.emplace_back(alpha, *sc);
    }
    const std::size_t b = best_index();
    for (const auto& [alpha, sc] : scored) out.cross_validation.push_back({alpha, sc.rms});
    out.options.alpha = scored[b].first;
    out.options.specular_gain = scored[b].second.gain;
    out.summary.set_used("specular_gain", concat(out.options.specular_gain));
    if (widened > 0) out.summary.message += concat("alpha's grid widened ", widened, " times beyond its edge; ");
    if (scored.size() > 1 && (b == 0 || b == scored.size() - 1))
      out.summary.message += concat("the best alpha ", scored[b].first, " is still at the grid's ",
                                    b == 0 ? "low" : "high", " edge (SharingOptions::alpha_candidates); ");
    if (singular > 0)
      out.summary.message += concat(singular, " held-out predictions had a singular local system and were not scored; ");
    out.summary.iterations = int(scored.size());
  }
  out.build_interpolator();
  out.summary.set_used("alpha", concat(out.options.alpha));
  if (out.options.specular_gain < 0) out.options.specular_gain = 1;
  out.summary.message += concat(out.samples.rows(), " samples (", out.masked_samples, " masked), alpha ", out.options.alpha,
                                ", specular gain ", out.options.specular_gain);
  out.summary.status = out.rbf->summary().status;
  if (!out.rbf->summary().usable()) out.summary.message += "; " + out.rbf->summary().message;
  out.summary.total_seconds = clock.seconds();
  return out;
}

}  // namespace aptk
