// aptk ptm: reflectance transformation imaging. fit (PTM or HSH from images under known
// lights, the inputs of aptk ps), render (the image under any light) and export (PTM 1.2
// or HSH .rti files for RTI viewers).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;

namespace {

struct FitArgs {
  std::string source, output, lights, mask, encoding = "auto", basis = "ptm", colour = "auto", space = "display";
  std::string export_path;
  RtiOptions options;
  bool no_pictures = false;
  CommonFlags common;
};

struct RenderArgs {
  std::string input, output, light;
  CommonFlags common;
};

struct ExportArgs {
  std::string input, output;
  CommonFlags common;
};

std::string extension(const std::string& path) { return std::filesystem::path(path).extension().string(); }

// The RTI's values as a picture: display-encoded values are shown as they are, linear ones encoded.
void write_render(Outputs* out, const std::string& path, const Rti& rti, const Eigen::MatrixX3d& values,
                  const std::string& suffix = {}) {
  Image img(rti.width, rti.height, 3, 0.0f);
  for (Eigen::Index p = 0; p < values.rows(); ++p)
    for (int c = 0; c < 3; ++c) img.pixels[std::size_t(p) * 3 + std::size_t(c)] = float(values(p, c));
  if (out) {
    if (rti.srgb_encoded) out->map(suffix, img);
    else out->picture(suffix, img);
  } else if (rti.srgb_encoded && extension(path) == ".png") {
    write_map(path, img);
  } else {
    if (rti.srgb_encoded) decode_srgb(img);  // PFM and EXR hold linear radiance
    write_picture(path, img);
  }
}

void run_fit(FitArgs& a) {
  name_flags({{"RtiOptions::order", "--order"}, {"RtiOptions::colour", "--colour"}, {"RtiOptions::ridge", "--ridge"}});
  if (a.space != "display" && a.space != "linear")
    throw InputError(concat("--space '", a.space, "': expected display or linear"));
  Outputs out(a.output, {a.source, a.lights, a.mask});
  if (!a.export_path.empty()) {
    check_writable_output(a.export_path, {a.source, a.lights, a.mask, a.output});
    if (a.space == "linear") throw InputError("--export with --space linear: PTM and .rti files hold display-encoded values");
  }
  RtiOptions& o = a.options;
  o.basis = parse_rti_basis(a.basis);
  o.colour = a.colour == "auto" ? (o.basis == RtiBasis::Ptm ? RtiColour::Lrgb : RtiColour::Rgb) : parse_rti_colour(a.colour);
  ImageSetOptions io;
  io.encoding = parse_image_encoding(a.encoding);
  io.lights = a.lights;
  io.mask = a.mask;
  ImageSet set = read_image_set(a.source, io);
  // PTM viewers show the fitted values as they are: fit display-encoded values by default.
  std::vector<Eigen::MatrixX3d> values = set.images.radiance;
  const bool display = a.space == "display";
  if (display)
    for (auto& v : values) v = v.unaryExpr([](double x) { return double(srgb_encode(float(x))); });
  RtiFit fit = fit_rti(values, set.images.lights, set.height, set.width, set.mask, o);
  fit.rti.srgb_encoded = display;
  const Eigen::Matrix3Xd normals = fit.rti.normals();
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_rti(f, fit, normals);
    std::vector<std::string> inputs = set.files;
    inputs.push_back(set.lights_file);
    if (!set.mask_file.empty()) inputs.push_back(set.mask_file);
    write_provenance(f, "/", provenance(inputs));
  });
  if (!a.no_pictures) {
    const Rti& r = fit.rti;
    Image nmap(r.width, r.height, 3, 0.0f);
    for (Eigen::Index p = 0; p < r.pixels(); ++p)
      if (r.mask[std::size_t(p)])
        for (int c = 0; c < 3; ++c) nmap.pixels[std::size_t(p) * 3 + std::size_t(c)] = float(0.5 * (normals(c, p) + 1));
    out.map("normals.png", nmap);
    Eigen::MatrixXd err = Eigen::Map<const Eigen::MatrixXd>(fit.error.data(), r.width, r.height).transpose();
    const double top = std::max(positive_quantile(fit.error, 0.99), 1e-12);
    out.map("error.png", with_caption(colorize_viridis(err.cwiseMin(top), 0, top), concat("RMS fit error, 0 to ", top)));
    // The object under five lights inside the cap the fit's lights cover (beyond it the
    // functions extrapolate): their mean direction, then 80% of the way to the cap's rim toward
    // the left, right, top and bottom of the image.
    std::vector<Image> tiles;
    Eigen::Vector3d centre = r.lights.rowwise().sum().normalized();
    double cap = 0;
    for (Eigen::Index j = 0; j < r.lights.cols(); ++j)
      cap = std::max(cap, std::acos(std::clamp(r.lights.col(j).normalized().dot(centre), -1.0, 1.0)));
    auto toward = [&](const Eigen::Vector3d& side) {
      const Eigen::Vector3d t = (side - side.dot(centre) * centre).normalized();
      return Eigen::Vector3d(std::cos(0.8 * cap) * centre + std::sin(0.8 * cap) * t);
    };
    const std::pair<Eigen::Vector3d, const char*> views[] = {{centre, "mean light"},
                                                             {toward({-1, 0, 0}), "toward the left"},
                                                             {toward({1, 0, 0}), "toward the right"},
                                                             {toward({0, 1, 0}), "toward the top"},
                                                             {toward({0, -1, 0}), "toward the bottom"}};
    for (const auto& [light, caption] : views) {
      const Eigen::MatrixX3d v = r.render(light);
      Image img(r.width, r.height, 3, 0.0f);
      for (Eigen::Index p = 0; p < v.rows(); ++p)
        for (int c = 0; c < 3; ++c) {
          const double x = std::clamp(v(p, c), 0.0, 1.0);
          img.pixels[std::size_t(p) * 3 + std::size_t(c)] = float(display ? x : srgb_encode(float(x)));
        }
      tiles.push_back(with_caption(img, caption));
    }
    out.map("relit.png", montage(tiles, 5, 4, 0.15f));
  }
  if (!a.export_path.empty()) save_rti(a.export_path, fit.rti);
  out.commit();
  // Fewer than two lights per term: the fit follows the given lights but extrapolates poorly
  // (on the real 12-light captures HSH order 3 predicts a held-out light 3-4x worse than order 2).
  if (set.files.size() < 2 * std::size_t(fit.rti.terms()))
    warn(a.common, concat(set.files.size(), " lights for ", fit.rti.terms(), " terms: the fit may not predict other lights; ",
                          "a smaller basis (--basis ptm, or --order 2) generalizes better"));
  nlohmann::json j = {{"output", a.output},      {"images", set.files.size()},  {"height", set.height},
                      {"width", set.width},      {"method", fit.summary.method}, {"terms", fit.rti.terms()},
                      {"rms_error", fit.rms_error}, {"space", a.space},           {"seconds", fit.summary.total_seconds},
                      {"pictures", out.siblings()}};
  if (!a.export_path.empty()) j["export"] = a.export_path;
  std::string text = concat(fit.summary.method, ": ", fit.summary.message, ", ", fit.summary.total_seconds, " s\nwrote ",
                            a.output, "\n");
  if (!a.export_path.empty()) text += "wrote " + a.export_path + "\n";
  for (const auto& p : out.siblings()) text += "wrote " + p + "\n";
  report(a.common, j, text);
}

void run_render(const RenderArgs& a) {
  check_writable_output(a.output, {a.input});
  const Rti rti = load_rti(a.input);
  const Eigen::Vector3d light = parse_direction(a.light, "--light");
  write_render(nullptr, a.output, rti, rti.render(light));
  report(a.common, {{"output", a.output}, {"light", {light.x(), light.y(), light.z()}}}, "wrote " + a.output);
}

void run_export(const ExportArgs& a) {
  check_writable_output(a.output, {a.input});
  const Rti rti = load_rti(a.input);
  save_rti(a.output, rti);
  report(a.common, {{"output", a.output}, {"basis", to_string(rti.basis)}, {"colour", to_string(rti.colour)}},
         "wrote " + a.output);
}

}  // namespace

void add_ptm_command(CLI::App& app) {
  CLI::App* c = app.add_subcommand("ptm", "Polynomial texture maps and hemispherical harmonics (RTI)");
  c->require_subcommand(1);

  auto f = std::make_shared<FitArgs>();
  CLI::App* fit = c->add_subcommand("fit", "Fit a PTM (Malzbender et al. 2001) or HSH per pixel from images under known lights");
  fit->add_option("source", f->source, "Image list (N, then N names, then the mask) or folder of images")->required();
  fit->add_option("-o,--output", f->output, "Output RTI.h5 (coefficients, fit error, normals)")->required();
  fit->add_option("--lights", f->lights, "Lights file (default: lights.txt beside the images or one folder up)");
  fit->add_option("--mask", f->mask, "Mask image (default: the list's mask, or *mask* in the folder)");
  fit->add_option("--encoding", f->encoding, "Images: auto (8-bit PNG sRGB, else linear), srgb or linear")->capture_default_str();
  fit->add_option("--basis", f->basis, "ptm (6 terms) or hsh (order^2 terms)")->capture_default_str();
  fit->add_option("--order", f->options.order, "HSH order: 2, 3 or 4 (4, 9, 16 terms)")->capture_default_str();
  fit->add_option("--colour", f->colour, "lrgb (luminance function and colour) or rgb; auto: lrgb for PTM, rgb for HSH")
      ->capture_default_str();
  fit->add_option("--space", f->space, "Fit display-encoded values (display, what RTI viewers show) or linear radiance")
      ->capture_default_str();
  fit->add_option("--ridge", f->options.ridge, "Least-squares damping, relative to the largest eigenvalue")->capture_default_str();
  fit->add_option("--export", f->export_path, "Also write a .ptm (PTM 1.2) or .rti (HSH) file");
  fit->add_flag("--no-pictures", f->no_pictures, "Do not write PNG pictures");
  add_common_flags(fit, f->common, false);
  fit->footer("Writes RTI.h5, RTI-normals.png (the normal at each pixel's maximum), RTI-error.png and RTI-relit.png\n"
              "(five lights within the cap the given lights cover).\n"
              "Example: aptk ptm fit horse/images.txt -o horse-ptm.h5 --export horse.ptm");
  fit->callback([f] { run_fit(*f); });

  auto r = std::make_shared<RenderArgs>();
  CLI::App* render = c->add_subcommand("render", "The image of an RTI (.h5, .ptm or .rti) under a light direction");
  render->add_option("input", r->input, "RTI.h5, FILE.ptm or FILE.rti")->required();
  render->add_option("--light", r->light, "Direction toward the light: x,y,z or theta,phi in degrees")->required();
  render->add_option("-o,--output", r->output, "Output image (.png shown as the RTI's values; .pfm or .exr linear)")->required();
  add_common_flags(render, r->common, false);
  render->callback([r] { run_render(*r); });

  auto e = std::make_shared<ExportArgs>();
  CLI::App* exp = c->add_subcommand("export", "Write an RTI.h5 as a PTM 1.2 (.ptm) or HSH (.rti) file for RTI viewers");
  exp->add_option("input", e->input, "RTI.h5 (or a .ptm or .rti file to convert)")->required();
  exp->add_option("-o,--output", e->output, "Output .ptm or .rti")->required();
  add_common_flags(exp, e->common, false);
  exp->callback([e] { run_export(*e); });
}

}  // namespace aptk::cli
