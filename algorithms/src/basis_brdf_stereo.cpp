#include "aptk/algorithms/basis_brdf_stereo.h"

#include "brdf_fit_common.h"
#include "ceres_log.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>

#include "aptk/algorithms/brdf_fit.h"
#include "aptk/algorithms/nnls.h"
#include "aptk/core/error.h"
#include "aptk/core/parallel.h"
#include "aptk/core/rng.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::Vector3d;
using Eigen::VectorXd;

namespace {
constexpr int kMaxMaterials = 16;  // terms live on the stack of the residuals
}  // namespace

void BasisBrdfStereoOptions::validate() const {
  if (materials < 1 || materials > kMaxMaterials)
    throw InputError(concat("BasisBrdfStereoOptions::materials = ", materials, ": must be in 1..", kMaxMaterials));
  if (model.terms().empty()) throw InputError("BasisBrdfStereoOptions::model is empty");
  if (iterations < 1) throw InputError(concat("BasisBrdfStereoOptions::iterations = ", iterations, ": must be >= 1"));
  if (!(tolerance >= 0)) throw InputError(concat("BasisBrdfStereoOptions::tolerance = ", tolerance, ": must be >= 0"));
  if (!(shadow_fraction >= 0 && shadow_fraction < 1))
    throw InputError(concat("BasisBrdfStereoOptions::shadow_fraction = ", shadow_fraction, ": must be in [0, 1)"));
  if (material_pixels < 1)
    throw InputError(concat("BasisBrdfStereoOptions::material_pixels = ", material_pixels, ": must be >= 1"));
  if (materials_per_pixel < 0)
    throw InputError(concat("BasisBrdfStereoOptions::materials_per_pixel = ", materials_per_pixel,
                            ": must be >= 0 (0: no limit)"));
}

OptionValues BasisBrdfStereoOptions::describe() const {
  return {{"materials", std::to_string(materials)},     {"model", model.spec()},
          {"iterations", std::to_string(iterations)},   {"tolerance", concat(tolerance)},
          {"shadow_fraction", concat(shadow_fraction)}, {"material_pixels", std::to_string(material_pixels)},
          {"materials_per_pixel", std::to_string(materials_per_pixel)}, {"seed", std::to_string(seed)}};
}

namespace {

/// The components of world direction d in the frame of normal n (any tangent: the models are isotropic).
template <typename T>
void to_local(const T* n, const Vector3d& d, T* out) {
  using std::sqrt;
  using std::abs;
  // t = a x n with a the axis least aligned with n; b = n x t.
  const bool use_x = abs(n[0]) < T(0.9);
  T t[3];
  if (use_x) {
    t[0] = T(0); t[1] = -n[2]; t[2] = n[1];  // (1,0,0) x n
  } else {
    t[0] = n[2]; t[1] = T(0); t[2] = -n[0];  // (0,1,0) x n
  }
  const T len = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
  for (T& v : t) v /= len;
  const T b[3] = {n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2], n[0] * t[1] - n[1] * t[0]};
  out[0] = t[0] * d(0) + t[1] * d(1) + t[2] * d(2);
  out[1] = b[0] * d(0) + b[1] * d(1) + b[2] * d(2);
  out[2] = n[0] * d(0) + n[1] * d(1) + n[2] * d(2);
}

struct Scene {
  const ShapeImages& im;  // radiance as if every light were uniform with intensity 1
  Index N = 0, P = 0;
  std::vector<char> mask;
  std::vector<char> lit;  // P x N
  Vector3d scale;         // E times the light's colour, per channel
  const BrdfModel& model;
  int K = 0;
};

/// The radiance (RGB) of each term of pixel p's model under light j at unit weight, for normal
/// n: the K materials at `params`, then the pixel's own Lambertian albedo. terms: 3 (K + 1).
template <typename T>
void unit_terms(const Scene& s, const T* n, Index j, const T* const* params, T* terms) {
  T wi[3], wo[3];
  to_local(n, Vector3d(s.im.lights.col(j)), wi);
  to_local(n, Vector3d(s.im.views.col(j)), wo);
  const bool above = wi[2] > T(0) && wo[2] > T(0);
  for (int k = 0; k < s.K; ++k) s.model.eval(params[k], wi, wo, terms + 3 * k);
  for (int c = 0; c < 3; ++c) terms[3 * s.K + c] = above ? T(1 / std::numbers::pi) : T(0);
  for (int k = 0; k <= s.K; ++k)
    for (int c = 0; c < 3; ++c) terms[3 * k + c] *= T(s.scale(c)) * wi[2];
}

/// Predicted radiance of pixel p under light j (RGB): the unit terms weighted by w (3 (K + 1)).
template <typename T>
void predict(const Scene& s, const T* n, Index j, const T* w, const T* const* params, T* rgb) {
  T terms[3 * (kMaxMaterials + 1)];
  unit_terms(s, n, j, params, terms);
  rgb[0] = rgb[1] = rgb[2] = T(0);
  for (int k = 0; k <= s.K; ++k)
    for (int c = 0; c < 3; ++c) rgb[c] += w[3 * k + c] * terms[3 * k + c];
}

template <typename T>
std::vector<T> cast_params(const std::vector<double>& p) {
  return std::vector<T>(p.begin(), p.end());
}

/// Step 2: a pixel's normal, the weights and materials fixed (tangent-plane coordinates a, b).
/// (Not by variable projection as the materials: with the weights re-solved for every trial
/// normal, a pixel under 12 lights in a narrow cone trades its tilt against a broad lobe's
/// weight. The horse's residual fell 13%, but its normals turned speckled, 28 degrees from the
/// Lambertian ones at the 90th percentile, and predicted held-out images worse.)
struct NormalResidual {
  const Scene* s;
  Index p;
  Vector3d n0, t1, t2;
  const std::vector<std::vector<double>>* materials;
  const double* w;  // 3K

  template <typename T>
  bool operator()(const T* ab, T* residuals) const {
    using std::sqrt;
    T n[3];
    for (int i = 0; i < 3; ++i) n[i] = T(n0(i)) + ab[0] * T(t1(i)) + ab[1] * T(t2(i));
    const T len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (T& v : n) v /= len;
    std::vector<std::vector<T>> params;
    std::vector<const T*> blocks;
    for (const auto& m : *materials) params.push_back(cast_params<T>(m));
    for (const auto& m : params) blocks.push_back(m.data());
    std::vector<T> wt(w, w + 3 * (s->K + 1));
    Index r = 0;
    for (Index j = 0; j < s->N; ++j) {
      if (!s->lit[std::size_t(p * s->N + j)]) continue;
      T rgb[3];
      predict(*s, n, j, wt.data(), blocks.data(), rgb);
      for (int c = 0; c < 3; ++c) residuals[r++] = rgb[c] - T(s->im.radiance[std::size_t(j)](p, c));
    }
    return true;
  }
};

int lit_count(const Scene& s, Index p) {
  int n = 0;
  for (Index j = 0; j < s.N; ++j) n += s.lit[std::size_t(p * s.N + j)];
  return n;
}

/// Sum of squared residuals of pixel p and its count of residuals.
double pixel_error(const Scene& s, Index p, const Vector3d& n, const double* w,
                   const std::vector<std::vector<double>>& materials, int* count) {
  std::vector<const double*> blocks;
  for (const auto& m : materials) blocks.push_back(m.data());
  double e = 0;
  *count = 0;
  for (Index j = 0; j < s.N; ++j) {
    if (!s.lit[std::size_t(p * s.N + j)]) continue;
    double rgb[3];
    predict(s, n.data(), j, w, blocks.data(), rgb);
    for (int c = 0; c < 3; ++c) e += std::pow(rgb[c] - s.im.radiance[std::size_t(j)](p, c), 2);
    *count += 3;
  }
  return e;
}

/// Pixel p's problem in its weights, per channel c: min ||A[c] w - b.row(c)|| over w >= 0, with
/// A[c] the unit terms (3 (K + 1) columns' channel c) under its lit lights, and its normal
/// equations Q[c] = A[c]^T A[c], q[c] = A[c]^T b.row(c).
struct PixelSystem {
  std::array<Eigen::MatrixXd, 3> A, Q;
  std::array<VectorXd, 3> q;
  Eigen::Matrix3Xd b;
};

/// One thread's buffers for the pixels' weight problems, which the weights' step and the
/// materials' variable projection solve millions of times (allocating them anew was 28% of a run).
struct PixelWorkspace {
  PixelSystem ps;
  std::vector<int> columns;
  Eigen::MatrixXd Qs;
  VectorXd qs, Qx;
  std::array<VectorXd, 3> x;
  NnlsSolver nnls;
};

PixelWorkspace& workspace() {
  thread_local PixelWorkspace w;
  return w;
}

/// Fills ps with pixel p's problem at normal n.
void pixel_system(const Scene& s, Index p, const Vector3d& n, const double* const* materials, PixelSystem& ps) {
  const int L = lit_count(s, p), K = s.K;
  for (auto& A : ps.A) A.resize(L, K + 1);
  ps.b.resize(3, L);
  double terms[3 * (kMaxMaterials + 1)];
  int row = 0;
  for (Index j = 0; j < s.N; ++j) {
    if (!s.lit[std::size_t(p * s.N + j)]) continue;
    unit_terms(s, n.data(), j, materials, terms);
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k <= K; ++k) ps.A[std::size_t(c)](row, k) = terms[3 * k + c];
      ps.b(c, row) = s.im.radiance[std::size_t(j)](p, c);
    }
    ++row;
  }
  for (std::size_t c = 0; c < 3; ++c) {
    ps.Q[c].noalias() = ps.A[c].transpose() * ps.A[c];
    ps.q[c].noalias() = ps.A[c].transpose() * ps.b.row(Index(c)).transpose();
  }
}

/// The columns of `set` (bit k: material k blends; the albedo, column K, always).
void set_columns(std::uint32_t set, int K, std::vector<int>& columns) {
  columns.clear();
  for (int k = 0; k < K; ++k)
    if (set >> k & 1u) columns.push_back(k);
  columns.push_back(K);
}

/// Every channel's weights on w.columns by NNLS (w.ps's principal submatrices) into w.x;
/// returns the squared residual less ||b||^2, which every set of columns shares.
double solve_on_columns(PixelWorkspace& w) {
  double error = 0;
  for (std::size_t c = 0; c < 3; ++c) {
    w.Qs = w.ps.Q[c](w.columns, w.columns);
    w.qs = w.ps.q[c](w.columns);
    w.x[c] = w.nnls.solve(w.Qs, w.qs);
    w.Qx.noalias() = w.Qs * w.x[c];
    error += w.x[c].dot(w.Qx) - 2 * w.qs.dot(w.x[c]);
  }
  return error;
}

std::vector<const double*> blocks_of(const std::vector<std::vector<double>>& materials) {
  std::vector<const double*> blocks;
  for (const auto& m : materials) blocks.push_back(m.data());
  return blocks;
}

/// Bit k set for the K materials.
std::uint32_t all_materials(int K) { return (std::uint32_t(1) << K) - 1; }

/// The next larger set of the same size (Gosper's hack).
std::uint32_t next_subset(std::uint32_t m) {
  const std::uint32_t low = m & (~m + 1), ripple = m + low;
  return (((ripple ^ m) >> 2) / low) | ripple;
}

/// Step 1: a pixel's weights per channel by non-negative least squares, over the set of at most
/// `limit` materials (0: all) that fits the pixel best, the same for its three channels.
/// Returns that set.
std::uint32_t fit_weights(const Scene& s, Index p, const Vector3d& n,
                          const std::vector<std::vector<double>>& materials, int limit, double* weights) {
  const int K = s.K;
  PixelWorkspace& w = workspace();
  pixel_system(s, p, n, blocks_of(materials).data(), w.ps);
  const bool limited = limit > 0 && limit < K;
  const std::uint32_t last = all_materials(K);
  std::uint32_t best = last;
  double best_error = std::numeric_limits<double>::infinity();
  std::array<VectorXd, 3> best_x;
  for (std::uint32_t set = limited ? all_materials(limit) : last; set <= last; set = next_subset(set)) {
    set_columns(set, K, w.columns);
    const double error = solve_on_columns(w);
    if (error < best_error) {
      best_error = error;
      best = set;
      best_x = w.x;
    }
    if (!limited) break;
  }
  for (int k = 0, i = 0; k <= K; ++k) {
    const bool on = k == K || (best >> k & 1u);
    for (std::size_t c = 0; c < 3; ++c) weights[3 * k + int(c)] = on ? best_x[c](i) : 0.0;
    i += on;
  }
  return best;
}

/// Pixel p's residuals at normal n (3 per lit light, RGB fastest) with its weights re-solved by
/// NNLS on the active materials: what variable projection minimizes over the other parameters.
void projected_residuals(const Scene& s, Index p, const Vector3d& n, const double* const* materials,
                         std::uint32_t active, double* residuals) {
  PixelWorkspace& w = workspace();
  pixel_system(s, p, n, materials, w.ps);
  set_columns(active, s.K, w.columns);
  solve_on_columns(w);
  const Index L = w.ps.b.cols();
  for (std::size_t c = 0; c < 3; ++c)
    for (Index row = 0; row < L; ++row) {
      double fit = 0;
      for (std::size_t i = 0; i < w.columns.size(); ++i) fit += w.ps.A[c](row, w.columns[i]) * w.x[c](Index(i));
      residuals[3 * row + Index(c)] = fit - w.ps.b(Index(c), row);
    }
}

/// Step 3, by variable projection (Golub and Pereyra 1973): the materials' shape parameters
/// (internal coordinates, one block per material), with a sampled pixel's weights re-solved by
/// NNLS on its active set at every evaluation, its normal fixed. The materials' colours are
/// held: per-channel weights carry a material's colour, and each pixel's albedo its diffuse part.
struct ShapeResidual {
  const Scene* s;
  const std::vector<ParameterInfo>* info;
  const std::vector<std::size_t>* shape;         // indices of the shape parameters
  const std::vector<std::vector<double>>* base;  // the materials, whose colours are used
  Index p;
  Vector3d n;
  std::uint32_t active;

  bool operator()(double const* const* internal, double* residuals) const {
    std::vector<std::vector<double>> m = *base;
    for (std::size_t k = 0; k < m.size(); ++k)
      for (std::size_t i = 0; i < shape->size(); ++i) {
        const ParameterInfo& pi = (*info)[(*shape)[i]];
        m[k][(*shape)[i]] = pi.log_scale ? std::exp(internal[k][i]) : internal[k][i];
      }
    projected_residuals(*s, p, n, blocks_of(m).data(), active, residuals);
    return true;
  }
};

}  // namespace

BasisBrdfStereoResult basis_brdf_stereo(const ShapeImages& images, const PhotometricStereoResult& initial,
                                        const BasisBrdfStereoOptions& o) {
  o.validate();
  detail::quiet_ceres();
  Stopwatch clock;
  const ShapeGeometry& g = initial.geometry;
  const Index P = g.pixels(), N = Index(images.radiance.size());
  if (g.normals.cols() != P || Index(g.mask.size()) != P || initial.albedo.rows() != P)
    throw InputError(concat("basis-BRDF stereo: the initial solution has ", g.normals.cols(), " normals for ", P,
                            " pixels"));
  if (initial.intensities.size() != N || images.lights.cols() != N || images.views.cols() != N)
    throw InputError(concat("basis-BRDF stereo: ", N, " images, ", images.lights.cols(), " lights, ",
                            images.views.cols(), " views and ", initial.intensities.size(), " light intensities"));
  ThreadScope threads(o.threads);
  const ShapeImages scaled = initial.equalized(images);
  Scene s{scaled, N, P, g.mask, std::vector<char>(std::size_t(P * N), 0), images.irradiance * images.light_colour,
          o.model, o.materials};
  // Shadows only: highlights are what the materials explain.
  std::vector<Index> pixels;
  for (Index p = 0; p < P; ++p) {
    if (!s.mask[std::size_t(p)]) continue;
    // Relative to the pixel's upper quartile, not its brightest: a highlight would put every
    // diffuse observation under the threshold.
    std::vector<double> gray(static_cast<std::size_t>(N));
    for (Index j = 0; j < N; ++j) gray[std::size_t(j)] = scaled.radiance[std::size_t(j)].row(p).mean();
    std::vector<double> sorted = gray;
    std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(3 * N / 4), sorted.end());
    const double bright = sorted[std::size_t(3 * N / 4)];
    int count = 0;
    for (Index j = 0; j < N; ++j) {
      const double v = gray[std::size_t(j)];
      const bool lit = std::isfinite(v) && v > o.shadow_fraction * bright && v > 0;
      s.lit[std::size_t(p * N + j)] = lit;
      count += lit;
    }
    if (count >= 3) pixels.push_back(p);
    else s.mask[std::size_t(p)] = 0;
  }
  if (pixels.empty()) throw InputError("basis-BRDF stereo: no pixel has 3 or more lit observations");

  BasisBrdfStereoResult r;
  r.model = o.model;
  r.normals = g.normals;
  // A Lambertian normal facing away from the camera (a few lit observations, one a highlight)
  // is no start: begin such pixels facing the camera.
  for (Index p : pixels)
    if (!(r.normals.col(p).dot(images.views.col(0)) > 0.05)) r.normals.col(p) = images.views.col(0);
  r.weights = Eigen::MatrixXd::Zero(P, 3 * (o.materials + 1));
  r.active.assign(std::size_t(P), 0);
  const auto info = o.model.parameters();
  // Lambertian residual for comparison, from the initial solution.
  r.lambertian_residual = VectorXd::Zero(P);
  for (Index p : pixels) {
    double e = 0;
    int count = 0;
    for (Index j = 0; j < N; ++j) {
      if (!s.lit[std::size_t(p * N + j)]) continue;
      const double cos = std::max(0.0, g.normals.col(p).dot(images.lights.col(j)));
      for (int c = 0; c < 3; ++c)
        e += std::pow(s.scale(c) / std::numbers::pi * initial.albedo(p, c) * cos - scaled.radiance[std::size_t(j)](p, c), 2);
      count += 3;
    }
    r.lambertian_residual(p) = std::sqrt(e / count);
  }

  ProgressReporter bar(o.progress, "basis-BRDF photometric stereo", std::size_t(o.iterations));
  Rng rng(o.seed);
  std::vector<Index> sample = pixels;
  if (Index(sample.size()) > o.material_pixels) {
    for (std::size_t i = 0; i < std::size_t(o.material_pixels); ++i)
      std::swap(sample[i], sample[i + std::size_t(rng.index(sample.size() - i))]);
    sample.resize(std::size_t(o.material_pixels));
  }
  // Materials start as the model's typical lobe spread over a factor of 3 per material in its
  // log-scale parameters (rougher to shinier), without diffuse colour (each pixel has its own).
  r.materials.assign(std::size_t(o.materials), o.model.typical_parameters());
  for (int k = 0; k < o.materials; ++k) {
    auto& m = r.materials[std::size_t(k)];
    const double spread = std::pow(3.0, 0.5 * (o.materials - 1) - k);
    std::size_t offset = 0;
    for (BrdfTerm t : o.model.terms()) {
      if (t == BrdfTerm::Lambertian)
        for (int c = 0; c < 3; ++c) m[offset + std::size_t(c)] = 0;
      offset += std::size_t(parameter_count(t));
    }
    for (std::size_t i = 0; i < info.size(); ++i)
      if (info[i].log_scale) m[i] = std::clamp(m[i] * spread, info[i].lower, info[i].upper);
  }
  auto weights_step = [&] {
#pragma omp parallel for schedule(dynamic, 64)
    for (Index i = 0; i < Index(pixels.size()); ++i) {
      const Index p = pixels[std::size_t(i)];
      std::vector<double> w(std::size_t(3 * (o.materials + 1)));
      r.active[std::size_t(p)] = fit_weights(s, p, Vector3d(r.normals.col(p)), r.materials, o.materials_per_pixel, w.data());
      for (std::size_t k = 0; k < w.size(); ++k) r.weights(p, Index(k)) = w[k];
    }
  };
  // The materials' shapes by variable projection: alternating them with the weights crawls (a
  // material's lobe and its pixels' weights trade against each other), and a joint fit with
  // the weights bounded at 0 stalls where most of them sit on the bound.
  std::vector<std::size_t> shape;
  for (std::size_t i = 0; i < info.size(); ++i)
    if (!info[i].colour) shape.push_back(i);
  auto materials_step = [&] {
    if (shape.empty()) return;
    std::vector<std::vector<double>> q(r.materials.size());
    for (std::size_t k = 0; k < q.size(); ++k)
      for (std::size_t i : shape)
        q[k].push_back(info[i].log_scale ? std::log(r.materials[k][i]) : r.materials[k][i]);
    const std::vector<std::vector<double>> base = r.materials;
    ceres::Problem problem;
    for (const Index p : sample) {
      auto* cost = new ceres::DynamicNumericDiffCostFunction<ShapeResidual, ceres::CENTRAL>(
          new ShapeResidual{&s, &info, &shape, &base, p, Vector3d(r.normals.col(p)), r.active[std::size_t(p)]});
      std::vector<double*> blocks;
      for (auto& m : q) {
        cost->AddParameterBlock(int(m.size()));
        blocks.push_back(m.data());
      }
      cost->SetNumResiduals(3 * lit_count(s, p));
      problem.AddResidualBlock(cost, nullptr, blocks);
    }
    for (auto& m : q)
      for (std::size_t i = 0; i < shape.size(); ++i) {
        const ParameterInfo& pi = info[shape[i]];
        const double lo = pi.log_scale ? std::log(pi.lower) : pi.lower, hi = pi.log_scale ? std::log(pi.upper) : pi.upper;
        if (std::isfinite(lo)) problem.SetParameterLowerBound(m.data(), int(i), lo);
        if (std::isfinite(hi)) problem.SetParameterUpperBound(m.data(), int(i), hi);
      }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    so.max_num_iterations = 50;
    so.num_threads = std::max(1, ThreadScope::current());
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    for (std::size_t k = 0; k < q.size(); ++k)
      for (std::size_t i = 0; i < shape.size(); ++i) {
        const ParameterInfo& pi = info[shape[i]];
        r.materials[k][shape[i]] = std::clamp(pi.log_scale ? std::exp(q[k][i]) : q[k][i], pi.lower, pi.upper);
      }
  };
  auto normals_step = [&] {
#pragma omp parallel for schedule(dynamic, 64)
    for (Index i = 0; i < Index(pixels.size()); ++i) {
      const Index p = pixels[std::size_t(i)];
      const Vector3d n0 = r.normals.col(p);
      const Vector3d a = std::fabs(n0.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
      const Vector3d t1 = a.cross(n0).normalized(), t2 = n0.cross(t1);
      std::vector<double> w(std::size_t(3 * (o.materials + 1)));
      for (Index k = 0; k < 3 * (o.materials + 1); ++k) w[std::size_t(k)] = r.weights(p, k);
      double ab[2] = {0, 0};
      ceres::Problem problem;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<NormalResidual, ceres::DYNAMIC, 2>(
                                   new NormalResidual{&s, p, n0, t1, t2, &r.materials, w.data()}, 3 * lit_count(s, p)),
                               nullptr, ab);
      ceres::Solver::Options so;
      so.linear_solver_type = ceres::DENSE_QR;
      so.max_num_iterations = 20;
      so.num_threads = 1;
      so.logging_type = ceres::SILENT;
      ceres::Solver::Summary summary;
      ceres::Solve(so, &problem, &summary);
      const Vector3d n = (n0 + ab[0] * t1 + ab[1] * t2).normalized();
      // A normal the camera cannot see is a degenerate fit (few lit observations): keep the last.
      if (n.allFinite() && n.dot(Vector3d(images.views.col(0))) > 0) r.normals.col(p) = n;
    }
  };
  auto objective = [&] {
    double e = 0;
    for (Index p : pixels) {
      int count = 0;
      e += pixel_error(s, p, Vector3d(r.normals.col(p)), r.weights.row(p).eval().data(), r.materials, &count);
    }
    return e;
  };

  weights_step();
  double previous = objective();
  r.history.push_back({0, previous, 0, clock.seconds()});
  for (int it = 1; it <= o.iterations; ++it) {
    materials_step();
    weights_step();
    normals_step();
    weights_step();
    const double e = objective();
    r.history.push_back({it, e, 0, clock.seconds()});
    r.summary.iterations = it;
    if (!bar.update(std::size_t(it), concat("sum of squared residuals ", e))) {
      r.summary.status = Status::Cancelled;
      r.summary.message = "cancelled by the progress callback";
      r.summary.total_seconds = clock.seconds();
      return r;
    }
    const bool converged = previous - e < o.tolerance * previous;
    previous = e;
    if (converged) break;
  }
  r.residual = VectorXd::Zero(P);
  double lambertian = 0, basis = 0;
  for (Index p : pixels) {
    int count = 0;
    r.residual(p) = std::sqrt(pixel_error(s, p, Vector3d(r.normals.col(p)), r.weights.row(p).eval().data(),
                                          r.materials, &count) / std::max(count, 1));
    basis += r.residual(p) * r.residual(p);
    lambertian += r.lambertian_residual(p) * r.lambertian_residual(p);
  }
  r.depth = integrate_normals(r.normals, s.mask, g.height, g.width);
  r.summary.method = concat("basis-brdf-stereo-", o.materials, "x", o.model.spec());
  r.summary.status = Status::Success;
  r.summary.options = o.describe();
  r.summary.threads_requested = o.threads;
  r.summary.threads_used = ThreadScope::current();
  r.summary.total_seconds = clock.seconds();
  r.summary.message = concat(pixels.size(), " pixels, RMS residual over lit observations ",
                             std::sqrt(basis / double(pixels.size())), " (Lambertian ",
                             std::sqrt(lambertian / double(pixels.size())), ")");
  // A lobe the range stopped is no free optimum (as for single fits, brdf_fit.h).
  for (std::size_t k = 0; k < r.materials.size(); ++k)
    if (const std::string at_bound = detail::bound_limited(info, r.materials[k]); !at_bound.empty()) {
      r.summary.status = Status::NoConvergence;
      r.summary.message += concat("; material ", k, " bound-limited: ", at_bound);
    }
  return r;
}

}  // namespace aptk
