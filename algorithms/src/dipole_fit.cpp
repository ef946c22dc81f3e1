#include "aptk/algorithms/dipole_fit.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include "aptk/core/dipole.h"
#include "aptk/core/error.h"
#include "aptk/core/progress.h"
#include "ceres_log.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::VectorXd;

FalloffGeometry parse_falloff_geometry(const std::string& name) {
  if (name == "point") return FalloffGeometry::Point;
  if (name == "line") return FalloffGeometry::Line;
  if (name == "edge") return FalloffGeometry::Edge;
  throw InputError(concat("fall-off geometry '", name, "': expected point, line or edge"));
}

const char* to_string(FalloffGeometry g) noexcept {
  return g == FalloffGeometry::Point ? "point" : g == FalloffGeometry::Line ? "line" : "edge";
}

namespace {

// R_d, L or E at distance x (see the header), for double or Ceres' Jet coefficients.
template <class T>
T falloff(FalloffGeometry g, const T& sa, const T& ss, double eta, double x, double extent) {
  if (g == FalloffGeometry::Point) return dipole_kernels::diffuse_reflectance(sa, ss, eta, x);
  // r = x + w^2, w in [0, sqrt(extent)]: composite Simpson over `n` intervals.
  constexpr int n = 400;
  const double wmax = std::sqrt(std::max(extent, 1e-12)), h = wmax / n;
  T sum = T(0.0);
  for (int i = 0; i <= n; ++i) {
    const double w = i * h, r = x + w * w;
    const double weight = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    double kernel;  // dr = 2 w dw times the geometry's factor
    if (g == FalloffGeometry::Line) {
      kernel = 4 * r / std::sqrt(2 * x + w * w + 1e-300);  // 2 r / sqrt(r^2 - x^2) * 2 w
    } else {
      kernel = 2 * r * std::acos(std::min(1.0, x / std::max(r, 1e-300))) * 2 * w;
    }
    if (kernel == 0) continue;
    sum += weight * kernel * dipole_kernels::diffuse_reflectance(sa, ss, eta, std::max(r, 1e-9));
  }
  return sum * (h / 3);
}

}  // namespace

double DipoleFit::value(std::size_t channel, double r) const {
  const DipoleChannelFit& c = channels.at(channel);
  return c.scale * dipole_falloff(geometry, DipoleMaterial{c.sigma_a, c.sigma_s_prime, eta}, r, extent);
}

double dipole_falloff(FalloffGeometry geometry, const DipoleMaterial& m, double r, double extent) {
  return falloff(geometry, m.sigma_a, m.sigma_s_prime, m.eta, r, extent);
}

void RadialProfile::validate() const {
  const Index K = radius.size();
  if (K == 0) throw InputError("radial profile: no radii");
  if (values.rows() != K)
    throw InputError(concat("radial profile: ", K, " radii but ", values.rows(), " rows of values"));
  if (values.cols() < 1) throw InputError("radial profile: no channels");
  if (counts.size() != 0 && counts.size() != K)
    throw InputError(concat("radial profile: ", counts.size(), " counts for ", K, " radii"));
  for (Index k = 0; k < K; ++k) {
    if (!(radius(k) > 0) || !std::isfinite(radius(k)))
      throw InputError(concat("radial profile: radius ", k, " = ", radius(k), ": must be finite and > 0"));
    if (k > 0 && !(radius(k) > radius(k - 1)))
      throw InputError(concat("radial profile: radius ", k, " = ", radius(k), " does not increase (", radius(k - 1), " before)"));
  }
  if (!values.allFinite()) throw InputError("radial profile: values hold NaN or infinite numbers");
  for (Index k = 0; k < counts.size(); ++k)
    if (!(counts(k) > 0) || !std::isfinite(counts(k)))
      throw InputError(concat("radial profile: count ", k, " = ", counts(k), ": must be finite and > 0"));
}

void RadialProfileOptions::validate() const {
  if (!(pixel_size > 0 && std::isfinite(pixel_size)))
    throw InputError(concat("RadialProfileOptions::pixel_size = ", pixel_size, ": must be > 0"));
  if (!(min_radius >= 0) || !(max_radius >= 0) || !(bin_width > 0))
    throw InputError(concat("RadialProfileOptions: min_radius ", min_radius, ", max_radius ", max_radius, ", bin_width ",
                            bin_width, ": must be >= 0 (bin_width > 0)"));
}

RadialProfile radial_profile(const Eigen::MatrixXd& image, int height, int width, const RadialProfileOptions& o,
                             Eigen::Vector2d* centre_out, const std::vector<char>& usable) {
  o.validate();
  const Index P = Index(height) * width, C = image.cols();
  if (height <= 0 || width <= 0 || image.rows() != P)
    throw InputError(concat("radial profile: image of ", image.rows(), " pixels for ", width, " x ", height));
  if (!image.allFinite()) throw InputError("radial profile: the image holds NaN or infinite values");
  if (!usable.empty() && usable.size() != std::size_t(P))
    throw InputError(concat("radial profile: ", usable.size(), " usable flags for ", P, " pixels"));
  const VectorXd gray = image.rowwise().mean();
  Eigen::Vector2d c = o.centre;
  if (c.x() < 0 || c.y() < 0) {
    const double peak = gray.maxCoeff();
    if (!(peak > 0)) throw InputError("radial profile: the image is black; no point of light to centre on");
    double sx = 0, sy = 0, sw = 0;
    for (Index p = 0; p < P; ++p)
      if (gray(p) >= 0.5 * peak) {
        sx += gray(p) * double(p % width), sy += gray(p) * double(p / width), sw += gray(p);
      }
    c = {sx / sw, sy / sw};
  }
  if (centre_out) *centre_out = c;
  const double edge = std::min({c.x(), c.y(), width - 1 - c.x(), height - 1 - c.y()});
  const double rmax = o.max_radius > 0 ? std::min(o.max_radius, edge) : edge;
  if (!(rmax > o.min_radius))
    throw InputError(concat("radial profile: the spot at (", c.x(), ", ", c.y(), ") leaves no annulus between radius ",
                            o.min_radius, " and ", rmax, " pixels"));
  const Index bins = Index(std::ceil((rmax - o.min_radius) / o.bin_width));
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(bins, C);
  VectorXd rsum = VectorXd::Zero(bins), count = VectorXd::Zero(bins);
  for (Index p = 0; p < P; ++p) {
    const double d = std::hypot(double(p % width) - c.x(), double(p / width) - c.y());
    if (d < o.min_radius || d >= rmax || (!usable.empty() && !usable[std::size_t(p)])) continue;
    const Index k = std::min(bins - 1, Index((d - o.min_radius) / o.bin_width));
    sum.row(k) += image.row(p);
    rsum(k) += d;
    count(k) += 1;
  }
  RadialProfile r;
  std::vector<Index> kept;
  for (Index k = 0; k < bins; ++k)
    if (count(k) > 0) kept.push_back(k);
  r.radius.resize(Index(kept.size()));
  r.values.resize(Index(kept.size()), C);
  r.counts.resize(Index(kept.size()));
  for (std::size_t i = 0; i < kept.size(); ++i) {
    const Index k = kept[i];
    r.radius(Index(i)) = o.pixel_size * rsum(k) / count(k);
    r.values.row(Index(i)) = sum.row(k) / count(k);
    r.counts(Index(i)) = count(k);
  }
  if (r.values.size() == 0 || !(r.values.maxCoeff() > 0))
    throw InputError("radial profile: no annulus around the spot holds a positive value");
  return r;
}

RadialProfile line_profile(const Eigen::MatrixXd& image, int height, int width, FalloffGeometry geometry,
                           const RadialProfileOptions& o, double* x0_out) {
  o.validate();
  if (geometry == FalloffGeometry::Point) throw InputError("line_profile: a point of light has a radial profile");
  const Index P = Index(height) * width, C = image.cols();
  if (height <= 0 || width <= 0 || image.rows() != P)
    throw InputError(concat("line profile: image of ", image.rows(), " pixels for ", width, " x ", height));
  if (!image.allFinite()) throw InputError("line profile: the image holds NaN or infinite values");
  Eigen::MatrixXd columns = Eigen::MatrixXd::Zero(width, C);
  for (Index p = 0; p < P; ++p) columns.row(p % width) += image.row(p);
  columns /= height;
  const VectorXd gray = columns.rowwise().mean();
  double x0 = o.centre.x();
  int dark_side = 0;  // Edge: +1 when the dark side is at larger x
  if (geometry == FalloffGeometry::Edge) {
    const Index edge_band = std::max<Index>(1, width / 10);
    const double left = gray.head(edge_band).mean(), right = gray.tail(edge_band).mean();
    dark_side = right < left ? 1 : -1;
    if (x0 < 0) {
      const double half = 0.5 * (left + right);
      for (Index x = 0; x + 1 < width; ++x)
        if ((gray(x) - half) * (gray(x + 1) - half) <= 0 && gray(x) != gray(x + 1)) {
          x0 = double(x) + (half - gray(x)) / (gray(x + 1) - gray(x));
          break;
        }
      if (x0 < 0) throw InputError("line profile: no column crosses half-way between the dark and the lit side; no edge");
    }
  } else if (x0 < 0) {
    const double peak = gray.maxCoeff();
    if (!(peak > 0)) throw InputError("line profile: the image is black; no line of light");
    double sx = 0, sw = 0;
    for (Index x = 0; x < width; ++x)
      if (gray(x) >= 0.5 * peak) sx += gray(x) * double(x), sw += gray(x);
    x0 = sx / sw;
  }
  if (x0_out) *x0_out = x0;
  // Distances with their column means, sorted and merged where equal (a line's two sides).
  std::vector<std::pair<double, Index>> at;
  for (Index x = 0; x < width; ++x) {
    const double d = (double(x) - x0) * (dark_side ? dark_side : (double(x) >= x0 ? 1 : -1));
    if (d < o.min_radius || (o.max_radius > 0 && d > o.max_radius)) continue;
    at.push_back({d, x});
  }
  std::sort(at.begin(), at.end());
  RadialProfile r;
  std::vector<double> radius, count;
  std::vector<Eigen::RowVectorXd> values;
  for (const auto& [d, x] : at) {
    if (!radius.empty() && std::abs(radius.back() - o.pixel_size * d) < 1e-9 * o.pixel_size) {
      values.back() = (values.back() * count.back() + columns.row(x)) / (count.back() + 1);
      count.back() += 1;
      continue;
    }
    radius.push_back(o.pixel_size * d);
    values.push_back(columns.row(x));
    count.push_back(1);
  }
  if (radius.empty()) throw InputError("line profile: no column lies beyond min_radius of the line");
  r.radius = Eigen::Map<const VectorXd>(radius.data(), Index(radius.size()));
  r.values.resize(Index(values.size()), C);
  for (std::size_t i = 0; i < values.size(); ++i) r.values.row(Index(i)) = values[i];
  r.counts = Eigen::Map<const VectorXd>(count.data(), Index(count.size())) * double(height);
  return r;
}

void DipoleFitOptions::validate(Index channels) const {
  if (!(eta > 1 && eta < 3)) throw InputError(concat("DipoleFitOptions::eta = ", eta, ": must be in (1, 3)"));
  if (!(min_coefficient > 0 && max_coefficient > min_coefficient && std::isfinite(max_coefficient)))
    throw InputError(concat("DipoleFitOptions: coefficient bounds [", min_coefficient, ", ", max_coefficient,
                            "] must satisfy 0 < min < max"));
  if (albedo.size() != 0 && albedo.size() != channels)
    throw InputError(concat("DipoleFitOptions::albedo has ", albedo.size(), " values for ", channels, " channels"));
  if (max_iterations < 1) throw InputError(concat("DipoleFitOptions::max_iterations = ", max_iterations, ": must be >= 1"));
  if (!(floor >= 0) || !std::isfinite(floor)) throw InputError(concat("DipoleFitOptions::floor = ", floor, ": must be >= 0"));
  if (!(integration_extent >= 2 && std::isfinite(integration_extent)))
    throw InputError(concat("DipoleFitOptions::integration_extent = ", integration_extent, ": must be >= 2"));
}

OptionValues DipoleFitOptions::describe() const {
  std::string a;
  for (Index c = 0; c < albedo.size(); ++c) a += (c ? "," : "") + concat(albedo(c));
  return {{"geometry", to_string(geometry)},
          {"integration_extent", concat(integration_extent)},
          {"eta", concat(eta)},
          {"absolute", absolute ? "true" : "false"},
          {"relative_errors", relative_errors ? "true" : "false"},
          {"albedo", a.empty() ? std::string("fitted") : a},
          {"min_coefficient", concat(min_coefficient)},
          {"max_coefficient", concat(max_coefficient)},
          {"floor", concat(floor)},
          {"max_iterations", std::to_string(max_iterations)}};
}

namespace {

// The model's coefficients from the fitted parameters: (log sigma_a, log sigma_s'), or with a
// known reduced albedo, (log sigma_tr).
template <class T>
void coefficients(const T* x, double alpha, T& sigma_a, T& sigma_s) {
  using std::exp;
  using std::sqrt;
  if (alpha < 0) {
    sigma_a = exp(x[0]);
    sigma_s = exp(x[1]);
  } else {
    const T st = exp(x[0]) / std::sqrt(3 * (1 - alpha));
    sigma_s = alpha * st;
    sigma_a = (1 - alpha) * st;
  }
}

struct Sample {
  double r, value, weight;
};

struct FalloffResidual {
  const Sample* s;
  double alpha, eta;
  bool relative;
  FalloffGeometry geometry;
  double extent;
  template <class T>
  bool operator()(const T* x, const T* log_scale, T* residual) const {
    using std::exp;
    using std::log;
    T sa, ss;
    coefficients(x, alpha, sa, ss);
    const T rd = falloff(geometry, sa, ss, eta, s->r, extent);
    residual[0] = relative ? s->weight * (log_scale[0] + log(rd) - std::log(s->value))
                           : s->weight * (exp(log_scale[0]) * rd - s->value);
    return true;
  }
};

// The residuals' sum of squares at x, with the best scale in closed form unless absolute.
double grid_cost(const std::vector<Sample>& samples, const double* x, double alpha, const DipoleFitOptions& o,
                 double extent, double& log_scale) {
  double sa, ss;
  coefficients(x, alpha, sa, ss);
  std::vector<double> rd(samples.size());
  for (std::size_t k = 0; k < samples.size(); ++k) {
    rd[k] = falloff(o.geometry, sa, ss, o.eta, samples[k].r, extent);
    if (!(rd[k] > 0) || !std::isfinite(rd[k])) return std::numeric_limits<double>::infinity();
  }
  log_scale = 0;
  if (!o.absolute) {
    double num = 0, den = 0;
    for (std::size_t k = 0; k < samples.size(); ++k) {
      const double w2 = samples[k].weight * samples[k].weight;
      if (o.relative_errors) num += w2 * (std::log(samples[k].value) - std::log(rd[k])), den += w2;
      else num += w2 * rd[k] * samples[k].value, den += w2 * rd[k] * rd[k];
    }
    log_scale = o.relative_errors ? num / den : std::log(std::max(num / den, 1e-300));
  }
  double cost = 0;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const double e = o.relative_errors ? log_scale + std::log(rd[k]) - std::log(samples[k].value)
                                       : std::exp(log_scale) * rd[k] - samples[k].value;
    cost += samples[k].weight * samples[k].weight * e * e;
  }
  return cost;
}

}  // namespace

DipoleFit fit_dipole(const RadialProfile& profile, const DipoleFitOptions& o) {
  profile.validate();
  const Index C = profile.values.cols(), K = profile.radius.size();
  o.validate(C);
  detail::quiet_ceres();
  Stopwatch clock;
  DipoleFit fit;
  fit.eta = o.eta;
  fit.geometry = o.geometry;
  fit.extent = o.integration_extent * profile.radius.maxCoeff();
  std::string log;
  const double lo = std::log(o.min_coefficient), hi = std::log(o.max_coefficient);
  for (Index c = 0; c < C; ++c) {
    std::vector<Sample> samples;
    for (Index k = 0; k < K; ++k) {
      const double v = profile.values(k, c);
      if (!(v > o.floor) || (o.relative_errors && !(v > 0))) continue;
      samples.push_back({profile.radius(k), v, std::sqrt(profile.counts.size() ? profile.counts(k) : 1.0)});
    }
    const int needed = o.albedo.size() ? 1 + !o.absolute : 2 + !o.absolute;
    if (int(samples.size()) < needed + 1)
      throw InputError(concat("dipole fit: channel ", c, " has ", samples.size(), " radii above the floor ", o.floor,
                              "; need at least ", needed + 1));
    const double alpha =
        o.albedo.size() ? dipole_kernels::reduced_albedo_from_total_reflectance(o.albedo(c), o.eta) : -1.0;
    const int n = alpha < 0 ? 2 : 1;
    // Coarse grid (in decades) for the start.
    double x[2] = {0, 0}, log_scale = 0, best = std::numeric_limits<double>::infinity();
    const double extent = fit.extent;
    const double step = std::log(10.0) / 4;
    for (double a = lo; a <= hi + 1e-9; a += step)
      for (double b = (n == 2 ? lo : 0); b <= (n == 2 ? hi + 1e-9 : 0); b += step) {
        const double t[2] = {a, b};
        double ls;
        const double cost = grid_cost(samples, t, alpha, o, extent, ls);
        if (cost < best) best = cost, x[0] = a, x[1] = b, log_scale = ls;
      }
    if (!std::isfinite(best)) throw NumericalError(concat("dipole fit: channel ", c, ": no start on the grid gives a finite fall-off"));
    ceres::Problem problem;
    auto add = [&](auto functor_size) {
      constexpr int N = decltype(functor_size)::value;
      for (const Sample& s : samples)
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<FalloffResidual, 1, N, 1>(
                                     new FalloffResidual{&s, alpha, o.eta, o.relative_errors, o.geometry, extent}),
                                 nullptr, x, &log_scale);
    };
    if (n == 2) add(std::integral_constant<int, 2>{});
    else add(std::integral_constant<int, 1>{});
    for (int i = 0; i < n; ++i) {
      // sigma_tr's bounds follow from the coefficients' (its range is wider by sqrt(3)).
      problem.SetParameterLowerBound(x, i, n == 2 ? lo : lo - 1);
      problem.SetParameterUpperBound(x, i, n == 2 ? hi : hi + 1);
    }
    if (o.absolute) problem.SetParameterBlockConstant(&log_scale);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = o.max_iterations;
    so.function_tolerance = 1e-12;
    so.gradient_tolerance = 1e-14;
    so.parameter_tolerance = 1e-12;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    {
      const detail::CeresLogCapture capture(&log);
      ceres::Solve(so, &problem, &summary);
    }
    DipoleChannelFit ch;
    coefficients(x, alpha, ch.sigma_a, ch.sigma_s_prime);
    ch.scale = std::exp(log_scale);
    const DipoleMaterial m{ch.sigma_a, ch.sigma_s_prime, o.eta};
    const double st = ch.sigma_a + ch.sigma_s_prime;
    ch.sigma_tr = std::sqrt(3 * ch.sigma_a * st);
    ch.mean_free_path = 1 / ch.sigma_tr;
    ch.reduced_albedo = ch.sigma_s_prime / st;
    ch.total_reflectance = m.total_diffuse_reflectance();
    ch.samples = int(samples.size());
    double wsum = 0;
    for (const Sample& s : samples) wsum += s.weight * s.weight;
    ch.rms_error = std::sqrt(2 * summary.final_cost / wsum);
    for (int i = 0; i < n; ++i) {
      const double l = n == 2 ? lo : lo - 1, h = n == 2 ? hi : hi + 1;
      ch.at_bound = ch.at_bound || x[i] <= l + 1e-3 || x[i] >= h - 1e-3;  // within 0.1% of a bound
    }
    fit.channels.push_back(ch);
    fit.summary.iterations = std::max(fit.summary.iterations, int(summary.iterations.size()));
  }
  Summary& s = fit.summary;
  s.method = concat(o.albedo.size() ? "dipole-translucency" : "dipole",
                    o.geometry == FalloffGeometry::Point ? std::string() : concat("-", to_string(o.geometry)));
  s.options = o.describe();
  s.total_seconds = clock.seconds();
  bool bound = false;
  for (const auto& ch : fit.channels) bound = bound || ch.at_bound;
  s.message = concat(C, " channel", C > 1 ? "s" : "", " fitted to ", K, " radii", bound ? "; a coefficient is on its bound" : "",
                     log.empty() ? std::string() : "; " + log);
  return fit;
}

}  // namespace aptk
