// Acquisition from Python: the planners of aptk acquire driven through a device spec
// (sim:, dir:, cmd:) or through a Python object that projects patterns and returns frames,
// so a lab's own capture script needs no folder protocol. The journal makes every frame
// durable; a resumed run replays it.
#include "aptk/acquisition/acquire_transport.h"
#include "aptk/core/error.h"
#include "common.h"

namespace aptk::python {

using namespace aptk::acquisition;
using detail::concat;

namespace {

/// A Device whose capture() is a Python object's: `capture(patterns)` with a list of arrays
/// in [0, 1] (h x w, or views x h x w) returns as many frames of digital numbers (the same
/// shapes, or flat). Called with the GIL held; a KeyboardInterrupt there cancels the run.
class PythonDevice final : public Device {
 public:
  PythonDevice(py::object rig, ProjectorDescription projector, CameraDescription camera, bool coaxial)
      : rig_(std::move(rig)), projector_(projector), camera_(camera), coaxial_(coaxial) {
    projector_.validate();
    camera_.validate();
    if (!py::hasattr(rig_, "capture")) throw InputError("device: a Python device needs a capture(patterns) method");
  }
  const ProjectorDescription& projector() const override { return projector_; }
  const CameraDescription& camera() const override { return camera_; }
  std::uint64_t frames_captured() const override { return next_; }
  bool coaxial() const override { return coaxial_; }
  /// A resumed run replayed `frames` journaled frames: the object's resume_after(frames), if it
  /// has one, lets the rig's own numbering continue after them.
  void resume_after(std::uint64_t frames) override {
    next_ = frames;
    py::gil_scoped_acquire gil;
    if (py::hasattr(rig_, "resume_after")) rig_.attr("resume_after")(frames);
  }

  /// The object's set_exposure(seconds), if it has one, takes auto-exposure's requests.
  bool set_exposure(double seconds) override {
    py::gil_scoped_acquire gil;
    if (!py::hasattr(rig_, "set_exposure")) return false;
    rig_.attr("set_exposure")(seconds);
    camera_.exposure = seconds;
    return true;
  }

  std::vector<Frame> capture(const std::vector<Pattern>& patterns) override {
    py::gil_scoped_acquire gil;
    py::list batch;
    const int v = projector_.views, h = projector_.height, w = projector_.width;
    const std::vector<py::ssize_t> shape = v == 1 ? std::vector<py::ssize_t>{h, w} : std::vector<py::ssize_t>{v, h, w};
    for (const Pattern& p : patterns) batch.append(py::array_t<double>(shape, p.data()));
    py::object result;
    try {
      result = rig_.attr("capture")(batch);
    } catch (py::error_already_set& e) {
      if (e.matches(PyExc_KeyboardInterrupt)) throw Cancelled("interrupted during a capture; the journal keeps what was captured");
      throw DeviceError(concat("the Python device's capture() raised ", e.what()));
    }
    const py::list frames = py::list(result);
    if (frames.size() != patterns.size())
      throw DeviceError(concat("the Python device returned ", frames.size(), " frames for ", patterns.size(), " patterns"));
    std::vector<Frame> out;
    for (const py::handle f : frames) {
      const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(f);
      if (!a || Eigen::Index(a.size()) != camera_.values())
        throw DeviceError(concat("the Python device's frame ", next_, " has ", a ? a.size() : 0, " values, the camera ",
                                 camera_.values(), camera_.channels > 1 ? " (views x h x w x channels)" : ""));
      Frame fr;
      // numpy's colour images interleave the channels; frames hold one plane per channel.
      fr.dn = planes_from_interleaved(a.data(), camera_.pixels(), camera_.channels);
      fr.sequence = next_++;
      fr.exposure = camera_.exposure;
      out.push_back(std::move(fr));
    }
    return out;
  }

 private:
  py::object rig_;
  ProjectorDescription projector_;
  CameraDescription camera_;
  bool coaxial_;
  std::uint64_t next_ = 0;
};

py::dict stats_dict(const AcquisitionResult& r) {
  py::dict d;
  d["planner"] = r.planner;
  d["patterns"] = r.stats.patterns;
  d["levels"] = r.stats.level;
  d["patterns_per_level"] = r.stats.patterns_per_level;
  d["captured"] = r.report.captured;
  d["replayed"] = r.report.replayed;
  d["frames_captured_by_device"] = r.frames_captured_by_device;
  d["exposure"] = r.exposure;
  d["signal_fill"] = r.signal_fill;
  d["frames_lengthened"] = r.report.lengthened;
  d["frames_recaptured"] = r.report.recaptured;
  if (r.planner == "dual-photography") {
    d["refitted_values"] = r.stats.refitted_rows;
    d["unrefitted_values"] = r.stats.unrefitted_rows;
  }
  if (!r.symmetric.longest_exposure.empty()) d["longest_exposure_per_level"] = r.symmetric.longest_exposure;
  d["warnings"] = r.warnings;
  if (const auto& a = r.auto_exposure) {
    py::dict m;
    m["exposure"] = a->exposure;
    m["fill"] = a->fill;
    m["settled"] = a->settled;
    m["meterings"] = a->meterings;
    m["frames"] = a->frames;
    m["note"] = a->note;
    m["history"] = a->history;
    d["auto_exposure"] = m;
  }
  if (r.truth) {
    d["primal_error_vs_truth"] = r.truth->primal;
    d["dual_error_vs_truth"] = r.truth->dual;
    d["relight_error_vs_truth"] = r.truth->relighting;
    d["frobenius_error_vs_truth"] = r.truth->frobenius;
  }
  return d;
}

}  // namespace

void bind_acquisition(py::module_& m) {
  py::class_<AcquisitionResult>(m, "Acquisition", "A measured transport with the run's statistics.")
      .def_readonly("transport", &AcquisitionResult::transport)
      .def_property_readonly("stats", &stats_dict)
      .def_property_readonly("summary", [](const AcquisitionResult& r) { return summary_dict(r.summary); })
      .def("save", [](const AcquisitionResult& r, const std::string& path) {
        save_acquisition(path, r, make_provenance("aptk python", r.inputs));
      }, py::arg("path"), "Writes the transport file aptk acquire writes (atomically).");

  m.def(
      "acquire",
      [](py::object device, std::string planner, py::object progress, std::string journal, bool resume, bool coaxial,
         const py::kwargs& kw) {
        AcquisitionOptions o;
        o.planner = parse_planner_kind(planner);
        o.journal = journal;
        o.resume = resume;
        std::pair<int, int> projector{0, 0}, camera{0, 0};
        int views = 1;
        Options("acquire")
            .field("projector_size", projector).field("camera_size", camera).field("views", views)
            .field("camera_channels", o.camera.channels)
            .field("camera_bit_depth", o.camera.bit_depth).field("camera_black_level", o.camera.black_level)
            .field("camera_gain", o.camera.gain).field("camera_sensitivity", o.camera.sensitivity)
            .field("camera_exposure", o.camera.exposure).field("auto_exposure", o.auto_exposure)
            .field("target_fill", o.metering.target_fill).field("hdr", o.hdr)
            .field("hdr_max", o.per_level_exposure.max_scale).field("hdr_fill", o.per_level_exposure.fill)
            .field("projector_black_level", o.projector.black_level)
            .field("projector_gamma", o.projector.gamma).field("read_noise", o.sensor.read_noise)
            .field("seed", o.sensor.seed).field("timeout_seconds", o.timeout_seconds).field("exchange", o.exchange)
            .field("block", o.block).field("batch", o.batch).field("noise_floor", o.dual.noise_floor)
            .field("refine", o.dual.refine).field("max_coarse_block", o.dual.max_coarse_block)
            .field("refit", o.dual.refit).field("refit_spread", o.dual.refit_spread).field("eps", o.symmetric.eps).field("noise_sigmas", o.symmetric.noise_sigmas)
            .field("max_rank", o.symmetric.max_rank).field("max_level", o.symmetric.max_level)
            .field("symmetry_tolerance", o.symmetric.symmetry_tolerance).field("flood_share", o.symmetric.flood_share)
            .field("crosstalk", o.symmetric.crosstalk).field("refine_leaves", o.symmetric.refine_leaves)
            .field("black_frames", o.symmetric.black_frames)
            .field("threads", o.threads)
            .apply(kw);
        auto set_sizes = [&] {
          if (projector.first > 0) std::tie(o.projector.width, o.projector.height) = projector;
          if (camera.first > 0) std::tie(o.camera.width, o.camera.height) = camera;
          o.projector.views = o.camera.views = views;
        };
        LongCall call(std::move(progress));
        if (py::isinstance<py::str>(device)) {
          o.device = device.cast<std::string>();
          set_sizes();
          return call.run([&](ProgressCallback cb) {
            o.progress = cb;
            return acquire_transport(o);
          });
        }
        // A Python device: its sizes are the rig's.
        if (projector.first <= 0 || camera.first <= 0)
          throw InputError("acquire: a Python device needs projector_size=(w, h) and camera_size=(w, h)");
        set_sizes();
        PythonDevice rig(device, o.projector, o.camera, coaxial);
        const std::string name = py::str(device.get_type().attr("__name__")).cast<std::string>();
        const std::string run_id = concat("python device ", name, " ", o.projector.width, "x", o.projector.height, " ",
                                          o.camera.width, "x", o.camera.height, " views ", views,
                                          o.camera.channels > 1 ? concat(" channels ", o.camera.channels) : "");
        return call.run([&](ProgressCallback cb) {
          o.progress = cb;
          return acquire_transport(o, rig, run_id);
        });
      },
      py::arg("device"), py::kw_only(), py::arg("planner") = "adaptive", py::arg("progress") = py::none(),
      py::arg("journal") = "", py::arg("resume") = false, py::arg("coaxial") = false,
      "Measures a transport with a planner (adaptive, brute, fixed, symmetric), as aptk acquire does.\n"
      "device: 'sim:FILE.h5', 'dir:FOLDER', 'cmd:PROGRAM', or a Python object with capture(patterns) -> frames\n"
      "(patterns: arrays in [0, 1]; frames: digital numbers, one per pattern); it then needs projector_size and\n"
      "camera_size (and views, coaxial for symmetric photography; camera_channels=3 for h x w x 3 colour frames).\n"
      "journal / resume: a folder keeping every\n"
      "frame, and continuing a run from it. Radiometry: camera_bit_depth (16), camera_black_level (64),\n"
      "camera_gain (1), camera_sensitivity (20000), camera_exposure (1: where auto-exposure starts),\n"
      "auto_exposure (True: metered through the device; a Python device takes requests with set_exposure(seconds)),\n"
      "target_fill (0.8), hdr (False: per-level HDR, symmetric and adaptive planners), hdr_max (64), hdr_fill (0.5),\n"
      "projector_black_level, projector_gamma;\n"
      "planners: noise_floor, refine, max_coarse_block, refit, refit_spread, block, batch, eps, noise_sigmas, max_rank, max_level, symmetry_tolerance,\n"
      "flood_share, crosstalk, refine_leaves, black_frames (symmetric photography, as aptk acquire symmetric's flags).");
}

}  // namespace aptk::python
