#include "fit_dipole.h"

#include <filesystem>
#include <sstream>

#include "aptk/algorithms.h"
#include "aptk/core.h"

namespace aptk::cli {

using detail::concat;

namespace {

std::vector<double> parse_numbers(const std::string& text, const std::string& flag) {
  std::vector<double> v;
  std::stringstream s(text);
  for (std::string item; std::getline(s, item, ',');) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError(concat(flag, " '", text, "': '", item, "' is not a number"));
    }
  }
  return v;
}

bool is_image(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".png" || ext == ".pfm" || ext == ".exr";
}

// Measured and fitted fall-off per channel, log scale.
Image falloff_plot(const DipoleFit& fit, const RadialProfile& p) {
  std::vector<PlotSeries> series;
  const char* names[] = {"red", "green", "blue"};
  const Color colours[] = {{0.85f, 0.2f, 0.15f}, {0.2f, 0.65f, 0.25f}, {0.2f, 0.35f, 0.85f}};
  const Eigen::Index C = p.values.cols();
  for (Eigen::Index c = 0; c < C; ++c) {
    const DipoleChannelFit& ch = fit.channels[std::size_t(c)];
    PlotSeries measured, fitted;
    const std::string name = C == 3 ? names[c] : "value";
    measured.label = name + " measured";
    fitted.label = concat(name, " dipole (sigma_a ", ch.sigma_a, ", sigma_s' ", ch.sigma_s_prime, ")");
    measured.line = false;
    measured.markers = true;
    measured.color = fitted.color = C == 3 ? colours[c] : Color{0.2f, 0.2f, 0.2f};
    for (Eigen::Index k = 0; k < p.radius.size(); ++k) {
      if (!(p.values(k, c) > 0)) continue;
      measured.x.push_back(p.radius(k));
      measured.y.push_back(p.values(k, c));
      fitted.x.push_back(p.radius(k));
      fitted.y.push_back(fit.value(std::size_t(c), p.radius(k)));
    }
    series.push_back(measured);
    series.push_back(fitted);
  }
  PlotOptions o;
  o.title = concat(fit.geometry == FalloffGeometry::Point ? "radial fall-off"
                   : fit.geometry == FalloffGeometry::Line ? "line-spread function" : "edge response",
                   " and the fitted dipole");
  o.x_label = fit.geometry == FalloffGeometry::Point ? "radius" : "distance";
  o.y_label = "value (log)";
  o.log_y = true;
  return plot(series, o);
}

}  // namespace

nlohmann::json dipole_json(const DipoleChannelFit& f) {
  return {{"sigma_a", f.sigma_a},
          {"sigma_s_prime", f.sigma_s_prime},
          {"scale", f.scale},
          {"sigma_tr", f.sigma_tr},
          {"mean_free_path", f.mean_free_path},
          {"reduced_albedo", f.reduced_albedo},
          {"total_reflectance", f.total_reflectance},
          {"rms_error", f.rms_error},
          {"radii", f.samples},
          {"at_bound", f.at_bound}};
}

void add_dipole_flags(CLI::App* c, DipoleFlags& d) {
  auto* g = c->add_option_group("dipole", "With --model dipole (INPUT: a fall-off table r v [v v], or an image of a point, line or "
                                           "edge of light; --iters applies, the other BRDF flags do not)");
  g->add_option("--geometry", d.geometry, "Dipole: the light is a point, a thin line or a lit half-plane (edge)")
      ->check(CLI::IsMember({"point", "line", "edge"}))
      ->capture_default_str();
  g->add_option("--eta", d.options.eta, "Dipole: relative index of refraction")->capture_default_str();
  g->add_flag("--absolute", d.options.absolute, "Dipole: the values are R_d in 1/length^2 (else a scale is fitted)");
  g->add_option("--albedo", d.albedo, "Dipole: total diffuse reflectance per channel (r,g,b): fit the translucency only");
  g->add_flag("--linear-errors", d.linear_errors, "Dipole: residuals of values (default: of log values)");
  g->add_option("--floor", d.options.floor, "Dipole: values at or below are not fitted")->capture_default_str();
  g->add_option("--pixel-size", d.profile.pixel_size, "Dipole image: length per pixel (the radii's unit)")->capture_default_str();
  g->add_option("--centre", d.centre, "Dipole image: the spot's centre x,y in pixels (default: found)");
  g->add_option("--min-radius", d.profile.min_radius, "Dipole image: skip the spot itself, pixels")->capture_default_str();
  g->add_option("--max-radius", d.profile.max_radius, "Dipole image: outermost radius, pixels (0: the nearest edge)")
      ->capture_default_str();
  g->add_option("--encoding", d.encoding, "Dipole image: auto (8-bit PNG sRGB, else linear), srgb or linear")
      ->capture_default_str();
}

void run_dipole_fit(const std::string& input, const std::string& output, DipoleFlags& d, const CommonFlags& common) {
  name_flags({{"DipoleFitOptions::eta", "--eta"}, {"DipoleFitOptions::albedo", "--albedo"},
              {"DipoleFitOptions::floor", "--floor"}, {"RadialProfileOptions::pixel_size", "--pixel-size"},
              {"RadialProfileOptions::min_radius", "--min-radius"}, {"RadialProfileOptions::max_radius", "--max-radius"}});
  Outputs out(output, {input});
  d.options.geometry = parse_falloff_geometry(d.geometry);
  RadialProfile profile;
  nlohmann::json j = {{"model", "dipole"}, {"output", output}};
  if (is_image(input)) {
    if (!d.centre.empty()) {
      const std::vector<double> c = parse_numbers(d.centre, "--centre");
      if (c.size() != 2) throw InputError(concat("--centre '", d.centre, "': expected x,y"));
      d.profile.centre = {c[0], c[1]};
    }
    const Image img = read_linear_image(input, parse_image_encoding(d.encoding));
    const Eigen::MatrixXd values = colour_values(img, input);  // an alpha channel left out
    Eigen::Vector2d centre;
    if (d.options.geometry == FalloffGeometry::Point) {
      profile = radial_profile(values, img.height, img.width, d.profile, &centre);
      j["centre"] = {centre.x(), centre.y()};
    } else {
      double x0 = 0;
      profile = line_profile(values, img.height, img.width, d.options.geometry, d.profile, &x0);
      j["line_x"] = x0;
    }
  } else {
    profile = read_radial_profile(input);
  }
  if (!d.albedo.empty()) {
    const std::vector<double> a = parse_numbers(d.albedo, "--albedo");
    d.options.albedo = Eigen::Map<const Eigen::VectorXd>(a.data(), Eigen::Index(a.size()));
  }
  d.options.relative_errors = !d.linear_errors;
  const DipoleFit fit = fit_dipole(profile, d.options);
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_dipole_fit(f, fit, profile);
    write_provenance(f, "/", provenance({input}));
  });
  out.map("falloff.png", falloff_plot(fit, profile));
  out.commit();
  std::string text = concat(fit.summary.method, ": ", fit.summary.message, "\n");
  for (std::size_t c = 0; c < fit.channels.size(); ++c) {
    const DipoleChannelFit& ch = fit.channels[c];
    j["channels"].push_back(dipole_json(ch));
    text += concat("channel ", c, ": sigma_a ", ch.sigma_a, ", sigma_s' ", ch.sigma_s_prime, ", mean free path ",
                   ch.mean_free_path, ", albedo ", ch.reduced_albedo, ", R_d ", ch.total_reflectance, ", RMS ",
                   ch.rms_error, ch.at_bound ? " (on a bound)" : "", "\n");
  }
  j["message"] = fit.summary.message;
  j["pictures"] = out.siblings();
  text += "wrote " + output + "\n";
  for (const auto& p : out.siblings()) text += "wrote " + p + "\n";
  report(common, j, text);
}

}  // namespace aptk::cli
