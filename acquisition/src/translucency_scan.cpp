#include "aptk/acquisition/translucency_scan.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "aptk/algorithms/dipole_fit_io.h"
#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;

void TranslucencyScanOptions::validate() const {
  if (columns < 1 || rows < 1 || columns > 4096 || rows > 4096 || columns * rows > 4096)
    throw InputError(concat("TranslucencyScanOptions: a grid of ", columns, " x ", rows, " points: 1 to 4096 points"));
  if (!(margin >= 0 && margin < 0.5)) throw InputError(concat("TranslucencyScanOptions::margin = ", margin, ": must be in [0, 0.5)"));
  if (spot_radius < 0) throw InputError(concat("TranslucencyScanOptions::spot_radius = ", spot_radius, ": must be >= 0"));
  if (!(target_fill > 0 && target_fill < 1))
    throw InputError(concat("TranslucencyScanOptions::target_fill = ", target_fill, ": must be in (0, 1)"));
  if (max_meterings < 1) throw InputError(concat("TranslucencyScanOptions::max_meterings = ", max_meterings, ": must be >= 1"));
  profile.validate();
  // Before the rig captures anything; the albedo's channels against the camera's in the scan.
  fit.validate(std::max<Index>(1, fit.albedo.size()));
}

OptionValues TranslucencyScanOptions::describe() const {
  OptionValues v = {{"columns", std::to_string(columns)},
                    {"rows", std::to_string(rows)},
                    {"margin", concat(margin)},
                    {"spot_radius", std::to_string(spot_radius)},
                    {"auto_exposure", auto_exposure ? concat("fill ", target_fill) : std::string("off")},
                    {"pixel_size", concat(profile.pixel_size)},
                    {"min_radius", concat(profile.min_radius)},
                    {"max_radius", concat(profile.max_radius)}};
  for (auto& kv : fit.describe()) v.push_back({"fit." + kv.first, kv.second});
  return v;
}

namespace {

/// Camera 0's pixels of a frame, one column per channel, and where any channel saturates.
Eigen::MatrixXd first_view(const Frame& f, const CameraDescription& cam, std::vector<char>* saturated) {
  const Index P = cam.view_pixels(), C = cam.channels;
  std::vector<char> all;
  const Eigen::VectorXd v = linearize(f, cam, saturated ? &all : nullptr);
  Eigen::MatrixXd image(P, C);
  if (saturated) saturated->assign(std::size_t(P), 0);
  for (Index c = 0; c < C; ++c) {
    image.col(c) = v.segment(c * cam.pixels(), P);
    if (saturated)
      for (Index p = 0; p < P; ++p) (*saturated)[std::size_t(p)] |= all[std::size_t(c * cam.pixels() + p)];
  }
  return image;
}

/// The brightest pixel beyond `radius` of the spot's centre, as a fraction of the camera's range
/// above black (> 1: one of them saturates; 0: no spot found).
double profiled_fill(const Frame& black, const Frame& lit, const CameraDescription& cam, const RadialProfileOptions& profile,
                     double radius) {
  std::vector<char> saturated;
  const Eigen::MatrixXd light = first_view(lit, cam, &saturated) - first_view(black, cam, nullptr);
  Eigen::Vector2d centre(-1, -1);
  try {
    radial_profile(light.rowwise().sum(), cam.height, cam.width, profile, &centre);
  } catch (const InputError&) {
    return 0;  // no light reached the camera
  }
  const double dn_per_unit = cam.gain * cam.sensitivity * lit.exposure, range = cam.max_dn() - cam.black_level;
  double fill = 0;
  for (Index p = 0; p < light.rows(); ++p)
    if (std::hypot(double(p % cam.width) - centre.x(), double(p / cam.width) - centre.y()) >= radius) {
      if (saturated[std::size_t(p)]) return 2;
      fill = std::max(fill, light.row(p).maxCoeff() * dn_per_unit / range);
    }
  return fill;
}

}  // namespace

TranslucencyScanResult scan_translucency(Device& device, const TranslucencyScanOptions& o) {
  o.validate();
  Stopwatch clock;
  const ProjectorDescription& pr = device.projector();
  const CameraDescription& cam = device.camera();
  require_single_view(pr, "a translucency scan");
  o.fit.validate(cam.channels);  // per-channel options against the camera, before any frame
  const Index K = Index(o.columns) * o.rows;
  TranslucencyScanResult r;
  r.columns = o.columns;
  r.rows = o.rows;
  r.eta = o.fit.eta;
  r.points.resize(K, 2);
  std::vector<Pattern> patterns{Pattern::Zero(pr.pixels())};
  for (int j = 0; j < o.rows; ++j)
    for (int i = 0; i < o.columns; ++i) {
      const double fx = o.columns == 1 ? 0.5 : o.margin + (1 - 2 * o.margin) * i / (o.columns - 1);
      const double fy = o.rows == 1 ? 0.5 : o.margin + (1 - 2 * o.margin) * j / (o.rows - 1);
      const int x = int(std::lround(fx * (pr.width - 1))), y = int(std::lround(fy * (pr.height - 1)));
      r.points.row(Index(j) * o.columns + i) << x, y;
      Pattern p = Pattern::Zero(pr.pixels());
      for (int dy = -o.spot_radius; dy <= o.spot_radius; ++dy)
        for (int dx = -o.spot_radius; dx <= o.spot_radius; ++dx)
          if (dx * dx + dy * dy <= o.spot_radius * o.spot_radius && x + dx >= 0 && x + dx < pr.width && y + dy >= 0 &&
              y + dy < pr.height)
            p(Index(y + dy) * pr.width + x + dx) = 1;
      patterns.push_back(std::move(p));
    }
  if (o.auto_exposure) {
    // Metering on the middle point: the brightest pixel beyond min_radius and the spot's radius.
    // Each step a black and a lit frame at one exposure, scaled
    // towards the target (at most 100x a step; a saturated tail divides by 4), keeping the
    // best unsaturated one.
    const std::vector<Pattern> meter{patterns[0], patterns[1 + std::size_t(K / 2)]};
    double e = cam.exposure, best = cam.exposure, best_distance = INFINITY;
    for (int m = 0; m < o.max_meterings; ++m) {
      if (!device.set_exposure(e)) {
        r.warnings.push_back("auto-exposure: the device's exposure is fixed; the scan was not metered");
        break;
      }
      const std::vector<Frame> f = device.capture(meter);
      if (f.size() != 2) throw DeviceError(concat("auto-exposure: the rig returned ", f.size(), " frames for 2 patterns"));
      ++r.meterings;
      // Beyond the lit disc too: its own rim is not the fall-off's tail.
      const double fill = profiled_fill(f[0], f[1], cam, o.profile, o.profile.min_radius + o.spot_radius),
                   used = f[1].exposure;
      if (fill <= 1 && std::fabs(fill - o.target_fill) < best_distance) {
        best_distance = std::fabs(fill - o.target_fill);
        best = used;
      }
      if (fill > 1) e = used / 4;
      else if (std::fabs(fill - o.target_fill) <= 0.25 * o.target_fill) break;
      else e = used * std::clamp(fill > 0 ? o.target_fill / fill : 100.0, 0.01, 100.0);
    }
    if (r.meterings > 0 && device.camera().exposure != best) device.set_exposure(best);
  }
  r.exposure = cam.exposure;
  ProgressReporter progress(o.progress, "translucency scan");
  progress.set_total(std::size_t(K) + 1);
  // Captured in batches (a real rig's frames arrive one by one); the black frame first.
  std::vector<Frame> frames;
  constexpr std::size_t batch = 16;
  for (std::size_t first = 0; first < patterns.size(); first += batch) {
    const std::vector<Pattern> part(patterns.begin() + std::ptrdiff_t(first),
                                    patterns.begin() + std::ptrdiff_t(std::min(patterns.size(), first + batch)));
    std::vector<Frame> got = device.capture(part);
    if (got.size() != part.size())
      throw DeviceError(concat("the rig returned ", got.size(), " frames for ", part.size(), " patterns"));
    for (Frame& f : got) frames.push_back(std::move(f));
    if (!progress.update(frames.size(), concat(frames.size(), " of ", patterns.size(), " frames")))
      throw Cancelled("translucency scan cancelled; no result");
  }
  const Index P = cam.view_pixels(), C = cam.channels;
  r.channels = cam.channels;
  const Eigen::MatrixXd black = first_view(frames[0], cam, nullptr);
  r.centres.resize(K, 2);
  std::string trouble;
  for (Index k = 0; k < K; ++k) {
    std::vector<char> saturated;
    const Eigen::MatrixXd lit = first_view(frames[std::size_t(k + 1)], cam, &saturated) - black;
    std::vector<char> usable(std::size_t(P), 1);
    for (Index p = 0; p < P; ++p)
      if (saturated[std::size_t(p)]) usable[std::size_t(p)] = 0, ++r.saturated_pixels;
    Eigen::Vector2d centre(-1, -1);
    try {
      // The centre from all channels' light together, then each channel's profile around it.
      RadialProfileOptions at = o.profile;
      if (C > 1) {
        radial_profile(lit.rowwise().sum(), cam.height, cam.width, o.profile, &centre, usable);
        at.centre = centre;
      }
      const RadialProfile profile = radial_profile(lit, cam.height, cam.width, at, &centre, usable);
      const DipoleFit fit = fit_dipole(profile, o.fit);
      for (const DipoleChannelFit& f : fit.channels) r.fits.push_back(f);
      r.profiles.push_back(profile);
    } catch (const InputError& e) {
      // One point that cannot be fitted (no light reached the camera there) keeps the others.
      DipoleChannelFit none;
      const double nan = std::numeric_limits<double>::quiet_NaN();
      none.sigma_a = none.sigma_s_prime = none.scale = none.sigma_tr = none.mean_free_path = nan;
      none.reduced_albedo = none.total_reflectance = none.rms_error = nan;
      for (Index c = 0; c < C; ++c) r.fits.push_back(none);
      r.profiles.emplace_back();
      r.warnings.push_back(concat("point ", k, " at projector (", r.points(k, 0), ", ", r.points(k, 1),
                                  ") was not fitted: ", e.what()));
      r.centres.row(k) = centre.transpose();
      continue;
    }
    r.centres.row(k) = centre.transpose();
    // How much of the sensor the profiled part of this frame used.
    const double dn_per_unit = cam.gain * cam.sensitivity * cam.exposure, range = cam.max_dn() - cam.black_level;
    for (Index p = 0; p < P; ++p) {
      const double d = std::hypot(double(p % cam.width) - centre.x(), double(p / cam.width) - centre.y());
      if (d >= o.profile.min_radius && usable[std::size_t(p)])
        r.signal_fill = std::max(r.signal_fill, lit.row(p).maxCoeff() * dn_per_unit / range);
    }
  }
  if (r.signal_fill < 0.1)
    r.warnings.push_back(concat("dim scan: the brightest profiled pixel fills ", r.signal_fill,
                                " of the camera's range; the fall-off's tail is noise. An exposure about ",
                                0.5 / std::max(r.signal_fill, 1e-9), " times longer fills half of it (the spot itself may saturate: it is left out)"));
  Summary& s = r.summary;
  s.method = "translucency-scan";
  s.options = o.describe();
  s.iterations = int(K);
  s.total_seconds = clock.seconds();
  Index bound = 0;
  for (const auto& f : r.fits) bound += f.at_bound;
  if (r.meterings > 0) s.set_used("exposure", concat(r.exposure));
  s.message = concat(K, " points of light", C > 1 ? concat(" (", C, " channels each)") : "", ", ", patterns.size(), " frames", r.saturated_pixels ? concat(", ", r.saturated_pixels, " saturated pixels left out") : "",
                     bound ? concat("; ", bound, " fits end on a bound") : "");
  return r;
}

void write_translucency_scan(h5::File& f, const TranslucencyScanResult& r) {
  f.write_matrix("/translucency/points", r.points);
  f.write_matrix("/translucency/centres", r.centres);
  write_dipole_channels(f, "/translucency", r.fits, r.channels);
  f.set_attribute("/translucency", "channels", std::int64_t(r.channels));
  f.set_attribute("/translucency", "columns", r.columns);
  f.set_attribute("/translucency", "rows", r.rows);
  f.set_attribute("/translucency", "eta", r.eta);
  f.set_attribute("/translucency", "saturated_pixels", std::int64_t(r.saturated_pixels));
  f.set_attribute("/translucency", "signal_fill", r.signal_fill);
  f.set_attribute("/translucency", "exposure", r.exposure);
  f.set_attribute("/translucency", "meterings", std::int64_t(r.meterings));
  write_summary(f, "/translucency", r.summary);
}

}  // namespace aptk::acquisition
