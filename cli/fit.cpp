// aptk fit: analytic BRDF fits with Ceres, to one BRDF's samples or per texel of an SVBRDF.
#include <iostream>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {
struct FitArgs {
  std::string input, output, model = "ward", loss = "squared";
  bool no_diffuse = false;
  int starts = 4, iters = 200;
  double loss_scale = 0.1;
  std::uint64_t seed = 0;
  CommonFlags common;
};

BrdfModel model_of(const FitArgs& a) {
  BrdfModel m = BrdfModel::parse(a.model);
  const bool has_diffuse =
      std::find(m.terms().begin(), m.terms().end(), BrdfTerm::Lambertian) != m.terms().end();
  if (!has_diffuse && !a.no_diffuse) m = BrdfModel::parse("lambertian+" + a.model);
  return m;
}

void run_fit(const FitArgs& a) {
  check_writable_output(a.output);
  BrdfFitOptions o;
  o.model = model_of(a);
  o.starts = a.starts;
  o.max_iterations = a.iters;
  o.loss = parse_fit_loss(a.loss);
  o.loss_scale = a.loss_scale;
  o.seed = a.seed;
  const auto names = o.model.parameters();
  std::vector<std::string> pnames;
  for (const auto& p : names) pnames.push_back(p.name);
  h5::File in = h5::File::open(a.input);
  nlohmann::json j = {{"model", o.model.spec()}, {"output", a.output}};
  std::vector<std::string> pictures;
  if (in.is_dataset("/svbrdf")) {
    in.close();
    const SvbrdfInput s = load_svbrdf_input(a.input);
    ProgressBar bar(a.common.quiet);
    const SvbrdfFit f = fit_svbrdf(s.wi, s.wo, s.values, o, a.common.threads, bar.callback());
    bar.finish();
    if (f.summary.status == Status::Cancelled) throw Cancelled("interrupted; no output was written");
    AtomicOutput out(a.output);
    {
      h5::File file = h5::File::create(out.temporary_string());
      Tensor<double> params({std::size_t(s.height), std::size_t(s.width), std::size_t(f.params.cols())},
                            {"y", "x", "parameter"});
      params.matrix(2) = f.params;
      file.write("/params", params);
      file.set_attribute("/params", "model", o.model.spec());
      Tensor<double> rms({std::size_t(s.height), std::size_t(s.width)}, {"y", "x"});
      for (Eigen::Index t = 0; t < f.rms.size(); ++t) rms[std::size_t(t)] = f.rms(t);
      file.write("/rms", rms);
      file.write_strings("/parameter_names", pnames);
      file.set_attribute("/", "method", f.summary.method);
      file.set_attribute("/", "total_seconds", f.summary.total_seconds);
      for (const auto& [k, v] : f.summary.options) file.set_attribute("/", "option." + k, v);
      write_provenance(file, "/", make_provenance(command_line(), {a.input}));
      file.close();
      out.commit();
    }
    // One map per parameter (each scaled to its own range) and the rms map.
    std::vector<Image> tiles;
    const int factor = std::max(1, 128 / std::max(s.height, s.width));
    for (Eigen::Index p = 0; p < f.params.cols(); ++p) {
      Eigen::MatrixXd map(s.height, s.width);
      for (int y = 0; y < s.height; ++y)
        for (int x = 0; x < s.width; ++x) map(y, x) = f.params(Eigen::Index(y) * s.width + x, p);
      const double lo = map.minCoeff(), hi = map.maxCoeff();
      tiles.push_back(with_caption(upscale(colorize_viridis(map, lo, hi > lo ? hi : lo + 1), factor),
                                   pnames[std::size_t(p)]));
    }
    Eigen::MatrixXd rmap(s.height, s.width);
    for (int y = 0; y < s.height; ++y)
      for (int x = 0; x < s.width; ++x) rmap(y, x) = f.rms(Eigen::Index(y) * s.width + x);
    tiles.push_back(with_caption(upscale(colorize_gray(rmap), factor), "rms"));
    const std::string pic = sibling_path(a.output, "params.png");
    write_png(pic, montage(tiles, 4, 6, 1.0f));
    pictures.push_back(pic);
    j["texels"] = f.rms.size();
    j["mean_rms"] = f.rms.mean();
    j["seconds"] = f.summary.total_seconds;
    j["texels_per_second"] = double(f.rms.size()) / f.summary.total_seconds;
  } else if (in.is_dataset("/wi") && in.is_dataset("/wo") && in.is_dataset("/values")) {
    BrdfSamples s;
    s.wi = in.read_matrix("/wi").transpose();
    s.wo = in.read_matrix("/wo").transpose();
    s.values = in.read_matrix("/values").transpose();
    if (in.is_dataset("/weights")) s.weights = in.read_vector("/weights");
    if (s.wi.rows() != 3 || s.wo.rows() != 3 || s.values.rows() != 3)
      throw InputError("file '" + a.input + "': /wi, /wo and /values must be N x 3");
    in.close();
    const BrdfFit f = fit_brdf(s, o);
    AtomicOutput out(a.output);
    {
      h5::File file = h5::File::create(out.temporary_string());
      file.write_vector("/params", Eigen::Map<const Eigen::VectorXd>(f.params.data(), Eigen::Index(f.params.size())));
      file.set_attribute("/params", "model", o.model.spec());
      file.write_strings("/parameter_names", pnames);
      file.set_attribute("/", "rms", f.rms);
      file.set_attribute("/", "cost", f.cost);
      file.set_attribute("/", "iterations", std::int64_t(f.iterations));
      file.set_attribute("/", "status", std::string(to_string(f.status)));
      file.set_attribute("/", "message", f.message);
      write_provenance(file, "/", make_provenance(command_line(), {a.input}));
      file.close();
      out.commit();
    }
    AnalyticBrdf brdf(o.model, f.params);
    SphereOptions so;
    const std::string pic = sibling_path(a.output, "sphere.png");
    PngOptions po;
    po.srgb = true;
    write_png(pic, render_sphere(brdf, so), po);
    pictures.push_back(pic);
    j["rms"] = f.rms;
    j["iterations"] = f.iterations;
    j["status"] = std::string(to_string(f.status));
    j["params"] = nlohmann::json::object();
    for (std::size_t i = 0; i < f.params.size(); ++i) j["params"][pnames[i]] = f.params[i];
  } else {
    throw InputError("file '" + a.input + "' holds neither /svbrdf (with /lights, /views) nor /wi, /wo, /values (N x 3)");
  }
  j["pictures"] = pictures;
  if (a.common.json) {
    print_json(j);
  } else {
    std::cout << "fit " << o.model.spec() << ": " << j.dump() << "\n";
  }
}
}  // namespace

void add_fit_command(CLI::App& app) {
  auto a = std::make_shared<FitArgs>();
  CLI::App* c = app.add_subcommand("fit", "Fit an analytic BRDF (Ceres Levenberg-Marquardt) to samples or per texel");
  c->footer(
      "SAMPLES.h5 holds either /wi, /wo, /values (N x 3 each, local unit directions and RGB BRDF values in 1/sr;\n"
      "optional /weights) for one BRDF, or an SVBRDF (/svbrdf, /lights, /views) fitted texel by texel.\n"
      "Models: lambertian, phong, blinn-phong, blinn-phong-normalized, lafortune[:N], lafortune-aniso[:N], ward,\n"
      "ward-aniso, cook-torrance, joined with '+'. A Lambertian term is added unless the model has one.\n"
      "Example: aptk fit --model cook-torrance svbrdf.h5 -o ct.h5");
  c->add_option("input", a->input, "SAMPLES.h5")->required();
  c->add_option("-o,--output", a->output, "Output HDF5 file")->required();
  c->add_option("--model", a->model, "BRDF model")->capture_default_str();
  c->add_flag("--no-diffuse", a->no_diffuse, "Do not add a Lambertian term");
  c->add_option("--starts", a->starts, "Multi-start count")->capture_default_str();
  c->add_option("--iters", a->iters, "Levenberg-Marquardt iterations per start")->capture_default_str();
  c->add_option("--loss", a->loss, "squared, huber, cauchy or soft-l1")->capture_default_str();
  c->add_option("--loss-scale", a->loss_scale, "Robust-loss scale (1/sr)")->capture_default_str();
  c->add_option("--seed", a->seed, "Seed of the multi-start perturbations")->capture_default_str();
  add_common_flags(c, a->common);
  c->callback([a] { run_fit(*a); });
}

}  // namespace aptk::cli
