// aptk share: reflectance sharing from a few images of a known shape, and
// renders of the shared model under new lights.
#include <algorithm>
#include <cstdio>
#include <iostream>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;

namespace {

struct ShareArgs {
  std::string images, geometry, output, angles = "2", kernel = "linear", use, separation = "auto";
  bool use_given = false;  // --use "" is an error, not "all images"
  SharingOptions options;
  double exposure = 1.0;
  bool no_pictures = false;
  CommonFlags common;
};

struct RenderArgs {
  std::string model, output, light, view = "0,0,1";
  double irradiance = 3.141592653589793, exposure = 1.0;
  CommonFlags common;
};

Image to_image(const Eigen::MatrixX3d& radiance, int height, int width, double exposure) {
  Image img(width, height, 3);
  for (Eigen::Index p = 0; p < radiance.rows(); ++p)
    for (int c = 0; c < 3; ++c) img.pixels[std::size_t(p) * 3 + std::size_t(c)] = float(radiance(p, c) * exposure);
  return img;
}

std::string caption_rms(const std::string& what, double rms) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s, RMS %.4f", what.c_str(), rms);
  return buf;
}

double masked_rms(const ShapeGeometry& g, const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b) {
  double e = 0;
  Eigen::Index n = 0;
  for (Eigen::Index p = 0; p < g.pixels(); ++p)
    if (g.mask[std::size_t(p)]) {
      e += (a.row(p) - b.row(p)).squaredNorm();
      n += 3;
    }
  return n ? std::sqrt(e / double(n)) : 0.0;
}

void run_share(ShareArgs& a) {
  name_flags({{"SharingOptions::alpha", "--alpha"}, {"SharingOptions::neighbors", "--neighbors"},
              {"SharingOptions::degree", "--degree"}, {"SharingOptions::smoothing", "--smoothing"},
              {"RbfOptions::degree", "--degree"}, {"RbfOptions::smoothing", "--smoothing"},
              {"RbfOptions::neighbors", "--neighbors"},
              {"SharingOptions::albedo_radius", "--albedo-radius"}, {"SharingOptions::albedo_prior", "--albedo-prior"},
              {"SharingOptions::specular_gain", "--specular-gain"}, {"SharingOptions::range_margin", "--range-margin"},
              {"SharingOptions::model_tolerance", "--model-tolerance"},
              {"SharingOptions::separation_snr", "--separation-snr"}});
  Outputs out(a.output, {a.images, a.geometry});
  const h5::File in = h5::File::open(a.images);
  const ShapeImages all = read_shape_images(in);
  std::vector<Eigen::Index> chosen;
  if (a.use_given && a.use.empty()) throw InputError("--use '': no images listed; expected indices such as 0,3,6");
  const Eigen::Index n_all = Eigen::Index(all.radiance.size());
  for (int i : a.use_given ? parse_ints(a.use, "--use") : std::vector<int>{}) chosen.push_back(i);
  const ShapeImages images = [&] {
    try {
      return chosen.empty() ? all : all.select(chosen);  // which checks the indices
    } catch (const InputError& e) {
      throw InputError(concat("--use ", a.use, ": ", e.what(), " (", a.images, " has ", n_all, " images)"));
    }
  }();
  // Every image shared: none is left to score.
  const bool held_out = chosen.empty() ? in.exists("/truth/images") : Eigen::Index(chosen.size()) < n_all;
  const ShapeGeometry geometry = a.geometry.empty() ? read_shape_geometry(in) : read_shape_geometry(h5::File::open(a.geometry));
  if (a.angles != "2" && a.angles != "3")
    throw InputError("--angles '" + a.angles + "': expected 2 (theta_h, theta_d) or 3 (with phi_d)");
  SharingOptions& o = a.options;
  o.angles = a.angles == "2" ? SharingAngles::HalfDiff2 : SharingAngles::HalfDiff3;
  o.kernel = parse_rbf_kernel(a.kernel);
  o.separation = parse_sharing_separation(a.separation);
  o.threads = a.common.threads;
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();
  const SharedReflectance model = share_reflectance(geometry, images, o);
  bar.finish();
  require_usable(model.summary);
  const double seconds = model.summary.total_seconds;
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_shared_reflectance(f, model);
    std::vector<std::string> inputs{a.images};
    if (!a.geometry.empty()) inputs.push_back(a.geometry);
    write_provenance(f, "/", provenance(inputs));
  });
  nlohmann::json j = {{"output", a.output}, {"samples", model.samples.rows()}, {"alpha", model.options.alpha},
                      {"specular_gain", model.options.specular_gain},
                      {"masked_samples", model.masked_samples}, {"inseparable_pixels", model.inseparable_pixels},
                      {"seconds", seconds}};
  for (const auto& s : model.cross_validation) j["cross_validation"].push_back({{"alpha", s.alpha}, {"rms", s.rms}});
  std::vector<std::string> pictures;
  // Held-out lights in the file (/truth): measure, and picture truth | shared | per-pixel Lambertian.
  if (held_out) {
    const ShapeImages truth = chosen.empty() ? read_shape_images(in, "/truth") : all.others(chosen);
    std::vector<std::string> names;  // the held-out images as the file numbers them
    for (Eigen::Index i = 0, k = 0; i < Eigen::Index(all.radiance.size()) && !chosen.empty(); ++i)
      if (std::find(chosen.begin(), chosen.end(), i) == chosen.end()) names.push_back(concat("image ", i, " (held out ", k++, ")"));
    const Eigen::MatrixX3d lambert_albedo = lambertian_per_pixel(geometry, images);
    std::vector<Image> tiles;
    double e_shared = 0, e_lambert = 0, e_diffuse = 0;
    for (std::size_t i = 0; i < truth.radiance.size(); ++i) {
      const Eigen::Vector3d l = truth.lights.col(Eigen::Index(i)), v = truth.views.col(Eigen::Index(i));
      const Eigen::MatrixX3d shared = model.render(l, v, images.irradiance);
      const Eigen::MatrixX3d lambert = render_lambertian(geometry, lambert_albedo, l, images.light_colour, images.irradiance);
      const double es = masked_rms(geometry, shared, truth.radiance[i]), el = masked_rms(geometry, lambert, truth.radiance[i]);
      e_shared += es * es;
      e_lambert += el * el;
      const double ed = masked_rms(geometry, render_lambertian(geometry, model.albedo, l, images.light_colour, images.irradiance),
                                   truth.radiance[i]);
      e_diffuse += ed * ed;
      if (!a.no_pictures) {
        const int h = geometry.height, w = geometry.width, up = std::max(1, 128 / std::max(h, w));
        tiles.push_back(with_caption(upscale(to_image(truth.radiance[i], h, w, a.exposure), up), names.empty() ? concat("truth ", i) : "truth, " + names[i]));
        tiles.push_back(with_caption(upscale(to_image(shared, h, w, a.exposure), up), caption_rms("shared", es)));
        tiles.push_back(with_caption(upscale(to_image(lambert, h, w, a.exposure), up), caption_rms("Lambertian", el)));
      }
    }
    const double n = double(truth.radiance.size());
    j["heldout_rms"] = {{"shared", std::sqrt(e_shared / n)},
                        {"shared_diffuse_only", std::sqrt(e_diffuse / n)},
                        {"lambertian_per_pixel", std::sqrt(e_lambert / n)}};
    if (!a.no_pictures && !tiles.empty()) out.picture("heldout.png", montage(tiles, 3));
  }
  if (!a.no_pictures) {
    out.picture("albedo.png", upscale(to_image(model.albedo, geometry.height, geometry.width, 1.0),
                                      std::max(1, 256 / std::max(geometry.height, geometry.width))));
    if (model.cross_validation.size() > 1) {
      PlotSeries s;
      s.label = "held-out specular RMS";
      s.markers = true;
      for (const auto& c : model.cross_validation) {
        s.x.push_back(c.alpha);
        s.y.push_back(c.rms);
      }
      PlotOptions po;
      po.title = "choice of alpha (spatial weight): leave-one-image-out cross-validation";
      po.x_label = "alpha";
      po.y_label = "RMS of the specular reflectance (1/sr)";
      po.log_x = true;
      out.map("alpha.png", plot({s}, po));
    }
  }
  out.commit();
  pictures = out.siblings();
  j["pictures"] = pictures;
  j["message"] = model.summary.message;
  if (model.summary.message.find("still at the grid's") != std::string::npos)
    warn(a.common, "cross-validation: " + model.summary.message.substr(0, model.summary.message.find(';')));
  std::string text = concat("reflectance sharing: ", model.samples.rows(), " samples (", model.masked_samples,
                            " shadowed or grazing masked), alpha ", model.options.alpha, ", specular gain ",
                            model.options.specular_gain, ", ", seconds, " s\n");
  if (j.contains("heldout_rms"))
    text += concat("held-out lights: RMS ", j["heldout_rms"]["shared"].get<double>(), " shared, ",
                   j["heldout_rms"]["lambertian_per_pixel"].get<double>(), " per-pixel Lambertian\n");
  if (model.inseparable_pixels > 0 && o.separation == SharingSeparation::Auto)
    text += concat(model.inseparable_pixels, " pixels too close to the light's colour for the noise: split by the robust diffuse fit\n");
  text += "wrote " + a.output + "\n";
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common, j, text);
}

void run_render(const RenderArgs& a) {
  check_writable_output(a.output, {a.model});
  const SharedReflectance model = read_shared_reflectance(h5::File::open(a.model));
  if (!(a.irradiance > 0)) throw InputError(concat("--irradiance ", a.irradiance, ": must be > 0"));
  const Eigen::MatrixX3d r =
      model.render(parse_direction(a.light, "--light"), parse_direction(a.view, "--view"), a.irradiance);
  write_picture(a.output, to_image(r, model.geometry.height, model.geometry.width, a.exposure));
  report(a.common, {{"output", a.output}}, "wrote " + a.output);
}

}  // namespace

void add_share_command(CLI::App& app) {
  auto a = std::make_shared<ShareArgs>();
  CLI::App* c = app.add_subcommand("share", "Reflectance sharing: an SVBRDF from a few images of a known shape");
  c->require_subcommand(0, 1);
  c->add_option("images", a->images, "IMAGES.h5 (/images N x H x W x 3, /lights, /views)");
  c->add_option("--geometry", a->geometry, "GEO.h5 (/geometry/positions, normals, mask; default: IMAGES.h5)");
  c->add_option("-o,--output", a->output, "Output MODEL.h5");
  c->add_option("--use", a->use, "Share these images (0,3,6: indices in IMAGES.h5); the others are held out and scored")
      ->each([a](const std::string&) { a->use_given = true; });
  c->add_option("--alpha", a->options.alpha, "Spatial weight (0 = choose by cross-validation)")->capture_default_str();
  c->add_option("--neighbors", a->options.neighbors, "Neighbours of each local RBF solve")->capture_default_str();
  c->add_option("--kernel", a->kernel, "RBF kernel (see aptk rbf fit --help)")->capture_default_str();
  c->add_option("--degree", a->options.degree, "Polynomial tail degree")->capture_default_str();
  c->add_option("--smoothing", a->options.smoothing, "RBF smoothing against noise")->capture_default_str();
  c->add_option("--separation", a->separation, "auto (colour where it beats the noise, else plain), colour or plain")
      ->capture_default_str();
  c->add_option("--albedo-radius", a->options.albedo_radius, "Diffuse sharing: neighbourhood radius in pixels (0 = per pixel)")
      ->capture_default_str();
  c->add_option("--albedo-prior", a->options.albedo_prior, "Diffuse sharing: weight of the neighbourhood, in frontal observations")
      ->capture_default_str();
  c->add_option("--specular-gain", a->options.specular_gain, "Factor on the shared specular part (< 0: cross-validate)")
      ->capture_default_str();
  c->add_option("--range-margin", a->options.range_margin, "Predictions within the neighbours' range widened by this fraction (< 0: none)")
      ->capture_default_str();
  c->add_option("--model-tolerance", a->options.model_tolerance, "Diffuse fit: model error allowed, fraction of the brightest (1 = least squares: better on a glaze with cast shadows, worse with strong highlights)")
      ->capture_default_str();
  c->add_option("--separation-snr", a->options.separation_snr, "auto: colour where the diffuse chroma is this many noise deviations")
      ->capture_default_str();
  c->add_option("--angles", a->angles, "2: (theta_h, theta_d); 3: with phi_d")->capture_default_str();
  c->add_option("--exposure", a->exposure, "Radiance scale of the pictures")->check(positive_finite())->capture_default_str();
  c->add_flag("--no-pictures", a->no_pictures, "Do not write PNG pictures");
  add_common_flags(c, a->common);
  c->footer("Writes MODEL.h5, MODEL-albedo.png, MODEL-alpha.png and, when IMAGES.h5 holds held-out lights\n"
            "(/truth/images), MODEL-heldout.png with truth | shared | per-pixel Lambertian.\n"
            "Example: aptk dataset sphere -o sphere.h5 && aptk share sphere.h5 -o model.h5");

  auto r = std::make_shared<RenderArgs>();
  CLI::App* rs = c->add_subcommand("render", "Render a shared model under a directional light");
  rs->add_option("model", r->model, "MODEL.h5 from aptk share")->required();
  rs->add_option("--light", r->light, "Direction toward the light: x,y,z or theta,phi (degrees)")->required();
  rs->add_option("--view", r->view, "Direction toward the camera")->capture_default_str();
  rs->add_option("--irradiance", r->irradiance, "Irradiance E of the light")->capture_default_str();
  rs->add_option("--exposure", r->exposure, "Radiance scale")->check(positive_finite())->capture_default_str();
  rs->add_option("-o,--output", r->output, "Output image (.png sRGB, .pfm/.exr linear)")->required();
  add_common_flags(rs, r->common, false);
  rs->callback([r] { run_render(*r); });

  c->callback([a, rs] {
    if (rs->parsed()) return;
    if (a->images.empty() || a->output.empty())
      throw InputError("aptk share: give IMAGES.h5 and -o MODEL.h5 (or the subcommand render)");
    run_share(*a);
  });
}

}  // namespace aptk::cli
