// aptk dataset symmetric and aptk acquire symmetric: coaxial rigs, dense
// data-sparse transports, and symmetric photography's H-matrix.
#include <filesystem>
#include <iostream>
#include <memory>

#include "aptk/acquisition.h"
#include "aptk/core.h"
#include "aptk/datasets/symmetric_scene.h"
#include "common.h"
#include "progress_bar.h"
#include "transport_common.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using namespace aptk::acquisition;

namespace {

struct SceneArgs {
  std::string kind = "corner", size = "64x64", output;
  datasets::SymmetricSceneOptions options;
  CommonFlags common;
};

void run_scene(SceneArgs& a) {
  check_writable_output(a.output);
  a.options.kind = datasets::parse_symmetric_scene(a.kind);
  std::tie(a.options.width, a.options.height) = parse_size(a.size, "--size");
  a.options.validate();
  AtomicOutput out(a.output);
  {
    h5::File f = h5::File::create(out.temporary_string());
    datasets::write_symmetric_scene(f, a.options);
    write_provenance(f, "/", make_provenance(command_line(), {}));
  }
  out.commit();
  std::cout << "wrote " << a.output << ": " << a.kind << " scene, " << a.options.views << " coaxial view"
            << (a.options.views > 1 ? "s" : "") << " of " << a.size << " pixels (the transport is rebuilt from "
            << "these parameters by --device sim:)\n";
}

struct AcquireArgs : RigFlags {
  std::string device, output, size;
  int views = 1;
  SymmetricPhotographyOptions planner;
  CommonFlags common;
};

void run_acquire(AcquireArgs& a) {
  check_writable_output(a.output);
  const DeviceSpec spec = parse_device(a.device);
  std::shared_ptr<const datasets::SymmetricScene> scene;
  std::unique_ptr<Device> device;
  std::string run_id;
  a.projector.views = a.camera.views = a.views;
  if (spec.kind == "sim") {
    const datasets::SymmetricSceneOptions so = datasets::read_symmetric_scene(h5::File::open(spec.where));
    scene = std::make_shared<const datasets::SymmetricScene>(so);
    a.projector.width = a.camera.width = so.width;
    a.projector.height = a.camera.height = so.height;
    a.projector.views = a.camera.views = so.views;
    // Every projector floodlit must stay below saturation: shorten the exposure if not.
    const double peak = scene->apply(VectorXd(VectorXd::Ones(scene->pixels()))).maxCoeff();
    const double limit = 0.8 * (a.camera.max_dn() - a.camera.black_level) / (a.camera.gain * a.camera.sensitivity);
    if (peak * a.camera.exposure > limit) a.camera.exposure = limit / peak;
    TransportOperator op{scene->pixels(), scene->pixels(), [scene](const VectorXd& x) -> VectorXd { return scene->apply(x); }};
    device = std::make_unique<SimulatedRig>(op, a.projector, a.camera, a.sensor, true);
    run_id = "scene " + file_xxh64(spec.where);
  } else {
    if (a.size.empty()) throw InputError("--device " + spec.kind + ": needs --size WxH (per view) and --views N");
    std::tie(a.projector.width, a.projector.height) = parse_size(a.size, "--size");
    a.camera.width = a.projector.width;
    a.camera.height = a.projector.height;
    device = exchange_device(spec, a, a.output, true, run_id);
  }
  SymmetricPhotographyPlanner planner(*device, a.planner);
  const std::optional<Journal> journal = open_journal(
      a, concat("symmetric device ", run_id, " views ", a.projector.views, a.key(), " eps ", a.planner.eps, " sigmas ", a.planner.noise_sigmas, " max level ",
                                 a.planner.max_level, " crosstalk ", a.planner.crosstalk, " flood ",
                                 a.planner.flood_share, " rank ", a.planner.max_rank, " gains ", a.sensor.view_gain_mismatch, "/",
                                 a.sensor.pixel_gain_mismatch, " seed ", a.sensor.seed));
  ProgressBar bar(a.common.quiet);
  Stopwatch clock;
  const AcquireReport report = acquire(planner, *device, journal ? &*journal : nullptr, bar.callback());
  bar.finish();
  const double seconds = clock.seconds();
  TransportFile t;
  t.H = std::make_shared<const HMatrix>(planner.hmatrix());
  t.projector_width = t.camera_width = a.projector.width;
  t.projector_height = t.camera_height = a.projector.height;
  t.projector_views = t.camera_views = a.projector.views;
  const PlannerStats& s = planner.stats();
  const SymmetricPhotographyStats& y = planner.symmetric_stats();
  const HMatrixStats hs = t.H->stats();
  const std::size_t brute = std::size_t(a.projector.pixels()) + 2;
  datasets::SymmetricScene::Errors err{-1, -1};
  if (scene) err = scene->compare([&](const MatrixXd& X) { return t.H->apply(X); });
  auto ints = [](const std::vector<std::size_t>& v) { return std::vector<std::int64_t>(v.begin(), v.end()); };
  nlohmann::json attributes = {{"planner", planner.name()}, {"patterns", std::int64_t(s.patterns)},
                               {"levels", std::int64_t(s.level)}, {"eps", a.planner.eps}};
  write_transport_file(a.output, t, scene ? std::vector<std::string>{spec.where} : std::vector<std::string>{}, attributes, &s);
  {
    h5::File f = h5::File::open(a.output, h5::File::Mode::ReadWrite);
    f.set_attribute("/", "accepted_per_level", ints(y.accepted_per_level));
    f.set_attribute("/", "zero_per_level", ints(y.zero_per_level));
    f.set_attribute("/", "dense_per_level", ints(y.dense_per_level));
    f.set_attribute("/", "low_rank_per_level", ints(y.low_rank_per_level));
    f.set_attribute("/", "nodes_in_parallel", ints(y.nodes_in_parallel));
    f.set_attribute("/", "symmetry_mismatch", y.symmetry_mismatch);
  }
  std::vector<std::string> pictures;
  if (!a.no_pictures) {
    const std::string blocks = sibling_path(a.output, "blocks.png"), primal = sibling_path(a.output, "primal.png"),
                      dual = sibling_path(a.output, "dual.png");
    write_picture(blocks, t.H->picture(800));
    const Index nv = a.projector.view_pixels();
    VectorXd flood = VectorXd::Zero(t.cols());
    flood.head(nv).setOnes();  // projector 0 floodlit, camera 0 seen
    write_picture(primal, enlarged(gray_image(t.relight(flood).head(nv), a.camera.width, a.camera.height, a.picture_exposure)));
    const VectorXd d = t.dual(flood).head(nv);
    write_picture(dual, enlarged(gray_image(d, a.projector.width, a.projector.height, 1.0 / std::max(1e-12, d.maxCoeff()))));
    pictures = {blocks, primal, dual};
  }
  nlohmann::json j = {{"output", a.output}, {"planner", planner.name()}, {"patterns", s.patterns},
                      {"brute_force_patterns", brute}, {"fraction_of_brute_force", double(s.patterns) / double(brute)},
                      {"pixels", a.projector.pixels()}, {"views", a.projector.views}, {"levels", s.level},
                      {"patterns_per_level", s.patterns_per_level}, {"nodes_in_parallel", y.nodes_in_parallel},
                      {"rank_histogram", hs.rank_histogram}, {"low_rank_blocks", hs.low_rank_blocks},
                      {"dense_blocks", hs.dense_blocks}, {"storage", hs.storage}, {"captured", report.captured},
                      {"replayed", report.replayed}, {"frames_captured_by_device", device->frames_captured()},
                      {"symmetry_mismatch", y.symmetry_mismatch}, {"exposure", a.camera.exposure}, {"seconds", seconds}, {"pictures", pictures}};
  if (scene) {
    j["relight_error_vs_truth"] = err.relighting;
    j["frobenius_error_vs_truth"] = err.frobenius;
  }
  if (a.common.json) {
    print_json(j);
    return;
  }
  std::cout << planner.name() << ": " << s.patterns << " patterns for " << a.projector.pixels() << " pixels ("
            << 100.0 * double(s.patterns) / double(brute) << "% of brute force; " << report.captured << " captured, "
            << report.replayed << " replayed), " << s.level << " levels, " << hs.low_rank_blocks << " low-rank and "
            << hs.dense_blocks << " dense blocks";
  if (scene) std::cout << "; error against the scene: relighting " << err.relighting << ", Frobenius " << err.frobenius;
  std::cout << "\nwrote " << a.output << "\n";
  for (const auto& p : pictures) std::cout << "wrote " << p << "\n";
}

}  // namespace

void add_symmetric_commands(CLI::App& app) {
  auto sc = std::make_shared<SceneArgs>();
  CLI::App* dataset = app.get_subcommand("dataset");
  CLI::App* s = dataset->add_subcommand("symmetric", "A coaxial scene with dense, data-sparse, symmetric transport (for sim:)");
  s->add_option("-o,--output", sc->output, "Output SCENE.h5 (/symmetric_scene)")->required();
  s->add_option("--kind", sc->kind, "corner (diffuse interreflection) or subsurface (dipole)")->capture_default_str();
  s->add_option("--size", sc->size, "Pixels per device, WIDTHxHEIGHT")->capture_default_str();
  s->add_option("--views", sc->options.views, "Coaxial projector-camera pairs (1..9, a 3 x 3 grid)")->capture_default_str();
  s->add_option("--view-spacing", sc->options.view_spacing, "Degrees between neighbouring views")->capture_default_str();
  s->add_option("--albedo", sc->options.albedo, "corner: mean diffuse albedo")->capture_default_str();
  s->add_option("--texture", sc->options.texture, "Texture contrast")->capture_default_str();
  s->add_option("--specular", sc->options.specular, "Albedo of the direct Phong lobe")->capture_default_str();
  s->add_option("--shininess", sc->options.shininess, "Phong exponent")->capture_default_str();
  s->add_option("--size-mm", sc->options.size_mm, "subsurface: slab width (mm)")->capture_default_str();
  add_common_flags(s, sc->common, false);
  s->callback([sc] { run_scene(*sc); });

  auto a = std::make_shared<AcquireArgs>();
  CLI::App* acq = app.get_subcommand("acquire");
  CLI::App* d = acq->add_subcommand("symmetric", "Symmetric photography: a coaxial rig's transport as an H-matrix");
  d->add_option("--device", a->device,
                "sim:SCENE.h5 (aptk dataset symmetric), dir:FOLDER or cmd:PROGRAM (coaxial views; see docs/devices.md)")
      ->required();
  d->add_option("-o,--output", a->output, "Output T.h5 (H-matrix transport)")->required();
  d->add_option("--eps", a->planner.eps, "Relative error a rank-1 block may make on its children's sums")->capture_default_str();
  d->add_option("--noise-sigmas", a->planner.noise_sigmas, "Noise allowance of the acceptance test")->capture_default_str();
  d->add_option("--symmetry-tolerance", a->planner.symmetry_tolerance,
                "Median mismatch of a block's two totals tolerated (0: no check)")->capture_default_str();
  d->add_option("--crosstalk", a->planner.crosstalk,
                "How far an unresolved coupling's subtracted rank-1 prediction is trusted (1: not at all)")
      ->capture_default_str();
  d->add_option("--flood-share", a->planner.flood_share,
                "Misfit also allowed relative to the flood light a block's pixels receive (0: own sums only)")
      ->capture_default_str();
  d->add_option("--max-rank", a->planner.max_rank, "1: rank-1 leaves (published); 2..4: the low-rank variant")
      ->capture_default_str();
  d->add_option("--max-level", a->planner.max_level, "Deepest level (-1: down to pixels)")->capture_default_str();
  d->add_option("--size", a->size, "Pixels per view WIDTHxHEIGHT (dir:, cmd:)");
  d->add_option("--views", a->views, "Coaxial pairs (dir:, cmd:)")->capture_default_str();
  add_rig_flags(d, *a);
  d->add_option("--view-gain-mismatch", a->sensor.view_gain_mismatch, "sim: camera/projector gain mismatch per view")
      ->capture_default_str();
  d->add_option("--pixel-gain-mismatch", a->sensor.pixel_gain_mismatch, "sim: gain ramp across each camera")
      ->capture_default_str();
  add_common_flags(d, a->common, false);
  d->footer("Writes T.h5, T-blocks.png (the acquired block structure), T-primal.png (projector 0 floodlit, seen by\n"
            "camera 0) and T-dual.png. Example: aptk dataset symmetric -o corner.h5 &&\n"
            "  aptk acquire symmetric --device sim:corner.h5 -o T.h5 && aptk relight T.h5 --pattern p.png -o relit.png");
  d->callback([a] { run_acquire(*a); });
}

}  // namespace aptk::cli
