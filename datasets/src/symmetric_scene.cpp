#include "aptk/datasets/symmetric_scene.h"

#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "aptk/algorithms/hmatrix.h"
#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk::datasets {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// A rectangle origin + s a + t b, s in [0, la], t in [0, lb], facing `normal`.
struct Wall {
  Vector3d origin, a, b, normal;
  double la, lb;
};

/// An orthographic view: rays along -omega through the window centre + u e_u + y e_y.
struct View {
  Vector3d omega, e_u, e_y, centre;
  double half_u, half_y;
};

Vector3d rotate(const Vector3d& v, const Vector3d& axis, double angle) {
  const Vector3d k = axis.normalized();
  return v * std::cos(angle) + k.cross(v) * std::sin(angle) + k * k.dot(v) * (1 - std::cos(angle));
}

struct Hit {
  int wall = -1;
  Vector3d point;
};

Hit cast(const std::vector<Wall>& walls, const View& v, double su, double sy) {
  const Vector3d o = v.centre + su * v.e_u + sy * v.e_y + 100.0 * v.omega;
  Hit best;
  double best_t = 1e300;
  for (std::size_t w = 0; w < walls.size(); ++w) {
    const Wall& W = walls[w];
    const double denom = -v.omega.dot(W.normal);
    if (std::fabs(denom) < 1e-12) continue;
    const double t = (W.origin - o).dot(W.normal) / denom;
    if (!(t > 0) || t >= best_t) continue;
    const Vector3d p = o - t * v.omega, q = p - W.origin;
    const double s = q.dot(W.a), r = q.dot(W.b);
    if (s < -1e-12 || s > W.la + 1e-12 || r < -1e-12 || r > W.lb + 1e-12) continue;
    best_t = t;
    best = {int(w), p};
  }
  return best;
}

/// Albedo-like texture in [-1, 1]: checks of 8 per unit length, mixed with a smooth wave.
double texture_at(const Vector3d& p, double scale) {
  const Vector3d q = p / scale;
  const int checks = int(std::floor(8 * q.x()) + std::floor(8 * q.y()) + std::floor(8 * q.z()));
  const double check = (checks % 2 == 0) ? 1.0 : -1.0;
  return 0.6 * check + 0.4 * std::sin(7 * q.x() + 3 * q.y()) * std::cos(5 * q.z() - 4 * q.y());
}

}  // namespace

SymmetricSceneKind parse_symmetric_scene(const std::string& name) {
  if (name == "corner") return SymmetricSceneKind::Corner;
  if (name == "subsurface") return SymmetricSceneKind::Subsurface;
  throw InputError("symmetric scene '" + name + "' is unknown; expected corner or subsurface");
}

std::string to_string(SymmetricSceneKind kind) { return kind == SymmetricSceneKind::Corner ? "corner" : "subsurface"; }

void SymmetricSceneOptions::validate() const {
  if (width < 8 || width > 512 || height < 8 || height > 512)
    throw InputError(concat("symmetric scene: ", width, " x ", height, " pixels per device, expected 8..512 each"));
  if (views < 1 || views > 9) throw InputError(concat("SymmetricSceneOptions::views = ", views, ": must be in 1..9"));
  if (!(view_spacing >= 0 && view_spacing <= 20))
    throw InputError(concat("SymmetricSceneOptions::view_spacing = ", view_spacing, ": must be in 0..20 degrees"));
  if (!(albedo > 0 && albedo <= 0.9)) throw InputError(concat("SymmetricSceneOptions::albedo = ", albedo, ": must be in (0, 0.9]"));
  if (!(texture >= 0 && texture <= 0.9))
    throw InputError(concat("SymmetricSceneOptions::texture = ", texture, ": must be in [0, 0.9]"));
  if (!(specular >= 0 && specular < 10)) throw InputError(concat("SymmetricSceneOptions::specular = ", specular, ": must be >= 0"));
  if (!(shininess >= 1)) throw InputError(concat("SymmetricSceneOptions::shininess = ", shininess, ": must be >= 1"));
  if (!(size_mm > 0)) throw InputError(concat("SymmetricSceneOptions::size_mm = ", size_mm, ": must be > 0"));
  if (!(kernel_eps > 0 && kernel_eps < 0.1))
    throw InputError(concat("SymmetricSceneOptions::kernel_eps = ", kernel_eps, ": must be in (0, 0.1)"));
  material.validate();
}

SymmetricScene::~SymmetricScene() = default;
SymmetricScene::SymmetricScene(SymmetricScene&&) noexcept = default;

SymmetricScene::SymmetricScene(const SymmetricSceneOptions& o) : options_(o) {
  o.validate();
  const bool corner = o.kind == SymmetricSceneKind::Corner;
  const int W = o.width, H = o.height;
  std::vector<Wall> walls;
  View centre;
  double scale = 1;  // texture length unit
  if (corner) {
    walls.push_back({Vector3d::Zero(), Vector3d::UnitZ(), Vector3d::UnitY(), Vector3d::UnitX(), 1, 1});
    walls.push_back({Vector3d::Zero(), Vector3d::UnitX(), Vector3d::UnitY(), Vector3d::UnitZ(), 1, 1});
    centre = {Vector3d(1, 0, 1).normalized(), Vector3d(1, 0, -1).normalized(), Vector3d::UnitY(), Vector3d(0, 0.5, 0),
              std::sqrt(0.5), 0.5};
  } else {
    const double L = o.size_mm, Ly = L * H / W;
    walls.push_back({Vector3d(-L / 2, -Ly / 2, 0), Vector3d::UnitX(), Vector3d::UnitY(), Vector3d::UnitZ(), L, Ly});
    centre = {Vector3d::UnitZ(), Vector3d::UnitX(), Vector3d::UnitY(), Vector3d::Zero(), L / 2, Ly / 2};
    scale = L;
  }
  // Views: the centre, then the 3 x 3 grid's neighbours, rotated about the centre's axes.
  const std::array<std::array<int, 2>, 9> grid{{{0, 0}, {-1, 0}, {1, 0}, {0, -1}, {0, 1}, {-1, -1}, {1, -1}, {-1, 1}, {1, 1}}};
  std::vector<View> views;
  for (int v = 0; v < o.views; ++v) {
    const double yaw = grid[std::size_t(v)][0] * o.view_spacing * kPi / 180, pitch = grid[std::size_t(v)][1] * o.view_spacing * kPi / 180;
    View view = centre;
    for (Vector3d* e : {&view.omega, &view.e_u, &view.e_y}) *e = rotate(rotate(*e, centre.e_y, yaw), centre.e_u, pitch);
    views.push_back(view);
  }
  auto window = [&](int px, int py, const View& v) {
    return std::pair{-v.half_u + (px + 0.5) / W * 2 * v.half_u, v.half_y - (py + 0.5) / H * 2 * v.half_y};
  };
  // Patches: where the central view's pixels land.
  const Index n_patches = Index(W) * H;
  std::vector<int> wall_of(static_cast<std::size_t>(n_patches), -1);
  std::vector<Vector3d> at(static_cast<std::size_t>(n_patches));
  for (int py = 0; py < H; ++py)
    for (int px = 0; px < W; ++px) {
      const auto [su, sy] = window(px, py, centre);
      const Hit h = cast(walls, centre, su, sy);
      APTK_CHECK(h.wall >= 0, "the central view sees the whole surface");
      wall_of[std::size_t(py) * W + px] = h.wall;
      at[std::size_t(py) * W + px] = h.point;
    }
  const double area = (2 * centre.half_u / W) * (2 * centre.half_y / H) / std::fabs(centre.omega.dot(walls[0].normal));
  rho_.resize(n_patches);
  for (Index s = 0; s < n_patches; ++s) {
    const double t = texture_at(at[std::size_t(s)] - walls[0].origin, scale);
    rho_(s) = corner ? std::min(0.95, o.albedo * (1 + o.texture * t)) : 1 - o.texture * (0.5 + 0.5 * t);
  }
  // P: each device pixel's ray splats bilinearly onto the patches of the wall it hits.
  std::vector<Eigen::Triplet<double>> pt;
  std::vector<std::vector<std::array<double, 3>>> on_patch(static_cast<std::size_t>(n_patches));  // (pixel, weight, view)
  for (int v = 0; v < o.views; ++v)
    for (int py = 0; py < H; ++py)
      for (int px = 0; px < W; ++px) {
        const auto [su, sy] = window(px, py, views[std::size_t(v)]);
        const Hit h = cast(walls, views[std::size_t(v)], su, sy);
        if (h.wall < 0) continue;  // this pixel sees past the surface: no light returns
        const Vector3d q = h.point - centre.centre;
        double fx = (q.dot(centre.e_u) + centre.half_u) / (2 * centre.half_u) * W - 0.5;
        double fy = (centre.half_y - q.dot(centre.e_y)) / (2 * centre.half_y) * H - 0.5;
        if (std::fabs(fx - std::round(fx)) < 1e-9) fx = std::round(fx);
        if (std::fabs(fy - std::round(fy)) < 1e-9) fy = std::round(fy);
        const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
        std::vector<std::pair<Index, double>> w;
        double total = 0;
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx) {
            const int xx = std::clamp(x0 + dx, 0, W - 1), yy = std::clamp(y0 + dy, 0, H - 1);
            const double weight = (dx ? fx - x0 : 1 - (fx - x0)) * (dy ? fy - y0 : 1 - (fy - y0));
            const Index s = Index(yy) * W + xx;
            if (weight <= 0 || wall_of[std::size_t(s)] != h.wall) continue;
            w.emplace_back(s, weight);
            total += weight;
          }
        if (total <= 0) continue;
        const Index pixel = Index(v) * W * H + Index(py) * W + px;
        for (auto [s, weight] : w) {
          pt.emplace_back(s, pixel, weight / total);
          on_patch[std::size_t(s)].push_back({double(pixel), weight / total, double(v)});
        }
      }
  P_.resize(n_patches, pixels());
  P_.setFromTriplets(pt.begin(), pt.end());
  // S: the direct Phong lobe between the views that see a patch.
  std::vector<Eigen::Triplet<double>> st;
  if (o.specular > 0)
    for (Index s = 0; s < n_patches; ++s) {
      const Vector3d n = walls[std::size_t(wall_of[std::size_t(s)])].normal;
      for (const auto& [i, wi, vi] : on_patch[std::size_t(s)]) {
        const Vector3d& wv = views[std::size_t(vi)].omega;
        const Vector3d r = 2 * n.dot(wv) * n - wv;
        for (const auto& [j, wj, vj] : on_patch[std::size_t(s)]) {
          const double c = r.dot(views[std::size_t(vj)].omega);
          if (c > 0) st.emplace_back(Index(i), Index(j), o.specular * std::pow(c, o.shininess) * wi * wj);
        }
      }
    }
  specular_.resize(pixels(), pixels());
  specular_.setFromTriplets(st.begin(), st.end());
  // The dense kernel between patches, compressed.
  MatrixXd points(3, n_patches);
  for (Index s = 0; s < n_patches; ++s) points.col(s) = at[std::size_t(s)];
  const double h2 = area;  // squared patch side
  std::function<double(Index, Index)> entry;
  if (corner) {
    entry = [&, area, h2](Index s, Index t) {
      if (wall_of[std::size_t(s)] == wall_of[std::size_t(t)]) return 0.0;
      const Vector3d d = at[std::size_t(t)] - at[std::size_t(s)];
      const double cs = walls[std::size_t(wall_of[std::size_t(s)])].normal.dot(d),
                   ct = -walls[std::size_t(wall_of[std::size_t(t)])].normal.dot(d);
      if (cs <= 0 || ct <= 0) return 0.0;
      const double r2 = d.squaredNorm() + h2 / 4;
      return cs * ct / (kPi * r2 * r2) * area;
    };
  } else {
    entry = [&, area, h2](Index s, Index t) {
      const double r = std::sqrt((at[std::size_t(t)] - at[std::size_t(s)]).squaredNorm() + h2 / 8);
      return o.material.diffuse_reflectance(r) * area;
    };
  }
  HMatrixOptions ho;
  ho.eps = o.kernel_eps;
  const ClusterTree tree(points, ClusterTreeOptions{32, 0.2});
  kernel_ = std::make_unique<HMatrix>(HMatrix::from_oracle(EntryOracle(n_patches, n_patches, entry), tree, tree, ho));
}

MatrixXd SymmetricScene::surface(const MatrixXd& E) const {
  if (options_.kind == SymmetricSceneKind::Subsurface)
    return rho_.asDiagonal() * kernel_->apply(MatrixXd(rho_.asDiagonal() * E));
  // Radiosity with every bounce: B = rho (E + F B), a contraction (rho < 1, form factors sum below 1).
  MatrixXd B = rho_.asDiagonal() * E;
  for (int it = 0; it < 500; ++it) {
    MatrixXd next = rho_.asDiagonal() * (E + kernel_->apply(B));
    const double change = (next - B).norm(), size = next.norm();
    B = std::move(next);
    if (change <= 1e-13 * size) break;
  }
  return B;
}

MatrixXd SymmetricScene::apply(const MatrixXd& X) const {
  if (X.rows() != pixels())
    throw InputError(concat("symmetric scene: a light of ", X.rows(), " values for ", pixels(), " device pixels"));
  MatrixXd Y;
  apply(Eigen::Ref<const MatrixXd>(X), Y);
  return Y;
}

VectorXd SymmetricScene::apply(const VectorXd& x) const { return apply(MatrixXd(x)).col(0); }

MatrixXd SymmetricScene::dense() const {
  const Index n = pixels();
  if (n > 16384) throw InputError(concat("symmetric scene: ", n, " pixels is too many for a dense transport (16384 at most)"));
  MatrixXd T(n, n);
  for (Index j = 0; j < n; j += 512) {
    const Index k = std::min<Index>(512, n - j);
    T.middleCols(j, k) = apply(MatrixXd(MatrixXd::Identity(n, n).middleCols(j, k)));
  }
  return T;
}

void SymmetricScene::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, pixels(), "T X");
  const MatrixXd E = P_ * X;
  Y = P_.transpose() * surface(E);
  Y += specular_ * X;
}

void SymmetricScene::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const { apply(X, Y); }

std::string SymmetricScene::describe() const {
  return concat("symmetric ", to_string(options_.kind), " scene, ", options_.views, " view", options_.views > 1 ? "s" : "",
                " of ", options_.width, " x ", options_.height, " pixels");
}

void write_symmetric_scene(h5::File& f, const SymmetricSceneOptions& o) {
  o.validate();
  f.create_group("/symmetric_scene");
  const std::string g = "/symmetric_scene";
  f.set_attribute(g, "kind", to_string(o.kind));
  f.set_attribute(g, "width", o.width);
  f.set_attribute(g, "height", o.height);
  f.set_attribute(g, "views", o.views);
  f.set_attribute(g, "view_spacing", o.view_spacing);
  f.set_attribute(g, "albedo", o.albedo);
  f.set_attribute(g, "texture", o.texture);
  f.set_attribute(g, "specular", o.specular);
  f.set_attribute(g, "shininess", o.shininess);
  f.set_attribute(g, "sigma_a", o.material.sigma_a);
  f.set_attribute(g, "sigma_s_prime", o.material.sigma_s_prime);
  f.set_attribute(g, "eta", o.material.eta);
  f.set_attribute(g, "size_mm", o.size_mm);
  f.set_attribute(g, "kernel_eps", o.kernel_eps);
}

SymmetricSceneOptions read_symmetric_scene(const h5::File& f) {
  const std::string g = "/symmetric_scene";
  if (!f.exists(g))
    throw InputError(concat(f.path(), ": no /symmetric_scene group (write one with `aptk dataset symmetric`)"));
  auto number = [&](const char* name) {
    const auto v = f.number_attribute(g, name);
    if (!v) throw InputError(concat(f.path(), ": /symmetric_scene lacks the attribute '", name, "'"));
    return *v;
  };
  auto integer = [&](const char* name) {
    const auto v = f.integer_attribute(g, name, 0, 1 << 20);
    if (!v) throw InputError(concat(f.path(), ": /symmetric_scene lacks the attribute '", name, "'"));
    return int(*v);
  };
  const auto kind = f.string_attribute(g, "kind");
  if (!kind) throw InputError(concat(f.path(), ": /symmetric_scene lacks the attribute 'kind'"));
  SymmetricSceneOptions o;
  o.kind = parse_symmetric_scene(*kind);
  o.width = integer("width");
  o.height = integer("height");
  o.views = integer("views");
  o.view_spacing = number("view_spacing");
  o.albedo = number("albedo");
  o.texture = number("texture");
  o.specular = number("specular");
  o.shininess = number("shininess");
  o.material = {number("sigma_a"), number("sigma_s_prime"), number("eta")};
  o.size_mm = number("size_mm");
  o.kernel_eps = number("kernel_eps");
  o.validate();
  return o;
}

}  // namespace aptk::datasets
