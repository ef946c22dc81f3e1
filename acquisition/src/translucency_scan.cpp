#include "aptk/acquisition/translucency_scan.h"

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
  profile.validate();
  fit.validate(1);  // before the rig captures anything
}

OptionValues TranslucencyScanOptions::describe() const {
  OptionValues v = {{"columns", std::to_string(columns)},
                    {"rows", std::to_string(rows)},
                    {"margin", concat(margin)},
                    {"spot_radius", std::to_string(spot_radius)},
                    {"pixel_size", concat(profile.pixel_size)},
                    {"min_radius", concat(profile.min_radius)},
                    {"max_radius", concat(profile.max_radius)}};
  for (auto& kv : fit.describe()) v.push_back({"fit." + kv.first, kv.second});
  return v;
}

TranslucencyScanResult scan_translucency(Device& device, const TranslucencyScanOptions& o) {
  o.validate();
  Stopwatch clock;
  const ProjectorDescription& pr = device.projector();
  const CameraDescription& cam = device.camera();
  require_single_view(pr, "a translucency scan");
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
  const Index P = cam.view_pixels();
  // Camera 0's pixels; a colour camera's channels averaged, saturated where any channel is.
  auto view0 = [&](const Frame& f, std::vector<char>* saturated) {
    std::vector<char> all;
    const Eigen::VectorXd r = linearize(f, cam, saturated ? &all : nullptr);
    Eigen::VectorXd v = Eigen::VectorXd::Zero(P);
    if (saturated) saturated->assign(std::size_t(P), 0);
    for (int k = 0; k < cam.channels; ++k) {
      v += r.segment(k * cam.pixels(), P) / cam.channels;
      if (saturated)
        for (Index p = 0; p < P; ++p) (*saturated)[std::size_t(p)] |= all[std::size_t(k * cam.pixels() + p)];
    }
    return v;
  };
  const Eigen::VectorXd black = view0(frames[0], nullptr);
  r.centres.resize(K, 2);
  std::string trouble;
  for (Index k = 0; k < K; ++k) {
    std::vector<char> saturated;
    const Eigen::VectorXd lit = view0(frames[std::size_t(k + 1)], &saturated) - black;
    std::vector<char> usable(std::size_t(P), 1);
    for (Index p = 0; p < P; ++p)
      if (saturated[std::size_t(p)]) usable[std::size_t(p)] = 0, ++r.saturated_pixels;
    Eigen::Vector2d centre(-1, -1);
    try {
      const RadialProfile profile = radial_profile(lit, cam.height, cam.width, o.profile, &centre, usable);
      const DipoleFit fit = fit_dipole(profile, o.fit);
      r.fits.push_back(fit.channels.front());
      r.profiles.push_back(profile);
    } catch (const InputError& e) {
      // One point that cannot be fitted (no light reached the camera there) keeps the others.
      DipoleChannelFit none;
      const double nan = std::numeric_limits<double>::quiet_NaN();
      none.sigma_a = none.sigma_s_prime = none.scale = none.sigma_tr = none.mean_free_path = nan;
      none.reduced_albedo = none.total_reflectance = none.rms_error = nan;
      r.fits.push_back(none);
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
        r.signal_fill = std::max(r.signal_fill, lit(p) * dn_per_unit / range);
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
  s.message = concat(K, " points of light, ", patterns.size(), " frames", r.saturated_pixels ? concat(", ", r.saturated_pixels, " saturated pixels left out") : "",
                     bound ? concat("; ", bound, " fits end on a bound") : "");
  return r;
}

void write_translucency_scan(h5::File& f, const TranslucencyScanResult& r) {
  f.write_matrix("/translucency/points", r.points);
  f.write_matrix("/translucency/centres", r.centres);
  write_dipole_channels(f, "/translucency", r.fits);
  f.set_attribute("/translucency", "columns", r.columns);
  f.set_attribute("/translucency", "rows", r.rows);
  f.set_attribute("/translucency", "eta", r.eta);
  f.set_attribute("/translucency", "saturated_pixels", std::int64_t(r.saturated_pixels));
  f.set_attribute("/translucency", "signal_fill", r.signal_fill);
  write_summary(f, "/translucency", r.summary);
}

}  // namespace aptk::acquisition
