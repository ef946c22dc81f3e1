// aptk fit: analytic BRDF fits to one BRDF's samples (Ceres) or per texel of an SVBRDF (the
// batched solver, or Ceres per texel).

#include <filesystem>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "aptk/datasets/brdf_collection.h"
#include "aptk/datasets/svbrdf.h"
#include "common.h"
#include "fit_dipole.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {
struct FitArgs {
  std::string input, output, model = "ward", loss = "squared", space = "auto", solver = "batched";
  bool no_diffuse = false;
  int starts = 4, iters = 200, grid = 256;
  double loss_scale = 0.1;
  std::uint64_t seed = 0;
  DipoleFlags dipole;
  CommonFlags common;
};

BrdfModel model_of(const FitArgs& a) {
  BrdfModel m = BrdfModel::parse(a.model);
  const bool has_diffuse =
      std::find(m.terms().begin(), m.terms().end(), BrdfTerm::Lambertian) != m.terms().end();
  if (!has_diffuse && !a.no_diffuse) m = BrdfModel::parse("lambertian+" + a.model);
  return m;
}

/// One map per parameter (each scaled to its own range) and the rms map.
Image parameter_maps(const SvbrdfFit& f) {
  std::vector<Image> tiles;
  const int factor = std::max(1, 128 / std::max(f.height, f.width));
  const auto names = f.model.parameters();
  auto grid_of = [&](auto value) {
    Eigen::MatrixXd map(f.height, f.width);
    for (int y = 0; y < f.height; ++y)
      for (int x = 0; x < f.width; ++x) map(y, x) = value(Eigen::Index(y) * f.width + x);
    return map;
  };
  for (Eigen::Index p = 0; p < f.params.cols(); ++p) {
    const Eigen::MatrixXd map = grid_of([&](Eigen::Index t) { return f.params(t, p); });
    const double lo = map.minCoeff(), hi = map.maxCoeff();
    tiles.push_back(with_caption(upscale(colorize_viridis(map, lo, hi > lo ? hi : lo + 1), factor),
                                 names[std::size_t(p)].name));
  }
  tiles.push_back(with_caption(upscale(colorize_gray(grid_of([&](Eigen::Index t) { return f.rms(t); })), factor), "rms"));
  return montage(tiles, 4, 6, 1.0f);
}

void run_fit(const FitArgs& a) {
  name_flags({{"BrdfFitOptions::starts", "--starts"}, {"BrdfFitOptions::max_iterations", "--iters"},
              {"BrdfFitOptions::loss_scale", "--loss-scale"}, {"BrdfFitOptions::model", "--model"},
              {"BrdfFitOptions::grid", "--grid"}});
  // A measured BRDF may be named inside its file (FILE.json:MATERIAL): provenance hashes the file.
  const std::string input_file = h5::parse_dataset_spec(a.input, "").first;
  Outputs out(a.output, {input_file});
  BrdfFitOptions o;
  o.model = model_of(a);
  o.starts = a.starts;
  o.max_iterations = a.iters;
  o.loss = parse_fit_loss(a.loss);
  o.loss_scale = a.loss_scale;
  o.seed = a.seed;
  o.solver = parse_fit_solver(a.solver);
  o.grid = a.grid;
  o.threads = a.common.threads;
  nlohmann::json j = {{"model", o.model.spec()}, {"output", a.output}};
  std::vector<std::string> pictures;
  std::string text;
  bool svbrdf = false, measured = false;
  const std::string ext = std::filesystem::path(input_file).extension().string();
  if (ext == ".h5" || ext == ".hdf5") {
    const h5::File in = h5::File::open(a.input);
    svbrdf = in.is_dataset("/svbrdf");
    measured = in.is_dataset("/brdf");
    if (!svbrdf && !measured && !(in.is_dataset("/wi") && in.is_dataset("/wo") && in.is_dataset("/values")))
      throw InputError("file '" + a.input + "' holds neither /svbrdf (with /lights, /views), /brdf (a table) nor "
                       "/wi, /wo, /values (N x 3)");
  } else {
    measured = true;  // a BRDF spec: FILE.json:MATERIAL, FILE.binary
  }
  // Measured BRDFs span orders of magnitude: fit compressed values unless told otherwise.
  o.space = a.space == "auto" ? (measured ? FitSpace::Log : FitSpace::Linear) : parse_fit_space(a.space);
  j["space"] = to_string(o.space);
  if (svbrdf) {
    const datasets::SvbrdfMatrix s = datasets::read_svbrdf_matrix(a.input);
    ProgressBar bar(a.common.quiet);
    o.progress = bar.callback();
    SvbrdfFit f = fit_svbrdf(s.wi, s.wo, s.values, o);
    bar.finish();
    require_usable(f.summary);
    f.height = s.height;
    f.width = s.width;
    h5::write_atomically(out.result(), [&](h5::File& file) {
      write_svbrdf_fit(file, f);
      write_provenance(file, "/", provenance({input_file}));
    });
    out.map("params.png", parameter_maps(f));
    j["texels"] = f.rms.size();
    j["mean_rms"] = f.rms.mean();
    j["seconds"] = f.summary.total_seconds;
    j["texels_per_second"] = double(f.rms.size()) / f.summary.total_seconds;
    j["message"] = f.summary.message;
    j["solver"] = to_string(o.solver);
    j["converged"] = std::count(f.status.begin(), f.status.end(), Status::Success);
    text = f.summary.brief() + "\n";
  } else {
    BrdfSamples s;
    if (measured) {
      // Sampled on the half/difference grid that material clustering uses.
      const datasets::BrdfCollection c{{a.input}, {load_brdf(a.input)}};
      const datasets::SvbrdfMatrix m = datasets::sample_brdf_collection(c, {});
      s.wi = m.wi;
      s.wo = m.wo;
      s.values = Eigen::Map<const Eigen::Matrix3Xd>(m.values.data(), 3, m.wi.cols());
      j["samples"] = m.wi.cols();
    } else {
      const h5::File in = h5::File::open(a.input);
      s.wi = in.read_matrix("/wi").transpose();
      s.wo = in.read_matrix("/wo").transpose();
      s.values = in.read_matrix("/values").transpose();
      if (in.is_dataset("/weights")) s.weights = in.read_vector("/weights");
      if (s.wi.rows() != 3 || s.wo.rows() != 3 || s.values.rows() != 3)
        throw InputError("file '" + a.input + "': /wi, /wo and /values must be N x 3");
    }
    const BrdfFit f = fit_brdf(s, o);
    if (f.summary.status == Status::NumericalIssue) require_usable(f.summary);
    h5::write_atomically(out.result(), [&](h5::File& file) {
      write_brdf_fit(file, f);
      write_provenance(file, "/", provenance({input_file}));
    });
    SphereOptions so;
    out.picture("sphere.png", render_sphere(AnalyticBrdf(o.model, f.params), so));
    j["rms"] = f.rms;
    j["iterations"] = f.summary.iterations;
    j["status"] = std::string(to_string(f.summary.status));
    j["params"] = nlohmann::json::object();
    const auto names = o.model.parameters();
    for (std::size_t i = 0; i < f.params.size(); ++i) j["params"][names[i].name] = f.params[i];
    text = "fit " + o.model.spec() + ": " + j.dump() + "\n";
  }
  out.commit();
  pictures = out.siblings();
  j["pictures"] = pictures;
  text += "wrote " + a.output + "\n";
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common, j, text);
}
}  // namespace

void add_fit_command(CLI::App& app) {
  auto a = std::make_shared<FitArgs>();
  CLI::App* c = app.add_subcommand("fit", "Fit an analytic BRDF (Levenberg-Marquardt) to samples or per texel");
  c->footer(
      "SAMPLES.h5 holds either /wi, /wo, /values (N x 3 each, local unit directions and RGB BRDF values in 1/sr;\n"
      "optional /weights) for one BRDF, or an SVBRDF (/svbrdf, /lights, /views) fitted texel by texel. A measured\n"
      "BRDF (FILE.json:MATERIAL of neural BRDFs, a MERL FILE.binary, an aptk table FILE.h5 with /brdf) is sampled\n"
      "on a half/difference grid within 80 degrees of the normal and fitted in log space (--space).\n"
      "One BRDF is fitted with Ceres. SVBRDF texels share their directions, so --solver batched (the default)\n"
      "computes the shapes' geometry and a start grid of shape parameters once for all texels and refines each\n"
      "texel's best grid points by a bounded Levenberg-Marquardt with analytic derivatives; --solver ceres\n"
      "solves one Ceres problem per texel (2.5-250x slower in docs/performance.md, with equal or higher costs\n"
      "on all but a few texels). --solver and --grid apply to SVBRDF input only.\n"
      "Models: lambertian, phong, blinn-phong, blinn-phong-normalized, lafortune[:N], lafortune-aniso[:N], ward,\n"
      "ward-aniso, cook-torrance, joined with '+'. A Lambertian term is added unless the model has one.\n"
      "--model dipole fits the dipole diffusion model (Jensen et al. 2001) to a radial fall-off: a table\n"
      "(r v or r v_r v_g v_b per line) or an image of a point of light (--pixel-size), writing OUT-falloff.png.\n"
      "Example: aptk fit --model cook-torrance svbrdf.h5 -o ct.h5");
  c->add_option("input", a->input, "SAMPLES.h5, or a measured BRDF")->required();
  c->add_option("-o,--output", a->output, "Output HDF5 file")->required();
  c->add_option("--model", a->model, "BRDF model")->capture_default_str();
  c->add_flag("--no-diffuse", a->no_diffuse, "Do not add a Lambertian term");
  c->add_option("--starts", a->starts, "Multi-start count (batched: the best local minima of the start grid)")
      ->capture_default_str();
  c->add_option("--solver", a->solver, "Per-texel solver: batched or ceres")
      ->check(CLI::IsMember({"batched", "ceres"}))
      ->capture_default_str();
  c->add_option("--grid", a->grid, "Batched solver: shape-parameter combinations on the start grid")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  c->add_option("--iters", a->iters, "Levenberg-Marquardt iterations per start")->capture_default_str();
  c->add_option("--loss", a->loss, "squared, huber, cauchy or soft-l1")->capture_default_str();
  c->add_option("--loss-scale", a->loss_scale, "Robust-loss scale (1/sr)")->capture_default_str();
  c->add_option("--space", a->space,
                "Residuals of linear values or of log(1 + f cos): auto = log for a measured BRDF, else linear")
      ->check(CLI::IsMember({"auto", "linear", "log"}))
      ->capture_default_str();
  c->add_option("--seed", a->seed, "Seed of the multi-start perturbations")->capture_default_str();
  add_common_flags(c, a->common);
  add_dipole_flags(c, a->dipole);
  c->callback([a] {
    if (a->model == "dipole") {
      a->dipole.options.max_iterations = a->iters;
      run_dipole_fit(a->input, a->output, a->dipole, a->common);
    }
    else run_fit(*a);
  });
}

}  // namespace aptk::cli
