// aptk separate: diffuse and specular reflection apart, from a cross-polarized pair
// (polarization) or by colour with the dichromatic model (colour).
#include <filesystem>
#include <sstream>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "common.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;

namespace {

struct PolarizationArgs {
  std::string parallel, crossed, output, encoding = "auto";
  double noise = 0;
  CommonFlags common;
};

struct ColourArgs {
  std::string source, output, mask, encoding = "auto", source_colour;
  DichromaticOptions options;
  bool per_image = false;
  CommonFlags common;
};

Image image_of(const Eigen::MatrixX3d& v, int height, int width) {
  Image img(width, height, 3, 0.0f);
  for (Eigen::Index p = 0; p < v.rows(); ++p)
    for (int c = 0; c < 3; ++c) img.pixels[std::size_t(p) * 3 + std::size_t(c)] = float(v(p, c));
  return img;
}

// One image, decoded to linear radiance as aptk ps decodes its images, as P x 3.
Eigen::MatrixX3d read_linear(const std::string& path, ImageEncoding encoding, int& height, int& width) {
  const Image img = to_rgb(read_linear_image(path, encoding));
  height = img.height;
  width = img.width;
  return colour_values(img, path);
}

// A stack of images (P x 3 each) with the same shape, written as N x H x W x 3.
void write_stack(h5::File& f, const std::string& name, const std::vector<Eigen::MatrixX3d>& v, int height, int width) {
  const std::size_t N = v.size(), P = std::size_t(height) * std::size_t(width);
  Tensor<double> t({N, std::size_t(height), std::size_t(width), 3}, {"image", "y", "x", "channel"});
  for (std::size_t j = 0; j < N; ++j)
    for (std::size_t p = 0; p < P; ++p)
      for (int c = 0; c < 3; ++c) t[(j * P + p) * 3 + std::size_t(c)] = v[j](Eigen::Index(p), c);
  f.write(name, t);
}

// Pictures share one scale (the input's 99.5th percentile) so that diffuse + specular = input.
double display_scale(const std::vector<Eigen::MatrixX3d>& images) {
  Eigen::VectorXd all(Eigen::Index(images.size()) * images[0].size());
  for (std::size_t j = 0; j < images.size(); ++j) all.segment(Eigen::Index(j) * images[0].size(), images[0].size()) =
      Eigen::Map<const Eigen::VectorXd>(images[j].data(), images[j].size());
  const double top = positive_quantile(all, 0.995);
  return top > 0 ? 1 / top : 1.0;
}

Image comparison(const std::vector<Eigen::MatrixX3d>& images, const std::vector<Eigen::MatrixX3d>& diffuse,
                 const std::vector<Eigen::MatrixX3d>& specular, int height, int width) {
  const double k = display_scale(images);
  std::vector<Image> tiles;
  const std::size_t shown = std::min<std::size_t>(images.size(), 4);
  for (std::size_t j = 0; j < shown; ++j) {
    const std::string n = images.size() > 1 ? concat(" ", j) : std::string();
    tiles.push_back(with_caption(image_of(images[j] * k, height, width), "input" + n));
    tiles.push_back(with_caption(image_of(diffuse[j] * k, height, width), "diffuse" + n));
    tiles.push_back(with_caption(image_of(specular[j] * k, height, width), "specular" + n));
  }
  return montage(tiles, 3, 4, 0.15f);
}

void run_polarization(const PolarizationArgs& a) {
  Outputs out(a.output, {a.parallel, a.crossed});
  const ImageEncoding enc = parse_image_encoding(a.encoding);
  int h1, w1, h2, w2;
  const Eigen::MatrixX3d parallel = read_linear(a.parallel, enc, h1, w1), crossed = read_linear(a.crossed, enc, h2, w2);
  if (h1 != h2 || w1 != w2)
    throw InputError(concat("'", a.crossed, "' is ", w2, " x ", h2, ", '", a.parallel, "' ", w1, " x ", h1, ": the pair must match"));
  const PolarizationSeparation s = separate_polarization(parallel, crossed, a.noise);
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_stack(f, "/diffuse", {s.diffuse}, h1, w1);
    write_stack(f, "/specular", {s.specular}, h1, w1);
    f.set_attribute("/", "method", "polarization");
    f.set_attribute("/", "negative_pixels", std::int64_t(s.negative_pixels));
    write_provenance(f, "/", provenance({a.parallel, a.crossed}));
  });
  out.picture("separation.png", comparison({parallel}, {s.diffuse}, {s.specular}, h1, w1));
  out.commit();
  nlohmann::json j = {{"output", a.output}, {"negative_pixels", s.negative_pixels}, {"most_negative", s.most_negative},
                      {"pictures", out.siblings()}};
  std::string text = concat("polarization separation: I_d = 2 I_crossed, I_s = I_parallel - I_crossed; ", s.negative_pixels,
                            " pixels darker in the parallel image (clamped)\nwrote ", a.output, "\n");
  for (const auto& p : out.siblings()) text += "wrote " + p + "\n";
  if (s.negative_pixels > 0)
    warn(a.common, concat(s.negative_pixels, " pixels are darker in the parallel image than in the crossed one (down to ",
                          s.most_negative, "): are the filters aligned, and the images in this order?"));
  report(a.common, j, text);
}

void run_colour(ColourArgs& a) {
  name_flags({{"DichromaticOptions::spatial_sigma", "--spatial-sigma"},
              {"DichromaticOptions::range_sigma", "--range-sigma"},
              {"DichromaticOptions::tolerance", "--tolerance"},
              {"DichromaticOptions::dark_fraction", "--dark-fraction"},
              {"DichromaticOptions::source_colour", "--source-colour"},
              {"DichromaticOptions::min_saturation", "--min-saturation"},
              {"DichromaticOptions::view_quantile", "--view-quantile"}});
  Outputs out(a.output, {a.source, a.mask});
  const ImageEncoding enc = parse_image_encoding(a.encoding);
  std::vector<Eigen::MatrixX3d> images;
  std::vector<char> mask;
  std::vector<std::string> inputs;
  int height = 0, width = 0;
  const std::string ext = std::filesystem::path(a.source).extension().string();
  if (ext == ".png" || ext == ".exr" || ext == ".pfm") {
    images.push_back(read_linear(a.source, enc, height, width));
    inputs.push_back(a.source);
    if (!a.mask.empty()) {
      mask = read_mask_image(a.mask, height, width);
      inputs.push_back(a.mask);
    }
  } else {
    ImageSetOptions io;
    io.encoding = enc;
    io.mask = a.mask;
    io.read_lights = false;
    ImageSet set = read_image_set(a.source, io);
    images = std::move(set.images.radiance);
    mask = std::move(set.mask);
    height = set.height;
    width = set.width;
    inputs = set.files;
    if (!set.mask_file.empty()) inputs.push_back(set.mask_file);
  }
  DichromaticOptions& o = a.options;
  if (!a.source_colour.empty()) {
    const std::vector<std::string> parts = [&] {
      std::vector<std::string> v;
      std::stringstream ss(a.source_colour);
      for (std::string item; std::getline(ss, item, ',');) v.push_back(item);
      return v;
    }();
    if (parts.size() != 3) throw InputError(concat("--source-colour '", a.source_colour, "': expected r,g,b"));
    for (int c = 0; c < 3; ++c) {
      try {
        o.source_colour(c) = std::stod(parts[std::size_t(c)]);
      } catch (const std::exception&) {
        throw InputError(concat("--source-colour '", a.source_colour, "': '", parts[std::size_t(c)], "' is not a number"));
      }
    }
  }
  o.share_across_images = !a.per_image;
  o.threads = a.common.threads;
  const DichromaticSeparation s = separate_dichromatic(images, height, width, mask, o);
  Eigen::Index rank_pixels = 0;
  const double rank_before = images.size() >= 4 ? rank3_residual(images, mask, 0.05, &rank_pixels) : -1;
  const double rank_after = images.size() >= 4 ? rank3_residual(s.diffuse, mask, 0.05) : -1;
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_stack(f, "/diffuse", s.diffuse, height, width);
    write_stack(f, "/specular", s.specular, height, width);
    Tensor<double> lam({std::size_t(s.max_chromaticity.cols()), std::size_t(height), std::size_t(width)}, {"image", "y", "x"});
    for (Eigen::Index k = 0; k < s.max_chromaticity.cols(); ++k)
      for (Eigen::Index p = 0; p < s.max_chromaticity.rows(); ++p)
        lam[std::size_t(k * s.max_chromaticity.rows() + p)] = s.max_chromaticity(p, k);
    f.write("/max_chromaticity", lam);
    f.write_vector("/source_colour", s.source_colour);
    f.set_attribute("/source_colour", "estimated", s.source_estimated ? "true" : "false");
    if (rank_before >= 0) {
      f.set_attribute("/", "rank3_residual_input", rank_before);
      f.set_attribute("/", "rank3_residual_diffuse", rank_after);
    }
    write_summary(f, "/", s.summary);
    write_provenance(f, "/", provenance(inputs));
  });
  out.picture("separation.png", comparison(images, s.diffuse, s.specular, height, width));
  out.commit();
  nlohmann::json j = {{"output", a.output},
                      {"images", images.size()},
                      {"source_colour", {s.source_colour(0), s.source_colour(1), s.source_colour(2)}},
                      {"source_estimated", s.source_estimated},
                      {"iterations", s.summary.iterations},
                      {"seconds", s.summary.total_seconds},
                      {"pictures", out.siblings()}};
  std::string text = concat(s.summary.method, ": ", s.summary.message, ", ", s.summary.iterations, " filter iterations, ",
                            s.summary.total_seconds, " s\n");
  if (rank_before >= 0) {
    j["rank3_residual"] = {{"input", rank_before}, {"diffuse", rank_after}, {"pixels", rank_pixels}};
    text += concat("energy beyond rank 3 over ", rank_pixels, " pixels lit in every image: input ", rank_before,
                   ", diffuse ", rank_after, " (Lambertian: 0)\n");
  }
  text += "wrote " + a.output + "\n";
  for (const auto& p : out.siblings()) text += "wrote " + p + "\n";
  report(a.common, j, text);
}

}  // namespace

void add_separate_command(CLI::App& app) {
  CLI::App* c = app.add_subcommand("separate", "Diffuse and specular reflection apart, by polarization or by colour");
  c->require_subcommand(1);

  auto p = std::make_shared<PolarizationArgs>();
  CLI::App* pol = c->add_subcommand("polarization", "From a cross-polarized pair: I_d = 2 I_crossed, I_s = I_parallel - I_crossed");
  pol->add_option("parallel", p->parallel, "Image with the camera's filter parallel to the specular polarization")->required();
  pol->add_option("crossed", p->crossed, "Image with the camera's filter crossed")->required();
  pol->add_option("-o,--output", p->output, "Output SEP.h5 (/diffuse, /specular)")->required();
  pol->add_option("--encoding", p->encoding, "auto (8-bit PNG sRGB, else linear), srgb or linear")->capture_default_str();
  pol->add_option("--noise", p->noise, "Differences down to -noise are zero, not misaligned filters")->capture_default_str();
  add_common_flags(pol, p->common, false);
  pol->footer("Near occluding contours diffuse light is partly polarized, so I_s there holds some diffuse light;\n"
              "metals do not separate by polarization.");
  pol->callback([p] { run_polarization(*p); });

  auto k = std::make_shared<ColourArgs>();
  CLI::App* col = c->add_subcommand("colour", "By colour (dichromatic model, Yang et al. 2010), one image or a stack");
  col->add_option("source", k->source, "An image, or an image list or folder (one view, e.g. aptk ps inputs)")->required();
  col->add_option("-o,--output", k->output, "Output SEP.h5 (/diffuse, /specular: N x H x W x 3)")->required();
  col->add_option("--mask", k->mask, "Mask image (default: the list's mask)");
  col->add_option("--encoding", k->encoding, "auto (8-bit PNG sRGB, else linear), srgb or linear")->capture_default_str();
  col->add_option("--source-colour", k->source_colour, "The light's colour r,g,b (default: estimated from the images)");
  col->add_option("--spatial-sigma", k->options.spatial_sigma, "Bilateral filter's spatial sigma, pixels")->capture_default_str();
  col->add_option("--range-sigma", k->options.range_sigma, "Its range sigma on the specular-free chromaticity")->capture_default_str();
  col->add_option("--tolerance", k->options.tolerance, "Stop when no chromaticity rises more than this")->capture_default_str();
  col->add_option("--dark-fraction", k->options.dark_fraction, "Darker than this fraction of the 99th percentile: left diffuse")
      ->capture_default_str();
  col->add_option("--min-saturation", k->options.min_saturation,
                  "Diffuse colours this close to the source's (in max chromaticity) are left whole")
      ->capture_default_str();
  col->add_option("--view-quantile", k->options.view_quantile,
                  "A stack: the quantile of each pixel's chromaticity over its views taken as diffuse (1: the least specular)")
      ->capture_default_str();
  col->add_flag("--filter-stack", k->options.filter_shared,
               "Also filter a stack's shared chromaticity spatially (for highlights present in every image)");
  col->add_flag("--per-image", k->per_image, "Each image on its own (default: one diffuse chromaticity per pixel over the stack)");
  add_common_flags(col, k->common);
  col->footer("Writes SEP.h5 and SEP-separation.png (input, diffuse, specular). With 4 or more images it reports how far\n"
              "input and diffuse are from rank 3 (Lambertian) over the pixels lit in every image.\n"
              "Example: aptk separate colour horse/images.txt -o horse-sep.h5");
  col->callback([k] { run_colour(*k); });
}

}  // namespace aptk::cli
