#include "aptk/acquisition/acquire_transport.h"

#include <algorithm>
#include <cmath>

#include "aptk/acquisition/folder_device.h"
#include "aptk/algorithms/factorization.h"
#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::VectorXd;

std::string DeviceSpec::text() const {
  switch (kind) {
    case DeviceKind::Simulated: return "sim:" + where;
    case DeviceKind::Folder: return "dir:" + where;
    case DeviceKind::Command: return "cmd:" + where;
  }
  return where;
}

DeviceSpec parse_device_spec(std::string_view text) {
  const auto colon = text.find(':');
  const std::string_view kind = text.substr(0, colon);
  DeviceSpec d;
  d.where = colon == std::string_view::npos ? "" : std::string(text.substr(colon + 1));
  if (kind == "sim") d.kind = DeviceKind::Simulated;
  else if (kind == "dir") d.kind = DeviceKind::Folder;
  else if (kind == "cmd") d.kind = DeviceKind::Command;
  if ((kind != "sim" && kind != "dir" && kind != "cmd") || d.where.empty())
    throw InputError(concat("AcquisitionOptions::device = '", text, "': must be sim:FILE.h5, dir:FOLDER or cmd:PROGRAM"));
  return d;
}

std::string_view to_string(PlannerKind k) noexcept {
  switch (k) {
    case PlannerKind::Adaptive: return "adaptive";
    case PlannerKind::BruteForce: return "brute";
    case PlannerKind::FixedBlocks: return "fixed";
    case PlannerKind::Symmetric: return "symmetric";
  }
  return "?";
}

const std::vector<std::string>& planner_kind_names() {
  static const std::vector<std::string> names{"adaptive", "brute", "fixed", "symmetric"};
  return names;
}

PlannerKind parse_planner_kind(std::string_view s) {
  for (PlannerKind k : {PlannerKind::Adaptive, PlannerKind::BruteForce, PlannerKind::FixedBlocks, PlannerKind::Symmetric})
    if (to_string(k) == s) return k;
  throw InputError(concat("AcquisitionOptions::planner = '", s, "': must be adaptive, brute, fixed or symmetric"));
}

double exposure_below_saturation(const LinearOperator& T, const CameraDescription& camera, double fill) {
  const double peak = T.times(VectorXd::Ones(T.cols())).maxCoeff();
  const double limit = fill * (camera.max_dn() - camera.black_level) / (camera.gain * camera.sensitivity);
  return peak * camera.exposure > limit && peak > 0 ? limit / peak : camera.exposure;
}

AcquisitionOptions::AcquisitionOptions() {
  camera.bit_depth = 16;
  camera.sensitivity = 20000;
}

void AcquisitionOptions::validate() const {
  parse_device_spec(device);
  if (block < 1) throw InputError(concat("AcquisitionOptions::block = ", block, ": must be >= 1"));
  if (batch < 1) throw InputError(concat("AcquisitionOptions::batch = ", batch, ": must be >= 1"));
  if (!(timeout_seconds > 0) || !std::isfinite(timeout_seconds))
    throw InputError(concat("AcquisitionOptions::timeout_seconds = ", timeout_seconds, ": must be a finite number > 0"));
  if (resume && journal.empty())
    throw InputError("AcquisitionOptions::resume needs AcquisitionOptions::journal (the folder of the interrupted run)");
  sensor.validate();
  metering.validate();
  per_level_exposure.validate();
  dual.validate();
  symmetric.validate();
}

OptionValues AcquisitionOptions::describe() const {
  OptionValues v{{"device", device},
                 {"planner", std::string(to_string(planner))},
                 {"camera_bit_depth", std::to_string(camera.bit_depth)},
                 {"camera_sensitivity", concat(camera.sensitivity)},
                 {"camera_exposure", concat(camera.exposure)},
                 {"auto_exposure", auto_exposure ? "true" : "false"},
                 {"hdr", hdr ? concat("fill ", per_level_exposure.fill, ", up to ", per_level_exposure.max_scale, "x")
                             : std::string("off")},
                 {"camera_gain", concat(camera.gain)},
                 {"camera_black_level", concat(camera.black_level)},
                 {"projector_black_level", concat(projector.black_level)},
                 {"read_noise", concat(sensor.read_noise)},
                 {"seed", std::to_string(sensor.seed)}};
  if (planner == PlannerKind::Adaptive) {
    v.push_back({"noise_floor", concat(dual.noise_floor)});
    v.push_back({"refine", concat(dual.refine)});
    v.push_back({"max_coarse_block", concat(dual.max_coarse_block)});
    v.push_back({"refit", dual.refit ? concat("spread ", dual.refit_spread) : std::string("off")});
  } else if (planner == PlannerKind::Symmetric) {
    v.push_back({"eps", concat(symmetric.eps)});
    v.push_back({"noise_sigmas", concat(symmetric.noise_sigmas)});
    v.push_back({"max_rank", std::to_string(symmetric.max_rank)});
    v.push_back({"max_level", std::to_string(symmetric.max_level)});
  } else {
    v.push_back({"batch", std::to_string(batch)});
    if (planner == PlannerKind::FixedBlocks) v.push_back({"block", std::to_string(block)});
  }
  return v;
}

namespace {

/// The radiometry the frames depend on, for the journal's run key (a metered exposure is in
/// the journal's metering.txt, and every frame carries its own).
std::string radiometry_key(const AcquisitionOptions& o, const CameraDescription& camera) {
  return concat(" camera ", camera.bit_depth, "/", camera.sensitivity, "/",
                o.auto_exposure ? std::string("auto") : concat(camera.exposure), " black ", o.projector.black_level,
                // Only for colour, so that journals from before channels still resume.
                camera.channels > 1 ? concat(" channels ", camera.channels) : "");
}

struct Rig {
  std::unique_ptr<Device> owned;
  Device* device = nullptr;
  std::optional<TransportFile> truth;  // sim:
  std::string run_id;                  // names the rig in the journal's key
  ProjectorDescription projector;
  CameraDescription camera;
};

Rig open_rig(const AcquisitionOptions& o, const DeviceSpec& spec, bool symmetric) {
  Rig rig;
  rig.projector = o.projector;
  rig.camera = o.camera;
  if (spec.kind == DeviceKind::Simulated) {
    rig.truth = read_simulation_source(spec.where);
    const TransportFile& t = *rig.truth;
    if (symmetric && !t.coaxial)
      throw InputError(concat("device 'sim:", spec.where, "': the ", to_string(t.format),
                              " transport there is not coaxial (its /transport attribute coaxial is not 1); symmetric "
                              "photography needs a coaxial rig, each camera sharing its projector's rays"));
    rig.projector.width = t.projector_width;
    rig.projector.height = t.projector_height;
    rig.projector.views = t.projector_views;
    rig.camera.width = t.camera_width;
    rig.camera.height = t.camera_height;
    rig.camera.views = t.camera_views;
    rig.camera.channels = t.channels;
    if (symmetric && o.limit_exposure && !o.auto_exposure)
      rig.camera.exposure = exposure_below_saturation(*t.T, rig.camera);
    rig.owned = std::make_unique<SimulatedRig>(t.T, rig.projector, rig.camera, o.sensor, t.coaxial);
    rig.device = rig.owned.get();
    rig.run_id = "scene " + file_xxh64(spec.where);
    return rig;
  }
  if (symmetric) {
    rig.camera.width = rig.projector.width;
    rig.camera.height = rig.projector.height;
    rig.camera.views = rig.projector.views;
  }
  std::string folder = spec.where;
  if (spec.kind == DeviceKind::Command) {
    if (o.exchange.empty())
      throw InputError(concat("AcquisitionOptions::exchange is empty: device '", spec.text(),
                              "' needs a folder for its pattern and frame files"));
    folder = o.exchange;
  }
  // The exchange folder of a command is where files pass, not what the frames depend on: a run
  // resumed with another output (so another default exchange folder) is the same run.
  rig.run_id = spec.kind == DeviceKind::Folder ? "folder " + spec.where : "command " + spec.where;
  auto device = std::make_unique<FolderDevice>(folder, rig.projector, rig.camera, o.timeout_seconds,
                                               spec.kind == DeviceKind::Command ? spec.where : "", symmetric);
  // While the rig works, the caller may cancel (Ctrl-C in the CLI, KeyboardInterrupt in Python).
  if (o.progress)
    device->set_keep_going([progress = o.progress] {
      ProgressEvent e;
      e.stage = "waiting for the rig";
      return progress(e);
    });
  rig.owned = std::move(device);
  rig.device = rig.owned.get();
  return rig;
}

std::unique_ptr<SparsePlanner> sparse_planner(const AcquisitionOptions& o, const Rig& rig) {
  switch (o.planner) {
    case PlannerKind::Adaptive: return std::make_unique<DualPhotographyPlanner>(rig.projector, rig.camera.values(), o.dual);
    case PlannerKind::BruteForce: return std::make_unique<BruteForcePlanner>(rig.projector, rig.camera.values(), o.batch);
    case PlannerKind::FixedBlocks:
      return std::make_unique<FixedBlockPlanner>(rig.projector, rig.camera.values(), o.block, o.batch);
    case PlannerKind::Symmetric: break;
  }
  APTK_CHECK(false, "not a sparse planner");
  return nullptr;
}

std::optional<Journal> open_journal(const AcquisitionOptions& o, const std::string& run) {
  if (o.journal.empty()) return std::nullopt;
  return Journal(o.journal, o.resume, run);
}

/// The capture run on an open rig.
AcquisitionResult run(const AcquisitionOptions& o, Rig& rig);

/// Auto-exposure before planning, or the exposure a resumed journal metered; returns the
/// frames the metering took (the device numbers the planner's after them).
std::uint64_t set_exposure(const AcquisitionOptions& o, Rig& rig, const Journal* journal, AcquisitionResult& r) {
  if (!o.auto_exposure) return 0;
  // A resumed run continues at its journal's metering (a fresh run meters anew and records it).
  if (journal && o.resume)
    if (const auto recorded = journal->metering()) {
      AutoExposure a;
      a.exposure = recorded->exposure;
      a.fill = recorded->fill;
      if (!rig.device->set_exposure(a.exposure)) a.note = "the device's exposure is fixed; it was not metered";
      else a.settled = true;
      r.auto_exposure = a;
      r.exposure = rig.device->camera().exposure;
      rig.camera.exposure = r.exposure;
      return recorded->frames;
    }
  if (o.progress) {
    ProgressEvent e;
    e.stage = "auto-exposure";
    if (!o.progress(e)) throw Cancelled("acquisition cancelled while metering the exposure; nothing was captured");
  }
  const AutoExposure a = meter_exposure(*rig.device, o.metering);
  r.auto_exposure = a;
  r.exposure = rig.device->camera().exposure;
  rig.camera.exposure = r.exposure;
  if (!a.note.empty() && !a.settled) r.warnings.push_back("auto-exposure: " + a.note);
  if (journal && a.frames > 0) journal->record_metering({r.exposure, a.fill, a.frames});
  return a.frames;
}

}  // namespace

AcquisitionResult acquire_transport(const AcquisitionOptions& o) {
  o.validate();
  const DeviceSpec spec = parse_device_spec(o.device);
  Rig rig = open_rig(o, spec, o.planner == PlannerKind::Symmetric);
  AcquisitionResult r = run(o, rig);
  if (rig.truth) r.inputs.push_back(spec.where);
  return r;
}

OpenedDevice open_device(const AcquisitionOptions& o) {
  o.validate();
  const DeviceSpec spec = parse_device_spec(o.device);
  Rig rig = open_rig(o, spec, false);
  OpenedDevice d;
  d.device = std::move(rig.owned);
  d.run_id = rig.run_id;
  if (rig.truth) d.inputs.push_back(spec.where);
  return d;
}

AcquisitionResult acquire_transport(const AcquisitionOptions& options, Device& device, const std::string& run_id) {
  AcquisitionOptions o = options;
  o.device = "sim:-";  // a valid spec for validate(); the device itself is the caller's
  o.validate();
  if (o.planner == PlannerKind::Symmetric && !device.coaxial())
    throw InputError("symmetric photography needs a coaxial rig (each camera sharing its projector's rays); this device "
                     "is not coaxial");
  Rig rig;
  rig.device = &device;
  rig.projector = device.projector();
  rig.camera = device.camera();
  rig.run_id = run_id;
  return run(o, rig);
}

namespace {

AcquisitionResult run(const AcquisitionOptions& o, Rig& rig) {
  ThreadScope threads(o.threads);
  Stopwatch clock;
  const bool symmetric = o.planner == PlannerKind::Symmetric;
  AcquisitionResult r;
  r.exposure = rig.camera.exposure;
  const std::string radiometry = radiometry_key(o, rig.camera);
  if (symmetric) {
    SymmetricPhotographyPlanner planner(*rig.device, o.symmetric);
    const SymmetricPhotographyOptions& s = o.symmetric;
    // What the frames depend on: a resumed journal must come from the same run.
    const std::optional<Journal> journal = open_journal(
        o, concat("symmetric device ", rig.run_id, " views ", rig.projector.views, radiometry, " eps ", s.eps, " sigmas ",
                  s.noise_sigmas, " max level ", s.max_level, " crosstalk ", s.crosstalk, " flood ", s.flood_share,
                  " rank ", s.max_rank, " gains ", o.sensor.view_gain_mismatch, "/", o.sensor.pixel_gain_mismatch,
                  " seed ", o.sensor.seed,
                  // Refined leaves change what is subtracted, so the frames; journals from before
                  // them resume with refine_leaves off.
                  s.refine_leaves ? " refined leaves" : "",
                  s.black_frames != 2 ? concat(" black frames ", s.black_frames) : "",
                  // Only where it changes the frames, so that journals from before it still resume.
                  o.hdr ? concat(" hdr ", o.per_level_exposure.fill, "/", o.per_level_exposure.max_scale) : ""));
    const std::uint64_t metered = set_exposure(o, rig, journal ? &*journal : nullptr, r);
    r.report = acquire(planner, *rig.device, journal ? &*journal : nullptr, o.progress, metered,
                       o.hdr ? &o.per_level_exposure : nullptr);
    r.transport = TransportFile::hmatrix(planner.hmatrix());
    r.transport.coaxial = true;
    r.planner = planner.name();
    r.stats = planner.stats();
    r.symmetric = planner.symmetric_stats();
  } else {
    const std::unique_ptr<SparsePlanner> planner = sparse_planner(o, rig);
    const std::optional<Journal> journal = open_journal(
        o, concat("device ", rig.run_id, " planner ", to_string(o.planner), " block ", o.block, radiometry, " tau ",
                  o.dual.noise_floor, "/", o.dual.refine,
                  // Only where it changes the frames, so that journals from before it still resume.
                  o.dual.max_coarse_block != DualPhotographyOptions{}.max_coarse_block
                      ? concat(" coarse ", o.dual.max_coarse_block)
                      : "",
                  // Only the adaptive planner predicts frames for per-level HDR.
                  o.hdr && o.planner == PlannerKind::Adaptive
                      ? concat(" hdr ", o.per_level_exposure.fill, "/", o.per_level_exposure.max_scale)
                      : ""));
    const std::uint64_t metered = set_exposure(o, rig, journal ? &*journal : nullptr, r);
    r.report = acquire(*planner, *rig.device, journal ? &*journal : nullptr, o.progress, metered,
                       o.hdr ? &o.per_level_exposure : nullptr);
    r.transport = TransportFile::csr(planner->transport());
    r.planner = planner->name();
    r.stats = planner->stats();
    if (!r.stats.refit_note.empty()) r.warnings.push_back("dual photography's refit: " + r.stats.refit_note);
  }
  TransportFile& t = r.transport;
  t.projector_width = rig.projector.width;
  t.projector_height = rig.projector.height;
  t.projector_views = rig.projector.views;
  t.camera_width = rig.camera.width;
  t.camera_height = rig.camera.height;
  t.camera_views = rig.camera.views;
  t.channels = rig.camera.channels;
  r.frames_captured_by_device = rig.device->frames_captured();
  if (rig.truth) r.truth = compare_transports(*t.T, *rig.truth->T);
  {
    // How much of the sensor the floodlit scene used, from the measured transport (every camera view).
    Eigen::MatrixXd flood;
    t.T->apply(Eigen::VectorXd::Ones(t.T->cols()), flood);
    const CameraDescription& cam = rig.camera;
    const double peak = flood.size() ? flood.maxCoeff() : 0.0;
    r.signal_fill = peak * cam.gain * cam.sensitivity * r.exposure / std::max(1e-300, cam.max_dn() - cam.black_level);
    if (r.signal_fill < kLowSignalFill)
      r.warnings.push_back(concat("the floodlit scene's brightest pixel fills only ", 100 * r.signal_fill,
                            "% of the camera's range, so noise limits the transport; an exposure of ",
                            r.signal_fill > 0 ? r.exposure * 0.8 / r.signal_fill : 0.0, " s (now ", r.exposure,
                            " s) would fill 80%"));
  }
  if (symmetric && o.symmetric.symmetry_tolerance > 0 &&
      std::all_of(r.symmetric.symmetry_mismatch.begin(), r.symmetric.symmetry_mismatch.end(),
                  [](double m) { return m < 0; }))
    r.warnings.push_back(concat("the symmetry check was skipped: no block between the ",
                                rig.projector.views > 1 ? "views" : "quadrants",
                                " stands 100 noise deviations above the noise, so a rig that is not symmetric would "
                                "go unnoticed (symmetry_mismatch is -1 at every level)"));

  Summary& s = r.summary;
  s.method = r.planner;
  s.status = Status::Success;
  s.iterations = r.stats.level;
  s.total_seconds = clock.seconds();
  s.threads_requested = o.threads;
  s.threads_used = ThreadScope::current();
  s.options = o.describe();
  if (r.exposure != o.camera.exposure) s.set_used("camera_exposure", concat(r.exposure));
  s.message = concat(r.stats.patterns, " patterns for ", rig.projector.pixels(), " projector pixels (", r.report.captured,
                     " captured, ", r.report.replayed, " replayed from the journal), ", r.stats.level, " levels");
  if (r.report.lengthened + r.report.recaptured > 0)
    s.message += concat("; per-level HDR: ", r.report.lengthened, " frames exposed longer (up to ",
                        r.report.longest_relative_exposure, "x), ", r.report.recaptured,
                        " captured again at the base exposure after saturating");
  return r;
}

}  // namespace

void save_transport(const std::string& path, const TransportFile& t, const Provenance& provenance,
                    const std::function<void(h5::File&)>& more) {
  h5::write_atomically(path, [&](h5::File& f) {
    write_transport(f, t);
    if (more) more(f);
    write_provenance(f, "/", provenance);
  });
}

void save_acquisition(const std::string& path, const AcquisitionResult& r, const Provenance& provenance) {
  auto ints = [](const std::vector<std::size_t>& v) { return std::vector<std::int64_t>(v.begin(), v.end()); };
  save_transport(path, r.transport, provenance, [&](h5::File& f) {
    const PlannerStats& s = r.stats;
    f.set_attribute("/", "planner", r.planner);
    f.set_attribute("/", "patterns", std::int64_t(s.patterns));
    f.set_attribute("/", "levels", std::int64_t(s.level));
    f.set_attribute("/", "pruned_energy", s.pruned_energy);
    f.set_attribute("/", "patterns_per_level", ints(s.patterns_per_level));
    f.set_attribute("/", "blocks_per_level", ints(s.blocks_per_level));
    f.set_attribute("/", "max_blocks_in_parallel", std::int64_t(s.max_blocks_in_parallel));
    f.set_attribute("/", "recorded_energy", s.recorded_energy);
    if (r.planner == "dual-photography") {
      f.set_attribute("/", "refitted_values", std::int64_t(s.refitted_rows));
      f.set_attribute("/", "unrefitted_values", std::int64_t(s.unrefitted_rows));
    }
    f.set_attribute("/", "exposure", r.exposure);
    f.set_attribute("/", "signal_fill", r.signal_fill);
    if (const auto& a = r.auto_exposure) {
      f.set_attribute("/", "auto_exposure_fill", a->fill);
      f.set_attribute("/", "auto_exposure_frames", std::int64_t(a->frames));
      f.set_attribute("/", "auto_exposure_note", a->note);
    }
    if (r.transport.format == TransportFormat::HMatrix) {
      const SymmetricPhotographyStats& y = r.symmetric;
      f.set_attribute("/", "accepted_per_level", ints(y.accepted_per_level));
      f.set_attribute("/", "quiet_per_level", ints(y.quiet_per_level));
      f.set_attribute("/", "concentrated_per_level", ints(y.concentrated_per_level));
      f.set_attribute("/", "dense_per_level", ints(y.dense_per_level));
      f.set_attribute("/", "refined_per_level", ints(y.refined_per_level));
      f.set_attribute("/", "low_rank_per_level", ints(y.low_rank_per_level));
      f.set_attribute("/", "nodes_in_parallel", ints(y.nodes_in_parallel));
      f.set_attribute("/", "symmetry_mismatch", y.symmetry_mismatch);
      f.set_attribute("/", "longest_exposure_per_level", y.longest_exposure);
      f.set_attribute("/", "frames_lengthened", std::int64_t(r.report.lengthened));
      f.set_attribute("/", "frames_recaptured", std::int64_t(r.report.recaptured));
    }
    if (r.truth) {
      f.set_attribute("/", "primal_error_vs_truth", r.truth->primal);
      f.set_attribute("/", "dual_error_vs_truth", r.truth->dual);
      f.set_attribute("/", "relight_error_vs_truth", r.truth->relighting);
      f.set_attribute("/", "frobenius_error_vs_truth", r.truth->frobenius);
    }
    write_summary(f, "/transport", r.summary);  // the root's method and eps are the H-matrix's
  });
}

}  // namespace aptk::acquisition
