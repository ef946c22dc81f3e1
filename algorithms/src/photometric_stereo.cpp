#include "aptk/algorithms/photometric_stereo.h"

#include <Eigen/Cholesky>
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
}

OptionValues PhotometricStereoOptions::describe() const {
  return {{"shadow_fraction", concat(shadow_fraction)},
          {"shadow_sigmas", concat(shadow_sigmas)},
          {"outlier_sigmas", concat(outlier_sigmas)},
          {"model_tolerance", concat(model_tolerance)},
          {"min_lights", std::to_string(min_lights)},
          {"robust", robust ? "true" : "false"},
          {"estimate_intensities", estimate_intensities ? "true" : "false"},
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

/// Each light's intensity relative to the others: the median over trusted observations of
/// observed over predicted gray intensity (cast shadows and highlights are already left out).
VectorXd relative_intensities(const PhotometricStereoResult& r, const ShapeImages& im) {
  const Index N = Index(im.radiance.size()), P = r.geometry.pixels();
  VectorXd e = VectorXd::Ones(N);
  for (Index j = 0; j < N; ++j) {
    std::vector<double> ratios;
    for (Index p = 0; p < P; ++p) {
      if (!r.geometry.mask[std::size_t(p)] || !r.trusted[std::size_t(p * N + j)]) continue;
      const double c = r.geometry.normals.col(p).dot(im.lights.col(j));
      const double predicted = im.irradiance / std::numbers::pi * c * r.albedo.row(p).cwiseProduct(im.light_colour.transpose()).mean();
      if (c > 0.3 && predicted > 0) ratios.push_back(im.radiance[std::size_t(j)].row(p).mean() / predicted);
    }
    if (ratios.size() < 20) continue;  // too few to tell: keep 1
    std::nth_element(ratios.begin(), ratios.begin() + std::ptrdiff_t(ratios.size() / 2), ratios.end());
    e(j) = ratios[ratios.size() / 2];
  }
  return e;
}

}  // namespace

PhotometricStereoResult photometric_stereo(const ShapeImages& im, int height, int width, const std::vector<char>& mask_in,
                                           const PhotometricStereoOptions& o) {
  Stopwatch clock;
  o.validate();
  if (height <= 0 || width <= 0) throw InputError(concat("photometric stereo: the image grid is ", height, " x ", width));
  const Index P = Index(height) * width, N = Index(im.radiance.size());
  if (N < 3) throw InputError(concat("photometric stereo: ", N, " images; at least 3 lights are needed"));
  if (im.lights.cols() != N) throw InputError(concat("photometric stereo: ", N, " images but ", im.lights.cols(), " lights"));
  for (Index j = 0; j < N; ++j) {
    if (im.radiance[std::size_t(j)].rows() != P)
      throw InputError(concat("photometric stereo: image ", j, " has ", im.radiance[std::size_t(j)].rows(),
                              " pixels, expected ", height, " x ", width, " = ", P));
    if (!(std::fabs(im.lights.col(j).norm() - 1) < 1e-3))
      throw InputError(concat("photometric stereo: light ", j, " has length ", im.lights.col(j).norm(), ", expected a unit vector"));
  }
  if (!mask_in.empty() && Index(mask_in.size()) != P)
    throw InputError(concat("photometric stereo: the mask has ", mask_in.size(), " pixels, the images ", P));
  if (!(im.irradiance > 0)) throw InputError(concat("photometric stereo: irradiance = ", im.irradiance, ", must be > 0"));
  {
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(im.lights);
    if (!(svd.singularValues()(2) > 1e-3 * svd.singularValues()(0)))
      throw InputError("photometric stereo: the light directions lie in one plane; they cannot determine a normal");
  }
  im.noise.validate();
  // Lights of unequal brightness: alternate the per-pixel solves with each light's intensity
  // (geometric mean 1), the images divided by them.
  VectorXd intensities = VectorXd::Ones(N);
  ShapeImages scaled = im;
  PhotometricStereoResult r = solve_pixels(scaled, height, width, mask_in, o, "photometric stereo");
  const int passes = o.estimate_intensities && N >= 4 ? o.intensity_iterations : 0;
  int pass = 0;
  for (; pass < passes && r.summary.status != Status::Cancelled; ++pass) {
    const VectorXd step = relative_intensities(r, scaled);
    // Alternating between normals and intensities converges slowly (the normals first absorb
    // part of every intensity error): over-relax each step, and stop once it is below 1e-4.
    const double change = step.array().log().abs().maxCoeff();
    intensities = intensities.cwiseProduct(step.array().pow(o.intensity_relaxation).matrix());
    intensities /= std::exp(intensities.array().log().mean());
    for (Index j = 0; j < N; ++j) scaled.radiance[std::size_t(j)] = im.radiance[std::size_t(j)] / intensities(j);
    r = solve_pixels(scaled, height, width, mask_in, o, concat("photometric stereo, light intensities pass ", pass + 1));
    if (change < 1e-4) {
      ++pass;
      break;
    }
  }
  r.intensities = intensities;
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
                             passes ? concat(", light intensities ", r.intensities.minCoeff(), " to ", r.intensities.maxCoeff()) : "");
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
