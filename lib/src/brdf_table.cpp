#include "aptk/core/brdf_table.h"

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"

namespace aptk {

using detail::concat;
constexpr double kHalfPi = std::numbers::pi / 2;
constexpr double kMerlScale[3] = {1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0};

void HalfDiffGrid::validate() const {
  if (theta_h < 1 || theta_d < 1 || phi_d < 1)
    throw InputError(concat("half/difference grid ", theta_h, "x", theta_d, "x", phi_d,
                            ": every dimension must be >= 1"));
}

std::array<int, 3> HalfDiffGrid::cell(const HalfDiff& raw) const {
  const HalfDiff hd = reduce_reciprocal(raw);
  const double th = std::clamp(hd.theta_h / kHalfPi, 0.0, 1.0);
  const double fh = mapping == ThetaHMapping::Sqrt ? std::sqrt(th) : th;
  const int ih = std::clamp(int(fh * theta_h), 0, theta_h - 1);
  const int id = std::clamp(int(hd.theta_d / kHalfPi * theta_d), 0, theta_d - 1);
  const int ip = std::clamp(int(hd.phi_d / std::numbers::pi * phi_d), 0, phi_d - 1);
  return {ih, id, ip};
}

HalfDiff HalfDiffGrid::center(int ih, int id, int ip) const {
  const double fh = (ih + 0.5) / theta_h;
  HalfDiff hd;
  hd.theta_h = kHalfPi * (mapping == ThetaHMapping::Sqrt ? fh * fh : fh);
  hd.phi_h = 0;
  hd.theta_d = kHalfPi * (id + 0.5) / theta_d;
  hd.phi_d = std::numbers::pi * (ip + 0.5) / phi_d;
  return hd;
}

BrdfTable::BrdfTable(HalfDiffGrid grid, std::string name)
    : grid_(grid), name_(std::move(name)), values_(3 * grid.cells(), 0.0), confidence_(grid.cells(), 1.0) {
  grid_.validate();
}

Eigen::Vector3d BrdfTable::eval(const Eigen::Vector3d& wi, const Eigen::Vector3d& wo) const {
  if (!(wi.z() > 0) || !(wo.z() > 0)) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d h = wi + wo;
  if (!(h.norm() > 1e-12)) return Eigen::Vector3d::Zero();
  const auto [ih, id, ip] = grid_.cell(to_half_diff(wi, wo));
  const std::size_t c = grid_.index(ih, id, ip);
  if (!(confidence_[c] > 0)) return Eigen::Vector3d::Zero();
  return {value(0, c), value(1, c), value(2, c)};
}

BrdfTable read_merl(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(concat("MERL file '", path, "' does not exist or cannot be read"));
  std::int32_t dims[3] = {0, 0, 0};
  f.read(reinterpret_cast<char*>(dims), sizeof dims);
  if (!f) throw InputError(concat("MERL file '", path, "' is too short for its 12-byte header"));
  if (dims[0] != 90 || dims[1] != 90 || dims[2] != 180)
    throw InputError(concat("MERL file '", path, "': header dimensions ", dims[0], "x", dims[1], "x", dims[2],
                            ", expected 90x90x180"));
  HalfDiffGrid grid;  // MERL's 90 x 90 x 180, sqrt mapping
  const std::size_t n = grid.cells();
  const std::uintmax_t expected = 12 + 3 * n * 8;
  const std::uintmax_t size = std::filesystem::file_size(path);
  if (size != expected)
    throw InputError(concat("MERL file '", path, "' has ", size, " bytes, expected ", expected,
                            " (12-byte header + 3 x 90 x 90 x 180 doubles)"));
  std::vector<double> raw(3 * n);
  f.read(reinterpret_cast<char*>(raw.data()), std::streamsize(raw.size() * sizeof(double)));
  if (!f) throw InputError(concat("MERL file '", path, "' is truncated"));
  BrdfTable t(grid, std::filesystem::path(path).stem().string());
  for (std::size_t c = 0; c < n; ++c) {
    bool valid = true;
    for (int ch = 0; ch < 3; ++ch) {
      const double v = raw[std::size_t(ch) * n + c];
      if (!(v >= 0) || !std::isfinite(v)) valid = false;
      t.value(ch, c) = std::max(0.0, v) * kMerlScale[ch];
    }
    t.confidence(c) = valid ? 1.0 : 0.0;
  }
  return t;
}

void write_merl(const BrdfTable& t, const std::string& path) {
  const HalfDiffGrid& g = t.grid();
  if (g.theta_h != 90 || g.theta_d != 90 || g.phi_d != 180 || g.mapping != ThetaHMapping::Sqrt)
    throw InputError(concat("cannot write '", path, "' as MERL: the table is ", g.theta_h, "x", g.theta_d, "x",
                            g.phi_d, (g.mapping == ThetaHMapping::Sqrt ? " (sqrt)" : " (linear)"),
                            ", MERL needs 90x90x180 with the sqrt theta_h mapping (resample it first)"));
  const std::size_t n = g.cells();
  std::vector<double> raw(3 * n);
  for (std::size_t c = 0; c < n; ++c)
    for (int ch = 0; ch < 3; ++ch)
      raw[std::size_t(ch) * n + c] = t.confidence(c) > 0 ? t.value(ch, c) / kMerlScale[ch] : -1.0;
  write_file_atomically(path, [&](std::ostream& f) {
    const std::int32_t dims[3] = {90, 90, 180};
    f.write(reinterpret_cast<const char*>(dims), sizeof dims);
    f.write(reinterpret_cast<const char*>(raw.data()), std::streamsize(raw.size() * sizeof(double)));
  });
}

void write_brdf_table(const BrdfTable& t, const std::string& path, const Provenance* provenance) {
  const HalfDiffGrid& g = t.grid();
  h5::write_atomically(path, [&](h5::File& f) {
    Tensor<double> v({3, std::size_t(g.theta_h), std::size_t(g.theta_d), std::size_t(g.phi_d)}, t.values(),
                     {"channel", "theta_h", "theta_d", "phi_d"});
    f.write("/brdf", v);
    Tensor<double> c({std::size_t(g.theta_h), std::size_t(g.theta_d), std::size_t(g.phi_d)}, t.confidences(),
                     {"theta_h", "theta_d", "phi_d"});
    f.write("/confidence", c);
    f.set_attribute("/brdf", "mapping", g.mapping == ThetaHMapping::Sqrt ? "sqrt" : "linear");
    f.set_attribute("/brdf", "units", "1/sr");
    f.set_attribute("/", "name", t.name());
    if (provenance) write_provenance(f, "/", *provenance);
  });
}

BrdfTable read_brdf_table(const std::string& path) {
  const h5::File f = h5::File::open(path);
  const Tensor<double> v = f.read<double>("/brdf");
  if (v.order() != 4 || v.dim(0) != 3)
    throw InputError(concat(f.where("/brdf"), ": has shape ", v.shape_string(),
                            ", expected 3 x theta_h x theta_d x phi_d"));
  HalfDiffGrid g{int(v.dim(1)), int(v.dim(2)), int(v.dim(3)), ThetaHMapping::Sqrt};
  if (auto m = f.string_attribute("/brdf", "mapping")) {
    if (*m == "linear") g.mapping = ThetaHMapping::Linear;
    else if (*m != "sqrt")
      throw InputError(concat(f.where("/brdf"), ": mapping '", *m, "', expected sqrt or linear"));
  }
  BrdfTable t(g, f.string_attribute("/", "name").value_or("table"));
  t.values().assign(v.values().begin(), v.values().end());
  if (f.exists("/confidence")) {
    const Tensor<double> c = f.read<double>("/confidence");
    if (c.size() != g.cells())
      throw InputError(concat(f.where("/confidence"), ": has ", c.size(), " cells, expected ", g.cells()));
    for (std::size_t i = 0; i < c.size(); ++i) t.confidence(i) = c[i];
  }
  return t;
}

BrdfTable resample(const Brdf& brdf, const HalfDiffGrid& grid) {
  grid.validate();
  BrdfTable t(grid, brdf.name());
#pragma omp parallel for collapse(2) schedule(static)
  for (int ih = 0; ih < grid.theta_h; ++ih)
    for (int id = 0; id < grid.theta_d; ++id)
      for (int ip = 0; ip < grid.phi_d; ++ip) {
        const auto [wi, wo] = from_half_diff(grid.center(ih, id, ip));
        const std::size_t c = grid.index(ih, id, ip);
        if (wi.z() <= 0 || wo.z() <= 0) {  // the cell lies outside the hemisphere
          t.confidence(c) = 0;
          continue;
        }
        const Eigen::Vector3d f = brdf.eval(wi, wo);
        for (int ch = 0; ch < 3; ++ch) t.value(ch, c) = f[ch];
      }
  return t;
}

}  // namespace aptk
