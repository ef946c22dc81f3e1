// The seed's imaging systems on numpy arrays: reflectance transformation imaging (PTM and
// HSH), reflection-component separation, and dipole fits to a radial fall-off.
#include "aptk/algorithms/dipole_fit.h"
#include "aptk/algorithms/reflection_separation.h"
#include "aptk/algorithms/rti.h"
#include "aptk/algorithms/rti_io.h"
#include "aptk/core/error.h"
#include "common.h"

namespace aptk::python {

using detail::concat;

namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// N x H x W x 3 (or H x W x 3 for one image) as N images of P x 3.
std::vector<Eigen::MatrixX3d> image_stack(const py::array& a, const char* what, int& h, int& w) {
  auto im = numeric_array<double>(a, what);
  if (!im || (im.ndim() != 4 && im.ndim() != 3) || im.shape(im.ndim() - 1) != 3)
    throw InputError(concat(what, ": images must be N x H x W x 3 (or H x W x 3)"));
  const bool one = im.ndim() == 3;
  const int n = one ? 1 : int(im.shape(0));
  h = int(im.shape(one ? 0 : 1));
  w = int(im.shape(one ? 1 : 2));
  std::vector<Eigen::MatrixX3d> out;
  const double* d = im.data();
  for (int i = 0; i < n; ++i)
    out.emplace_back(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
        d + std::size_t(i) * std::size_t(h) * std::size_t(w) * 3, Eigen::Index(h) * w, 3));
  return out;
}

py::array_t<double> as_stack(const std::vector<Eigen::MatrixX3d>& v, int h, int w) {
  py::array_t<double> out({py::ssize_t(v.size()), py::ssize_t(h), py::ssize_t(w), py::ssize_t(3)});
  double* d = out.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i)
    for (Eigen::Index p = 0; p < v[i].rows(); ++p)
      for (int c = 0; c < 3; ++c) *d++ = v[i](p, c);
  return out;
}

py::array_t<double> as_image(const Eigen::MatrixXd& v /* P x C */, int h, int w) {
  const py::ssize_t C = v.cols();
  py::array_t<double> out(C == 1 ? std::vector<py::ssize_t>{h, w} : std::vector<py::ssize_t>{h, w, C});
  double* d = out.mutable_data();
  for (Eigen::Index p = 0; p < v.rows(); ++p)
    for (Eigen::Index c = 0; c < C; ++c) *d++ = v(p, c);
  return out;
}

std::vector<char> mask_of(const py::object& mask, int h, int w) {
  std::vector<char> mk;
  if (mask.is_none()) return mk;
  py::array m = py::array::ensure(mask);
  if (!m || m.size() != py::ssize_t(h) * w)
    throw InputError(concat("mask: ", m ? m.size() : 0, " values for ", h, " x ", w, " pixels"));
  const Eigen::VectorXd v = to_vector(py::array::ensure(m.reshape({py::ssize_t(h) * w})), "mask");
  for (Eigen::Index p = 0; p < v.size(); ++p) mk.push_back(v(p) != 0);
  return mk;
}

}  // namespace

void bind_imaging(py::module_& m) {
  py::class_<Rti>(m, "Rti", "A fitted PTM or HSH reflectance transformation image")
      .def_property_readonly("basis", [](const Rti& r) { return std::string(to_string(r.basis)); })
      .def_property_readonly("colour", [](const Rti& r) { return std::string(to_string(r.colour)); })
      .def_readonly("order", &Rti::order)
      .def_readonly("height", &Rti::height)
      .def_readonly("width", &Rti::width)
      .def_readonly("srgb_encoded", &Rti::srgb_encoded)
      .def_property_readonly("terms", &Rti::terms)
      .def_property_readonly("coefficients",
                             [](const Rti& r) {
                               py::array_t<double> out({py::ssize_t(r.height), py::ssize_t(r.width),
                                                        py::ssize_t(r.planes()), py::ssize_t(r.terms())});
                               double* d = out.mutable_data();
                               for (Eigen::Index p = 0; p < r.pixels(); ++p)
                                 for (Eigen::Index k = 0; k < r.coefficients.cols(); ++k) *d++ = r.coefficients(p, k);
                               return out;
                             },
                             "H x W x planes x terms (planes: 1 for LRGB, 3 for RGB)")
      .def("render", [](const Rti& r, const Eigen::Vector3d& light) { return as_image(r.render(light), r.height, r.width); },
           py::arg("light"), "The H x W x 3 image under a light direction (x right, y up, z toward the camera)")
      .def("normals", [](const Rti& r) { return as_image(r.normals().transpose(), r.height, r.width); },
           "H x W x 3: the light direction of each pixel's maximum, within the lights' cap")
      .def("save", [](const Rti& r, const std::string& path) { save_rti(path, r); }, py::arg("path"), "Writes a PTM 1.2 (.ptm) or HSH (.rti) file, atomically");

  m.def(
      "fit_rti",
      [](const py::array& images, const py::array& lights, py::object mask, const py::kwargs& kw) {
        int h = 0, w = 0;
        const std::vector<Eigen::MatrixX3d> im = image_stack(images, "fit_rti", h, w);
        RtiOptions o;
        bool colour_given = false;
        bool srgb = true;
        Options("fit_rti")
            .custom("basis", [&](py::handle v) { o.basis = parse_rti_basis(v.cast<std::string>()); })
            .field("order", o.order)
            .custom("colour", [&](py::handle v) { o.colour = parse_rti_colour(v.cast<std::string>()), colour_given = true; })
            .field("ridge", o.ridge)
            .field("srgb_encoded", srgb)
            .apply(kw);
        if (!colour_given) o.colour = o.basis == RtiBasis::Ptm ? RtiColour::Lrgb : RtiColour::Rgb;
        RtiFit f = fit_rti(im, to_directions(lights, "lights"), h, w, mask_of(mask, h, w), o);
        f.rti.srgb_encoded = srgb;
        py::dict d;
        d["rti"] = f.rti;
        d["error"] = as_image(f.error, h, w);
        d["rms_error"] = f.rms_error;
        d["summary"] = summary_dict(f.summary);
        return d;
      },
      py::arg("images"), py::arg("lights"), py::arg("mask") = py::none(),
      "PTM (Malzbender et al. 2001) or HSH per pixel: images N x H x W x 3 (values as given: display-encoded\n"
      "for RTI viewers), lights N x 3. Options: basis 'ptm' | 'hsh', order (HSH 2-4), colour 'lrgb' | 'rgb'\n"
      "(default lrgb for PTM, rgb for HSH), ridge, srgb_encoded (True: the values are display-encoded).\n"
      "Returns {'rti': Rti, 'error': H x W RMS, 'rms_error', 'summary'}.");
  m.def("load_rti", &load_rti, py::arg("path"), "An Rti from aptk's RTI.h5, a PTM 1.2 .ptm or an HSH .rti file");

  m.def(
      "separate_polarization",
      [](const py::array& parallel, const py::array& crossed, double noise) {
        int h = 0, w = 0, h2 = 0, w2 = 0;
        const auto a = image_stack(parallel, "separate_polarization", h, w);
        const auto b = image_stack(crossed, "separate_polarization", h2, w2);
        if (a.size() != 1 || b.size() != 1 || h != h2 || w != w2)
          throw InputError("separate_polarization: two H x W x 3 images of one size");
        const PolarizationSeparation s = separate_polarization(a[0], b[0], noise);
        py::dict d;
        d["diffuse"] = as_image(s.diffuse, h, w);
        d["specular"] = as_image(s.specular, h, w);
        d["negative_pixels"] = s.negative_pixels;
        d["most_negative"] = s.most_negative;
        return d;
      },
      py::arg("parallel"), py::arg("crossed"), py::arg("noise") = 0.0,
      "Cross-polarized pair (H x W x 3, linear): diffuse = 2 crossed, specular = parallel - crossed (clamped).");

  m.def(
      "separate_dichromatic",
      [](const py::array& images, py::object mask, py::object source_colour, const py::kwargs& kw) {
        int h = 0, w = 0;
        const auto im = image_stack(images, "separate_dichromatic", h, w);
        DichromaticOptions o;
        if (!source_colour.is_none()) o.source_colour = to_vector(py::array::ensure(source_colour), "source_colour");
        Options("separate_dichromatic")
            .field("spatial_sigma", o.spatial_sigma).field("range_sigma", o.range_sigma)
            .field("tolerance", o.tolerance).field("max_iterations", o.max_iterations)
            .field("dark_fraction", o.dark_fraction).field("min_saturation", o.min_saturation)
            .field("view_quantile", o.view_quantile).field("share_across_images", o.share_across_images)
            .field("filter_shared", o.filter_shared).field("threads", o.threads)
            .apply(kw);
        DichromaticSeparation s;
        {
          py::gil_scoped_release release;
          s = separate_dichromatic(im, h, w, mask_of(mask, h, w), o);
        }
        py::dict d;
        d["diffuse"] = as_stack(s.diffuse, h, w);
        d["specular"] = as_stack(s.specular, h, w);
        d["source_colour"] = s.source_colour;
        d["source_estimated"] = s.source_estimated;
        d["summary"] = summary_dict(s.summary);
        return d;
      },
      py::arg("images"), py::arg("mask") = py::none(), py::arg("source_colour") = py::none(),
      "Dichromatic separation (Yang et al. 2010; a stack shares each pixel's diffuse chromaticity): images\n"
      "N x H x W x 3 (or H x W x 3), linear; source_colour (3) or None to estimate it (Lee 1986). Options:\n"
      "spatial_sigma, range_sigma, tolerance, max_iterations, dark_fraction, min_saturation, view_quantile,\n"
      "share_across_images, filter_shared, threads. Returns diffuse and specular N x H x W x 3.");
  m.def(
      "rank3_residual",
      [](const py::array& images, py::object mask, double dark_fraction) {
        int h = 0, w = 0;
        const auto im = image_stack(images, "rank3_residual", h, w);
        return rank3_residual(im, mask_of(mask, h, w), dark_fraction);
      },
      py::arg("images"), py::arg("mask") = py::none(), py::arg("dark_fraction") = 0.05,
      "Energy beyond rank 3 of the gray images over the pixels lit in every image (0: Lambertian, unshadowed)");

  m.def(
      "fit_dipole",
      [](const py::array& radius, const py::array& values, py::object counts, const py::kwargs& kw) {
        RadialProfile p;
        p.radius = to_vector(radius, "radius");
        p.values = to_matrix(values, "values");
        if (p.values.rows() != p.radius.size() && p.values.cols() == p.radius.size()) p.values.transposeInPlace();
        if (!counts.is_none()) p.counts = to_vector(py::array::ensure(counts), "counts");
        DipoleFitOptions o;
        Options("fit_dipole")
            .custom("geometry", [&](py::handle v) { o.geometry = parse_falloff_geometry(v.cast<std::string>()); })
            .field("integration_extent", o.integration_extent)
            .field("eta", o.eta).field("absolute", o.absolute).field("relative_errors", o.relative_errors)
            .custom("albedo", [&](py::handle v) { o.albedo = to_vector(py::array::ensure(v), "albedo"); })
            .field("min_coefficient", o.min_coefficient).field("max_coefficient", o.max_coefficient)
            .field("floor", o.floor).field("max_iterations", o.max_iterations)
            .apply(kw);
        const DipoleFit f = fit_dipole(p, o);
        py::list channels;
        for (const DipoleChannelFit& c : f.channels) {
          py::dict d;
          d["sigma_a"] = c.sigma_a;
          d["sigma_s_prime"] = c.sigma_s_prime;
          d["scale"] = c.scale;
          d["sigma_tr"] = c.sigma_tr;
          d["mean_free_path"] = c.mean_free_path;
          d["reduced_albedo"] = c.reduced_albedo;
          d["total_reflectance"] = c.total_reflectance;
          d["rms_error"] = c.rms_error;
          d["at_bound"] = c.at_bound;
          channels.append(d);
        }
        py::dict d;
        d["channels"] = channels;
        d["summary"] = summary_dict(f.summary);
        return d;
      },
      py::arg("radius"), py::arg("values"), py::arg("counts") = py::none(),
      "Dipole diffusion (Jensen et al. 2001) fitted to a fall-off: radius K, values K x C. Options: geometry\n"
      "('point': R_d(r); 'line': across a thin line; 'edge': into the dark side of a lit half-plane), eta,\n"
      "absolute (values are R_d; else a scale is fitted), relative_errors, albedo (C: fit the translucency\n"
      "only, Weyrich et al. 2006), min_coefficient, max_coefficient, floor, max_iterations.");
  m.def(
      "radial_profile",
      [](const py::array& image, double pixel_size, double min_radius, double max_radius) {
        auto im = numeric_array<double>(image, "image");
        if (!im || (im.ndim() != 2 && im.ndim() != 3)) throw InputError("radial_profile: image must be H x W or H x W x C");
        const int h = int(im.shape(0)), w = int(im.shape(1)), C = im.ndim() == 3 ? int(im.shape(2)) : 1;
        const Eigen::MatrixXd values = Eigen::Map<const RowMatrix>(im.data(), Eigen::Index(h) * w, C);
        RadialProfileOptions o;
        o.pixel_size = pixel_size;
        o.min_radius = min_radius;
        o.max_radius = max_radius;
        Eigen::Vector2d centre;
        const RadialProfile p = radial_profile(values, h, w, o, &centre);
        py::dict d;
        d["radius"] = p.radius;
        d["values"] = p.values;
        d["counts"] = p.counts;
        d["centre"] = centre;
        return d;
      },
      py::arg("image"), py::arg("pixel_size") = 1.0, py::arg("min_radius") = 1.5, py::arg("max_radius") = 0.0,
      "Annulus means around a point of light (its centre found as the centroid above half the peak).");
}

}  // namespace aptk::python
