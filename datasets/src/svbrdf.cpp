#include "aptk/datasets/svbrdf.h"

#include "aptk/algorithms/brdf_fit.h"

#include <cmath>
#include <numbers>

#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"
#include "aptk/core/provenance.h"
#include "aptk/core/rng.h"

namespace aptk::datasets {

using detail::concat;

void SvbrdfOptions::validate() const {
  if (width < 4 || height < 4)
    throw InputError(concat("SvbrdfOptions: size ", width, "x", height, ", must be at least 4x4 texels"));
  if (lights < 1) throw InputError(concat("SvbrdfOptions::lights = ", lights, ": must be >= 1"));
  if (views < 1) throw InputError(concat("SvbrdfOptions::views = ", views, ": must be >= 1"));
  if (materials < 2 || materials > 6)
    throw InputError(concat("SvbrdfOptions::materials = ", materials, ": must be in 2..6"));
  if (!(overlay_alpha > 0 && overlay_alpha < 1))
    throw InputError(concat("SvbrdfOptions::overlay_alpha = ", overlay_alpha, ": must be in (0, 1)"));
  if (!(noise >= 0)) throw InputError(concat("SvbrdfOptions::noise = ", noise, ": must be >= 0"));
}

Eigen::Matrix3Xd hemisphere_directions(int count, double max_theta) {
  Eigen::Matrix3Xd d(3, count);
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  const double zmin = std::cos(max_theta);
  for (int i = 0; i < count; ++i) {
    // Equal-area in z over [zmin, 1]: z = 1 - (i + 0.5) / count * (1 - zmin).
    const double z = 1.0 - (i + 0.5) / count * (1.0 - zmin);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden * i;
    d.col(i) << r * std::cos(phi), r * std::sin(phi), z;
  }
  return d;
}

namespace {

std::vector<Material> base_materials(int count) {
  const BrdfModel bp = BrdfModel::parse("lambertian+blinn-phong-normalized");
  const BrdfModel ward = BrdfModel::parse("lambertian+ward");
  std::vector<Material> all = {
      {"blue paper", bp, {0.10, 0.22, 0.60, 0.04, 0.04, 0.04, 12.0}},
      {"yellow paper", ward, {0.70, 0.55, 0.12, 0.05, 0.05, 0.04, 0.30}},
      {"gold paint", ward, {0.08, 0.06, 0.02, 0.55, 0.42, 0.16, 0.09}},
      {"red ink", bp, {0.55, 0.08, 0.07, 0.10, 0.10, 0.10, 60.0}},
      {"green felt", ward, {0.12, 0.40, 0.15, 0.02, 0.02, 0.02, 0.6}},
      {"silver foil", ward, {0.05, 0.05, 0.05, 0.70, 0.72, 0.75, 0.05}},
  };
  all.resize(std::size_t(count));
  return all;
}

Material overlay_material() {
  return {"tape overlay", BrdfModel::parse("lambertian+blinn-phong-normalized"),
          {0.62, 0.62, 0.58, 0.25, 0.25, 0.25, 200.0}};  // albedo <= 0.87: physically valid
}

/// Base material index at texel (x, y): background 0, wavy stripes 1, disks 2..
int base_label(double u, double v, int materials, const std::vector<Eigen::Vector3d>& disks) {
  for (std::size_t d = 0; d < disks.size(); ++d)
    if (std::hypot(u - disks[d].x(), v - disks[d].y()) < disks[d].z()) return int(d) + 2;
  const double wave = 0.06 * std::sin(2 * std::numbers::pi * 2.0 * u);
  const double stripe = std::fmod(v + wave + 10.0, 0.5);
  if (materials >= 2 && stripe > 0.30) return 1;
  return 0;
}

}  // namespace

SvbrdfDataset make_svbrdf(const SvbrdfOptions& o) {
  o.validate();
  SvbrdfDataset ds;
  ds.options = o;
  ds.lights = hemisphere_directions(o.lights, 75.0 * std::numbers::pi / 180.0);
  ds.views.resize(3, o.views);
  ds.views.col(0) = Eigen::Vector3d::UnitZ();
  const double tv = 40.0 * std::numbers::pi / 180.0;
  for (int v = 1; v < o.views; ++v) {
    const double phi = 2 * std::numbers::pi * (v - 1) / std::max(1, o.views - 1) + 0.3;
    ds.views.col(v) << std::sin(tv) * std::cos(phi), std::sin(tv) * std::sin(phi), std::cos(tv);
  }
  ds.materials = base_materials(o.materials);
  if (o.overlay) ds.materials.push_back(overlay_material());
  const int K = int(ds.materials.size());
  const std::size_t L = std::size_t(o.lights), V = std::size_t(o.views);

  // Basis: every material's BRDF at every (light, view) pair.
  ds.basis = Tensor<float>({std::size_t(K), L, V, 3}, {"material", "light", "view", "channel"});
  for (int k = 0; k < K; ++k) {
    const AnalyticBrdf brdf(ds.materials[std::size_t(k)].model, ds.materials[std::size_t(k)].params);
    for (std::size_t l = 0; l < L; ++l)
      for (std::size_t v = 0; v < V; ++v) {
        const Eigen::Vector3d f = brdf.eval(Eigen::Vector3d(ds.lights.col(Eigen::Index(l))),
                                            Eigen::Vector3d(ds.views.col(Eigen::Index(v))));
        for (int c = 0; c < 3; ++c) ds.basis.at({std::size_t(k), l, v, std::size_t(c)}) = float(f[c]);
      }
  }

  // Spatial layout: disks placed by the seed, away from the borders.
  Rng placement(o.seed, 0x5eed);
  std::vector<Eigen::Vector3d> disks;
  for (int d = 2; d < o.materials; ++d)
    disks.emplace_back(0.25 + 0.5 * placement.uniform(), 0.25 + 0.5 * placement.uniform(),
                       0.12 + 0.06 * placement.uniform());
  const std::size_t H = std::size_t(o.height), W = std::size_t(o.width);
  ds.weights = Tensor<float>({H, W, std::size_t(K)}, {"y", "x", "material"});
  for (std::size_t y = 0; y < H; ++y)
    for (std::size_t x = 0; x < W; ++x) {
      const double u = (x + 0.5) / W, v = (y + 0.5) / H;
      const int base = base_label(u, v, o.materials, disks);
      // The overlay: a band tilted by 30 degrees through the middle of the sample.
      const double dist = std::fabs((u - 0.5) * std::sin(0.52) - (v - 0.5) * std::cos(0.52));
      const bool covered = o.overlay && dist < 0.11;
      const double alpha = covered ? o.overlay_alpha : 0.0;
      ds.weights.at({y, x, std::size_t(base)}) = float(1.0 - alpha);
      if (covered) ds.weights.at({y, x, std::size_t(K - 1)}) = float(alpha);
    }

  // Data = weights x basis (+ noise), one texel per row.
  ds.data = Tensor<float>({H, W, L, V, 3}, {"y", "x", "light", "view", "channel"});
  const auto Wm = ds.weights.matrix(2);  // texels x K
  const auto Bm = ds.basis.matrix(1);    // K x (L V 3)
  auto D = ds.data.matrix(2);
  D = Wm * Bm;
  if (o.noise > 0) {
#pragma omp parallel for schedule(static)
    for (Eigen::Index t = 0; t < D.rows(); ++t) {
      Rng rng(o.seed, std::uint64_t(t) + 1);
      for (Eigen::Index j = 0; j < D.cols(); ++j)
        D(t, j) = std::max(0.0f, D(t, j) * float(1.0 + o.noise * rng.normal()));
    }
  }
  return ds;
}

void write_svbrdf(const SvbrdfDataset& ds, const std::string& path, const std::string& command) {
  AtomicOutput out(path);
  {
    h5::File f = h5::File::create(out.temporary_string());
    f.write("/svbrdf", ds.data);
    f.set_attribute("/svbrdf", "quantity", "brdf");
    f.set_attribute("/svbrdf", "units", "1/sr");
    f.set_attribute("/svbrdf", "geometry", "planar sample, local frame = world frame, normal +z");
    auto directions = [](const Eigen::Matrix3Xd& d) {
      Tensor<double> t({std::size_t(d.cols()), 3}, {"index", "xyz"});
      t.matrix(1) = d.transpose();
      return t;
    };
    f.write("/lights", directions(ds.lights));
    f.write("/views", directions(ds.views));
    f.write("/truth/weights", ds.weights);
    f.write("/truth/basis", ds.basis);
    std::vector<std::string> names, specs;
    for (const auto& m : ds.materials) {
      names.push_back(m.name);
      specs.push_back(m.model.spec());
      Tensor<double> p({m.params.size()}, m.params, {});
      f.write("/truth/params/" + m.name, p);
      f.set_attribute("/truth/params/" + m.name, "model", m.model.spec());
    }
    f.write_strings("/truth/material_names", names);
    f.write_strings("/truth/material_models", specs);
    const auto& o = ds.options;
    f.set_attribute("/", "dataset", "synthetic planar svbrdf");
    f.set_attribute("/", "noise", o.noise);
    f.set_attribute("/", "overlay_alpha", o.overlay ? o.overlay_alpha : 0.0);
    f.set_attribute("/", "seed", std::int64_t(o.seed));
    write_provenance(f, "/", make_provenance(command.empty() ? "aptk::datasets::make_svbrdf" : command));
  }
  out.commit();
}

SvbrdfDataset read_svbrdf(const std::string& path) {
  const h5::File f = h5::File::open(path);
  SvbrdfDataset ds;
  ds.data = f.read<float>("/svbrdf");
  if (ds.data.order() != 5)
    throw InputError(concat(f.where("/svbrdf"), ": has shape ", ds.data.shape_string(),
                            ", expected 5 axes (y, x, light, view, channel)"));
  ds.lights = f.read_matrix("/lights").transpose();
  ds.views = f.read_matrix("/views").transpose();
  if (ds.lights.cols() != Eigen::Index(ds.data.dim(2)) || ds.views.cols() != Eigen::Index(ds.data.dim(3)))
    throw InputError(concat("file '", path, "': /lights has ", ds.lights.cols(), " and /views ", ds.views.cols(),
                            " directions but /svbrdf has shape ", ds.data.shape_string()));
  if (f.exists("/truth/weights")) ds.weights = f.read<float>("/truth/weights");
  if (f.exists("/truth/basis")) ds.basis = f.read<float>("/truth/basis");
  if (f.exists("/truth/material_names")) {
    const auto names = f.read_strings("/truth/material_names");
    const auto specs = f.read_strings("/truth/material_models");
    for (std::size_t i = 0; i < names.size(); ++i) {
      Material m{names[i], BrdfModel::parse(specs.at(i)), {}};
      const auto p = f.read<double>("/truth/params/" + names[i]);
      m.params.assign(p.values().begin(), p.values().end());
      ds.materials.push_back(std::move(m));
    }
  }
  ds.options.width = int(ds.data.dim(1));
  ds.options.height = int(ds.data.dim(0));
  ds.options.lights = int(ds.data.dim(2));
  ds.options.views = int(ds.data.dim(3));
  return ds;
}

SvbrdfMatrix read_svbrdf_matrix(const std::string& file) {
  const SvbrdfDataset ds = read_svbrdf(file);
  SvbrdfMatrix in;
  in.height = int(ds.data.dim(0));
  in.width = int(ds.data.dim(1));
  if (const std::ptrdiff_t bad = ds.data.first_non_finite(); bad >= 0) {
    const Shape idx = unravel_index(std::size_t(bad), ds.data.shape());
    std::string where;
    for (std::size_t i = 0; i < idx.size(); ++i) where += (i ? ", " : "") + std::to_string(idx[i]);
    throw InputError(concat("file '", file, "', dataset '/svbrdf': entry (", where, ") is ", ds.data[std::size_t(bad)],
                            ", expected finite values"));
  }
  in.values = ds.data.matrix(2).cast<double>();
  svbrdf_sample_directions(ds.lights, ds.views, in.wi, in.wo);
  in.lights = ds.lights;
  in.views = ds.views;
  if (!ds.weights.empty()) {
    const auto W = ds.weights.matrix(2);
    in.truth_weights = W.cast<double>();
    in.truth_materials = int(W.cols());
    for (Eigen::Index t = 0; t < W.rows(); ++t) {
      Eigen::Index k = 0;
      W.row(t).maxCoeff(&k);
      in.truth_labels.push_back(int(k));
    }
    for (const auto& m : ds.materials) in.truth_names.push_back(m.name);
  }
  return in;
}

}  // namespace aptk::datasets
