// aptk acquire | relight | dual, and aptk dataset scene: transports measured with
// a planner through a device, and what they are used for.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "aptk/acquisition.h"
#include "aptk/core.h"
#include "aptk/datasets.h"
#include "common.h"
#include "progress_bar.h"
#include "transport_common.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;
using namespace aptk::acquisition;

namespace {
/// relight/dual: where the image went, and its negative entries (an H-matrix's approximation
/// error): kept in linear PFM/EXR output, clipped at 0 in PNG, said either way.
void report_light_image(const CommonFlags& common, const std::string& output, const Eigen::VectorXd& v) {
  nlohmann::json j = negative_entries(v);
  j["output"] = output;
  std::string text = "wrote " + output;
  if (j["negative_pixels"].get<Eigen::Index>() > 0) {
    const bool png = output.size() > 4 && output.substr(output.size() - 4) == ".png";
    text += detail::concat("\n", j["negative_pixels"].get<Eigen::Index>(), " of ", v.size(),
                           " pixels are negative (down to ", j["most_negative"].get<double>(), "; the largest is ",
                           j["largest"].get<double>(), "): ", png ? "clipped at 0 in the PNG" : "kept in the linear file");
  }
  report(common, j, text);
}

struct SceneArgs {
  std::string kind = "direct", projector = "64x64", camera = "64x64", output;
  double blur = 0.6;
  bool colour = false;
  CommonFlags common;
};

void run_scene(const SceneArgs& a) {
  name_flags({{"TransportSceneOptions::blur", "--blur"}});
  check_writable_output(a.output);
  datasets::TransportSceneOptions o;
  o.scene = datasets::parse_transport_scene(a.kind);
  std::tie(o.projector_width, o.projector_height) = parse_size(a.projector, "--projector");
  std::tie(o.camera_width, o.camera_height) = parse_size(a.camera, "--camera");
  o.blur = a.blur;
  o.channels = a.colour ? 3 : 1;
  TransportFile t = TransportFile::csr(datasets::make_transport_scene(o));
  t.channels = o.channels;
  t.projector_width = o.projector_width;
  t.projector_height = o.projector_height;
  t.camera_width = o.camera_width;
  t.camera_height = o.camera_height;
  save_transport(a.output, t, provenance({}), [&](h5::File& f) {
    f.set_attribute("/", "scene", a.kind);
    f.set_attribute("/", "blur", a.blur);
  });
  report(a.common, {{"output", a.output}, {"entries", t.sparse()->nonZeros()}},
         concat("wrote ", a.output, ": ", a.kind, " scene, projector ", a.projector, ", camera ", a.camera,
                a.colour ? " (RGB)" : "", ", ",
                t.sparse()->nonZeros(), " transport entries"));
}

struct AcquireArgs : RigFlags {
  std::string planner = "adaptive", projector_size, camera_size;
  bool colour = false;
};

void run_acquire(AcquireArgs& a) {
  name_rig_flags();
  Outputs out(a.output, rig_inputs(a));
  AcquisitionOptions& o = a.options;
  o.planner = parse_planner_kind(a.planner);
  if (o.planner == PlannerKind::Symmetric)
    throw InputError("--planner symmetric: use aptk acquire symmetric (a coaxial rig and its own flags)");
  if (parse_device_spec(o.device).kind != DeviceKind::Simulated) {
    if (a.projector_size.empty() || a.camera_size.empty())
      throw InputError("--device " + o.device + ": needs --projector WxH and --camera WxH");
    std::tie(o.projector.width, o.projector.height) = parse_size(a.projector_size, "--projector");
    std::tie(o.camera.width, o.camera.height) = parse_size(a.camera_size, "--camera");
    o.camera.channels = a.colour ? 3 : 1;
  } else if (a.colour) {
    throw InputError("--colour: the simulated rig takes its channels from the transport of --device " + o.device +
                     " (aptk dataset scene --colour writes an RGB one)");
  }
  finish_rig_flags(a);
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();
  const AcquisitionResult r = acquire_transport(o);
  bar.finish();
  write_acquisition(a, r, out);
  report_acquisition(a, r, out.siblings());
}

struct PatternArgs {
  std::string kind, projector = "64x64", output;
  int level = 2, square = 8, step = 2, sources = 15;
  bool no_inverse = false;
  CommonFlags common;
};

void run_patterns(const PatternArgs& a) {
  ProjectorDescription p;
  std::tie(p.width, p.height) = parse_size(a.projector, "--projector");
  std::vector<Pattern> patterns;
  if (a.kind == "gray" || a.kind == "binary") {
    patterns = stripe_patterns(p, a.kind == "gray", !a.no_inverse);
  } else if (a.kind == "checker") {
    patterns = checkerboard_patterns(p, a.square, a.step);
  } else if (a.kind == "blocks") {
    patterns = block_patterns(p, a.level);
  } else if (a.kind == "hadamard") {
    // Sources: vertical bands of equal width, one per source.
    if (a.sources < 1 || a.sources > p.width)
      throw InputError(concat("--sources ", a.sources, ": must be in 1..", p.width, " (bands across the projector)"));
    std::vector<std::vector<Eigen::Index>> bands(static_cast<std::size_t>(a.sources));
    for (int y = 0; y < p.height; ++y)
      for (int x = 0; x < p.width; ++x) bands[std::size_t(x * a.sources / p.width)].push_back(Eigen::Index(y) * p.width + x);
    patterns = hadamard_patterns(p, bands);
  } else {
    throw InputError("pattern kind '" + a.kind + "' is unknown; expected gray, binary, checker, blocks or hadamard");
  }
  std::error_code ec;
  std::filesystem::create_directories(a.output, ec);
  if (!std::filesystem::is_directory(a.output)) throw IoError("cannot create the folder '" + a.output + "'");
  std::ofstream index(std::filesystem::path(a.output) / "index.txt");
  for (std::size_t i = 0; i < patterns.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "pattern-%06zu.png", i);
    write_pattern_png((std::filesystem::path(a.output) / name).string(), patterns[i], p);
    index << i << " " << name << "\n";
  }
  report(a.common, {{"output", a.output}, {"patterns", patterns.size()}},
         concat("wrote ", patterns.size(), " ", a.kind, " patterns (", a.projector, ", 16-bit PNG) and index.txt to ",
                a.output));
}

struct UseArgs {
  std::string transport, pattern, light, output;
  int projector_view = 0, camera_view = 0;
  double exposure = 1.0;
  CommonFlags common;
};

}  // namespace

void add_acquire_commands(CLI::App& app) {
  auto sc = std::make_shared<SceneArgs>();
  CLI::App* dataset = app.get_subcommand("dataset");
  CLI::App* s = dataset->add_subcommand("scene", "A projector-camera scene with its ground-truth transport (for sim:)");
  s->add_option("-o,--output", sc->output, "Output SCENE.h5 (/transport)")->required();
  s->add_option("--kind", sc->kind, "direct or refractive")->capture_default_str();
  s->add_option("--projector", sc->projector, "Projector WIDTHxHEIGHT")->capture_default_str();
  s->add_option("--camera", sc->camera, "Camera WIDTHxHEIGHT")->capture_default_str();
  s->add_option("--blur", sc->blur, "Footprint std in projector pixels")->capture_default_str();
  s->add_flag("--colour", sc->colour, "An RGB camera: tinted albedo, one transport per channel");
  add_common_flags(s, sc->common, false);
  s->callback([sc] { run_scene(*sc); });

  auto a = std::make_shared<AcquireArgs>();
  CLI::App* acq = app.add_subcommand("acquire", "Measure a projector-to-camera transport with a planner");
  acq->require_subcommand(1);
  CLI::App* d = acq->add_subcommand("dual", "Dual photography: the adaptive hierarchical planner (or a baseline)");
  add_rig_flags(d, *a);
  d->add_option("--projector", a->projector_size, "Projector WIDTHxHEIGHT (dir:, cmd:)");
  d->add_option("--camera", a->camera_size, "Camera WIDTHxHEIGHT (dir:, cmd:)");
  d->add_flag("--colour", a->colour, "An RGB camera (dir:, cmd:): colour frames give one transport per channel "
                                     "(default: one channel, colour frames averaged)");
  d->add_option("--planner", a->planner, "adaptive, brute or fixed")
      ->check(CLI::IsMember({"adaptive", "brute", "fixed"}))
      ->capture_default_str();
  d->add_option("--block", a->options.block, "Fixed-block size")->capture_default_str();
  d->add_option("--batch", a->options.batch, "Patterns per batch (brute, fixed)")->capture_default_str();
  d->add_option("--noise-floor", a->options.dual.noise_floor, "tau_0 in noise sigmas")->capture_default_str();
  d->add_option("--refine", a->options.dual.refine, "tau_s in noise sigmas")->capture_default_str();
  d->add_option("--max-coarse-block", a->options.dual.max_coarse_block,
                "Largest block (projector pixels) kept at its resolution rather than split")
      ->capture_default_str();
  d->add_flag("--no-refit{false}", a->options.dual.refit,
              "Split a kept block's light evenly over its pixels (the paper), rather than refitting every camera "
              "pixel's entries to all of its readings");
  d->add_option("--refit-spread", a->options.dual.refit_spread,
                "Refit prior: a pixel's spread about its block's mean, relative to the mean")
      ->capture_default_str();
  d->footer("Writes T.h5, T-primal.png (lit by the full pattern) and T-dual.png (seen from the projector, lit from\n"
            "the camera). Example: aptk dataset scene -o scene.h5 && aptk acquire dual --device sim:scene.h5 -o T.h5");
  d->callback([a] { run_acquire(*a); });

  auto pa = std::make_shared<PatternArgs>();
  CLI::App* pt = app.add_subcommand("patterns", "Export pattern sequences (16-bit PNG + index.txt) for other software");
  pt->add_option("kind", pa->kind, "gray, binary, checker, blocks or hadamard")->required();
  pt->add_option("--projector", pa->projector, "Projector WIDTHxHEIGHT")->capture_default_str();
  pt->add_option("-o,--output", pa->output, "Output folder")->required();
  pt->add_flag("--no-inverse", pa->no_inverse, "gray/binary: without the complement of each bit plane");
  pt->add_option("--square", pa->square, "checker: square size")->capture_default_str();
  pt->add_option("--step", pa->step, "checker: shift step (divides the square)")->capture_default_str();
  pt->add_option("--level", pa->level, "blocks: quadtree level")->capture_default_str();
  pt->add_option("--sources", pa->sources, "hadamard: vertical bands multiplexed")->capture_default_str();
  add_common_flags(pt, pa->common, false);
  pt->callback([pa] { run_patterns(*pa); });

  auto r = std::make_shared<UseArgs>();
  CLI::App* rel = app.add_subcommand("relight", "Relight a measured transport (CSR or H-matrix) with a projector pattern");
  rel->add_option("transport", r->transport, "T.h5")->required();
  rel->add_option("--pattern", r->pattern, "Pattern image (projector size; gray or colour, averaged)")->required();
  rel->add_option("--projector-view", r->projector_view, "Projector showing the pattern (the others stay black)")
      ->capture_default_str();
  rel->add_option("--camera-view", r->camera_view, "Camera whose image is written")->capture_default_str();
  rel->add_option("--exposure", r->exposure, "Radiance scale")->check(positive_finite())->capture_default_str();
  rel->add_option("-o,--output", r->output, "Output image (.png sRGB, .pfm/.exr linear)")->required();
  add_common_flags(rel, r->common, false);
  rel->callback([r] {
    check_writable_output(r->output, {r->transport, r->pattern});
    const TransportFile t = read_transport(h5::File::open(r->transport));
    check_view(r->projector_view, t.projector_views, "--projector-view");
    check_view(r->camera_view, t.camera_views, "--camera-view");
    const Eigen::VectorXd y = t.relight_view(read_plane(r->pattern, t.projector_width, t.projector_height, "--pattern"),
                                             r->projector_view, r->camera_view);
    write_picture(r->output, light_image(y, t.camera_width, t.camera_height, t.channels, r->exposure));
    report_light_image(r->common, r->output, y);
  });

  auto u = std::make_shared<UseArgs>();
  CLI::App* du = app.add_subcommand("dual", "The dual image of a transport: seen from the projector, lit from the camera");
  du->add_option("transport", u->transport, "T.h5")->required();
  du->add_option("--light", u->light,
                 "Light image on the camera's grid, colour for an RGB transport (default: uniform white, a point light at "
                 "the camera)");
  du->add_option("--camera-view", u->camera_view, "Camera that emits the light (in the dual configuration)")
      ->capture_default_str();
  du->add_option("--projector-view", u->projector_view, "Projector whose (dual) image is written")->capture_default_str();
  du->add_option("--exposure", u->exposure, "Scale after normalizing the brightest pixel to 1")->check(positive_finite())->capture_default_str();
  du->add_option("-o,--output", u->output, "Output image")->required();
  add_common_flags(du, u->common, false);
  du->callback([u] {
    check_writable_output(u->output, {u->transport, u->light});
    const TransportFile t = read_transport(h5::File::open(u->transport));
    check_view(u->projector_view, t.projector_views, "--projector-view");
    check_view(u->camera_view, t.camera_views, "--camera-view");
    const Eigen::VectorXd light = u->light.empty() ? Eigen::VectorXd::Ones(t.camera_pixels())
                                                   : read_planes(u->light, t.camera_width, t.camera_height, t.channels,
                                                                 "--light");
    const Eigen::VectorXd d = t.dual_view(light, u->camera_view, u->projector_view);
    // Reciprocity fixes the dual image up to one scale (pixel etendue): normalize its brightest pixel.
    write_picture(u->output, light_image(d, t.projector_width, t.projector_height, t.channels,
                                         u->exposure / std::max(1e-12, d.maxCoeff())));
    report_light_image(u->common, u->output, d);
  });
}

}  // namespace aptk::cli
