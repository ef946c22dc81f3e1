// aptk dataset symmetric and aptk acquire symmetric: coaxial rigs, dense
// data-sparse transports, and symmetric photography's H-matrix.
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
  h5::write_atomically(a.output, [&](h5::File& f) {
    datasets::write_symmetric_scene(f, a.options);
    write_provenance(f, "/", provenance({}));
  });
  report(a.common, {{"output", a.output}, {"views", a.options.views}},
         concat("wrote ", a.output, ": ", a.kind, " scene, ", a.options.views, " coaxial view",
                a.options.views > 1 ? "s" : "", " of ", a.size,
                " pixels (the transport is rebuilt from these parameters by --device sim:)"));
}

struct AcquireArgs : RigFlags {
  std::string size;
  int views = 1;
  bool colour = false;
};

void run_acquire(AcquireArgs& a) {
  name_rig_flags();
  Outputs out(a.output, rig_inputs(a));
  AcquisitionOptions& o = a.options;
  o.planner = PlannerKind::Symmetric;
  if (parse_device_spec(o.device).kind != DeviceKind::Simulated) {
    if (a.size.empty()) throw InputError("--device " + o.device + ": needs --size WxH (per view) and --views N");
    std::tie(o.projector.width, o.projector.height) = parse_size(a.size, "--size");
    o.projector.views = a.views;
    o.camera.channels = a.colour ? 3 : 1;
  } else if (a.colour) {
    throw InputError("--colour: the simulated rig takes its channels from the transport of --device " + o.device +
                     " (a coaxial transport with 3 channels gives a colour rig)");
  }
  finish_rig_flags(a);
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();
  const AcquisitionResult r = acquire_transport(o);
  bar.finish();
  write_acquisition(a, r, out);
  report_acquisition(a, r, out.siblings());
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
  add_rig_flags(d, *a);
  d->add_option("--eps", a->options.symmetric.eps, "Relative error a rank-1 block may make on its children's sums")->capture_default_str();
  d->add_option("--noise-sigmas", a->options.symmetric.noise_sigmas, "Noise allowance of the acceptance test")->capture_default_str();
  d->add_option("--symmetry-tolerance", a->options.symmetric.symmetry_tolerance,
                "Mismatch of the two totals of the blocks between quadrants (or views) tolerated, as a share of their light (0: no check)")->capture_default_str();
  d->add_option("--crosstalk", a->options.symmetric.crosstalk,
                "How far an unresolved coupling's subtracted rank-1 prediction is trusted (1: not at all)")
      ->capture_default_str();
  d->add_option("--flood-share", a->options.symmetric.flood_share,
                "Misfit also allowed relative to the flood light a block's pixels receive (0: own sums only)")
      ->capture_default_str();
  d->add_option("--max-rank", a->options.symmetric.max_rank, "1: rank-1 leaves (published); 2..4: the low-rank variant")
      ->capture_default_str();
  d->add_flag("!--no-refine-leaves", a->options.symmetric.refine_leaves,
              "Accepted blocks keep their rank-1 model even where their children's own sums fit better (as published)");
  d->add_option("--black-frames", a->options.symmetric.black_frames,
                "Black frames averaged for the black level subtracted from every frame (2..64; 2 as published)")
      ->capture_default_str();
  d->add_option("--max-level", a->options.symmetric.max_level, "Deepest level (-1: down to pixels)")->capture_default_str();
  d->add_option("--size", a->size, "Pixels per view WIDTHxHEIGHT (dir:, cmd:)");
  d->add_option("--views", a->views, "Coaxial pairs (dir:, cmd:)")->capture_default_str();
  d->add_flag("--colour", a->colour, "An RGB camera (dir:, cmd:): one symmetric transport per channel, measured together "
                                     "(default: one channel, colour frames averaged)");
  d->add_option("--view-gain-mismatch", a->options.sensor.view_gain_mismatch, "sim: camera/projector gain mismatch per view")
      ->capture_default_str();
  d->add_option("--pixel-gain-mismatch", a->options.sensor.pixel_gain_mismatch, "sim: gain ramp across each camera")
      ->capture_default_str();
  d->footer("sim: takes a scene of aptk dataset symmetric or any stored transport whose /transport attribute coaxial\n"
            "is 1 (CSR, dense or H-matrix). Writes T.h5, T-blocks.png (the acquired block structure), T-primal.png\n"
            "(projector 0 floodlit, seen by camera 0) and T-dual.png. Example: aptk dataset symmetric -o corner.h5 &&\n"
            "  aptk acquire symmetric --device sim:corner.h5 -o T.h5 && aptk relight T.h5 --pattern p.png -o relit.png");
  d->callback([a] { run_acquire(*a); });
}

}  // namespace aptk::cli
