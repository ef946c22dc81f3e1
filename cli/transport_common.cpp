#include "transport_common.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "aptk/core.h"

namespace aptk::cli {

using detail::concat;
using namespace aptk::acquisition;

void add_rig_flags(CLI::App* d, RigFlags& a) {
  AcquisitionOptions& o = a.options;
  d->add_option("--device", o.device,
                "sim:FILE.h5 (the simulated rig over a stored transport or a scene), dir:FOLDER (a rig's capture "
                "software exchanging files) or cmd:PROGRAM (run per batch: PROGRAM PATTERNS_DIR FRAMES_DIR FIRST "
                "COUNT); see docs/devices.md")
      ->required();
  d->add_option("-o,--output", a.output, "Output T.h5")->required();
  d->add_option("--timeout", o.timeout_seconds, "Seconds to wait for each frame (dir:)")->capture_default_str();
  d->add_option("--exchange", o.exchange, "Folder of the pattern and frame files (cmd:; default OUTPUT.exchange)");
  d->add_option("--journal", o.journal, "Folder journaling every batch of frames (for --resume)");
  d->add_flag("--resume", o.resume, "Continue the run journaled in --journal");
  d->add_option("--black-dn", o.camera.black_level, "Camera black level (DN)")->capture_default_str();
  d->add_option("--gain", o.camera.gain, "Camera DN per photo-electron")->capture_default_str();
  d->add_option("--sensitivity", o.camera.sensitivity, "Photo-electrons per unit of light per second")->capture_default_str();
  d->add_option("--bit-depth", o.camera.bit_depth, "Camera bits")->capture_default_str();
  d->add_option("--exposure-time", o.camera.exposure,
                "Camera exposure (s): fixed, unless --auto-exposure meters from it (default: metered from 1 s)")
      ->each([&a](const std::string&) { a.exposure_given = true; });
  d->add_flag("--auto-exposure", a.auto_exposure, "Meter the exposure even with --exposure-time (starting from it)");
  d->add_flag("--no-auto-exposure", a.no_auto_exposure, "Keep the exposure as given (no metering frames)");
  d->add_option("--target-fill", o.metering.target_fill,
                "Auto-exposure: the floodlit scene's brightest pixel at this fraction of the camera's range")
      ->capture_default_str();
  d->add_flag("--hdr", o.hdr, "Per-level HDR: expose the frames that the planner predicts dim longer "
                            "(default: every frame at the metered exposure)");
  d->add_option("--hdr-max", o.per_level_exposure.max_scale, "Per-level HDR: the longest exposure, as a multiple of the base one")
      ->capture_default_str();
  d->add_option("--hdr-fill", o.per_level_exposure.fill,
                "Per-level HDR: a lengthened frame's brightest predicted pixel at about this fraction of the range")
      ->capture_default_str();
  d->add_option("--black-level", o.projector.black_level, "Projector black level (fraction of white)")->capture_default_str();
  d->add_option("--read-noise", o.sensor.read_noise, "sim: read noise (electrons)")->capture_default_str();
  d->add_option("--seed", o.sensor.seed, "sim: noise seed")->capture_default_str();
  d->add_option("--picture-exposure", a.picture_exposure, "Scale of the primal and dual pictures (1: each one's 99.5th percentile white)")->check(positive_finite())->capture_default_str();
  d->add_flag("--no-pictures", a.no_pictures, "Do not write PNG pictures");
  add_common_flags(d, a.common, false);
}

void name_rig_flags() {
  name_flags({{"AcquisitionOptions::device", "--device"}, {"AcquisitionOptions::planner", "--planner"},
              {"AcquisitionOptions::timeout_seconds", "--timeout"}, {"AcquisitionOptions::exchange", "--exchange"},
              {"AcquisitionOptions::journal", "--journal"}, {"AcquisitionOptions::resume", "--resume"},
              {"AcquisitionOptions::block", "--block"}, {"AcquisitionOptions::batch", "--batch"},
              {"CameraDescription::black_level", "--black-dn"}, {"CameraDescription::gain", "--gain"},
              {"CameraDescription::sensitivity", "--sensitivity"}, {"CameraDescription::bit_depth", "--bit-depth"},
              {"CameraDescription::exposure", "--exposure-time"}, {"ProjectorDescription::black_level", "--black-level"},
              {"AutoExposureOptions::target_fill", "--target-fill"},
              {"PerLevelExposure::max_scale", "--hdr-max"}, {"PerLevelExposure::fill", "--hdr-fill"},
              {"SensorModel::read_noise", "--read-noise"}, {"SensorModel::view_gain_mismatch", "--view-gain-mismatch"},
              {"SensorModel::pixel_gain_mismatch", "--pixel-gain-mismatch"},
              {"DualPhotographyOptions::noise_floor", "--noise-floor"}, {"DualPhotographyOptions::refine", "--refine"},
              {"DualPhotographyOptions::max_coarse_block", "--max-coarse-block"},
              {"DualPhotographyOptions::refit_spread", "--refit-spread"},
              {"SymmetricPhotographyOptions::eps", "--eps"}, {"SymmetricPhotographyOptions::noise_sigmas", "--noise-sigmas"},
              {"SymmetricPhotographyOptions::symmetry_tolerance", "--symmetry-tolerance"},
              {"SymmetricPhotographyOptions::crosstalk", "--crosstalk"},
              {"SymmetricPhotographyOptions::flood_share", "--flood-share"},
              {"SymmetricPhotographyOptions::max_rank", "--max-rank"},
              {"SymmetricPhotographyOptions::max_level", "--max-level"}});
}

void finish_rig_flags(RigFlags& a) {
  if (a.options.exchange.empty()) a.options.exchange = a.output + ".exchange";
  if (a.auto_exposure && a.no_auto_exposure) throw InputError("--auto-exposure and --no-auto-exposure: give one of them");
  a.options.auto_exposure = a.auto_exposure || (!a.no_auto_exposure && !a.exposure_given);
}

nlohmann::json negative_entries(const Eigen::VectorXd& v) {
  Eigen::Index n = 0;
  for (Eigen::Index i = 0; i < v.size(); ++i) n += v(i) < 0;
  return {{"negative_pixels", n}, {"most_negative", std::min(0.0, v.size() ? v.minCoeff() : 0.0)},
          {"largest", v.size() ? v.maxCoeff() : 0.0}};
}

void check_view(int view, int views, const char* flag) {
  if (view < 0 || view >= views) throw InputError(concat(flag, " ", view, ": the transport has views 0..", views - 1));
}

namespace {
Image read_finite_image(const std::string& path, int w, int h, const std::string& flag) {
  Image img = read_image(path);
  if (img.width != w || img.height != h)
    throw InputError(concat(flag, " '", path, "' is ", img.width, " x ", img.height, ", expected ", w, " x ", h));
  for (std::size_t i = 0; i < img.pixels.size(); ++i)
    if (!std::isfinite(img.pixels[i])) {
      const std::size_t pixel = i / std::size_t(img.channels);
      throw InputError(concat(flag, " '", path, "': pixel (", pixel % std::size_t(w), ", ", pixel / std::size_t(w),
                              ") is ", img.pixels[i], ", expected finite values"));
    }
  return img;
}
}  // namespace

Eigen::VectorXd read_plane(const std::string& path, int w, int h, const std::string& flag) {
  return channel_mean(read_finite_image(path, w, h, flag));
}

Eigen::VectorXd read_planes(const std::string& path, int w, int h, int channels, const std::string& flag) {
  if (channels == 1) return read_plane(path, w, h, flag);
  const Image img = read_finite_image(path, w, h, flag);
  const std::size_t n = std::size_t(w) * std::size_t(h), step = std::size_t(img.channels);
  Eigen::VectorXd planes(Eigen::Index(n) * channels);
  for (int k = 0; k < channels; ++k)
    for (std::size_t i = 0; i < n; ++i)
      planes(Eigen::Index(std::size_t(k) * n + i)) = img.pixels[i * step + (step >= 3 ? std::size_t(k) : 0)];
  return planes;
}

std::vector<std::string> rig_inputs(const RigFlags& a) {
  const DeviceSpec spec = parse_device_spec(a.options.device);
  if (spec.kind == DeviceKind::Simulated) return {spec.where};
  return {};
}

void write_acquisition(const RigFlags& a, const AcquisitionResult& r, Outputs& out) {
  save_acquisition(out.result(), r, provenance(r.inputs));
  if (a.no_pictures) return out.commit();
  const TransportFile& t = r.transport;
  if (const HMatrix* H = t.h_matrix()) out.map("blocks.png", H->picture(800));
  // Projector 0 floodlit, camera 0 seen.
  const Eigen::VectorXd primal = t.relight_view(Eigen::VectorXd::Ones(t.projector_pixels()), 0, 0);
  out.picture("primal.png", enlarged(light_image(primal, t.camera_width, t.camera_height, t.channels,
                                                 a.picture_exposure * display_scale(primal))));
  // Camera 0 lit uniformly (white), projector 0's image.
  const Eigen::VectorXd d = t.dual_view(Eigen::VectorXd::Ones(t.camera_pixels()), 0, 0);
  out.picture("dual.png", enlarged(light_image(d, t.projector_width, t.projector_height, t.channels,
                                               a.picture_exposure * display_scale(d))));
  out.commit();
}

void report_acquisition(const RigFlags& a, const AcquisitionResult& r, const std::vector<std::string>& pictures) {
  const PlannerStats& s = r.stats;
  const TransportFile& t = r.transport;
  const std::size_t pixels = std::size_t(t.cols()), brute = pixels + 2;
  nlohmann::json j = {{"output", a.output}, {"planner", r.planner}, {"patterns", s.patterns},
                      {"projector_pixels", pixels}, {"channels", t.channels}, {"brute_force_patterns", brute},
                      {"fraction_of_brute_force", double(s.patterns) / double(brute)}, {"levels", s.level},
                      {"patterns_per_level", s.patterns_per_level}, {"max_blocks_in_parallel", s.max_blocks_in_parallel},
                      {"captured", r.report.captured}, {"replayed", r.report.replayed},
                      {"frames_captured_by_device", r.frames_captured_by_device}, {"exposure", r.exposure},
                      {"signal_fill", r.signal_fill}, {"seconds", r.summary.total_seconds}, {"pictures", pictures}};
  j["warnings"] = r.warnings;
  std::string metering;
  if (const auto& m = r.auto_exposure) {
    nlohmann::json history = nlohmann::json::array();
    for (const auto& [e, f] : m->history) history.push_back({{"exposure", e}, {"fill", f}});
    j["auto_exposure"] = {{"exposure", m->exposure}, {"fill", m->fill}, {"settled", m->settled},
                          {"meterings", m->meterings}, {"frames", m->frames}, {"note", m->note}, {"history", history}};
    metering = m->frames > 0 ? concat("auto-exposure: ", r.exposure, " s in ", m->meterings, " meterings (", m->frames,
                                      " frames), the floodlit scene's brightest pixel at ", 100 * m->fill, "% of the range\n")
                             : concat("auto-exposure: ", r.exposure, " s (", m->note, ")\n");
  }
  for (const auto& w : r.warnings) warn(a.common, w);
  std::string text = metering + concat(r.planner, ": ", s.patterns, " patterns for ", pixels, " projector pixels (",
                            100.0 * double(s.patterns) / double(brute), "% of brute force; ", r.report.captured,
                            " captured, ", r.report.replayed, " replayed from the journal), ", s.level, " levels");
  j["frames_lengthened"] = r.report.lengthened;
  j["frames_recaptured"] = r.report.recaptured;
  j["longest_relative_exposure"] = r.report.longest_relative_exposure;
  if (r.report.lengthened > 0)
    text += concat(", ", r.report.lengthened, " frames exposed up to ", r.report.longest_relative_exposure,
                   "x longer (per-level HDR)");
  if (const HMatrix* H = t.h_matrix()) {
    const HMatrixStats hs = H->stats();
    j["views"] = t.projector_views;
    j["pixels"] = pixels;
    j["nodes_in_parallel"] = r.symmetric.nodes_in_parallel;
    j["rank_histogram"] = hs.rank_histogram;
    j["low_rank_blocks"] = hs.low_rank_blocks;
    j["dense_blocks"] = hs.dense_blocks;
    j["storage"] = hs.storage;
    j["symmetry_mismatch"] = r.symmetric.symmetry_mismatch;
    j["longest_exposure_per_level"] = r.symmetric.longest_exposure;
    text += concat(", ", hs.low_rank_blocks, " low-rank and ", hs.dense_blocks, " dense blocks");
  } else if (const auto* T = t.sparse()) {
    j["entries"] = T->nonZeros();
    text += concat(", up to ", s.max_blocks_in_parallel, " blocks in one pattern");
    if (r.planner == "dual-photography") {
      j["refitted_values"] = s.refitted_rows;
      j["unrefitted_values"] = s.unrefitted_rows;
    }
  }
  if (r.truth) {
    j["primal_error_vs_truth"] = r.truth->primal;
    j["dual_error_vs_truth"] = r.truth->dual;
    j["relight_error_vs_truth"] = r.truth->relighting;
    j["frobenius_error_vs_truth"] = r.truth->frobenius;
    text += concat("; error against the truth: primal ", r.truth->primal, ", dual ", r.truth->dual, ", relighting ",
                   r.truth->relighting, ", Frobenius ", r.truth->frobenius);
  }
  text += "\nwrote " + a.output + "\n";
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common, j, text);
}

}  // namespace aptk::cli
