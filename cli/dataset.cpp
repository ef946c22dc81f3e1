// aptk dataset: synthetic datasets with ground truth.
#include <iostream>

#include "aptk/core.h"
#include "aptk/datasets.h"
#include "common.h"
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
  check_writable_output(a.output);
  a.options.overlay = !a.no_overlay;
  const auto ds = datasets::make_svbrdf(a.options);
  datasets::write_svbrdf(ds, a.output, command_line());
  const std::string truth = sibling_path(a.output, "truth-weights.png");
  // Ground-truth weight maps, one per material.
  const Eigen::MatrixXd W = ds.weights.matrix(2).cast<double>();
  write_png(truth, weight_map_montage(W, a.options.height, a.options.width, false, "material "));
  if (a.common.json) {
    nlohmann::json j = {{"output", a.output},
                        {"shape", ds.data.shape()},
                        {"axes", ds.data.axes()},
                        {"materials", nlohmann::json::array()},
                        {"pictures", {truth}}};
    for (const auto& m : ds.materials) j["materials"].push_back({{"name", m.name}, {"model", m.model.spec()}});
    print_json(j);
  } else {
    std::cout << "wrote " << a.output << ": svbrdf " << ds.data.shape_string() << " (" << ds.data.axes().size()
              << " axes: " << join_axes(ds.data.axes()) << "), " << ds.materials.size() << " materials\n";
    std::cout << "wrote " << truth << "\n";
  }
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
}

}  // namespace aptk::cli
