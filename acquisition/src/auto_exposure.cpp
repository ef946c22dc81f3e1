#include "aptk/acquisition/auto_exposure.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;

void AutoExposureOptions::validate() const {
  if (!(target_fill > 0 && target_fill < 1))
    throw InputError(concat("AutoExposureOptions::target_fill = ", target_fill, ": must be in (0, 1)"));
  if (!(low_fill > 0 && low_fill <= target_fill && target_fill <= high_fill && high_fill < 1))
    throw InputError(concat("AutoExposureOptions::low_fill = ", low_fill, ", high_fill = ", high_fill,
                            ": must satisfy 0 < low_fill <= target_fill <= high_fill < 1"));
  if (max_meterings < 1) throw InputError(concat("AutoExposureOptions::max_meterings = ", max_meterings, ": must be >= 1"));
  if (!(min_exposure > 0 && min_exposure <= max_exposure && std::isfinite(max_exposure)))
    throw InputError(concat("AutoExposureOptions::min_exposure = ", min_exposure, ", max_exposure = ", max_exposure,
                            ": must satisfy 0 < min_exposure <= max_exposure < infinity"));
}

AutoExposure meter_exposure(Device& device, const AutoExposureOptions& o) {
  o.validate();
  AutoExposure a;
  const double start = device.camera().exposure;
  a.exposure = start;
  const ProjectorDescription& p = device.projector();
  const std::vector<Pattern> meter{Pattern::Zero(p.pixels()), Pattern::Ones(p.pixels())};
  double e = std::clamp(start, o.min_exposure, o.max_exposure);
  double best_distance = INFINITY;  // of a non-saturated metering from the target
  bool reported = false;            // a frame said which exposure it was taken at
  for (int m = 0; m < o.max_meterings; ++m) {
    if (!device.set_exposure(e)) {
      a.note = "the device's exposure is fixed; it was not metered";
      return a;
    }
    const std::vector<Frame> f = device.capture(meter);
    if (f.size() != 2) throw DeviceError(concat("auto-exposure: the device returned ", f.size(), " frames for 2 patterns"));
    a.frames += 2;
    ++a.meterings;
    const CameraDescription& c = device.camera();
    const double range = c.max_dn() - c.black_level;
    const double used = f[1].exposure;  // what the rig says it used, else the request
    reported = reported || std::fabs(used - e) > 1e-9 * e;
    const bool saturated = f[1].dn.size() && f[1].dn.maxCoeff() >= c.max_dn();
    const double fill = f[1].dn.size() ? (f[1].dn.maxCoeff() - c.black_level) / range : 0.0;
    // The black frame's brightest pixel: how high noise alone reaches.
    const double noise = f[0].dn.size() ? std::max(0.0, (f[0].dn.maxCoeff() - c.black_level) / range) : 0.0;
    a.history.push_back({used, saturated ? std::max(1.0, fill) * 1.0000001 : fill});
    if (!saturated && std::fabs(fill - o.target_fill) < best_distance) {
      best_distance = std::fabs(fill - o.target_fill);
      a.exposure = used;
      a.fill = fill;
    }
    if (!saturated && fill >= o.low_fill && fill <= o.high_fill) {
      a.settled = true;
      break;
    }
    // A rig that ignores the request: the fill did not follow a change of exposure (two
    // meterings below saturation, where the fill measures the light).
    if (a.history.size() >= 2 && !reported && a.history[a.history.size() - 2].second < 1 && !saturated) {
      const auto [e0, f0] = a.history[a.history.size() - 2];
      const auto [e1, f1] = a.history.back();
      const double asked = e1 / e0, seen = (f1 + 1e-12) / (f0 + 1e-12);
      if (std::fabs(std::log(asked)) > std::log(2.0) && std::fabs(std::log(seen)) < 0.1 * std::fabs(std::log(asked)) &&
          f0 > 3 * noise) {
        device.set_exposure(start);
        a.exposure = start;
        a.fill = f0;
        a.settled = false;
        a.note = concat("the rig does not seem to change its exposure when asked (the flood filled ", 100 * f0, "% at ", e0,
                        " s and ", 100 * f1, "% at ", e1, " s): it was set back to ", start,
                        " s; give the rig's exposure, or have it honour the pattern-NNNNNN.exposure requests");
        return a;
      }
    }
    double next;
    if (saturated) next = used / 8;                        // how far above is unknown
    else if (fill <= 3 * noise || fill <= 1e-6) next = used * 30;  // no signal above the noise yet
    else next = used * o.target_fill / fill;
    next = std::clamp(next, std::max(o.min_exposure, used / 1000), std::min(o.max_exposure, used * 1000));
    if (std::fabs(next - used) <= 1e-12 * used) {
      a.note = concat("the exposure reached its ", next >= o.max_exposure ? "maximum" : "minimum", " (", next,
                      " s, AutoExposureOptions::", next >= o.max_exposure ? "max" : "min", "_exposure)");
      break;
    }
    e = next;
  }
  if (!a.settled && a.note.empty())
    a.note = concat("the fill did not settle within ", o.max_meterings, " meterings (AutoExposureOptions::max_meterings)");
  if (!std::isfinite(best_distance)) {  // every metering saturated: the shortest one, flagged
    a.exposure = a.history.back().first;
    a.fill = 1;
  }
  device.set_exposure(a.exposure);
  return a;
}

}  // namespace aptk::acquisition
