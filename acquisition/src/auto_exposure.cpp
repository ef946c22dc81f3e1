#include "aptk/acquisition/auto_exposure.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;

double AutoExposureOptions::low() const { return low_fill > 0 ? low_fill : std::min(0.55, target_fill); }
double AutoExposureOptions::high() const {
  return high_fill > 0 ? high_fill : std::max(0.9, std::min(0.99, target_fill));
}

void AutoExposureOptions::validate() const {
  if (!(target_fill > 0 && target_fill < 1))
    throw InputError(concat("AutoExposureOptions::target_fill = ", target_fill, ": must be in (0, 1)"));
  if (!(low_fill >= 0 && high_fill >= 0 && low() <= target_fill && target_fill <= high() && high() < 1))
    throw InputError(concat("AutoExposureOptions::low_fill = ", low_fill, ", high_fill = ", high_fill,
                            ": must satisfy low_fill <= target_fill <= high_fill < 1 (0: the default band)"));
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
  bool lit = false;                 // some metering saw light above the black frame's noise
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
    if (!saturated && fill >= o.low() && fill <= o.high()) {
      a.settled = true;
      break;
    }
    if (fill > 3 * noise && fill > 1e-6) lit = true;
    // A rig that ignores the request: over the meterings below saturation (where the fill
    // measures the light) the exposures asked span more than 2x and the fills hardly move,
    // or the flood saturates at every exposure over a range of 1000.
    if (!reported && a.history.size() >= 2) {
      double e_lo = INFINITY, e_hi = 0, f_lo = INFINITY, f_hi = 0, s_lo = INFINITY, s_hi = 0;
      for (const auto& [ei, fi] : a.history) {
        if (fi < 1) {
          e_lo = std::min(e_lo, ei), e_hi = std::max(e_hi, ei), f_lo = std::min(f_lo, fi), f_hi = std::max(f_hi, fi);
        } else {
          s_lo = std::min(s_lo, ei), s_hi = std::max(s_hi, ei);
        }
      }
      const bool flat = e_hi > 2 * e_lo && f_lo > 3 * noise && std::log(f_hi / f_lo) < 0.1 * std::log(e_hi / e_lo);
      const bool stuck = e_hi == 0 && s_hi > 1000 * s_lo;
      if (flat || stuck) {
        device.set_exposure(start);
        a.exposure = start;
        a.fill = a.history.front().second;
        a.settled = false;
        a.note = flat ? concat("the rig does not seem to change its exposure when asked (the flood filled ", 100 * f_lo,
                               "% to ", 100 * f_hi, "% at exposures from ", e_lo, " to ", e_hi, " s)")
                      : concat("the flood saturates at every exposure asked, from ", s_lo, " to ", s_hi,
                               " s: the rig may not change its exposure when asked");
        a.note += concat(": it was set back to ", start,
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
  if (!a.settled && !lit && std::isfinite(best_distance)) {
    // Noise alone: the fill closest to the target would be chosen by chance.
    a.note = concat("no light above the black frame's noise at any exposure up to ", a.history.back().first,
                    " s (is the projector on and the camera's view lit?): it was set back to ", start, " s");
    a.exposure = start;
    a.fill = a.history.front().second;
  } else if (!a.settled && a.note.empty()) {
    a.note = concat("the fill did not settle within ", o.max_meterings, " meterings (AutoExposureOptions::max_meterings)");
  }
  if (!std::isfinite(best_distance)) {  // every metering saturated: the shortest one, flagged
    a.exposure = a.history.back().first;
    a.fill = 1;
  }
  device.set_exposure(a.exposure);
  return a;
}

}  // namespace aptk::acquisition
