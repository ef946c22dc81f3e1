// Photometric stereo (robust Lambertian, then optionally basis BRDFs) on numpy arrays.
#include <algorithm>
#include <numbers>
#include <optional>

#include "aptk/algorithms/basis_brdf_stereo.h"
#include "aptk/algorithms/photometric_stereo.h"
#include "aptk/core/error.h"
#include "common.h"

namespace aptk::python {

using detail::concat;

namespace {

/// P values as an H x W (x C) array.
py::array_t<double> grid(const Eigen::MatrixXd& values /* P x C */, int h, int w) {
  const py::ssize_t C = values.cols();
  py::array_t<double> out(C == 1 ? std::vector<py::ssize_t>{h, w} : std::vector<py::ssize_t>{h, w, C});
  double* d = out.mutable_data();
  std::fill(d, d + py::ssize_t(h) * w * C, 0.0);  // a cancelled run leaves some results empty
  for (Eigen::Index p = 0; p < std::min<Eigen::Index>(values.rows(), Eigen::Index(h) * w); ++p)
    for (Eigen::Index c = 0; c < C; ++c) d[p * C + c] = values(p, c);
  return out;
}

}  // namespace

void bind_photometric(py::module_& m) {
  m.def(
      "photometric_stereo",
      [](const py::array& images, const py::array& lights, py::object mask, py::object views, double irradiance,
         py::object progress, const py::kwargs& kw) {
        const auto im = numeric_array<double>(images, "photometric_stereo: images");
        if (!im || im.ndim() != 4 || im.shape(3) != 3)
          throw InputError("photometric_stereo: images must be N x H x W x 3 (linear radiance)");
        const int n = int(im.shape(0)), h = int(im.shape(1)), w = int(im.shape(2));
        ShapeImages s;
        for (int i = 0; i < n; ++i)
          s.radiance.emplace_back(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
              im.data(i), Eigen::Index(h) * w, 3));
        s.lights = to_directions(lights, "lights");
        s.views = Eigen::Matrix3Xd::Zero(3, n);
        s.views.row(2).setOnes();
        if (!views.is_none()) s.views = to_directions(py::array::ensure(views), "views");
        s.irradiance = irradiance;
        std::vector<char> mk;
        if (!mask.is_none()) mk = mask_flags(mask, h, w, "photometric_stereo: mask");
        PhotometricStereoOptions o;
        BasisBrdfStereoOptions bo;
        bo.materials = 0;
        Options opts("photometric_stereo");
        noise_fields(opts, s.noise)
            .field("shadow_fraction", o.shadow_fraction).field("shadow_sigmas", o.shadow_sigmas)
            .field("outlier_sigmas", o.outlier_sigmas).field("model_tolerance", o.model_tolerance)
            .field("min_lights", o.min_lights).field("robust", o.robust)
            .field("estimate_intensities", o.estimate_intensities).field("estimate_gradients", o.estimate_gradients)
            .field("min_gradient_span", o.min_gradient_span).field("intensity_iterations", o.intensity_iterations)
            .field("threads", o.threads)
            .field("basis", bo.materials)
            .custom("basis_model", [&](py::handle v) { bo.model = BrdfModel::parse(v.cast<std::string>()); })
            .field("basis_iterations", bo.iterations)
            .field("basis_per_pixel", bo.materials_per_pixel)
            ;
        opts.apply(kw);
        s.noise.validate();
        if (bo.materials < 0) throw InputError(concat("photometric_stereo: basis = ", bo.materials, ": must be >= 0"));
        bo.threads = o.threads;
        PhotometricStereoResult r;
        std::optional<BasisBrdfStereoResult> b;
        LongCall(std::move(progress)).run([&](ProgressCallback cb) {
          o.progress = cb;
          r = photometric_stereo(s, h, w, mk, o);
          if (bo.materials > 0 && r.summary.usable()) {
            bo.progress = cb;
            b = basis_brdf_stereo(s, r, bo);
          }
          return 0;
        });
        py::dict d;
        const ShapeGeometry& g = r.geometry;
        Eigen::MatrixXd mask_out(g.pixels(), 1);
        for (Eigen::Index p = 0; p < g.pixels(); ++p) mask_out(p) = g.mask[std::size_t(p)];
        const Eigen::MatrixXd normals = (b ? b->normals : g.normals).transpose();
        d["normals"] = grid(normals, h, w);
        d["depth"] = grid(b ? b->depth : r.depth, h, w);
        Eigen::MatrixXd positions = g.positions.transpose();  // (x, -y, depth): share_reflectance's geometry
        if (b && positions.rows() == b->depth.size()) positions.col(2) = b->depth;
        d["positions"] = grid(positions, h, w);
        d["albedo"] = grid(r.albedo, h, w);
        d["mask"] = grid(mask_out, h, w);
        d["residual"] = grid(r.residual, h, w);
        d["light_intensities"] = r.intensities;
        d["light_gradients"] = Eigen::MatrixXd(r.light_gradients);
        {
          const ShapeImages eq = r.equalized(s);
          py::array_t<double> out({py::ssize_t(n), py::ssize_t(h), py::ssize_t(w), py::ssize_t(3)});
          double* o = out.mutable_data();
          for (int i = 0; i < n; ++i)
            for (Eigen::Index p = 0; p < Eigen::Index(h) * w; ++p)
              for (int c = 0; c < 3; ++c) o[(std::size_t(i) * std::size_t(h) * std::size_t(w) + std::size_t(p)) * 3 + std::size_t(c)] = eq.radiance[std::size_t(i)](p, c);
          d["equalized"] = out;
        }
        d["summary"] = summary_dict(r.summary);
        if (b) {
          py::dict bd;
          bd["model"] = b->model.spec();
          bd["materials"] = b->materials;
          bd["weights"] = grid(b->weights, h, w);
          bd["residual"] = grid(b->residual, h, w);
          bd["lambertian_residual"] = grid(b->lambertian_residual, h, w);
          bd["lambertian_normals"] = grid(g.normals.transpose(), h, w);
          bd["summary"] = summary_dict(b->summary);
          d["basis"] = bd;
        }
        return d;
      },
      py::arg("images"), py::arg("lights"), py::arg("mask") = py::none(), py::kw_only(),
      py::arg("views") = py::none(), py::arg("irradiance") = std::numbers::pi, py::arg("progress") = py::none(),
      "Photometric stereo: images N x H x W x 3 (linear radiance), lights N x 3, mask H x W (optional).\n"
      "Robust Lambertian normals, albedo, depth, positions (x, -y, depth), light intensities and gradients (each light's irradiance\n"
      "is intensity * exp(g . (u, v)) across the image, photometric_stereo.h), and the images equalized\n"
      "by them (what share_reflectance takes); basis=K (0) then refines the\n"
      "normals with K basis BRDFs (Goldman et al. 2005; basis_model 'lambertian+ward', basis_iterations 8,\n"
      "basis_per_pixel 2: at most that many materials blend at a pixel, 0 = no limit),\n"
      "returned as normals/depth with the details under 'basis' (weights H x W x 3(K+1), the last three\n"
      "the pixel's own albedo). Options: shadow_fraction, shadow_sigmas, outlier_sigmas, model_tolerance,\n"
      "min_lights, robust, estimate_intensities, estimate_gradients, min_gradient_span, intensity_iterations,\n"
      "threads; how the values were coded: code_bits (0: floating point; 8 for 8-bit images), srgb (codes were\n"
      "sRGB), read_noise, shot_noise.");

}

}  // namespace aptk::python
