#include "aptk/acquisition/frame_pipeline.h"

#include <algorithm>
#include <cmath>

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;
using Eigen::Index;
using Eigen::VectorXd;

Frame subtract_dark(const Frame& frame, const Frame& dark, const CameraDescription& c) {
  if (frame.dn.size() != dark.dn.size())
    throw InputError(concat("dark frame has ", dark.dn.size(), " pixels, the frame ", frame.dn.size()));
  if (std::fabs(frame.exposure - dark.exposure) > 1e-9 * frame.exposure)
    throw InputError(concat("dark frame exposure ", dark.exposure, " s, the frame's ", frame.exposure,
                            " s: take the dark frame at the same exposure"));
  Frame out = frame;
  out.dn = (frame.dn - dark.dn).array() + c.black_level;
  return out;
}

HdrResult merge_hdr(const std::vector<Frame>& brackets, const CameraDescription& c) {
  if (brackets.empty()) throw InputError("HDR merge: no frames");
  const Index n = brackets.front().dn.size();
  for (std::size_t k = 0; k < brackets.size(); ++k) {
    if (brackets[k].dn.size() != n)
      throw InputError(concat("HDR merge: frame ", k, " has ", brackets[k].dn.size(), " pixels, frame 0 ", n));
    if (!(brackets[k].exposure > 0)) throw InputError(concat("HDR merge: frame ", k, " has exposure ", brackets[k].exposure));
  }
  const double range = c.max_dn() - c.black_level;
  HdrResult r;
  r.radiance = VectorXd::Zero(n);
  r.saturated.assign(std::size_t(n), 1);
  r.dark.assign(std::size_t(n), 1);
  for (Index i = 0; i < n; ++i) {
    double num = 0, den = 0, shortest = std::numeric_limits<double>::infinity(), shortest_value = 0;
    for (const Frame& f : brackets) {
      const double x = (f.dn(i) - c.black_level) / range;  // normalized signal
      const double value = (f.dn(i) - c.black_level) / (c.gain * c.sensitivity * f.exposure);
      if (f.dn(i) < c.max_dn()) r.saturated[std::size_t(i)] = 0;
      if (x > 0.002) r.dark[std::size_t(i)] = 0;
      if (f.exposure < shortest) {
        shortest = f.exposure;
        shortest_value = value;
      }
      if (x <= 0.002 || x >= 0.98) continue;
      const double w = std::min(x, 1 - x);  // hat: most weight mid-range
      num += w * value;
      den += w;
    }
    r.radiance(i) = den > 0 ? num / den : shortest_value;
  }
  return r;
}

std::vector<double> response_levels(int n) {
  if (n < 3) throw InputError(concat("response levels: ", n, " steps, need >= 3"));
  std::vector<double> v;
  for (int i = 0; i < n; ++i) v.push_back(double(i) / (n - 1));
  return v;
}

ProjectorResponse fit_projector_response(const std::vector<double>& levels, const std::vector<double>& radiance) {
  if (levels.size() != radiance.size() || levels.size() < 3)
    throw InputError(concat("projector response: ", levels.size(), " levels and ", radiance.size(),
                            " measurements; need the same number, at least 3"));
  const auto zero = std::find(levels.begin(), levels.end(), 0.0), one = std::find(levels.begin(), levels.end(), 1.0);
  if (zero == levels.end() || one == levels.end())
    throw InputError("projector response: the levels must include 0 (black) and 1 (white)");
  const double r0 = radiance[std::size_t(zero - levels.begin())], r1 = radiance[std::size_t(one - levels.begin())];
  if (!(r1 > r0)) throw InputError(concat("projector response: white (", r1, ") is not brighter than black (", r0, ")"));
  ProjectorResponse p;
  p.black_level = std::max(0.0, r0 / r1);
  // (r - r0) / (r1 - r0) = v^gamma: least squares of log y = gamma log v over the mid-range.
  double num = 0, den = 0;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const double v = levels[i], y = (radiance[i] - r0) / (r1 - r0);
    if (v <= 0.05 || v >= 1 || y <= 1e-4) continue;
    num += std::log(y) * std::log(v);
    den += std::log(v) * std::log(v);
  }
  if (!(den > 0)) throw InputError("projector response: no usable levels strictly between black and white");
  p.gamma = num / den;
  double e = 0;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const double model = r0 + (r1 - r0) * std::pow(levels[i], p.gamma);
    e += (model - radiance[i]) * (model - radiance[i]);
  }
  p.rms = std::sqrt(e / double(levels.size())) / r1;
  return p;
}

Pattern linear_light_pattern(const VectorXd& light, const ProjectorResponse& r) {
  Pattern p(light.size());
  for (Index i = 0; i < light.size(); ++i) p(i) = std::pow(std::clamp(light(i), 0.0, 1.0), 1.0 / r.gamma);
  return p;
}

}  // namespace aptk::acquisition
