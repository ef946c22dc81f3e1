// aptk fit --model dipole: the dipole diffusion model fitted to a radial fall-off (a table or
// an image of a point of light). Its flags join aptk fit's.
#pragma once

#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "aptk/algorithms/dipole_fit.h"
#include "common.h"

namespace aptk::cli {

struct DipoleFlags {
  DipoleFitOptions options;
  RadialProfileOptions profile;
  std::string centre, albedo, encoding = "auto", geometry = "point";
  bool linear_errors = false;
};

void add_dipole_flags(CLI::App* fit, DipoleFlags& flags);
/// One fit (a channel, or a point of a scan) as the verbs report it in --json.
nlohmann::json dipole_json(const DipoleChannelFit& fit);
void run_dipole_fit(const std::string& input, const std::string& output, DipoleFlags& flags, const CommonFlags& common);

}  // namespace aptk::cli
