#include "aptk/algorithms/photometric_stereo.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <numbers>
#include <string>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"
#include "aptk/core/parallel.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::VectorXd;

void PhotometricStereoOptions::validate() const {
  if (!(shadow_fraction >= 0 && shadow_fraction < 1))
    throw InputError(concat("PhotometricStereoOptions::shadow_fraction = ", shadow_fraction, ": must be in [0, 1)"));
  for (auto [name, v] : {std::pair{"shadow_sigmas", shadow_sigmas}, {"outlier_sigmas", outlier_sigmas},
                         {"model_tolerance", model_tolerance}})
    if (!(v >= 0 && std::isfinite(v)))
      throw InputError(concat("PhotometricStereoOptions::", name, " = ", v, ": must be finite and >= 0"));
  if (!(intensity_relaxation > 0 && intensity_relaxation < 2))
    throw InputError(concat("PhotometricStereoOptions::intensity_relaxation = ", intensity_relaxation, ": must be in (0, 2)"));
  if (intensity_iterations < 0)
    throw InputError(concat("PhotometricStereoOptions::intensity_iterations = ", intensity_iterations, ": must be >= 0"));
  if (min_lights < 3) throw InputError(concat("PhotometricStereoOptions::min_lights = ", min_lights, ": must be >= 3"));
  if (!(min_gradient_span >= 0 && min_gradient_span <= 1))
    throw InputError(concat("PhotometricStereoOptions::min_gradient_span = ", min_gradient_span, ": must be in [0, 1]"));
}

OptionValues PhotometricStereoOptions::describe() const {
  return {{"shadow_fraction", concat(shadow_fraction)},
          {"shadow_sigmas", concat(shadow_sigmas)},
          {"outlier_sigmas", concat(outlier_sigmas)},
          {"model_tolerance", concat(model_tolerance)},
          {"min_lights", std::to_string(min_lights)},
          {"robust", robust ? "true" : "false"},
          {"estimate_intensities", estimate_intensities ? "true" : "false"},
          {"estimate_gradients", estimate_gradients ? "true" : "false"},
          {"min_gradient_span", concat(min_gradient_span)},
          {"intensity_iterations", std::to_string(intensity_iterations)},
          {"intensity_relaxation", concat(intensity_relaxation)},
          {"threads", std::to_string(threads)}};
}

void LightCalibrationOptions::validate() const {
  if (!(highlight_fraction > 0 && highlight_fraction < 1))
    throw InputError(concat("LightCalibrationOptions::highlight_fraction = ", highlight_fraction, ": must be in (0, 1)"));
}

namespace {

struct PixelFit {
  Vector3d g = Vector3d::Zero();  // albedo-scaled normal of the gray intensities
  double rms = 0;
  bool ok = false;
};

/// Weighted least squares g = argmin sum_j w_j (i_j - g . l_j)^2 over the trusted lights.
PixelFit fit_gray(const Eigen::Matrix3Xd& L, const VectorXd& gray, const VectorXd& w, const std::vector<char>& use) {
  Matrix3d A = Matrix3d::Zero();
  Vector3d b = Vector3d::Zero();
  double n = 0;
  for (Index j = 0; j < gray.size(); ++j) {
    if (!use[std::size_t(j)]) continue;
    A.noalias() += w(j) * L.col(j) * L.col(j).transpose();
    b += w(j) * gray(j) * L.col(j);
    n += 1;
  }
  PixelFit f;
  const Eigen::LDLT<Matrix3d> ldlt(A);
  // Lights of one plane (or fewer than three) leave g undetermined.
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().cwiseAbs().minCoeff() > 1e-9 * A.trace())) return f;
  f.g = ldlt.solve(b);
  double e = 0;
  for (Index j = 0; j < gray.size(); ++j)
    if (use[std::size_t(j)]) e += std::pow(gray(j) - f.g.dot(L.col(j)), 2);
  f.rms = std::sqrt(e / n);
  f.ok = f.g.allFinite() && f.g.norm() > 0;
  return f;
}

/// One pass of the per-pixel solves, the lights' intensities fixed (im already divided by them).
PhotometricStereoResult solve_pixels(const ShapeImages& im, int height, int width, const std::vector<char>& mask_in,
                                     const PhotometricStereoOptions& o, const std::string& stage) {
  Stopwatch clock;
  const Index P = Index(height) * width, N = Index(im.radiance.size());
  ThreadScope threads(o.threads);

  PhotometricStereoResult r;
  r.summary.method = o.robust ? "photometric-stereo-robust" : "photometric-stereo-woodham";
  r.summary.options = o.describe();
  r.summary.threads_requested = o.threads;
  r.summary.threads_used = ThreadScope::current();
  ShapeGeometry& g = r.geometry;
  g.height = height;
  g.width = width;
  g.mask = mask_in.empty() ? std::vector<char>(std::size_t(P), 1) : mask_in;
  for (char& m : g.mask) m = m ? 1 : 0;
  g.normals = Eigen::Matrix3Xd::Zero(3, P);
  g.normals.row(2).setOnes();
  r.albedo = Eigen::MatrixX3d::Zero(P, 3);
  r.lights_used = Eigen::VectorXi::Zero(P);
  r.residual = VectorXd::Zero(P);
  r.trusted.assign(std::size_t(P * N), 0);

  const double to_albedo = std::numbers::pi / im.irradiance;
  std::atomic<Index> unsolved{0}, rejected{0};
  std::atomic<bool> cancelled{false};
  ProgressReporter bar(o.progress, stage, std::size_t(height));
  std::atomic<int> rows_done{0};
  FirstError errors;
#pragma omp parallel for schedule(dynamic, 4)
  for (int y = 0; y < height; ++y) errors.run([&] {
    if (cancelled.load(std::memory_order_relaxed)) return;
    VectorXd gray(N), w(N), sigma(N);
    std::vector<char> use(static_cast<std::size_t>(N));
    for (int x = 0; x < width; ++x) {
      const Index p = Index(y) * width + x;
      if (!g.mask[std::size_t(p)]) continue;
      double bright = 0;
      for (Index j = 0; j < N; ++j) {
        gray(j) = im.radiance[std::size_t(j)].row(p).mean();
        if (!std::isfinite(gray(j))) gray(j) = 0;
        bright = std::max(bright, gray(j));
      }
      const double floor = o.robust ? std::max(o.shadow_fraction * bright, o.shadow_sigmas * im.noise.sigma(0)) : 0.0;
      int count = 0;
      for (Index j = 0; j < N; ++j) {
        use[std::size_t(j)] = o.robust ? gray(j) > floor : std::isfinite(gray(j));
        count += use[std::size_t(j)];
        // The variance of an observation: the sensor's, plus the model's own error on real surfaces.
        sigma(j) = im.noise.sigma(gray(j));
        const double m = o.model_tolerance * bright;
        w(j) = 1 / (sigma(j) * sigma(j) + m * m + 1e-300);
      }
      PixelFit f;
      if (count >= o.min_lights && bright > 0) f = fit_gray(im.lights, gray, w, use);
      while (o.robust && f.ok && count > o.min_lights) {
        Index worst = -1;
        double worst_ratio = 1;
        for (Index j = 0; j < N; ++j) {
          if (!use[std::size_t(j)]) continue;
          const double tol = o.outlier_sigmas * sigma(j) + o.model_tolerance * bright;
          const double ratio = std::fabs(gray(j) - f.g.dot(im.lights.col(j))) / std::max(tol, 1e-300);
          if (ratio > worst_ratio) {
            worst_ratio = ratio;
            worst = j;
          }
        }
        if (worst < 0) break;
        use[std::size_t(worst)] = 0;
        --count;
        rejected.fetch_add(1, std::memory_order_relaxed);
        const PixelFit refit = fit_gray(im.lights, gray, w, use);
        if (!refit.ok) {  // the rest cannot determine g: keep the last fit's lights
          use[std::size_t(worst)] = 1;
          ++count;
          break;
        }
        f = refit;
      }
      if (!f.ok) {
        g.mask[std::size_t(p)] = 0;
        unsolved.fetch_add(1, std::memory_order_relaxed);
        continue;
      }
      const Vector3d n = f.g.normalized();
      g.normals.col(p) = n;
      Vector3d num = Vector3d::Zero();
      double den = 0;
      for (Index j = 0; j < N; ++j) {
        r.trusted[std::size_t(p * N + j)] = use[std::size_t(j)];
        const double c = n.dot(im.lights.col(j));
        if (!use[std::size_t(j)] || c <= 0) continue;
        num += c * im.radiance[std::size_t(j)].row(p).transpose();
        den += c * c;
      }
      if (den > 0) r.albedo.row(p) = (to_albedo * num / den).cwiseQuotient(im.light_colour).transpose();
      r.lights_used(p) = count;
      r.residual(p) = f.rms;
    }
    const int done = rows_done.fetch_add(1) + 1;
#pragma omp critical(aptk_ps_progress)
    if (!bar.update(std::size_t(done))) cancelled = true;
  });
  errors.rethrow();
  if (cancelled) {
    r.summary.status = Status::Cancelled;
    r.summary.message = "cancelled by the progress callback";
    r.summary.total_seconds = clock.seconds();
    return r;
  }
  r.unsolved_pixels = unsolved;
  r.rejected_observations = rejected;
  r.summary.total_seconds = clock.seconds();
  return r;
}

/// A pixel's position from the image centre, over the image's larger side, y up.
Eigen::Vector2d image_position(Index p, int height, int width) {
  const double s = std::max(height, width);
  return {(double(p % width) + 0.5 - 0.5 * width) / s, (0.5 * height - double(p / width) - 0.5) / s};
}

/// A step of each light's log intensity alone (N x 3, the gradients' columns 0): the median over
/// the trusted observations of the log ratio of observed to predicted gray intensity (cast
/// shadows and highlights are already left out).
Eigen::MatrixX3d intensity_step(const PhotometricStereoResult& r, const ShapeImages& im) {
  const Index N = Index(im.radiance.size()), P = r.geometry.pixels();
  Eigen::MatrixX3d step = Eigen::MatrixX3d::Zero(N, 3);
  for (Index j = 0; j < N; ++j) {
    std::vector<double> ratios;
    for (Index p = 0; p < P; ++p) {
      if (!r.geometry.mask[std::size_t(p)] || !r.trusted[std::size_t(p * N + j)]) continue;
      const double c = r.geometry.normals.col(p).dot(im.lights.col(j));
      const double predicted = im.irradiance / std::numbers::pi * c * r.albedo.row(p).cwiseProduct(im.light_colour.transpose()).mean();
      if (c > 0.3 && predicted > 0) ratios.push_back(im.radiance[std::size_t(j)].row(p).mean() / predicted);
    }
    if (ratios.size() < 20) continue;  // too few to tell: keep the light as it is
    std::nth_element(ratios.begin(), ratios.begin() + std::ptrdiff_t(ratios.size() / 2), ratios.end());
    if (ratios[ratios.size() / 2] > 0) step(j, 0) = std::log(ratios[ratios.size() / 2]);
  }
  return step;
}

/// An orthonormal basis (N x 4 columns) of the lights' vectors (1, l_x, l_y, l_z): gradients along
/// them are not estimated. A gradient that all lights share is the albedo's; one that follows each
/// light's direction, g_j = M l_j, is nearly a linear warp of the normals (n -> n + n_z M^T (u, v)
/// changes the shading by the same factor to first order in the lights' tilt), which real data
/// would otherwise push wherever a non-Lambertian effect is best fitted.
Eigen::MatrixXd held_gradient_directions(const Eigen::Matrix3Xd& lights) {
  const Index N = lights.cols();
  Eigen::MatrixXd B(N, 4);
  B.col(0).setOnes();
  B.rightCols<3>() = lights.transpose();
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(B);
  return Eigen::MatrixXd(qr.householderQ()).leftCols(qr.rank());
}

/// A Gauss-Newton step of every light's log irradiance theta_j = (log intensity, g_u, g_v) at once,
/// the pixels' gray albedo-scaled normals projected out (variable projection, Golub and Pereyra
/// 1973): r_p = y_p - L_p g_p(y_p) over each pixel's trusted lights, y_pj = i_pj exp(-theta_j .
/// (1, u, v)). Alternating normals and gradients converges slowly (the normals absorb part of
/// every step); the joint step does not. Held by penalties: the intensities' mean (the albedo's
/// scale) and the gradients along held_gradient_directions().
Eigen::MatrixX3d gradient_step(const PhotometricStereoResult& r, const ShapeImages& im, const Eigen::MatrixXd& held,
                               const PhotometricStereoOptions& o) {
  const Index N = Index(im.radiance.size()), P = r.geometry.pixels(), K = 3 * N;
  const int height = r.geometry.height, width = r.geometry.width;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(K, K);
  VectorXd b = VectorXd::Zero(K);
  Eigen::MatrixX2d lo_j = Eigen::MatrixX2d::Constant(N, 2, 1e9), hi_j = -lo_j;
  Eigen::VectorXi seen = Eigen::VectorXi::Zero(N);  // pixels whose fit each light is part of
  std::vector<Index> use;
  Eigen::MatrixXd Lp;
  VectorXd y;
  Index pixels = 0;
  for (Index p = 0; p < P; ++p) {
    if (!r.geometry.mask[std::size_t(p)]) continue;
    use.clear();
    for (Index j = 0; j < N; ++j)
      if (r.trusted[std::size_t(p * N + j)] && im.radiance[std::size_t(j)].row(p).mean() > 0) use.push_back(j);
    const Index T = Index(use.size());
    if (T < 4) continue;  // three lights fit any intensities exactly: nothing to learn
    Lp.resize(T, 3);
    y.resize(T);
    for (Index t = 0; t < T; ++t) {
      Lp.row(t) = im.lights.col(use[std::size_t(t)]).transpose();
      y(t) = im.radiance[std::size_t(use[std::size_t(t)])].row(p).mean();
    }
    const Eigen::LDLT<Matrix3d> ldlt(Lp.transpose() * Lp);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-9)) continue;
    const Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(T, T) - Lp * ldlt.solve(Lp.transpose());
    const VectorXd res = Q * y;
    const Eigen::Vector2d uv = image_position(p, height, width);
    const Vector3d phi(1, uv(0), uv(1));
    for (Index t = 0; t < T; ++t) {
      const Index j = use[std::size_t(t)];
      lo_j.row(j) = lo_j.row(j).cwiseMin(uv.transpose());
      hi_j.row(j) = hi_j.row(j).cwiseMax(uv.transpose());
      ++seen(j);
      b.segment<3>(3 * j) += y(t) * res(t) * phi;
      for (Index s = 0; s < T; ++s) {
        const Index k = use[std::size_t(s)];
        A.block<3, 3>(3 * j, 3 * k).noalias() += (y(t) * y(s) * Q(t, s)) * phi * phi.transpose();
      }
    }
    ++pixels;
  }
  Eigen::MatrixX3d step = Eigen::MatrixX3d::Zero(N, 3);
  if (pixels < 20) return step;
  const double scale = A.trace() / double(K);
  if (!(scale > 0)) return step;
  // Held: the intensities' mean (the albedo's scale) and the gradients' components along
  // (1, l_x, l_y, l_z) over the lights (held: the albedo's gradient, and the linear warps of the normals).
  for (Index i = 0; i < N; ++i)
    for (Index j = 0; j < N; ++j) {
      A(3 * i, 3 * j) += scale / double(N);
      for (int k = 1; k < 3; ++k) A(3 * i + k, 3 * j + k) += 1e6 * scale * held.row(i).dot(held.row(j));
    }
  for (Index j = 0; j < N; ++j) {
    // A light too few pixels trust keeps its irradiance as it is (without data its intensity
    // would take the mean's penalty and drift); one whose pixels span too little keeps its gradient.
    const bool idle = seen(j) < 20;
    if (idle) A(3 * j, 3 * j) += 1e6 * scale;
    if (idle || (hi_j.row(j) - lo_j.row(j)).minCoeff() < o.min_gradient_span)
      for (int k = 1; k < 3; ++k) A(3 * j + k, 3 * j + k) += 1e6 * scale;
    for (int k = 0; k < 3; ++k) A(3 * j + k, 3 * j + k) += 1e-9 * scale;
  }
  const VectorXd delta = A.ldlt().solve(b);
  if (!delta.allFinite()) return step;
  for (Index j = 0; j < N; ++j) step.row(j) = delta.segment<3>(3 * j).cwiseMax(-0.5).cwiseMin(0.5).transpose();
  return step;
}

/// How far the lights' irradiance varies across the solved pixels, for the summary.
std::string gradient_range(const PhotometricStereoResult& r) {
  if (r.light_gradients.isZero(0)) return "";
  double lo = 1, hi = 1;
  for (Index p = 0; p < r.geometry.pixels(); ++p)
    if (r.geometry.mask[std::size_t(p)]) {
      const Eigen::VectorXd g = (r.light_gradients * image_position(p, r.geometry.height, r.geometry.width)).array().exp();
      lo = std::min(lo, g.minCoeff());
      hi = std::max(hi, g.maxCoeff());
    }
  return concat(", each light's irradiance across the object within ", lo, " to ", hi, " of its intensity");
}

}  // namespace

double PhotometricStereoResult::light_scale(Index j, Index p) const {
  const double e = intensities.size() > j ? intensities(j) : 1.0;
  if (light_gradients.rows() <= j) return e;
  return e * std::exp(light_gradients.row(j).dot(image_position(p, geometry.height, geometry.width)));
}

ShapeImages PhotometricStereoResult::equalized(const ShapeImages& images) const {
  ShapeImages out = images;
  const Index N = Index(images.radiance.size());
  if (intensities.size() != N) return out;
  const bool uniform = light_gradients.rows() != N || light_gradients.isZero(0);
  for (Index j = 0; j < N; ++j) {
    Eigen::MatrixX3d& r = out.radiance[std::size_t(j)];
    if (uniform) {
      r /= intensities(j);
      continue;
    }
    APTK_CHECK(r.rows() == geometry.pixels(), "equalized: image ", j, " has ", r.rows(), " pixels, the geometry ",
               geometry.pixels());
    for (Index p = 0; p < r.rows(); ++p) r.row(p) /= light_scale(j, p);
  }
  return out;
}

PhotometricStereoResult photometric_stereo(const ShapeImages& im, int height, int width, const std::vector<char>& mask_in,
                                           const PhotometricStereoOptions& o) {
  Stopwatch clock;
  o.validate();
  if (height <= 0 || width <= 0) throw InputError(concat("photometric stereo: the image grid is ", height, " x ", width));
  const Index P = Index(height) * width, N = Index(im.radiance.size());
  if (N < 3) throw InputError(concat("photometric stereo: ", N, " images; at least 3 lights are needed"));
  if (im.lights.cols() != N) throw InputError(concat("photometric stereo: ", N, " images but ", im.lights.cols(), " lights"));
  if (o.min_lights > N)  // no pixel could keep that many: say so rather than solve none
    throw InputError(concat("PhotometricStereoOptions::min_lights = ", o.min_lights, ": more than the ", N, " images"));
  for (Index j = 0; j < N; ++j) {
    if (im.radiance[std::size_t(j)].rows() != P)
      throw InputError(concat("photometric stereo: image ", j, " has ", im.radiance[std::size_t(j)].rows(),
                              " pixels, expected ", height, " x ", width, " = ", P));
    if (!(std::fabs(im.lights.col(j).norm() - 1) < 1e-3))
      throw InputError(concat("photometric stereo: light ", j, " has length ", im.lights.col(j).norm(), ", expected a unit vector"));
  }
  if (!mask_in.empty() && Index(mask_in.size()) != P)
    throw InputError(concat("photometric stereo: the mask has ", mask_in.size(), " pixels, the images ", P));
  for (Index j = 0; j < N; ++j)  // as the image files' readers: a value that is no number is named
    for (Index p = 0; p < P; ++p)
      if ((mask_in.empty() || mask_in[std::size_t(p)]) && !im.radiance[std::size_t(j)].row(p).allFinite())
        throw InputError(concat("photometric stereo: image ", j, " at pixel (", p % width, ", ", p / width, ") holds ",
                                im.radiance[std::size_t(j)].row(p), ", expected finite radiance"));
  if (!(im.irradiance > 0)) throw InputError(concat("photometric stereo: irradiance = ", im.irradiance, ", must be > 0"));
  {
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(im.lights);
    if (!(svd.singularValues()(2) > 1e-3 * svd.singularValues()(0)))
      throw InputError("photometric stereo: the light directions lie in one plane; they cannot determine a normal");
  }
  im.noise.validate();
  // Lights of unequal brightness (and irradiance that varies across the image): alternate the
  // per-pixel solves with each light's log irradiance, the images divided by it. The intensities'
  // geometric mean is 1; the gradients stay orthogonal to the held directions.
  PhotometricStereoResult r = solve_pixels(im, height, width, mask_in, o, "photometric stereo");
  Eigen::MatrixX3d field = Eigen::MatrixX3d::Zero(N, 3);
  const auto set_field = [&](PhotometricStereoResult& result) {
    result.intensities = field.col(0).array().exp().matrix();
    result.light_gradients = field.rightCols<2>();
  };
  set_field(r);
  const int passes = o.estimate_intensities && N >= 4 ? o.intensity_iterations : 0;
  const Eigen::MatrixXd held = held_gradient_directions(im.lights);
  int pass = 0;
  for (; pass < passes && r.summary.status != Status::Cancelled; ++pass) {
    // Intensities alone alternate with the normals, which first absorb part of every intensity
    // error: each step is over-relaxed. With gradients the step is joint (Gauss-Newton). Stop once
    // no light's log irradiance moves by 1e-4 anywhere in the image (|u|, |v| <= 1/2).
    const ShapeImages equalized = r.equalized(im);
    double change = 0;
    if (o.estimate_gradients) {
      const Eigen::MatrixX3d before = field;
      field += gradient_step(r, equalized, held, o);
      field.col(0).array() -= field.col(0).mean();
      if (held.cols() >= N) field.rightCols<2>().setZero();  // 4 lights: no gradient is free
      else field.rightCols<2>() -= held * (held.transpose() * field.rightCols<2>());
      const Eigen::MatrixX3d step = field - before;
      change = (step.col(0).cwiseAbs() + 0.5 * step.rightCols<2>().cwiseAbs().rowwise().sum()).maxCoeff();
    } else {
      const Eigen::MatrixX3d step = intensity_step(r, equalized);
      change = step.col(0).cwiseAbs().maxCoeff();
      field.col(0) += o.intensity_relaxation * step.col(0);
      field.col(0).array() -= field.col(0).mean();
    }
    set_field(r);
    PhotometricStereoResult next = solve_pixels(r.equalized(im), height, width, mask_in, o,
                                                concat("photometric stereo, light intensities pass ", pass + 1));
    r = std::move(next);
    set_field(r);
    if (change < 1e-4) {
      ++pass;
      break;
    }
  }
  if (r.summary.status == Status::Cancelled) {
    r.summary.total_seconds = clock.seconds();
    return r;
  }
  ShapeGeometry& g = r.geometry;

  r.depth = integrate_normals(g.normals, g.mask, height, width);
  g.positions = Eigen::Matrix3Xd::Zero(3, P);
  for (Index p = 0; p < P; ++p) g.positions.col(p) = Vector3d(double(p % width), -double(p / width), r.depth(p));
  Index solved = 0;
  for (char m : g.mask) solved += m;
  r.summary.message = concat(solved, " pixels solved, ", r.unsolved_pixels, " with fewer than ", o.min_lights,
                             " trusted lights dropped, ", r.rejected_observations, " observations rejected as outliers",
                             passes ? concat(", light intensities ", r.intensities.minCoeff(), " to ", r.intensities.maxCoeff()) : "",
                             gradient_range(r));
  if (solved == 0) {
    r.summary.status = Status::NumericalIssue;
    r.summary.message = "no pixel has enough lit observations; " + r.summary.message;
  }
  r.summary.iterations = pass + 1;
  r.summary.total_seconds = clock.seconds();
  return r;
}

Eigen::VectorXd integrate_normals(const Eigen::Matrix3Xd& normals, const std::vector<char>& mask, int height, int width,
                                  double min_nz) {
  const Index P = Index(height) * width;
  APTK_CHECK(normals.cols() == P && Index(mask.size()) == P, "integrate_normals: ", normals.cols(), " normals and ",
             mask.size(), " mask values for ", height, " x ", width);
  std::vector<Index> unknown(std::size_t(P), -1);
  Index n = 0;
  for (Index p = 0; p < P; ++p)
    if (mask[std::size_t(p)]) unknown[std::size_t(p)] = n++;
  VectorXd depth = VectorXd::Zero(P);
  if (n == 0) return depth;
  // Slopes dz/dx = -n_x / n_z and, rows running down, z(row + 1) - z(row) = n_y / n_z.
  auto slope = [&](Index p, int axis) {
    const double nz = std::max(normals(2, p), min_nz);
    return axis == 0 ? -normals(0, p) / nz : normals(1, p) / nz;
  };
  std::vector<Eigen::Triplet<double>> t;
  VectorXd rhs = VectorXd::Zero(n);
  t.reserve(std::size_t(n) * 5);
  auto pair = [&](Index p, Index q, int axis) {
    const Index a = unknown[std::size_t(p)], b = unknown[std::size_t(q)];
    if (a < 0 || b < 0) return;
    const double d = 0.5 * (slope(p, axis) + slope(q, axis));  // z_b - z_a = d
    t.emplace_back(a, a, 1.0);
    t.emplace_back(b, b, 1.0);
    t.emplace_back(a, b, -1.0);
    t.emplace_back(b, a, -1.0);
    rhs(a) -= d;
    rhs(b) += d;
  };
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const Index p = Index(y) * width + x;
      if (x + 1 < width) pair(p, p + 1, 0);
      if (y + 1 < height) pair(p, p + width, 1);
    }
  // A tiny pull toward 0 fixes the free constant of each connected part at its mean 0.
  for (Index a = 0; a < n; ++a) t.emplace_back(a, a, 1e-8);
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(t.begin(), t.end());
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
  if (solver.info() != Eigen::Success) throw NumericalError("integrate_normals: the Poisson system could not be factored");
  const VectorXd z = solver.solve(rhs);
  for (Index p = 0; p < P; ++p)
    if (unknown[std::size_t(p)] >= 0) depth(p) = z(unknown[std::size_t(p)]);
  return depth;
}

LightCalibration calibrate_lights(const std::vector<VectorXd>& images, const std::vector<char>& mask, int height,
                                  int width, const LightCalibrationOptions& o) {
  Stopwatch clock;
  o.validate();
  const Index P = Index(height) * width;
  if (images.empty()) throw InputError("light calibration: no images of the mirror sphere");
  if (Index(mask.size()) != P) throw InputError(concat("light calibration: the mask has ", mask.size(), " pixels, the images ", P));
  LightCalibration c;
  c.summary.method = "mirror-sphere-calibration";
  c.summary.options = {{"highlight_fraction", concat(o.highlight_fraction)}};
  double count = 0;
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (Index p = 0; p < P; ++p)
    if (mask[std::size_t(p)]) {
      sum += Eigen::Vector2d(double(p % width), double(p / width));
      count += 1;
    }
  if (count < 20) throw InputError(concat("light calibration: the sphere's mask covers ", count, " pixels; expected a disc"));
  c.centre = sum / count;
  c.radius = std::sqrt(count / std::numbers::pi);
  // The sphere's outline is a disc: the circle of the mask's area and centroid holds all of it
  // but its rim's rasterization. Another object's mask gives lights from a sphere that is not there.
  double outside = 0;
  for (Index p = 0; p < P; ++p)
    if (mask[std::size_t(p)] && (Eigen::Vector2d(double(p % width), double(p / width)) - c.centre).norm() > c.radius + 1.5)
      outside += 1;
  if (outside > 0.02 * count)
    throw InputError(concat("light calibration: the mask is not a disc (", 100 * outside / count,
                            "% of it lies outside the circle of its area, radius ", c.radius, " px at (", c.centre.x(), ", ",
                            c.centre.y(), ")); expected the mask of a mirror sphere"));
  c.lights.resize(3, Index(images.size()));
  for (std::size_t i = 0; i < images.size(); ++i) {
    const VectorXd& v = images[i];
    if (v.size() != P) throw InputError(concat("light calibration: image ", i, " has ", v.size(), " pixels, expected ", P));
    double peak = 0;
    for (Index p = 0; p < P; ++p)
      if (mask[std::size_t(p)] && std::isfinite(v(p))) peak = std::max(peak, v(p));
    if (!(peak > 0)) throw InputError(concat("light calibration: image ", i, " is black on the sphere; no highlight"));
    Eigen::Vector2d spot = Eigen::Vector2d::Zero();
    double weight = 0;
    for (Index p = 0; p < P; ++p)
      if (mask[std::size_t(p)] && v(p) >= o.highlight_fraction * peak) {
        spot += v(p) * Eigen::Vector2d(double(p % width), double(p / width));
        weight += v(p);
      }
    spot /= weight;
    c.spots.push_back(spot);
    const double nx = (spot.x() - c.centre.x()) / c.radius, ny = -(spot.y() - c.centre.y()) / c.radius;
    const double rr = nx * nx + ny * ny;
    if (rr >= 1)
      throw InputError(concat("light calibration: the highlight of image ", i, " lies on the sphere's rim (at ",
                              spot.x(), ", ", spot.y(), "); the light is behind the sphere or the mask is wrong"));
    const Vector3d n(nx, ny, std::sqrt(1 - rr));
    c.lights.col(Index(i)) = (2 * n.z() * n - Vector3d::UnitZ()).normalized();
  }
  c.summary.iterations = 1;
  c.summary.message = concat(images.size(), " lights from a sphere of radius ", c.radius, " px at (", c.centre.x(), ", ",
                             c.centre.y(), ")");
  c.summary.total_seconds = clock.seconds();
  return c;
}

}  // namespace aptk
