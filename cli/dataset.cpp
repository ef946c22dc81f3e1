// aptk dataset: synthetic datasets with ground truth.
#include <sstream>

#include "aptk/core.h"
#include "aptk/datasets.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {
struct SvbrdfArgs {
  datasets::SvbrdfOptions options;
  bool no_overlay = false;
  std::string output;
  CommonFlags common;
};

void run_svbrdf(SvbrdfArgs& a) {
  Outputs out(a.output, {});
  a.options.overlay = !a.no_overlay;
  const auto ds = datasets::make_svbrdf(a.options);
  datasets::write_svbrdf(ds, out.result(), command_line());
  // Ground-truth weight maps, one per material.
  const Eigen::MatrixXd W = ds.weights.matrix(2).cast<double>();
  out.map("truth-weights.png", weight_map_montage(W, a.options.height, a.options.width, false, "material "));
  out.commit();
  const std::string truth = out.siblings().front();
  nlohmann::json j = {{"output", a.output},
                      {"shape", ds.data.shape()},
                      {"axes", ds.data.axes()},
                      {"materials", nlohmann::json::array()},
                      {"pictures", {truth}}};
  for (const auto& m : ds.materials) j["materials"].push_back({{"name", m.name}, {"model", m.model.spec()}});
  report(a.common, j,
         detail::concat("wrote ", a.output, ": svbrdf ", ds.data.shape_string(), " (", ds.data.axes().size(), " axes: ",
                        join_axes(ds.data.axes()), "), ", ds.materials.size(), " materials\nwrote ", truth));
}
struct TensorArgs {
  std::string shape = "64,64,64", ranks = "8,8,8", axes, output;
  double noise = 0;
  std::uint64_t seed = 0;
  bool float64 = false;
  CommonFlags common;
};

std::vector<std::size_t> parse_sizes(const std::string& s, const std::string& flag) {
  std::vector<std::size_t> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      const long x = std::stol(item, &used);
      if (used != item.size() || x < 1) throw std::invalid_argument(item);
      v.push_back(std::size_t(x));
    } catch (const std::exception&) {
      throw InputError(flag + " '" + s + "': '" + item + "' is not a positive integer");
    }
  }
  return v;
}

void run_tensor(const TensorArgs& a) {
  check_writable_output(a.output);
  datasets::PlantedTuckerOptions o;
  o.shape = parse_sizes(a.shape, "--shape");
  o.ranks.clear();
  for (auto r : parse_sizes(a.ranks, "--ranks")) o.ranks.push_back(int(r));
  o.noise = a.noise;
  o.seed = a.seed;
  o.float32 = !a.float64;
  o.axes = split_axes(a.axes);
  ProgressBar bar(a.common.quiet);
  const double floor = datasets::write_planted_tucker(a.output, o, bar.callback());
  bar.finish();
  report(a.common, {{"output", a.output}, {"shape", o.shape}, {"ranks", o.ranks}, {"noise_floor_rel_err", floor}},
         detail::concat("wrote ", a.output, ": /T ", shape_to_string(o.shape), ", planted ranks ", a.ranks,
                        ", noise floor ", floor));
}

struct SphereArgs {
  datasets::KnownShapeOptions options;
  std::string output;
  CommonFlags common;
};

void run_sphere(const SphereArgs& a) {
  check_writable_output(a.output);
  const auto d = datasets::make_known_shape(a.options);
  datasets::write_known_shape(d, a.output, command_line());
  report(a.common,
         {{"output", a.output}, {"size", a.options.size}, {"images", d.images.radiance.size()},
          {"test_images", d.test.radiance.size()}},
         detail::concat("wrote ", a.output, ": ", d.images.radiance.size(), " images of a ", a.options.size, "x",
                        a.options.size, " sphere, geometry, ", d.test.radiance.size(), " held-out images in /truth"));
}

}  // namespace

void add_dataset_command(CLI::App& app) {
  CLI::App* c = app.add_subcommand("dataset", "Generate synthetic datasets with ground truth");
  c->require_subcommand(1);
  auto args = std::make_shared<SvbrdfArgs>();
  CLI::App* s = c->add_subcommand(
      "svbrdf", "Planar SVBRDF with known materials and a semi-transparent overlay (make demo's input)");
  s->add_option("-o,--output", args->output, "Output HDF5 file")->required();
  s->add_option("--width", args->options.width, "Texels along x")->capture_default_str();
  s->add_option("--height", args->options.height, "Texels along y")->capture_default_str();
  s->add_option("--lights", args->options.lights, "Light directions")->capture_default_str();
  s->add_option("--views", args->options.views, "View directions")->capture_default_str();
  s->add_option("--materials", args->options.materials, "Base materials (2..6)")->capture_default_str();
  s->add_option("--overlay-alpha", args->options.overlay_alpha, "Opacity of the overlay")->capture_default_str();
  s->add_flag("--no-overlay", args->no_overlay, "No semi-transparent overlay");
  s->add_option("--noise", args->options.noise, "Multiplicative Gaussian noise (relative std)")->capture_default_str();
  s->add_option("--seed", args->options.seed, "Random seed")->capture_default_str();
  add_common_flags(s, args->common, false);
  s->callback([args] { run_svbrdf(*args); });

  auto t = std::make_shared<TensorArgs>();
  CLI::App* ts = c->add_subcommand("tensor", "Planted Tucker tensor (core x factors + noise), streamed to disk");
  ts->add_option("-o,--output", t->output, "Output HDF5 file (/T)")->required();
  ts->add_option("--shape", t->shape, "Mode sizes")->capture_default_str();
  ts->add_option("--ranks", t->ranks, "Planted ranks")->capture_default_str();
  ts->add_option("--noise", t->noise, "||E|| / ||core||")->capture_default_str();
  ts->add_option("--axes", t->axes, "Axis names, comma separated");
  ts->add_option("--seed", t->seed, "Random seed")->capture_default_str();
  ts->add_flag("--float64", t->float64, "Store float64 (default float32)");
  add_common_flags(ts, t->common, false);
  ts->callback([t] { run_tensor(*t); });

  auto sp = std::make_shared<SphereArgs>();
  CLI::App* ss = c->add_subcommand("sphere", "Known-shape sphere with a two-material SVBRDF under a few lights "
                                             "(reflectance sharing's input)");
  ss->add_option("-o,--output", sp->output, "Output HDF5 file")->required();
  ss->add_option("--size", sp->options.size, "Image width and height")->capture_default_str();
  ss->add_option("--lights", sp->options.lights, "Input images")->capture_default_str();
  ss->add_option("--test-lights", sp->options.test_lights, "Held-out images (ground truth)")->capture_default_str();
  ss->add_option("--noise", sp->options.noise, "Multiplicative Gaussian noise (relative std)")->capture_default_str();
  ss->add_option("--seed", sp->options.seed, "Random seed")->capture_default_str();
  add_common_flags(ss, sp->common, false);
  ss->callback([sp] { run_sphere(*sp); });
}

}  // namespace aptk::cli
