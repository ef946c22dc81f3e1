#include "aptk/datasets/known_shape.h"

#include <cmath>
#include <numbers>

#include "aptk/algorithms/reflectance_sharing_io.h"
#include "aptk/core/atomic_file.h"
#include "aptk/core/brdf_model.h"
#include "aptk/core/provenance.h"
#include "aptk/core/frame.h"
#include "aptk/core/rng.h"

namespace aptk::datasets {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixX3d;
using Eigen::Vector3d;

void KnownShapeOptions::validate() const {
  if (size < 8 || size > 4096) throw InputError(concat("KnownShapeOptions::size = ", size, ": must be in 8..4096"));
  if (lights < 1 || lights > 64) throw InputError(concat("KnownShapeOptions::lights = ", lights, ": must be in 1..64"));
  if (test_lights < 0 || test_lights > 64)
    throw InputError(concat("KnownShapeOptions::test_lights = ", test_lights, ": must be in 0..64"));
  if (!(noise >= 0 && noise < 0.5)) throw InputError(concat("KnownShapeOptions::noise = ", noise, ": must be in [0, 0.5)"));
}

namespace {

Eigen::Matrix3Xd ring(int n, double theta_deg, double phase) {
  Eigen::Matrix3Xd d(3, n);
  const double t = theta_deg * std::numbers::pi / 180;
  for (int i = 0; i < n; ++i) d.col(i) = from_spherical(t, phase + 2 * std::numbers::pi * i / n);
  return d;
}

}  // namespace

MatrixX3d render_known_shape(const KnownShapeDataset& d, const Vector3d& light, const Vector3d& view) {
  static const BrdfModel ward = BrdfModel::parse("ward");
  const ShapeGeometry& g = d.geometry;
  MatrixX3d out = MatrixX3d::Zero(g.pixels(), 3);
  for (Index p = 0; p < g.pixels(); ++p) {
    if (!g.mask[std::size_t(p)]) continue;
    const Frame f = Frame::from_normal(g.normals.col(p));
    const Vector3d wi = f.to_local(light), wo = f.to_local(view);
    if (wi.z() <= 0 || wo.z() <= 0) continue;
    const double rho = d.specular_rho(p);
    const double params[4] = {rho, rho, rho, d.specular_alpha(p)};
    Vector3d spec;
    ward.eval(params, wi.data(), wo.data(), spec.data());
    const Vector3d fr = d.diffuse_albedo.row(p).transpose() / std::numbers::pi + spec;
    out.row(p) = (d.images.irradiance * wi.z()) * fr.cwiseProduct(d.images.light_colour).transpose();
  }
  return out;
}

KnownShapeDataset make_known_shape(const KnownShapeOptions& o) {
  o.validate();
  KnownShapeDataset d;
  ShapeGeometry& g = d.geometry;
  const int n = o.size;
  g.height = g.width = n;
  const Index P = Index(n) * n;
  g.positions = Eigen::Matrix3Xd::Zero(3, P);
  g.normals = Eigen::Matrix3Xd::Zero(3, P);
  g.mask.assign(std::size_t(P), 0);
  d.diffuse_albedo = MatrixX3d::Zero(P, 3);
  d.specular_rho = Eigen::VectorXd::Zero(P);
  d.specular_alpha = Eigen::VectorXd::Zero(P);
  const Vector3d albedo_a(0.55, 0.18, 0.10), albedo_b(0.12, 0.30, 0.50);  // coloured: separable by colour
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const Index p = Index(y) * n + x;
      // Unit sphere in [-1, 1]^2, y up.
      const double u = (x + 0.5) / n * 2 - 1, v = 1 - (y + 0.5) / n * 2, r2 = u * u + v * v;
      if (r2 >= 0.97) continue;
      g.mask[std::size_t(p)] = 1;
      const Vector3d pos(u, v, std::sqrt(1 - r2));
      g.positions.col(p) = pos;
      g.normals.col(p) = pos.normalized();
      // Diffuse stripes, 6 pixels wide at 64 px: full spatial resolution matters.
      const bool stripe = int(std::floor((u + v + 2) * n / 12.0)) % 2 == 0;
      d.diffuse_albedo.row(p) = (stripe ? albedo_a : albedo_b).transpose();
      // Specular: smooth blend, left = sharp and strong, right = broad and weak.
      const double t = 0.5 + 0.5 * std::tanh(2.5 * u);
      d.specular_rho(p) = (1 - t) * 0.20 + t * 0.08;
      d.specular_alpha(p) = (1 - t) * 0.12 + t * 0.30;
    }
  auto image_set = [&](const Eigen::Matrix3Xd& lights) {
    ShapeImages s;
    s.lights = lights;
    s.views = Eigen::Matrix3Xd(3, lights.cols());
    for (Index i = 0; i < lights.cols(); ++i) s.views.col(i) = Vector3d::UnitZ();
    return s;
  };
  Eigen::Matrix3Xd in(3, o.lights);
  in.col(0) = from_spherical(8 * std::numbers::pi / 180, 0.3);
  if (o.lights > 1) in.rightCols(o.lights - 1) = ring(o.lights - 1, 35, 0.0);
  d.images = image_set(in);
  d.test = image_set(ring(o.test_lights, 25, std::numbers::pi / std::max(1, o.test_lights)));
  Rng rng(o.seed, 11);
  for (Index i = 0; i < d.images.lights.cols(); ++i) {
    MatrixX3d img = render_known_shape(d, d.images.lights.col(i), d.images.views.col(i));
    for (Index k = 0; k < img.size(); ++k) img.data()[k] *= std::max(0.0, 1 + o.noise * rng.normal());
    d.images.radiance.push_back(img);
  }
  for (Index i = 0; i < d.test.lights.cols(); ++i)
    d.test.radiance.push_back(render_known_shape(d, d.test.lights.col(i), d.test.views.col(i)));
  return d;
}

void write_known_shape(const KnownShapeDataset& d, const std::string& path, const std::string& command) {
  AtomicOutput out(path);
  {
    h5::File f = h5::File::create(out.temporary_string());
    const ShapeGeometry& g = d.geometry;
    write_shape_images(f, d.images, g.height, g.width);
    write_shape_geometry(f, g);
    write_shape_images(f, d.test, g.height, g.width, "/truth");
    Tensor<double> albedo({std::size_t(g.height), std::size_t(g.width), 3}, {"y", "x", "channel"});
    for (Index p = 0; p < g.pixels(); ++p)
      for (int c = 0; c < 3; ++c) albedo[std::size_t(p) * 3 + std::size_t(c)] = d.diffuse_albedo(p, c);
    f.write("/truth/diffuse_albedo", albedo);
    auto map = [&](const Eigen::VectorXd& v) {
      return Tensor<double>({std::size_t(g.height), std::size_t(g.width)}, std::vector<double>(v.data(), v.data() + v.size()),
                            {"y", "x"});
    };
    f.write("/truth/specular_rho", map(d.specular_rho));
    f.write("/truth/specular_alpha", map(d.specular_alpha));
    f.set_attribute("/", "dataset", "synthetic known-shape sphere (reflectance sharing)");
    f.set_attribute("/truth/specular_rho", "model", "ward (isotropic), source-coloured");
    write_provenance(f, "/", make_provenance(command.empty() ? "aptk::datasets::make_known_shape" : command));
  }
  out.commit();
}

}  // namespace aptk::datasets
