#include "aptk/algorithms/reflectance_sharing_io.h"

#include <algorithm>
#include <cstdint>

namespace aptk {

using detail::concat;
using Eigen::Index;

namespace {

Tensor<double> grid3(const Eigen::Matrix3Xd& m, int h, int w) {
  Tensor<double> t({std::size_t(h), std::size_t(w), 3}, {"y", "x", "xyz"});
  for (Index p = 0; p < m.cols(); ++p)
    for (int k = 0; k < 3; ++k) t[std::size_t(p) * 3 + std::size_t(k)] = m(k, p);
  return t;
}

Eigen::Matrix3Xd from_grid3(const Tensor<double>& t, const std::string& where) {
  if (t.order() != 3 || t.dim(2) != 3)
    throw InputError(concat(where, ": has shape ", t.shape_string(), ", expected H x W x 3"));
  Eigen::Matrix3Xd m(3, Index(t.dim(0) * t.dim(1)));
  for (Index p = 0; p < m.cols(); ++p)
    for (int k = 0; k < 3; ++k) m(k, p) = t[std::size_t(p) * 3 + std::size_t(k)];
  return m;
}

Tensor<double> directions(const Eigen::Matrix3Xd& d) {
  Tensor<double> t({std::size_t(d.cols()), 3}, {"index", "xyz"});
  t.matrix(1) = d.transpose();
  return t;
}

/// One direction per image: `images` rows of 3.
Eigen::Matrix3Xd read_directions(const h5::File& f, const std::string& path, std::size_t images) {
  const Eigen::MatrixXd d = f.read_matrix(path);
  if (d.cols() != 3 || std::size_t(d.rows()) != images)
    throw InputError(concat(f.where(path), ": has shape ", d.rows(), " x ", d.cols(), ", expected ", images,
                            " x 3 (one direction per image)"));
  return d.transpose();
}

}  // namespace

void write_shape_geometry(h5::File& f, const ShapeGeometry& g) {
  f.write("/geometry/positions", grid3(g.positions, g.height, g.width));
  f.write("/geometry/normals", grid3(g.normals, g.height, g.width));
  Tensor<std::int64_t> mask({std::size_t(g.height), std::size_t(g.width)}, {"y", "x"});
  for (std::size_t p = 0; p < g.mask.size(); ++p) mask[p] = g.mask[p] ? 1 : 0;
  f.write("/geometry/mask", mask);
}

ShapeGeometry read_shape_geometry(const h5::File& f) {
  for (const char* p : {"/geometry/positions", "/geometry/normals", "/geometry/mask"})
    if (!f.exists(p)) throw InputError(concat(f.where(p), ": missing; a geometry file holds positions, normals and mask"));
  ShapeGeometry g;
  const Tensor<double> pos = f.read<double>("/geometry/positions");
  g.positions = from_grid3(pos, f.where("/geometry/positions"));
  g.normals = from_grid3(f.read<double>("/geometry/normals"), f.where("/geometry/normals"));
  g.height = int(pos.dim(0));
  g.width = int(pos.dim(1));
  const Tensor<double> mask = f.read<double>("/geometry/mask");
  if (mask.size() != std::size_t(g.pixels()))
    throw InputError(concat(f.where("/geometry/mask"), ": has ", mask.size(), " pixels, the positions ", g.pixels()));
  g.mask.resize(mask.size());
  for (std::size_t p = 0; p < mask.size(); ++p) g.mask[p] = mask[p] != 0;
  g.validate();
  return g;
}

void write_shape_images(h5::File& f, const ShapeImages& im, int h, int w, const std::string& prefix) {
  const std::size_t n = im.radiance.size(), P = std::size_t(h) * std::size_t(w);
  Tensor<float> t({n, std::size_t(h), std::size_t(w), 3}, {"image", "y", "x", "channel"});
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t p = 0; p < P; ++p)
      for (int c = 0; c < 3; ++c) t[(i * P + p) * 3 + std::size_t(c)] = float(im.radiance[i](Index(p), c));
  f.write(prefix + "/images", t);
  f.set_attribute(prefix + "/images", "quantity", "radiance");
  f.write(prefix + "/lights", directions(im.lights));
  f.write(prefix + "/views", directions(im.views));
  f.set_attribute(prefix + "/images", "light_colour",
                  std::vector<double>{im.light_colour(0), im.light_colour(1), im.light_colour(2)});
  f.set_attribute(prefix + "/images", "irradiance", im.irradiance);
  f.set_attribute(prefix + "/images", "code_bits", im.noise.code_bits);
  f.set_attribute(prefix + "/images", "encoding", im.noise.srgb ? "srgb" : "linear");
  f.set_attribute(prefix + "/images", "read_noise", im.noise.read_noise);
  f.set_attribute(prefix + "/images", "shot_noise", im.noise.shot_noise);
  if (!im.specular.empty()) {
    Tensor<float> s({n, std::size_t(h), std::size_t(w)}, {"image", "y", "x"});
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t p = 0; p < P; ++p) s[i * P + p] = float(im.specular[i](Index(p)));
    f.write(prefix + "/specular", s);
  }
}

ShapeImages read_shape_images(const h5::File& f, const std::string& prefix) {
  const std::string path = prefix + "/images";
  if (!f.exists(path)) throw InputError(concat(f.where(path), ": missing; expected N x H x W x 3 radiance images"));
  const Tensor<double> t = f.read<double>(path);
  if (t.order() != 4 || t.dim(3) != 3)
    throw InputError(concat(f.where(path), ": has shape ", t.shape_string(), ", expected N x H x W x 3"));
  ShapeImages im;
  const std::size_t n = t.dim(0), P = t.dim(1) * t.dim(2);
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::MatrixX3d r(Index(P), 3);
    for (std::size_t p = 0; p < P; ++p)
      for (int c = 0; c < 3; ++c) r(Index(p), c) = t[(i * P + p) * 3 + std::size_t(c)];
    im.radiance.push_back(std::move(r));
  }
  im.lights = read_directions(f, prefix + "/lights", n);
  im.views = read_directions(f, prefix + "/views", n);
  if (auto c = f.numbers_attribute(path, "light_colour")) {
    if (c->size() != 3) throw InputError(concat(f.where(path), ": light_colour has ", c->size(), " values, expected 3"));
    im.light_colour = Eigen::Vector3d((*c)[0], (*c)[1], (*c)[2]);
  }
  if (auto e = f.number_attribute(path, "irradiance")) im.irradiance = *e;
  if (auto b = f.integer_attribute(path, "code_bits", 0, 32)) im.noise.code_bits = int(*b);
  if (auto e = f.string_attribute(path, "encoding")) im.noise.srgb = *e == "srgb";
  if (auto v = f.number_attribute(path, "read_noise")) im.noise.read_noise = *v;
  if (auto v = f.number_attribute(path, "shot_noise")) im.noise.shot_noise = *v;
  im.noise.validate();
  if (f.exists(prefix + "/specular")) {
    const Tensor<double> s = f.read<double>(prefix + "/specular");
    if (s.size() != n * P)
      throw InputError(concat(f.where(prefix + "/specular"), ": has shape ", s.shape_string(), ", expected N x H x W"));
    for (std::size_t i = 0; i < n; ++i)
      im.specular.push_back(Eigen::Map<const Eigen::VectorXd>(s.data() + i * P, Index(P)));
  }
  return im;
}

void write_shared_reflectance(h5::File& f, const SharedReflectance& m) {
  write_shape_geometry(f, m.geometry);
  Tensor<double> albedo({std::size_t(m.geometry.height), std::size_t(m.geometry.width), 3}, {"y", "x", "channel"});
  for (Index p = 0; p < m.albedo.rows(); ++p)
    for (int c = 0; c < 3; ++c) albedo[std::size_t(p) * 3 + std::size_t(c)] = m.albedo(p, c);
  f.write("/diffuse_albedo", albedo);
  f.write_matrix("/samples/points", m.samples);
  f.set_attribute("/samples/points", "columns",
                  m.options.angles == SharingAngles::HalfDiff2 ? "pixel,x,y,z,theta_h,theta_d"
                                                               : "pixel,x,y,z,theta_h,theta_d,phi_d");
  f.write_vector("/samples/specular", m.specular);
  Eigen::MatrixXd cv(Index(m.cross_validation.size()), 2);
  for (std::size_t i = 0; i < m.cross_validation.size(); ++i) cv.row(Index(i)) << m.cross_validation[i].alpha,
      m.cross_validation[i].rms;
  if (cv.rows()) {
    f.write_matrix("/cross_validation", cv);
    f.set_attribute("/cross_validation", "columns", "alpha,rms");
  }
  const SharingOptions& o = m.options;
  f.set_attribute("/", "model", "reflectance-sharing");
  f.set_attribute("/", "light_colour", std::vector<double>{m.light_colour(0), m.light_colour(1), m.light_colour(2)});
  f.set_attribute("/", "alpha", o.alpha);
  f.set_attribute("/", "specular_gain", o.specular_gain);
  f.set_attribute("/", "range_margin", o.range_margin);
  f.set_attribute("/", "kernel", std::string(to_string(o.kernel)));
  f.set_attribute("/", "degree", o.degree);
  f.set_attribute("/", "smoothing", o.smoothing);
  f.set_attribute("/", "neighbors", o.neighbors);
  f.set_attribute("/", "angles", o.angles == SharingAngles::HalfDiff2 ? "theta_h,theta_d" : "theta_h,theta_d,phi_d");
  f.set_attribute("/", "masked_samples", std::int64_t(m.masked_samples));
  f.set_attribute("/", "inseparable_pixels", std::int64_t(m.inseparable_pixels));
  write_summary(f, "/", m.summary);
}

SharedReflectance read_shared_reflectance(const h5::File& f) {
  const std::optional<std::string> kind = f.string_attribute("/", "model");
  if (!kind || *kind != "reflectance-sharing")
    throw InputError(concat(f.where("/"), ": is not a reflectance-sharing model (no model = reflectance-sharing)"));
  SharedReflectance m;
  m.geometry = read_shape_geometry(f);
  const Tensor<double> a = f.read<double>("/diffuse_albedo");
  if (a.size() != std::size_t(m.geometry.pixels()) * 3)
    throw InputError(concat(f.where("/diffuse_albedo"), ": has shape ", a.shape_string(), ", expected H x W x 3"));
  m.albedo = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(a.data(), m.geometry.pixels(), 3);
  m.samples = f.read_matrix("/samples/points");
  m.specular = f.read_vector("/samples/specular");
  if (auto c = f.numbers_attribute("/", "light_colour"); c && c->size() == 3)
    m.light_colour = Eigen::Vector3d((*c)[0], (*c)[1], (*c)[2]);
  SharingOptions& o = m.options;
  o.alpha = f.number_attribute("/", "alpha").value_or(1.0);
  o.specular_gain = f.number_attribute("/", "specular_gain").value_or(1.0);
  o.range_margin = f.number_attribute("/", "range_margin").value_or(-1.0);
  if (!(o.specular_gain >= 0 && o.specular_gain <= 1))
    throw InputError(concat(f.where("/"), ": specular_gain = ", o.specular_gain, ", expected a value in [0, 1]"));
  o.kernel = parse_rbf_kernel(f.string_attribute("/", "kernel").value_or("linear"));
  o.degree = int(f.integer_attribute("/", "degree", -2, 64).value_or(1));
  o.smoothing = f.number_attribute("/", "smoothing").value_or(0);
  o.neighbors = int(f.integer_attribute("/", "neighbors", 0, INT32_MAX).value_or(64));
  o.angles = f.string_attribute("/", "angles").value_or("") == "theta_h,theta_d,phi_d" ? SharingAngles::HalfDiff3
                                                                                         : SharingAngles::HalfDiff2;
  if (m.samples.cols() != 4 + (o.angles == SharingAngles::HalfDiff2 ? 2 : 3) || m.samples.rows() != m.specular.size())
    throw InputError(concat(f.where("/samples/points"), ": has ", m.samples.rows(), " x ", m.samples.cols(),
                            " entries for ", m.specular.size(), " values; the file is inconsistent"));
  if (f.exists("/cross_validation")) {
    const Eigen::MatrixXd cv = f.read_matrix("/cross_validation");
    for (Index i = 0; i < cv.rows(); ++i) m.cross_validation.push_back({cv(i, 0), cv(i, 1)});
  }
  m.masked_samples = Index(f.integer_attribute("/", "masked_samples", 0, INT64_MAX / 2).value_or(0));
  m.inseparable_pixels = Index(f.integer_attribute("/", "inseparable_pixels", 0, INT64_MAX / 2).value_or(0));
  m.summary = read_summary(f, "/");
  m.build_interpolator();
  return m;
}

}  // namespace aptk
