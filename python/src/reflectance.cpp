// Reflectance: analytic BRDF fits (one BRDF or per texel), Lensch materials (of an SVBRDF or
// a collection of measured BRDFs), the inverse shade tree, RBF interpolation and reflectance sharing.
#include "aptk/algorithms/brdf_fit.h"
#include "aptk/algorithms/materials.h"
#include "aptk/algorithms/rbf.h"
#include "aptk/algorithms/reflectance_sharing.h"
#include "aptk/algorithms/shade_tree.h"
#include "aptk/core/error.h"
#include "aptk/core/render.h"
#include "aptk/datasets/brdf_collection.h"
#include "common.h"

namespace aptk::python {

using detail::concat;

namespace {

/// An Image as an H x W x C float32 array.
py::array_t<float> image_array(const Image& img) {
  return py::array_t<float>({py::ssize_t(img.height), py::ssize_t(img.width), py::ssize_t(img.channels)},
                            img.pixels.data());
}

Eigen::Vector3d direction(const py::handle& v, const char* what) {
  const Eigen::VectorXd d = to_vector(py::array::ensure(v), what);
  if (d.size() != 3 || !(d.norm() > 0)) throw InputError(concat(what, ": expected a non-zero 3-vector"));
  return d.normalized();
}

/// per_texel: fit_svbrdf's options too (solver, grid).
BrdfFitOptions fit_options(const std::string& function, const py::kwargs& kw, bool per_texel = false) {
  BrdfFitOptions o;
  Options options(function);
  if (per_texel)
    options.custom("solver", [&](py::handle v) { o.solver = parse_fit_solver(v.cast<std::string>()); })
        .field("grid", o.grid);
  options
      .custom("model", [&](py::handle v) { o.model = BrdfModel::parse(v.cast<std::string>()); })
      .field("initial", o.initial).field("starts", o.starts)
      .custom("loss", [&](py::handle v) { o.loss = parse_fit_loss(v.cast<std::string>()); })
      .field("loss_scale", o.loss_scale).field("max_iterations", o.max_iterations).field("seed", o.seed)
      .custom("space", [&](py::handle v) { o.space = parse_fit_space(v.cast<std::string>()); })
      .field("threads", o.threads)
      .apply(kw);
  return o;
}

/// values: texels x 3S (RGB fastest) with wi, wo S x 3; or H x W x L x V x 3 with lights and views.
struct TexelSamples {
  Eigen::MatrixXd values;
  Eigen::Matrix3Xd wi, wo;
  int height = 0, width = 0;
};

TexelSamples texel_samples(const py::array& values, const py::array& lights, const py::array& views) {
  TexelSamples s;
  const Eigen::Matrix3Xd L = to_directions(lights, "lights"), V = to_directions(views, "views");
  svbrdf_sample_directions(L, V, s.wi, s.wo);
  const auto c = numeric_array<double>(values, "values");
  if (c.ndim() != 5 || c.shape(2) != L.cols() || c.shape(3) != V.cols() || c.shape(4) != 3)
    throw InputError(concat("svbrdf: an array of ", c.ndim(), " axes; expected y, x, light, view, channel (H x W x ",
                            L.cols(), " x ", V.cols(), " x 3)"));
  s.height = int(c.shape(0));
  s.width = int(c.shape(1));
  s.values = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      c.data(), c.shape(0) * c.shape(1), L.cols() * V.cols() * 3);
  return s;
}

/// Lensch clustering of texel samples with keyword options; `space` is the default of `space=`.
LenschResult lensch_on(const char* function, const TexelSamples& s, FitSpace space, py::object progress,
                       const py::kwargs& kw) {
  LenschOptions o;
  o.space = space;
  Options(function)
      .field("clusters", o.clusters)
      .custom("model", [&](py::handle v) { o.model = BrdfModel::parse(v.cast<std::string>()); })
      .field("refinement_iterations", o.refinement_iterations).field("split_scale", o.split_scale)
      .field("fit_starts", o.fit_starts).field("seed", o.seed).field("threads", o.threads)
      .custom("space", [&](py::handle v) { o.space = parse_fit_space(v.cast<std::string>()); })
      .apply(kw);
  LenschResult r = LongCall(std::move(progress)).run([&](ProgressCallback cb) {
    o.progress = cb;
    return lensch_materials(s.wi, s.wo, s.values, o);
  });
  r.height = s.height;
  r.width = s.width;
  return r;
}

/// A collection of measured BRDFs sampled as texels (each material one).
TexelSamples collection_samples(const std::string& source, double max_theta, datasets::BrdfCollection* collection) {
  *collection = datasets::read_brdf_collection(source);
  datasets::BrdfSamplingOptions so;
  so.max_theta = max_theta;
  datasets::SvbrdfMatrix m = datasets::sample_brdf_collection(*collection, so);
  return {std::move(m.values), std::move(m.wi), std::move(m.wo), m.height, m.width};
}

}  // namespace

void bind_reflectance(py::module_& m) {
  py::class_<BrdfFit>(m, "BrdfFit")
      .def_property_readonly("model", [](const BrdfFit& f) { return f.model.spec(); })
      .def_readonly("params", &BrdfFit::params)
      .def_readonly("cost", &BrdfFit::cost)
      .def_readonly("rms", &BrdfFit::rms)
      .def_property_readonly("summary", [](const BrdfFit& f) { return summary_dict(f.summary); })
      .def("sphere", [](const BrdfFit& f, int size) {
        SphereOptions so;
        so.size = size;
        return image_array(render_sphere(AnalyticBrdf(f.model, f.params), so));
      }, py::arg("size") = 256, "A lit sphere of the fitted BRDF (linear radiance, H x W x 3).");
  m.def(
      "fit_brdf",
      [](const py::array& wi, const py::array& wo, const py::array& values, py::object weights, const py::kwargs& kw) {
        BrdfSamples s{to_directions(wi, "wi"), to_directions(wo, "wo"), to_directions(values, "values"), {}};
        if (!weights.is_none()) s.weights = to_vector(py::array::ensure(weights), "weights");
        const BrdfFitOptions o = fit_options("fit_brdf", kw);
        py::gil_scoped_release release;
        return fit_brdf(s, o);
      },
      py::arg("wi"), py::arg("wo"), py::arg("values"), py::kw_only(), py::arg("weights") = py::none(),
      "Fits an analytic BRDF (model = 'lambertian+ward', ...) to N samples: wi, wo (N x 3 local unit\n"
      "directions), values (N x 3 RGB, 1/sr). Options: model, initial, starts (4), loss (squared), loss_scale,\n"
      "max_iterations (200), seed, space ('linear' or 'log': residuals of log(1 + f cos), for measured BRDFs).");

  py::class_<SvbrdfFit>(m, "SvbrdfFit")
      .def_property_readonly("model", [](const SvbrdfFit& f) { return f.model.spec(); })
      .def_readonly("params", &SvbrdfFit::params, "texels x parameters")
      .def_readonly("rms", &SvbrdfFit::rms)
      .def_readonly("cost", &SvbrdfFit::cost)
      .def_property_readonly("status", [](const SvbrdfFit& f) {
        std::vector<std::string> s;
        for (Status st : f.status) s.emplace_back(to_string(st));
        return s;
      })
      .def_readonly("height", &SvbrdfFit::height)
      .def_readonly("width", &SvbrdfFit::width)
      .def_property_readonly("summary", [](const SvbrdfFit& f) { return summary_dict(f.summary); });
  m.def(
      "fit_svbrdf",
      [](const py::array& svbrdf, const py::array& lights, const py::array& views, py::object progress,
         const py::kwargs& kw) {
        const TexelSamples s = texel_samples(svbrdf, lights, views);
        BrdfFitOptions o = fit_options("fit_svbrdf", kw, true);
        SvbrdfFit f = LongCall(std::move(progress)).run([&](ProgressCallback cb) {
          o.progress = cb;
          return fit_svbrdf(s.wi, s.wo, s.values, o);
        });
        f.height = s.height;
        f.width = s.width;
        return f;
      },
      py::arg("svbrdf"), py::arg("lights"), py::arg("views"), py::kw_only(), py::arg("progress") = py::none(),
      "Per-texel fits of an SVBRDF (H x W x L x V x 3, 1/sr; lights L x 3, views V x 3). Options as fit_brdf, threads,\n"
      "solver ('batched': shared geometry, a start grid and analytic derivatives; 'ceres': one Ceres problem per\n"
      "texel) and grid (256: shape-parameter combinations on the batched solver's start grid).");

  py::class_<LenschResult>(m, "LenschMaterials")
      .def_property_readonly("model", [](const LenschResult& r) { return r.model.spec(); })
      .def_readonly("materials", &LenschResult::materials)
      .def_readonly("labels", &LenschResult::labels)
      .def_readonly("weights", &LenschResult::weights)
      .def_readonly("cluster_error", &LenschResult::cluster_error)
      .def_readonly("projection_rms", &LenschResult::projection_rms)
      .def_property_readonly("summary", [](const LenschResult& r) { return summary_dict(r.summary); });
  m.def(
      "lensch_materials",
      [](const py::array& svbrdf, const py::array& lights, const py::array& views, py::object progress,
         const py::kwargs& kw) {
        const TexelSamples s = texel_samples(svbrdf, lights, views);
        return lensch_on("lensch_materials", s, FitSpace::Linear, std::move(progress), kw);
      },
      py::arg("svbrdf"), py::arg("lights"), py::arg("views"), py::kw_only(), py::arg("progress") = py::none(),
      ("Lensch-style clustering into component materials. Options and defaults:\n" +
       [] {
         std::string d;
         for (const auto& [k, v] : LenschOptions{}.describe()) d += "    " + k + " = " + v + "\n";
         return d;
       }())
          .c_str());

  py::class_<ShadeTree>(m, "ShadeTree", "The inverse shade tree: weight maps, basis BRDFs as 2D factors and 1D curves.")
      .def_readonly("weights", &ShadeTree::weights, "texels x K blending weights")
      .def_readonly("height", &ShadeTree::height)
      .def_readonly("width", &ShadeTree::width)
      .def_readonly("level_errors", &ShadeTree::level_errors)
      .def_property_readonly("shape", [](const ShadeTree& t) { return t.shape.to_json(); })
      .def_property_readonly("summary", [](const ShadeTree& t) { return summary_dict(t.summary); })
      .def("render", [](const ShadeTree& t, py::object light, py::object view) {
        return image_array(t.render(direction(light, "light"), direction(view, "view")));
      }, py::arg("light"), py::arg("view"), "The sample under a directional light (radiance, H x W x 3).")
      .def("warp_highlight", &ShadeTree::warp_highlight, py::arg("material"), py::arg("factor"),
           "Material k shinier (factor > 1) or duller.")
      .def("sphere", [](const ShadeTree& t, int k, int size) {
        SphereOptions so;
        so.size = size;
        return image_array(render_sphere(*t.basis_brdf(k), so));
      }, py::arg("material"), py::arg("size") = 160);
  m.def(
      "build_shade_tree",
      [](const py::array& svbrdf, const py::array& lights, const py::array& views, py::object progress,
         const py::kwargs& kw) {
        const auto c = numeric_array<double>(svbrdf, "svbrdf");
        if (c.ndim() != 5) throw InputError("build_shade_tree: expected an H x W x L x V x 3 SVBRDF");
        const Eigen::MatrixXd V = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            c.data(), c.shape(0) * c.shape(1), c.size() / (c.shape(0) * c.shape(1)));
        ShadeTreeOptions o;
        if (kw.size()) o.shape = TreeShape::from_json(py::module_::import("json").attr("dumps")(kw).cast<std::string>(),
                                                      "build_shade_tree keywords");
        const Eigen::Matrix3Xd L = to_directions(lights, "lights"), W = to_directions(views, "views");
        const int h = int(c.shape(0)), w = int(c.shape(1));
        return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
          o.progress = cb;
          return build_shade_tree(V, L, W, h, w, o);
        });
      },
      py::arg("svbrdf"), py::arg("lights"), py::arg("views"), py::kw_only(), py::arg("progress") = py::none(),
      "Builds the inverse shade tree of an SVBRDF (H x W x L x V x 3). Keywords: the tree shape's keys\n"
      "(materials, terms, curve_terms, theta_h_bins, theta_d_bins, phi_d_bins, monotone_theta_h, weight_sum,\n"
      "sparsity, energy_conservation, iterations, curve_ridge), as the --shape JSON of aptk tree build.");

  py::class_<RbfInterpolator>(m, "Rbf", "Scattered-data RBF interpolation (aptk/algorithms/rbf.h).")
      .def(py::init([](const py::array& centers, const py::array& values, const py::kwargs& kw) {
             RbfOptions o;
             Options("Rbf")
                 .custom("kernel", [&](py::handle v) { o.kernel = parse_rbf_kernel(v.cast<std::string>()); })
                 .field("epsilon", o.epsilon).field("degree", o.degree).field("smoothing", o.smoothing)
                 .field("neighbors", o.neighbors).field("threads", o.threads)
                 .custom("axis_scale", [&](py::handle v) { o.axis_scale = to_vector(py::array::ensure(v), "axis_scale"); })
                 .apply(kw);
             const Eigen::MatrixXd Y = to_matrix(centers, "centers"), F = to_matrix(values, "values");
             py::gil_scoped_release release;
             return RbfInterpolator(Y, F, o);
           }),
           py::arg("centers"), py::arg("values"),
           "Fits an interpolant to N x d centres and N (x c) values. Options: kernel (thin_plate_spline), epsilon,\n"
           "degree, smoothing, neighbors (0: global), axis_scale, threads.")
      .def("__call__", [](const RbfInterpolator& r, const py::array& queries) {
             const Eigen::MatrixXd Q = to_matrix(queries, "queries");
             py::gil_scoped_release release;
             return r(Q);
           }, py::arg("queries"))
      .def_property_readonly("summary", [](const RbfInterpolator& r) { return summary_dict(r.summary()); })
      .def_property_readonly("reciprocal_condition", &RbfInterpolator::reciprocal_condition);

  py::class_<SharedReflectance>(m, "SharedReflectance", "An SVBRDF shared over a known shape from a few images.")
      .def_readonly("albedo", &SharedReflectance::albedo, "pixels x 3 diffuse albedo")
      .def_property_readonly("alpha", [](const SharedReflectance& s) { return s.options.alpha; })
      .def_property_readonly("summary", [](const SharedReflectance& s) { return summary_dict(s.summary); })
      .def("render", [](const SharedReflectance& s, py::object light, py::object view, double irradiance) {
             const Eigen::MatrixX3d r = s.render(direction(light, "light"), direction(view, "view"), irradiance);
             py::array_t<double> out({py::ssize_t(s.geometry.height), py::ssize_t(s.geometry.width), py::ssize_t(3)});
             auto v = out.mutable_unchecked<3>();
             for (int y = 0; y < s.geometry.height; ++y)
               for (int x = 0; x < s.geometry.width; ++x)
                 for (int c = 0; c < 3; ++c) v(y, x, c) = r(Eigen::Index(y) * s.geometry.width + x, c);
             return out;
           }, py::arg("light"), py::arg("view") = std::vector<double>{0, 0, 1}, py::arg("irradiance") = 3.141592653589793);
  m.def(
      "share_reflectance",
      [](const py::array& images, const py::array& lights, const py::array& views, py::array positions,
         py::array normals, py::array mask, std::vector<double> light_colour, double irradiance,
         py::object progress, const py::kwargs& kw) {
        const auto im = numeric_array<double>(images, "share_reflectance: images");
        if (im.ndim() != 4 || im.shape(3) != 3) throw InputError("share_reflectance: images must be N x H x W x 3");
        const int n = int(im.shape(0)), h = int(im.shape(1)), w = int(im.shape(2));
        ShapeGeometry g;
        g.height = h;
        g.width = w;
        g.positions = grid_vectors(positions, h, w, "share_reflectance: positions");
        g.normals = grid_vectors(normals, h, w, "share_reflectance: normals");
        g.mask = mask_flags(mask, h, w, "share_reflectance: mask");
        ShapeImages s;
        for (int i = 0; i < n; ++i)
          s.radiance.emplace_back(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
              im.data(i), Eigen::Index(h) * w, 3));
        s.lights = to_directions(lights, "lights");
        s.views = to_directions(views, "views");
        if (light_colour.size() != 3) throw InputError("share_reflectance: light_colour must have 3 entries");
        s.light_colour = Eigen::Vector3d(light_colour[0], light_colour[1], light_colour[2]);
        s.irradiance = irradiance;
        SharingOptions o;
        Options opts("share_reflectance");
        noise_fields(opts, s.noise)
            .field("alpha", o.alpha).field("neighbors", o.neighbors).field("degree", o.degree)
            .field("smoothing", o.smoothing).field("alpha_candidates", o.alpha_candidates)
            .field("min_cosine", o.min_cosine).field("cv_queries", o.cv_queries).field("threads", o.threads)
            .field("separation_snr", o.separation_snr).field("outlier_sigmas", o.outlier_sigmas)
            .field("model_tolerance", o.model_tolerance).field("albedo_radius", o.albedo_radius)
            .field("albedo_prior", o.albedo_prior).field("specular_gain", o.specular_gain)
            .field("cv_widen", o.cv_widen).field("range_margin", o.range_margin)
            .custom("separation", [&](py::handle v) { o.separation = parse_sharing_separation(v.cast<std::string>()); })
            .custom("kernel", [&](py::handle v) { o.kernel = parse_rbf_kernel(v.cast<std::string>()); })
            .custom("angles", [&](py::handle v) {
              o.angles = v.cast<int>() == 3 ? SharingAngles::HalfDiff3 : SharingAngles::HalfDiff2;
            });
        opts.apply(kw);
        s.noise.validate();
        return LongCall(std::move(progress)).run([&](ProgressCallback cb) {
          o.progress = cb;
          return share_reflectance(g, s, o);
        });
      },
      py::arg("images"), py::arg("lights"), py::arg("views"), py::arg("positions"), py::arg("normals"), py::arg("mask"),
      py::kw_only(), py::arg("light_colour") = std::vector<double>{1, 1, 1}, py::arg("irradiance") = 3.141592653589793,
      py::arg("progress") = py::none(),
      "Reflectance sharing (Zickler et al.): images N x H x W x 3 radiance under lights (N x 3) seen from views\n"
      "(N x 3), geometry positions and normals (H x W x 3) and mask (H x W). Options (SharingOptions, as aptk share):\n"
      "alpha (0: cross-validate), neighbors (64), kernel (linear), degree (1), smoothing, alpha_candidates,\n"
      "min_cosine, cv_queries, cv_widen, angles, separation (auto, colour, plain), separation_snr, outlier_sigmas,\n"
      "model_tolerance, albedo_radius, albedo_prior, specular_gain, range_margin, threads; how the values were\n"
      "coded: code_bits (0: floating point; 8 for 8-bit images), srgb, read_noise, shot_noise.");

  m.def(
      "sample_brdfs",
      [](const std::string& source, double max_theta) {
        datasets::BrdfCollection c;
        const TexelSamples s = collection_samples(source, max_theta, &c);
        const py::ssize_t N = s.values.rows(), S = s.wi.cols();
        py::array_t<double> values({N, S, py::ssize_t(3)});
        double* v = values.mutable_data();
        for (py::ssize_t t = 0; t < N; ++t)
          for (py::ssize_t k = 0; k < 3 * S; ++k) v[t * 3 * S + k] = s.values(t, k);
        py::dict d;
        d["names"] = c.names;
        d["values"] = values;
        d["wi"] = Eigen::MatrixXd(s.wi.transpose());
        d["wo"] = Eigen::MatrixXd(s.wo.transpose());
        return d;
      },
      py::arg("source"), py::arg("max_theta") = 80.0,
      "Samples a collection of measured BRDFs (neural BRDFs in JSON, a folder of MERL .binary files, or a\n"
      "list of BRDF specs) at the half/difference cell centres within max_theta degrees of the normal:\n"
      "{names, values (N x S x 3, 1/sr), wi, wo (S x 3)}.");

  m.def(
      "cluster_brdfs",
      [](const std::string& source, double max_theta, py::object progress, const py::kwargs& kw) {
        datasets::BrdfCollection c;
        const TexelSamples s = collection_samples(source, max_theta, &c);
        // A collection spans orders of magnitude: compressed errors unless told otherwise.
        return lensch_on("cluster_brdfs", s, FitSpace::Log, std::move(progress), kw);
      },
      py::arg("source"), py::arg("max_theta") = 80.0, py::kw_only(), py::arg("progress") = py::none(),
      "Lensch clustering of a collection of measured BRDFs (as sample_brdfs; texel t is names[t]), with\n"
      "errors in log(1 + f cos) by default (space = 'log'). Options as lensch_materials, and space.");
}

}  // namespace aptk::python
