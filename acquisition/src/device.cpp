#include "aptk/acquisition/device.h"

#include <cmath>

#include "aptk/core/error.h"

namespace aptk::acquisition {

using detail::concat;

void ProjectorDescription::validate() const {
  if (width < 1 || height < 1)
    throw InputError(concat("ProjectorDescription::width x height = ", width, " x ", height, ": must be at least 1 x 1"));
  if (views < 1 || views > 64) throw InputError(concat("ProjectorDescription::views = ", views, ": must be in 1..64"));
  if (bit_depth != 8 && bit_depth != 16) throw InputError(concat("ProjectorDescription::bit_depth = ", bit_depth, ": must be 8 or 16"));
  if (!(gamma > 0)) throw InputError(concat("ProjectorDescription::gamma = ", gamma, ": must be > 0"));
  if (!(black_level >= 0 && black_level < 1))
    throw InputError(concat("ProjectorDescription::black_level = ", black_level, ": must be in [0, 1)"));
}

void CameraDescription::validate() const {
  if (width < 1 || height < 1)
    throw InputError(concat("CameraDescription::width x height = ", width, " x ", height, ": must be at least 1 x 1"));
  if (views < 1 || views > 64) throw InputError(concat("CameraDescription::views = ", views, ": must be in 1..64"));
  if (channels != 1 && channels != 3)
    throw InputError(concat("CameraDescription::channels = ", channels, ": must be 1 (monochrome) or 3 (RGB)"));
  if (bit_depth < 1 || bit_depth > 32) throw InputError(concat("CameraDescription::bit_depth = ", bit_depth, ": must be in 1..32"));
  if (!(black_level >= 0 && black_level < max_dn()))
    throw InputError(concat("CameraDescription::black_level = ", black_level, ": must be in [0, ", max_dn(), ")"));
  for (const auto& [name, v] : {std::pair{"gain", gain}, {"sensitivity", sensitivity}, {"exposure", exposure}})
    if (!(v > 0) || !std::isfinite(v)) throw InputError(concat("CameraDescription::", name, " = ", v, ": must be a finite number > 0"));
}

Eigen::VectorXd linearize(const Frame& f, const CameraDescription& c, std::vector<char>* saturated) {
  if (f.dn.size() != c.values())
    throw DeviceError(concat("frame ", f.sequence, " has ", f.dn.size(), " values, the camera ", c.values(), " (",
                             c.width, " x ", c.height, c.views > 1 ? concat(" x ", c.views, " views") : "",
                             c.channels > 1 ? concat(" x ", c.channels, " channels") : "", ")"));
  if (saturated) {
    saturated->assign(std::size_t(f.dn.size()), 0);
    for (Eigen::Index i = 0; i < f.dn.size(); ++i) (*saturated)[std::size_t(i)] = f.dn(i) >= c.max_dn();
  }
  return (f.dn.array() - c.black_level) / (c.gain * c.sensitivity * f.exposure);
}

void require_single_view(const ProjectorDescription& p, const char* what) {
  if (p.views != 1)
    throw InputError(concat(what, " works on one projector image; this rig has ", p.views,
                            " views (use the symmetric or brute-force planner)"));
}

void validate_pattern(const Pattern& p, const ProjectorDescription& proj, std::size_t index) {
  if (p.size() != proj.pixels())
    throw InputError(concat("pattern ", index, " has ", p.size(), " values, the projector ", proj.pixels(), " (",
                            proj.width, " x ", proj.height, ")"));
  for (Eigen::Index i = 0; i < p.size(); ++i)
    if (!(p(i) >= 0 && p(i) <= 1))
      throw InputError(concat("pattern ", index, ": value ", p(i), " at pixel ", i, " is outside [0, 1]"));
}

}  // namespace aptk::acquisition
