#include "aptk/algorithms/reflectance_sharing.h"

#include <algorithm>
#include <cmath>
#include <numbers>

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

void SharingOptions::validate() const {
  if (neighbors < 1) throw InputError(concat("SharingOptions::neighbors = ", neighbors, ": must be >= 1"));
  if (!(alpha >= 0)) throw InputError(concat("SharingOptions::alpha = ", alpha, ": must be >= 0 (0 = cross-validate)"));
  if (alpha == 0 && alpha_candidates.empty()) throw InputError("SharingOptions::alpha_candidates is empty");
  for (double a : alpha_candidates)
    if (!(a > 0)) throw InputError(concat("SharingOptions::alpha_candidates holds ", a, ", every candidate must be > 0"));
  if (!(min_cosine > 0 && min_cosine < 1))
    throw InputError(concat("SharingOptions::min_cosine = ", min_cosine, ": must be in (0, 1)"));
  if (cv_queries < 1) throw InputError(concat("SharingOptions::cv_queries = ", cv_queries, ": must be >= 1"));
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
          {"threads", std::to_string(threads)}};
}

namespace {

RbfOptions rbf_options(const SharingOptions& o, double alpha) {
  RbfOptions r;
  r.kernel = o.kernel;
  r.degree = o.degree;
  r.smoothing = o.smoothing;
  r.neighbors = o.neighbors;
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
  // max(0, NaN) is 0: a query whose local RBF system was singular predicts no specular part.
  for (std::size_t k = 0; k < pixels.size(); ++k) v(Index(k)) = valid[k] ? std::max(0.0, v(Index(k))) : 0.0;
  return v;
}

Vector3d SharedReflectance::eval(Index pixel, const Vector3d& light, const Vector3d& view) const {
  APTK_CHECK(pixel >= 0 && pixel < geometry.pixels(), "pixel ", pixel, " outside 0..", geometry.pixels() - 1);
  const double fs = specular_at({pixel}, light, view)(0);
  return albedo.row(pixel).transpose() / std::numbers::pi + Vector3d::Constant(fs);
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
    out.row(p) += (irradiance * cos_i * fs(Index(k))) * light_colour.transpose();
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

  // 1. Separation: the specular magnitude m along the light colour, per image and pixel.
  MatrixXd m = MatrixXd::Zero(P, N);  // P x N
  for (Index p = 0; p < P; ++p) {
    if (!g.mask[std::size_t(p)]) continue;
    if (!im.specular.empty()) {
      for (Index i = 0; i < N; ++i) m(p, i) = std::max(0.0, im.specular[std::size_t(i)](p));
      continue;
    }
    double kappa = std::numeric_limits<double>::infinity();
    bool lit = false;
    std::vector<Vector3d> suv(static_cast<std::size_t>(N), Vector3d::Zero());
    for (Index i = 0; i < N; ++i) {
      if (g.normals.col(p).dot(im.lights.col(i)) <= 0) continue;
      suv[std::size_t(i)] = R * im.radiance[std::size_t(i)].row(p).transpose();
      const double s = suv[std::size_t(i)](0), uv = suv[std::size_t(i)].tail(2).norm();
      lit = lit || s > 0;
      if (uv > 1e-6 * std::max(1e-12, std::fabs(s))) kappa = std::min(kappa, s / uv);
    }
    if (!std::isfinite(kappa)) {  // no colour contrast: the diffuse colour is the light's
      if (lit) ++out.inseparable_pixels;
      continue;
    }
    for (Index i = 0; i < N; ++i)  // unlit images have suv = 0 and keep m = 0
      m(p, i) = std::max(0.0, suv[std::size_t(i)](0) - kappa * suv[std::size_t(i)].tail(2).norm());
  }

  // 2. Diffuse albedo per pixel from the radiance less the specular part.
  out.albedo = MatrixX3d::Zero(P, 3);
  for (Index p = 0; p < P; ++p) {
    if (!g.mask[std::size_t(p)]) continue;
    Vector3d num = Vector3d::Zero();
    double den = 0;
    for (Index i = 0; i < N; ++i) {
      const double a = im.irradiance * std::max(0.0, g.normals.col(p).dot(im.lights.col(i))) / std::numbers::pi;
      num += a * (im.radiance[std::size_t(i)].row(p).transpose() - m(p, i) * s_hat);
      den += a * a;
    }
    if (den > 0) out.albedo.row(p) = (num / den).cwiseQuotient(im.light_colour).cwiseMax(0.0).transpose();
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
    ProgressReporter bar(progress, "cross-validation", o.alpha_candidates.size() * folds.size());
    std::size_t step = 0;
    double best = std::numeric_limits<double>::infinity();
    Index singular = 0;  // held-out queries whose local system was singular, over all candidates
    for (double c : o.alpha_candidates) {
      const double alpha = c * unit;
      double err = 0;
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
          const double e = std::max(0.0, predicted(k)) - f.test_values(k);
          err += e * e;
          ++count;
        }
        if (!bar.update(++step, concat("alpha ", alpha))) {
          out.summary.status = Status::Cancelled;
          out.summary.message = "cancelled by the progress callback during cross-validation";
          out.summary.total_seconds = clock.seconds();
          return out;
        }
      }
      const double rms = count ? std::sqrt(err / double(count)) : std::numeric_limits<double>::infinity();
      out.cross_validation.push_back({alpha, rms});
      if (rms < best) {
        best = rms;
        out.options.alpha = alpha;
      }
    }
    out.summary.iterations = int(o.alpha_candidates.size());
    if (singular > 0)
      out.summary.message = concat(singular, " held-out predictions had a singular local system and were not scored; ");
  }
  out.build_interpolator();
  out.summary.set_used("alpha", concat(out.options.alpha));
  out.summary.message += concat(out.samples.rows(), " samples (", out.masked_samples, " masked), alpha ", out.options.alpha);
  out.summary.status = out.rbf->summary().status;
  if (!out.rbf->summary().usable()) out.summary.message += "; " + out.rbf->summary().message;
  out.summary.total_seconds = clock.seconds();
  return out;
}

}  // namespace aptk
