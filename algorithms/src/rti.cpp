#include "aptk/algorithms/rti.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "aptk/core/error.h"
#include "aptk/core/progress.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

RtiBasis parse_rti_basis(const std::string& name) {
  if (name == "ptm") return RtiBasis::Ptm;
  if (name == "hsh") return RtiBasis::Hsh;
  throw InputError(concat("RTI basis '", name, "': expected ptm or hsh"));
}

RtiColour parse_rti_colour(const std::string& name) {
  if (name == "lrgb") return RtiColour::Lrgb;
  if (name == "rgb") return RtiColour::Rgb;
  throw InputError(concat("RTI colour '", name, "': expected lrgb or rgb"));
}

const char* to_string(RtiBasis basis) noexcept { return basis == RtiBasis::Ptm ? "ptm" : "hsh"; }
const char* to_string(RtiColour colour) noexcept { return colour == RtiColour::Lrgb ? "lrgb" : "rgb"; }

int rti_terms(RtiBasis basis, int order) {
  if (basis == RtiBasis::Ptm) return 6;
  if (order < 2 || order > 4) throw InputError(concat("HSH order ", order, ": must be 2, 3 or 4"));
  return order * order;
}

VectorXd rti_basis_values(RtiBasis basis, int order, const Vector3d& light) {
  const int T = rti_terms(basis, order);
  VectorXd b(T);
  double x = light.x(), y = light.y(), z = light.z();
  if (z < 0) {  // below the horizon: its projection onto the horizon
    const double r = std::hypot(x, y);
    if (r > 0) x /= r, y /= r;
    z = 0;
  }
  if (basis == RtiBasis::Ptm) {
    b << x * x, y * y, x * y, x, y, 1;
    return b;
  }
  constexpr double pi = std::numbers::pi;
  const double phi = std::atan2(y, x);
  const double w = std::max(0.0, z - z * z);  // sin^2 of the half-angle map: (1 - t^2) / 4 for t = 2z - 1
  const double s = std::sqrt(w), t = 2 * z - 1;
  const double c1 = std::cos(phi), s1 = std::sin(phi);
  b(0) = 1 / std::sqrt(2 * pi);
  b(1) = std::sqrt(6 / pi) * c1 * s;
  b(2) = std::sqrt(3 / (2 * pi)) * t;
  b(3) = std::sqrt(6 / pi) * s * s1;
  if (order >= 3) {
    const double c2 = std::cos(2 * phi), s2 = std::sin(2 * phi);
    b(4) = std::sqrt(30 / pi) * c2 * (-w);
    b(5) = std::sqrt(30 / pi) * c1 * t * s;
    b(6) = std::sqrt(5 / (2 * pi)) * (1 - 6 * z + 6 * z * z);
    b(7) = std::sqrt(30 / pi) * t * s * s1;
    b(8) = std::sqrt(30 / pi) * (-w) * s2;
    if (order >= 4) {
      const double c3 = std::cos(3 * phi), s3 = std::sin(3 * phi), w32 = w * s;
      const double q = 1 - 5 * z + 5 * z * z;
      b(9) = 2 * std::sqrt(35 / pi) * c3 * w32;
      b(10) = std::sqrt(210 / pi) * c2 * t * (-w);
      b(11) = 2 * std::sqrt(21 / pi) * c1 * s * q;
      b(12) = std::sqrt(7 / (2 * pi)) * (-1 + 12 * z - 30 * z * z + 20 * z * z * z);
      b(13) = 2 * std::sqrt(21 / pi) * s * q * s1;
      b(14) = std::sqrt(210 / pi) * t * (-w) * s2;
      b(15) = 2 * std::sqrt(35 / pi) * w32 * s3;
    }
  }
  return b;
}

void RtiOptions::validate() const {
  (void)rti_terms(basis, order);
  if (basis == RtiBasis::Hsh && colour == RtiColour::Lrgb)
    throw InputError("RtiOptions::colour = lrgb: HSH fits are RGB (the .rti layout); use rgb");
  if (!(ridge >= 0 && ridge < 1)) throw InputError(concat("RtiOptions::ridge = ", ridge, ": must be in [0, 1)"));
}

OptionValues RtiOptions::describe() const {
  return {{"basis", to_string(basis)},
          {"order", std::to_string(basis == RtiBasis::Hsh ? order : 0)},
          {"colour", to_string(colour)},
          {"ridge", concat(ridge)}};
}

void Rti::validate() const {
  if (height <= 0 || width <= 0) throw InputError(concat("RTI of ", width, " x ", height, " pixels: must be positive"));
  const Index P = pixels(), T = terms();
  if (coefficients.rows() != P || coefficients.cols() != planes() * T)
    throw InputError(concat("RTI coefficients are ", coefficients.rows(), " x ", coefficients.cols(), ", expected ", P,
                            " x ", planes() * T));
  if (colour == RtiColour::Lrgb && pixel_colour.rows() != P)
    throw InputError(concat("LRGB RTI has ", pixel_colour.rows(), " pixel colours, expected ", P));
  if (mask.size() != std::size_t(P)) throw InputError(concat("RTI mask has ", mask.size(), " pixels, expected ", P));
}

MatrixXd Rti::luminance_coefficients() const {
  const int T = terms();
  if (colour == RtiColour::Lrgb) return coefficients;
  return (coefficients.middleCols(0, T) + coefficients.middleCols(T, T) + coefficients.middleCols(2 * T, T)) / 3;
}

Eigen::MatrixX3d Rti::render(const Vector3d& light) const {
  const VectorXd b = rti_basis_values(basis, order, light.normalized());
  const int T = terms();
  const Index P = pixels();
  Eigen::MatrixX3d out(P, 3);
  if (colour == RtiColour::Lrgb) {
    const VectorXd L = coefficients * b;
    for (int c = 0; c < 3; ++c) out.col(c) = pixel_colour.col(c).cwiseProduct(L);
  } else {
    for (int c = 0; c < 3; ++c) out.col(c) = coefficients.middleCols(c * T, T) * b;
  }
  for (Index p = 0; p < P; ++p)
    if (!mask[std::size_t(p)]) out.row(p).setZero();
  return out;
}

namespace {

// Directions over the upper hemisphere for the normals' search: rings of equal polar
// step, each with azimuths spaced about as far apart.
std::vector<Vector3d> hemisphere_grid(int rings) {
  std::vector<Vector3d> dirs{Vector3d(0, 0, 1)};
  for (int i = 1; i <= rings; ++i) {
    const double theta = 0.5 * std::numbers::pi * i / rings;
    const int n = std::max(6, int(std::lround(4 * rings * std::sin(theta))));
    for (int k = 0; k < n; ++k) {
      const double phi = 2 * std::numbers::pi * k / n;
      dirs.emplace_back(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
    }
  }
  return dirs;
}

Vector3d from_disc(double u, double v) {
  const double r2 = u * u + v * v;
  if (r2 >= 1) {
    const double r = std::sqrt(r2);
    return {u / r, v / r, 0};
  }
  return {u, v, std::sqrt(1 - r2)};
}

}  // namespace

Eigen::Matrix3Xd Rti::normals() const {
  validate();
  const Index P = pixels();
  const int T = terms();
  const MatrixXd L = luminance_coefficients();
  // The cap the lights cover: around their mean direction, out to the farthest light.
  Vector3d centre(0, 0, 1);
  double cos_cap = 0;
  if (lights.cols() > 0) {
    centre = lights.rowwise().sum().normalized();
    cos_cap = 1;
    for (Index j = 0; j < lights.cols(); ++j) cos_cap = std::min(cos_cap, lights.col(j).normalized().dot(centre));
    cos_cap = std::max(cos_cap, 0.0);
  }
  const double sin_cap = std::sqrt(1 - cos_cap * cos_cap);
  auto into_cap = [&](Vector3d d) {
    if (d.dot(centre) >= cos_cap) return d;
    const Vector3d t = d - d.dot(centre) * centre;
    return Vector3d(t.norm() > 0 ? Vector3d(cos_cap * centre + sin_cap * t.normalized()) : centre);
  };
  std::vector<Vector3d> grid;
  for (const Vector3d& d : hemisphere_grid(16))
    if (d.dot(centre) >= cos_cap) grid.push_back(d);
  grid.push_back(centre);
  MatrixXd G(T, Index(grid.size()));
  for (std::size_t g = 0; g < grid.size(); ++g) G.col(Index(g)) = rti_basis_values(basis, order, grid[g]);
  Eigen::Matrix3Xd n(3, P);
  n.colwise() = Vector3d(0, 0, 1);
  constexpr Index block = 2048;
#pragma omp parallel for schedule(dynamic)
  for (Index first = 0; first < P; first += block) {
    const Index count = std::min(block, P - first);
    const MatrixXd values = L.middleRows(first, count) * G;  // count x grid
    for (Index i = 0; i < count; ++i) {
      const Index p = first + i;
      if (!mask[std::size_t(p)]) continue;
      const Eigen::VectorXd a = L.row(p).transpose();
      auto at = [&](double u, double v) { return into_cap(from_disc(u, v)); };
      auto lum = [&](double u, double v) { return a.dot(rti_basis_values(basis, order, at(u, v))); };
      if (basis == RtiBasis::Ptm) {
        const double det = 4 * a(0) * a(1) - a(2) * a(2);
        // A maximum needs a negative-definite quadratic part (a0 < 0, det > 0).
        if (det > 0 && a(0) < 0) {
          const double u = (a(2) * a(4) - 2 * a(1) * a(3)) / det, v = (a(2) * a(3) - 2 * a(0) * a(4)) / det;
          if (u * u + v * v <= 1 && from_disc(u, v).dot(centre) >= cos_cap) {
            n.col(p) = from_disc(u, v);
            continue;
          }
        }
      }
      Index best;
      values.row(i).maxCoeff(&best);
      // Gradient ascent on the disc (u, v), kept in the cap; central differences, the step
      // grown on success and halved on failure.
      double u = grid[std::size_t(best)].x(), v = grid[std::size_t(best)].y(), f = lum(u, v);
      double step = 0.03;
      for (int it = 0; it < 80 && step > 1e-6; ++it) {
        constexpr double h = 1e-5;
        const double gu = (lum(u + h, v) - lum(u - h, v)) / (2 * h), gv = (lum(u, v + h) - lum(u, v - h)) / (2 * h);
        const double norm = std::hypot(gu, gv);
        if (norm == 0) break;
        const Vector3d d = at(u + step * gu / norm, v + step * gv / norm);
        const double nf = a.dot(rti_basis_values(basis, order, d));
        if (nf > f) {
          u = d.x(), v = d.y(), f = nf;
          step *= 1.5;
        } else {
          step *= 0.5;
        }
      }
      n.col(p) = at(u, v);
    }
  }
  return n;
}

RtiFit fit_rti(const std::vector<Eigen::MatrixX3d>& images, const Eigen::Matrix3Xd& lights, int height, int width,
               const std::vector<char>& mask, const RtiOptions& options) {
  options.validate();
  Stopwatch clock;
  const Index N = Index(images.size());
  const Index P = Index(height) * width;
  const int T = rti_terms(options.basis, options.order);
  if (height <= 0 || width <= 0) throw InputError(concat("RTI fit of ", width, " x ", height, " images: must be positive"));
  if (lights.cols() != N) throw InputError(concat("RTI fit: ", N, " images but ", lights.cols(), " lights"));
  if (N < T)
    throw InputError(concat("RTI fit: ", N, " images cannot determine the ", T, " terms of ", to_string(options.basis),
                            options.basis == RtiBasis::Hsh ? concat(" order ", options.order) : std::string(),
                            "; need at least ", T, " lights"));
  for (Index j = 0; j < N; ++j)
    if (images[std::size_t(j)].rows() != P)
      throw InputError(concat("RTI fit: image ", j, " has ", images[std::size_t(j)].rows(), " pixels, expected ", P));
  if (!mask.empty() && mask.size() != std::size_t(P))
    throw InputError(concat("RTI fit: mask has ", mask.size(), " pixels, expected ", P));

  // One least-squares operator for every pixel (they share the lights).
  MatrixXd A(N, T);
  for (Index j = 0; j < N; ++j) A.row(j) = rti_basis_values(options.basis, options.order, lights.col(j).normalized());
  MatrixXd normal = A.transpose() * A;
  // Degenerate light sets (repeated lights, all on one circle) are refused before the damping,
  // which only steadies sets that are nearly so.
  const Eigen::VectorXd eig = Eigen::SelfAdjointEigenSolver<MatrixXd>(normal, Eigen::EigenvaluesOnly).eigenvalues();
  const double top = eig.maxCoeff(), smallest = eig.minCoeff();
  if (!(smallest > 1e-12 * top))
    throw InputError(concat("RTI fit: the ", N, " light directions do not determine the ", T, " terms of ",
                            to_string(options.basis), " (condition ", top / std::max(smallest, 1e-300),
                            "); spread the lights over the hemisphere"));
  normal.diagonal().array() += options.ridge * top;
  const MatrixXd solve = Eigen::LDLT<MatrixXd>(normal).solve(A.transpose());  // T x N

  RtiFit fit;
  Rti& r = fit.rti;
  r.basis = options.basis;
  r.order = options.basis == RtiBasis::Hsh ? options.order : 0;
  r.colour = options.colour;
  r.height = height;
  r.width = width;
  r.mask = mask.empty() ? std::vector<char>(std::size_t(P), 1) : mask;
  r.lights = lights;
  r.coefficients = MatrixXd::Zero(P, r.planes() * T);
  if (r.colour == RtiColour::Lrgb) r.pixel_colour = Eigen::MatrixX3d::Zero(P, 3);
  fit.error = VectorXd::Zero(P);

  constexpr Index block = 4096;
#pragma omp parallel for schedule(dynamic)
  for (Index first = 0; first < P; first += block) {
    const Index count = std::min(block, P - first);
    // values(c) is N x count for channel c.
    std::array<MatrixXd, 3> values;
    for (int c = 0; c < 3; ++c) {
      values[std::size_t(c)].resize(N, count);
      for (Index j = 0; j < N; ++j) values[std::size_t(c)].row(j) = images[std::size_t(j)].col(c).segment(first, count).transpose();
    }
    std::array<MatrixXd, 3> predicted;
    if (r.colour == RtiColour::Lrgb) {
      // The colour that scales one luminance to all three channels best (largest channel 1),
      // then each image's luminance as the least-squares multiple of that colour.
      MatrixXd lum(N, count);
      Eigen::MatrixX3d col(count, 3);
      for (Index i = 0; i < count; ++i) {
        Vector3d c(values[0].col(i).sum(), values[1].col(i).sum(), values[2].col(i).sum());
        const double m = c.maxCoeff();
        c = m > 0 ? Vector3d(c / m) : Vector3d(1, 1, 1);
        col.row(i) = c.transpose();
        lum.col(i) = (values[0].col(i) * c(0) + values[1].col(i) * c(1) + values[2].col(i) * c(2)) / c.squaredNorm();
      }
      const MatrixXd coef = solve * lum;  // T x count
      r.coefficients.middleRows(first, count) = coef.transpose();
      r.pixel_colour.middleRows(first, count) = col;
      const MatrixXd fitted = A * coef;
      for (int c = 0; c < 3; ++c) predicted[std::size_t(c)] = fitted * col.col(c).asDiagonal();
    } else {
      for (int c = 0; c < 3; ++c) {
        const MatrixXd coef = solve * values[std::size_t(c)];
        r.coefficients.block(first, c * T, count, T) = coef.transpose();
        predicted[std::size_t(c)] = A * coef;
      }
    }
    for (Index i = 0; i < count; ++i) {
      double e = 0;
      for (int c = 0; c < 3; ++c) e += (predicted[std::size_t(c)].col(i) - values[std::size_t(c)].col(i)).squaredNorm();
      fit.error(first + i) = std::sqrt(e / double(3 * N));
    }
  }
  double sum = 0;
  Index used = 0;
  for (Index p = 0; p < P; ++p) {
    if (r.mask[std::size_t(p)]) {
      sum += fit.error(p) * fit.error(p);
      ++used;
    } else {
      r.coefficients.row(p).setZero();
      if (r.colour == RtiColour::Lrgb) r.pixel_colour.row(p).setZero();
      fit.error(p) = 0;
    }
  }
  fit.rms_error = used ? std::sqrt(sum / double(used)) : 0;
  Summary& s = fit.summary;
  s.method = options.basis == RtiBasis::Ptm ? concat("ptm-", to_string(options.colour)) : concat("hsh", options.order);
  s.options = options.describe();
  s.iterations = 1;
  s.total_seconds = clock.seconds();
  s.message = concat(T, " terms from ", N, " lights, RMS fit error ", fit.rms_error);
  return fit;
}

}  // namespace aptk
