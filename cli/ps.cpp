// aptk ps: photometric stereo from images under known lights, and light
// calibration from a mirror sphere (aptk ps calibrate).
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <utility>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;

namespace {

struct PsArgs {
  std::string source, output, lights, mask, encoding = "auto";
  PhotometricStereoOptions options;
  BasisBrdfStereoOptions basis;
  std::string basis_model = "lambertian+ward";
  bool woodham = false, no_pictures = false, uniform_lights = false, equal_lights = false;
  double read_noise = ImageNoise{}.read_noise;
  CommonFlags common;
};

struct CalibrateArgs {
  std::string source, output, mask, reference, encoding = "auto";
  LightCalibrationOptions options;
  CommonFlags common;
};

Image normal_map(const ShapeGeometry& g) {
  Image img(g.width, g.height, 3, 0.0f);
  for (Eigen::Index p = 0; p < g.pixels(); ++p)
    if (g.mask[std::size_t(p)])
      for (int c = 0; c < 3; ++c) img.pixels[std::size_t(p) * 3 + std::size_t(c)] = float(0.5 * (g.normals(c, p) + 1));
  return img;
}

Image albedo_picture(const PhotometricStereoResult& r) {
  Image img(r.geometry.width, r.geometry.height, 3, 0.0f);
  const double top = std::max(1e-12, r.albedo.maxCoeff());
  for (Eigen::Index p = 0; p < r.geometry.pixels(); ++p)
    for (int c = 0; c < 3; ++c) img.pixels[std::size_t(p) * 3 + std::size_t(c)] = float(r.albedo(p, c) / top);
  return img;
}

/// Values over the mask (P, one per pixel) in viridis from lo to hi, black off the mask.
Image masked_viridis(const ShapeGeometry& g, const Eigen::VectorXd& values, double lo, double hi) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Constant(g.height, g.width, lo);
  for (Eigen::Index p = 0; p < g.pixels(); ++p)
    if (g.mask[std::size_t(p)]) m(p / g.width, p % g.width) = values(p);
  Image img = colorize_viridis(m, lo, hi > lo ? hi : lo + 1);
  for (Eigen::Index p = 0; p < g.pixels(); ++p)
    if (!g.mask[std::size_t(p)])
      for (int c = 0; c < img.channels; ++c) img.pixels[std::size_t(p) * std::size_t(img.channels) + std::size_t(c)] = 0;
  return img;
}

/// The smallest and largest of the values over the mask (0, 0 for an empty mask).
std::pair<double, double> masked_range(const ShapeGeometry& g, const Eigen::VectorXd& values) {
  double lo = 0, hi = 0;
  bool any = false;
  for (Eigen::Index p = 0; p < g.pixels(); ++p)
    if (g.mask[std::size_t(p)]) {
      lo = any ? std::min(lo, values(p)) : values(p);
      hi = any ? std::max(hi, values(p)) : values(p);
      any = true;
    }
  return {lo, hi};
}

Image depth_picture(const PhotometricStereoResult& r) {
  const auto [lo, hi] = masked_range(r.geometry, r.depth);
  return masked_viridis(r.geometry, r.depth, lo, hi);
}

/// Each light's irradiance across the object (relative to its intensity), on one colour scale.
Image light_fields_picture(const PhotometricStereoResult& r) {
  const ShapeGeometry& g = r.geometry;
  const Eigen::Index N = r.light_gradients.rows();
  Eigen::MatrixXd field = Eigen::MatrixXd::Ones(g.pixels(), N);
  std::vector<std::pair<double, double>> range;
  double lo = 1, hi = 1;
  for (Eigen::Index j = 0; j < N; ++j) {
    for (Eigen::Index p = 0; p < g.pixels(); ++p)
      if (g.mask[std::size_t(p)]) field(p, j) = r.light_scale(j, p) / r.intensities(j);
    range.push_back(masked_range(g, field.col(j)));
    lo = std::min(lo, range.back().first);
    hi = std::max(hi, range.back().second);
  }
  std::vector<Image> tiles;
  const int factor = std::max(1, 160 / std::max(g.height, g.width));
  for (Eigen::Index j = 0; j < N; ++j) {
    char caption[64];
    std::snprintf(caption, sizeof caption, "light %d: %.2f to %.2f", int(j), range[std::size_t(j)].first,
                  range[std::size_t(j)].second);
    tiles.push_back(with_caption(upscale(masked_viridis(g, field.col(j), lo, hi), factor), caption));
  }
  char title[96];
  std::snprintf(title, sizeof title, "each light's irradiance over its intensity (%.2f to %.2f)", lo, hi);
  return with_caption(montage(tiles, 4, 6, 1.0f), title);
}

/// The basis fit's objective after each alternation (0: the weights at the starting materials).
Image basis_convergence_plot(const BasisBrdfStereoResult& b) {
  PlotSeries s;
  s.label = b.summary.method;
  for (const auto& h : b.history) {
    s.x.push_back(h.iteration);
    s.y.push_back(h.objective);
  }
  s.markers = true;
  PlotOptions o;
  o.title = "Basis-BRDF photometric stereo";
  o.x_label = "alternation (weights, materials, normals)";
  o.y_label = "sum of squared residuals, lit observations";
  o.log_y = true;
  return plot({s}, o);
}

/// Every file an image set was read from: outputs must replace none of them.
std::vector<std::string> inputs_of(const std::string& source, const ImageSet& set) {
  std::vector<std::string> inputs{source, set.lights_file, set.mask_file};
  inputs.insert(inputs.end(), set.files.begin(), set.files.end());
  return inputs;
}

void run_ps(PsArgs& a) {
  name_flags({{"PhotometricStereoOptions::shadow_fraction", "--shadow-fraction"},
              {"PhotometricStereoOptions::outlier_sigmas", "--outlier-sigmas"},
              {"PhotometricStereoOptions::model_tolerance", "--model-tolerance"},
              {"PhotometricStereoOptions::min_lights", "--min-lights"},
              {"ImageNoise::read_noise", "--read-noise"},
              {"BasisBrdfStereoOptions::materials", "--basis"},
              {"BasisBrdfStereoOptions::iterations", "--basis-iterations"},
              {"BasisBrdfStereoOptions::materials_per_pixel", "--basis-per-pixel"}});
  if (a.basis.materials < 0) throw InputError(concat("--basis ", a.basis.materials, ": must be >= 0 (0: off)"));
  check_writable_output(a.output, {a.source, a.lights, a.mask});  // before the images are read
  ImageSetOptions io;
  io.encoding = parse_image_encoding(a.encoding);
  io.lights = a.lights;
  io.mask = a.mask;
  ImageSet set = read_image_set(a.source, io);
  Outputs out(a.output, inputs_of(a.source, set));  // the result and its pictures replace none of them
  set.images.noise.read_noise = a.read_noise;
  PhotometricStereoOptions& o = a.options;
  o.robust = !a.woodham;
  o.estimate_gradients = !a.uniform_lights && !a.equal_lights;
  o.estimate_intensities = !a.equal_lights;
  o.threads = a.common.threads;
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();
  PhotometricStereoResult r = photometric_stereo(set.images, set.height, set.width, set.mask, o);
  bar.finish();
  require_usable(r.summary);
  // Non-Lambertian option: the Lambertian solution refined with basis BRDFs (Goldman et al.).
  std::optional<BasisBrdfStereoResult> basis;
  if (a.basis.materials > 0) {
    BasisBrdfStereoOptions& bo = a.basis;
    bo.model = BrdfModel::parse(a.basis_model);
    bo.threads = a.common.threads;
    ProgressBar basis_bar(a.common.quiet);
    bo.progress = basis_bar.callback();
    basis = basis_brdf_stereo(set.images, r, bo);
    basis_bar.finish();
    require_usable(basis->summary);
    // Its normals are the file's geometry (what aptk share then uses).
    ShapeGeometry& g = r.geometry;
    g.normals = basis->normals;
    r.depth = basis->depth;
    for (Eigen::Index p = 0; p < g.pixels(); ++p) g.positions(2, p) = r.depth(p);
  }
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_photometric_stereo(f, r, set);
    if (basis) write_basis_brdf_stereo(f, *basis, set.height, set.width);
    std::vector<std::string> inputs = set.files;
    inputs.push_back(set.lights_file);
    if (!set.mask_file.empty()) inputs.push_back(set.mask_file);
    write_provenance(f, "/", provenance(inputs));
  });
  if (!a.no_pictures) {
    out.map("normals.png", normal_map(r.geometry));
    out.picture("albedo.png", albedo_picture(r));
    out.map("depth.png", depth_picture(r));
    if (!r.light_gradients.isZero(0)) out.map("lights.png", light_fields_picture(r));
    if (basis) {
      const int K = int(basis->materials.size());
      // Each material's weight (mean over channels), shown up to its 99th percentile: a lobe's
      // weight is large at the few pixels whose highlight it explains. (The last column of the
      // weights, each pixel's own albedo, is albedo.png.)
      Eigen::MatrixXd gray(basis->weights.rows(), K);
      for (int k = 0; k < K; ++k) {
        gray.col(k) = basis->weights.middleCols(3 * k, 3).rowwise().mean();
        if (const double top = positive_quantile(gray.col(k), 0.99); top > 0) gray.col(k) = gray.col(k).cwiseMin(top);
      }
      out.map("basis-weights.png", weight_map_montage(gray, set.height, set.width, false, "material "));
      std::vector<Image> spheres;
      for (int k = 0; k < K; ++k) {
        SphereOptions so;
        so.size = 128;
        spheres.push_back(with_caption(render_sphere(AnalyticBrdf(basis->model, basis->materials[std::size_t(k)]), so),
                                       "material " + std::to_string(k)));
      }
      out.picture("basis-spheres.png", montage(spheres, K, 6, 1.0f));
      if (basis->history.size() > 1) out.picture("basis-convergence.png", basis_convergence_plot(*basis));
    }
  }
  out.commit();
  Eigen::Index solved = 0;
  for (char m : r.geometry.mask) solved += m;
  nlohmann::json j = {{"output", a.output},           {"images", set.files.size()},
                      {"height", set.height},         {"width", set.width},
                      {"pixels", solved},             {"unsolved_pixels", r.unsolved_pixels},
                      {"rejected_observations", r.rejected_observations},
                      {"encoding", set.images.noise.srgb ? "srgb" : "linear"},
                      {"seconds", r.summary.total_seconds}, {"pictures", out.siblings()},
                      {"message", r.summary.message}};
  for (Eigen::Index l = 0; l < r.intensities.size(); ++l) {
    j["light_intensities"].push_back(r.intensities(l));
    j["light_gradients"].push_back({r.light_gradients(l, 0), r.light_gradients(l, 1)});
  }
  std::string text = concat("photometric stereo (", r.summary.method, "): ", set.files.size(), " images ", set.width,
                            " x ", set.height, ", ", r.summary.message, ", ", r.summary.total_seconds, " s\n");
  if (basis) {
    double e = 0, l = 0;
    for (Eigen::Index p = 0; p < basis->residual.size(); ++p) {
      e += basis->residual(p) * basis->residual(p);
      l += basis->lambertian_residual(p) * basis->lambertian_residual(p);
    }
    j["basis"] = {{"method", basis->summary.method},
                  {"status", std::string(to_string(basis->summary.status))},
                  {"iterations", basis->summary.iterations},
                  {"seconds", basis->summary.total_seconds},
                  {"residual_rms", std::sqrt(e / double(std::max<Eigen::Index>(solved, 1)))},
                  {"lambertian_residual_rms", std::sqrt(l / double(std::max<Eigen::Index>(solved, 1)))},
                  {"message", basis->summary.message}};
    text += concat(basis->summary.method, ": ", basis->summary.message, ", ", basis->summary.iterations,
                   " iterations, ", basis->summary.total_seconds, " s\n");
  }
  text += "wrote " + a.output + "\n";
  for (const auto& p : out.siblings()) text += "wrote " + p + "\n";
  report(a.common, j, text);
}

void run_calibrate(const CalibrateArgs& a) {
  name_flags({{"LightCalibrationOptions::highlight_fraction", "--highlight-fraction"}});
  check_writable_output(a.output, {a.source, a.mask, a.reference});
  ImageSetOptions io;
  io.encoding = parse_image_encoding(a.encoding);
  io.mask = a.mask;
  io.read_lights = false;
  const ImageSet set = read_image_set(a.source, io);
  std::vector<std::string> inputs = inputs_of(a.source, set);
  inputs.push_back(a.reference);
  check_writable_output(a.output, inputs);
  if (set.mask_file.empty())
    throw InputError("aptk ps calibrate: no mask of the sphere; give --mask or a mask line in the list");
  std::vector<Eigen::VectorXd> gray;
  for (const auto& r : set.images.radiance) gray.push_back(r.rowwise().mean());
  const LightCalibration c = calibrate_lights(gray, set.mask, set.height, set.width, a.options);
  nlohmann::json j = {{"output", a.output}, {"lights", c.lights.cols()}, {"radius", c.radius},
                      {"centre", {c.centre.x(), c.centre.y()}}};
  std::string text = concat("light calibration: ", c.summary.message, "\n");
  if (!a.reference.empty()) {
    const Eigen::Matrix3Xd ref = read_lights_file(a.reference);
    if (ref.cols() != c.lights.cols())
      throw InputError(concat("--reference '", a.reference, "' has ", ref.cols(), " lights, calibrated ", c.lights.cols()));
    double worst = 0, sum = 0;
    for (Eigen::Index i = 0; i < ref.cols(); ++i) {
      const double deg = std::acos(std::clamp(ref.col(i).dot(c.lights.col(i)), -1.0, 1.0)) * 180 / std::numbers::pi;
      j["angular_error_degrees"].push_back(deg);
      worst = std::max(worst, deg);
      sum += deg;
    }
    text += concat("against ", a.reference, ": mean ", sum / double(ref.cols()), " degrees, worst ", worst, "\n");
  }
  write_lights_file(a.output, c.lights);  // only once every check has passed
  text += "wrote " + a.output;
  report(a.common, j, text);
}

}  // namespace

void add_ps_command(CLI::App& app) {
  auto a = std::make_shared<PsArgs>();
  CLI::App* c = app.add_subcommand("ps", "Photometric stereo: normals, albedo and depth from images under known lights");
  c->require_subcommand(0, 1);
  c->add_option("source", a->source, "Image list (N, then N names, then the mask) or folder of images");
  c->add_option("-o,--output", a->output, "Output PS.h5 (geometry, albedo, depth and the images, for aptk share)");
  c->add_option("--lights", a->lights, "Lights file (default: lights.txt beside the images or one folder up)");
  c->add_option("--mask", a->mask, "Mask image (default: the list's mask, or *mask* in the folder)");
  c->add_option("--encoding", a->encoding, "auto (8-bit PNG sRGB, else linear), srgb or linear")->capture_default_str();
  c->add_option("--shadow-fraction", a->options.shadow_fraction, "Darker than this fraction of the pixel's brightest: shadow")
      ->capture_default_str();
  c->add_option("--outlier-sigmas", a->options.outlier_sigmas, "Residuals beyond this many noise deviations are outliers")
      ->capture_default_str();
  c->add_option("--model-tolerance", a->options.model_tolerance, "Model error allowed, as a fraction of the brightest")
      ->capture_default_str();
  c->add_option("--min-lights", a->options.min_lights, "Trusted lights kept at least")->capture_default_str();
  c->add_option("--read-noise", a->read_noise, "Sensor noise at black (linear units)")->capture_default_str();
  c->add_flag("--uniform-lights", a->uniform_lights,
              "Each light's irradiance is the same across the object (estimate its intensity only)");
  c->add_flag("--equal-lights", a->equal_lights, "Every light has the same intensity, uniform across the object");
  c->add_flag("--woodham", a->woodham, "Plain least squares over every light (no shadow or highlight rejection)");
  c->add_option("--basis", a->basis.materials,
                "Then refine with this many basis BRDFs (non-Lambertian photometric stereo, Goldman et al. 2005; 0: off)")
      ->default_val(0);
  c->add_option("--basis-model", a->basis_model, "Each basis material's BRDF model")->capture_default_str();
  c->add_option("--basis-iterations", a->basis.iterations, "Alternations of weights, materials and normals, at most")
      ->capture_default_str();
  c->add_option("--basis-per-pixel", a->basis.materials_per_pixel,
                "At most this many basis materials blend at a pixel (Goldman et al.: 2; 0 = no limit)")
      ->capture_default_str();
  c->add_flag("--no-pictures", a->no_pictures, "Do not write PNG pictures");
  add_common_flags(c, a->common);
  c->footer("Writes PS.h5, PS-normals.png, PS-albedo.png, PS-depth.png and PS-lights.png (the lights' fields).\n"
            "With --basis K also PS-basis-weights.png, PS-basis-spheres.png and PS-basis-convergence.png.\n"
            "Example: aptk ps horse/images.txt --lights lights.txt -o horse.h5 && aptk share horse.h5 --use 0,3,6,9 -o m.h5");

  auto k = std::make_shared<CalibrateArgs>();
  CLI::App* cal = c->add_subcommand("calibrate", "Light directions from images of a mirror sphere");
  cal->add_option("source", k->source, "Image list or folder of the sphere (with its mask)")->required();
  cal->add_option("-o,--output", k->output, "Output lights file")->required();
  cal->add_option("--mask", k->mask, "Mask of the sphere (default: the list's mask)");
  cal->add_option("--reference", k->reference, "A lights file to compare with (angular error per light)");
  cal->add_option("--highlight-fraction", k->options.highlight_fraction, "The highlight: pixels above this fraction of the peak")
      ->capture_default_str();
  cal->add_option("--encoding", k->encoding, "auto, srgb or linear")->capture_default_str();
  add_common_flags(cal, k->common, false);
  cal->footer("Writes LIGHTS.txt: the count, then one unit direction x y z per image (x right, y up, z toward the camera).\n"
              "Example: aptk ps calibrate chrome/images.txt -o lights.txt && aptk ps horse/images.txt --lights lights.txt -o horse.h5");
  cal->callback([k] { run_calibrate(*k); });

  c->callback([a, cal] {
    if (cal->parsed()) return;
    if (a->source.empty() || a->output.empty())
      throw InputError("aptk ps: give an image list or folder and -o PS.h5 (or the subcommand calibrate)");
    run_ps(*a);
  });
}

}  // namespace aptk::cli
