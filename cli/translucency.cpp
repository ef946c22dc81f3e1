// aptk acquire translucency: points of light scanned over a surface through a rig (sim:,
// dir:, cmd:), each fall-off fitted with the dipole: sigma_a and sigma_s' across the surface.
#include <algorithm>
#include <cmath>
#include <limits>

#include "aptk/acquisition/acquire_transport.h"
#include "aptk/acquisition/translucency_scan.h"
#include "aptk/core.h"
#include "common.h"
#include "fit_dipole.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;

namespace {

struct ScanArgs {
  acquisition::AcquisitionOptions rig;
  acquisition::TranslucencyScanOptions scan;
  std::string output, grid = "4x4", projector, camera;
  double albedo = 0;
  bool colour = false, exposure_given = false, auto_exposure = false, no_auto_exposure = false;
  CommonFlags common;
};

// One value per point as a map over the grid, enlarged.
Image grid_map(const Eigen::VectorXd& v, int columns, int rows, const std::string& caption) {
  Eigen::MatrixXd m(rows, columns);
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < columns; ++i) m(j, i) = v(Eigen::Index(j) * columns + i);
  double lo = 0, hi = 0;  // over the points that were fitted (NaN elsewhere, shown black)
  bool any = false;
  for (Eigen::Index k = 0; k < v.size(); ++k)
    if (std::isfinite(v(k))) lo = any ? std::min(lo, v(k)) : v(k), hi = any ? std::max(hi, v(k)) : v(k), any = true;
  m = m.unaryExpr([lo](double x) { return std::isfinite(x) ? x : lo; });
  const int factor = std::max(1, 192 / std::max(columns, rows));
  return with_caption(upscale(colorize_viridis(m, lo, hi > lo ? hi : lo + 1e-12), factor),
                      concat(caption, " ", lo, " to ", hi));
}

void run_scan(ScanArgs& a) {
  name_flags({{"TranslucencyScanOptions::margin", "--margin"}, {"TranslucencyScanOptions::spot_radius", "--spot-radius"},
              {"RadialProfileOptions::pixel_size", "--pixel-size"}, {"RadialProfileOptions::min_radius", "--min-radius"},
              {"DipoleFitOptions::eta", "--eta"}, {"AcquisitionOptions::device", "--device"},
              {"TranslucencyScanOptions::target_fill", "--target-fill"}});
  const auto [cols, rows] = parse_size(a.grid, "--grid");
  a.scan.columns = cols;
  a.scan.rows = rows;
  if (!a.projector.empty()) std::tie(a.rig.projector.width, a.rig.projector.height) = parse_size(a.projector, "--projector");
  if (!a.camera.empty()) std::tie(a.rig.camera.width, a.rig.camera.height) = parse_size(a.camera, "--camera");
  if (a.colour && a.rig.device.rfind("sim:", 0) == 0)
    throw InputError("--colour: the simulated rig takes its channels from the transport of --device " + a.rig.device);
  a.rig.camera.channels = a.colour ? 3 : 1;
  if (a.auto_exposure && a.no_auto_exposure) throw InputError("--auto-exposure and --no-auto-exposure: give one of them");
  a.scan.auto_exposure = a.auto_exposure || (!a.no_auto_exposure && !a.exposure_given);
  if (a.albedo > 0) a.scan.fit.albedo = Eigen::VectorXd::Constant(1, a.albedo);
  a.scan.validate();
  const std::string sim = a.rig.device.rfind("sim:", 0) == 0 ? a.rig.device.substr(4) : std::string();
  Outputs out(a.output, sim.empty() ? std::vector<std::string>{} : std::vector<std::string>{sim});
  acquisition::OpenedDevice device = acquisition::open_device(a.rig);
  // One total diffuse reflectance for every channel of the camera.
  if (a.albedo > 0) a.scan.fit.albedo = Eigen::VectorXd::Constant(device.device->camera().channels, a.albedo);
  ProgressBar bar(a.common.quiet);
  a.scan.progress = bar.callback();
  const acquisition::TranslucencyScanResult r = acquisition::scan_translucency(*device.device, a.scan);
  bar.finish();
  h5::write_atomically(out.result(), [&](h5::File& f) {
    acquisition::write_translucency_scan(f, r);
    f.set_attribute("/translucency", "device", a.rig.device);
    write_provenance(f, "/", provenance(device.inputs));
  });
  const Eigen::Index K = r.points.rows(), C = r.channels;
  // Per channel: the mean free path, sigma_a and sigma_s' at each point.
  std::vector<Eigen::VectorXd> mfp(std::size_t(C), Eigen::VectorXd::Zero(K)), sa = mfp, ss = mfp;
  for (Eigen::Index k = 0; k < K; ++k)
    for (Eigen::Index c = 0; c < C; ++c) {
      const DipoleChannelFit& f = r.fits[std::size_t(k * C + c)];
      mfp[std::size_t(c)](k) = f.mean_free_path;
      sa[std::size_t(c)](k) = f.sigma_a;
      ss[std::size_t(c)](k) = f.sigma_s_prime;
    }
  const std::string names = "RGB";
  auto label = [&](const char* what, Eigen::Index c) {
    return C == 1 ? std::string(what) : concat(what, " (", names[std::size_t(c)], ")");
  };
  std::vector<Image> tiles;
  for (Eigen::Index c = 0; c < C; ++c) tiles.push_back(grid_map(mfp[std::size_t(c)], r.columns, r.rows, label("mean free path", c)));
  for (Eigen::Index c = 0; c < C; ++c) tiles.push_back(grid_map(sa[std::size_t(c)], r.columns, r.rows, label("sigma_a", c)));
  for (Eigen::Index c = 0; c < C; ++c) tiles.push_back(grid_map(ss[std::size_t(c)], r.columns, r.rows, label("sigma_s'", c)));
  out.map("maps.png", montage(tiles, C == 1 ? 3 : int(C), 4, 1.0f));
  out.commit();
  nlohmann::json j = {{"output", a.output}, {"points", K}, {"channels", C}, {"frames", K + 1 + 2 * r.meterings},
                      {"exposure", r.exposure}, {"meterings", r.meterings},
                      {"saturated_pixels", r.saturated_pixels}, {"seconds", r.summary.total_seconds},
                      {"message", r.summary.message}, {"pictures", out.siblings()}};
  for (Eigen::Index k = 0; k < K; ++k) {
    nlohmann::json fit = C == 1 ? dipole_json(r.fits[std::size_t(k)]) : nlohmann::json::object();
    for (Eigen::Index c = 0; C > 1 && c < C; ++c) fit["channels"].push_back(dipole_json(r.fits[std::size_t(k * C + c)]));
    fit["point"] = {r.points(k, 0), r.points(k, 1)};
    j["fits"].push_back(fit);
  }
  const auto median = [](const Eigen::VectorXd& v) {
    std::vector<double> f;
    for (Eigen::Index k = 0; k < v.size(); ++k)
      if (std::isfinite(v(k))) f.push_back(v(k));
    if (f.empty()) return std::numeric_limits<double>::quiet_NaN();
    std::sort(f.begin(), f.end());
    return f[f.size() / 2];
  };
  std::string text = concat(r.summary.method, ": ", r.summary.message, ", ", r.summary.total_seconds, " s",
                            r.meterings > 0 ? concat(", exposure ", r.exposure, " s metered in ", r.meterings, " steps") : "",
                            "\n");
  for (Eigen::Index c = 0; c < C; ++c)
    text += concat("median over the points", C > 1 ? concat(" (", names[std::size_t(c)], ")") : "", ": sigma_a ",
                   median(sa[std::size_t(c)]), ", sigma_s' ", median(ss[std::size_t(c)]), ", mean free path ",
                   median(mfp[std::size_t(c)]), "\n");
  text += "wrote " + a.output + "\n";
  for (const auto& p : out.siblings()) text += "wrote " + p + "\n";
  j["signal_fill"] = r.signal_fill;
  j["warnings"] = r.warnings;
  for (const auto& w : r.warnings) warn(a.common, w);
  report(a.common, j, text);
}

}  // namespace

void add_translucency_command(CLI::App& app) {
  CLI::App* acq = app.get_subcommand("acquire");
  auto a = std::make_shared<ScanArgs>();
  CLI::App* c = acq->add_subcommand("translucency", "Scan points of light over a surface and fit the dipole at each (sigma_a, sigma_s')");
  c->add_option("--device", a->rig.device, "sim:SCENE.h5, dir:FOLDER or cmd:PROGRAM")->required();
  c->add_option("-o,--output", a->output, "Output SCAN.h5 (/translucency)")->required();
  c->add_option("--grid", a->grid, "Points of light, COLUMNSxROWS")->capture_default_str();
  c->add_option("--margin", a->scan.margin, "Fraction of the projector left out at each side")->capture_default_str();
  c->add_option("--spot-radius", a->scan.spot_radius, "Projector pixels lit around each point")->capture_default_str();
  c->add_option("--pixel-size", a->scan.profile.pixel_size, "The camera's length per pixel on the surface (the radii's unit)")
      ->capture_default_str();
  c->add_option("--min-radius", a->scan.profile.min_radius, "Camera pixels around each spot left out")->capture_default_str();
  c->add_option("--max-radius", a->scan.profile.max_radius, "Outermost radius, camera pixels (0: the nearest edge)")
      ->capture_default_str();
  c->add_option("--eta", a->scan.fit.eta, "Relative index of refraction")->capture_default_str();
  c->add_option("--albedo", a->albedo, "Total diffuse reflectance: fit only the translucency (Weyrich et al.)");
  c->add_option("--projector", a->projector, "dir:/cmd: the projector's WIDTHxHEIGHT");
  c->add_option("--camera", a->camera, "dir:/cmd: the camera's WIDTHxHEIGHT");
  c->add_flag("--colour", a->colour, "dir:/cmd: an RGB camera, each channel fitted on its own (sim: takes the file's)");
  c->add_option("--exposure-time", a->rig.camera.exposure,
                "Camera exposure (s): fixed, unless --auto-exposure meters from it (default: metered from 1 s)")
      ->each([a](const std::string&) { a->exposure_given = true; });
  c->add_flag("--auto-exposure", a->auto_exposure, "Meter the exposure even with --exposure-time (starting from it)");
  c->add_flag("--no-auto-exposure", a->no_auto_exposure, "Keep the exposure as given (no metering frames)");
  c->add_option("--target-fill", a->scan.target_fill,
                "Auto-exposure: the brightest profiled pixel (beyond --min-radius) at this fraction of the range")
      ->capture_default_str();
  c->add_option("--timeout", a->rig.timeout_seconds, "dir: seconds to wait for each frame")->capture_default_str();
  c->add_option("--exchange", a->rig.exchange, "cmd: folder of the pattern and frame files");
  add_common_flags(c, a->common, false);
  c->footer("Writes SCAN.h5 and SCAN-maps.png (mean free path, sigma_a, sigma_s' over the grid).\n"
            "Example: aptk dataset symmetric --kind subsurface -o slab.h5 && "
            "aptk acquire translucency --device sim:slab.h5 --pixel-size 0.625 -o scan.h5");
  c->callback([a] { run_scan(*a); });
}

}  // namespace aptk::cli
