#include "aptk/algorithms/photometric_stereo_io.h"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "aptk/algorithms/factorization_io.h"
#include "aptk/algorithms/reflectance_sharing_io.h"
#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
namespace fs = std::filesystem;

ImageEncoding parse_image_encoding(const std::string& name) {
  if (name == "auto") return ImageEncoding::Auto;
  if (name == "srgb") return ImageEncoding::Srgb;
  if (name == "linear") return ImageEncoding::Linear;
  throw InputError("image encoding '" + name + "': expected auto, srgb or linear");
}

namespace {

/// A file whose name says "mask" (any case): a folder's mask, never one of its images.
bool names_a_mask(const std::string& name) {
  std::string l = fs::path(name).filename().string();
  for (char& c : l) c = char(std::tolower(static_cast<unsigned char>(c)));
  return l.find("mask") != std::string::npos;
}

std::string lower_extension(const fs::path& p) {
  std::string e = p.extension().string();
  for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

bool is_image_file(const fs::path& p) {
  const std::string e = lower_extension(p);
  return e == ".png" || e == ".pfm" || e == ".exr";
}

/// "img10" after "img9": runs of digits compare as numbers.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      const std::string x = a.substr(i, i2 - i), y = b.substr(j, j2 - j);
      const std::string xs = x.substr(std::min(x.find_first_not_of('0'), x.size())),
                        ys = y.substr(std::min(y.find_first_not_of('0'), y.size()));
      if (xs.size() != ys.size()) return xs.size() < ys.size();
      if (xs != ys) return xs < ys;
      i = i2;
      j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

struct Decoded {
  Image image;
  int bits = 0;  // PNG code bits, 0 for float formats
};

Decoded read_decoded(const std::string& path) {
  Decoded d;
  if (lower_extension(path) == ".png") d.image = read_png(path, &d.bits);
  else d.image = read_image(path);
  return d;
}

}  // namespace

std::vector<char> read_mask_image(const std::string& path, int height, int width) {
  const Image m = read_decoded(path).image;
  if (m.width != width || m.height != height)
    throw InputError(concat("mask '", path, "' is ", m.width, " x ", m.height, ", the images ", width, " x ", height));
  std::vector<char> mask(std::size_t(width) * std::size_t(height));
  const int colour = m.channels == 2 || m.channels == 4 ? m.channels - 1 : m.channels;
  for (std::size_t p = 0; p < mask.size(); ++p) {
    double v = 0;
    for (int c = 0; c < colour; ++c) v += m.pixels[p * std::size_t(m.channels) + std::size_t(c)];
    mask[p] = v / colour > 0.5;
  }
  return mask;
}

Image read_linear_image(const std::string& path, ImageEncoding encoding) {
  Decoded d = read_decoded(path);
  if (encoding == ImageEncoding::Srgb || (encoding == ImageEncoding::Auto && d.bits == 8)) decode_srgb(d.image);
  return std::move(d.image);
}

Eigen::MatrixXd colour_values(const Image& img, const std::string& path) {
  const int colour = img.channels == 2 || img.channels == 4 ? img.channels - 1 : img.channels;
  Eigen::MatrixXd v(Index(img.width) * img.height, colour);
  for (Index p = 0; p < v.rows(); ++p)
    for (int c = 0; c < colour; ++c) v(p, c) = img.pixels[std::size_t(p) * std::size_t(img.channels) + std::size_t(c)];
  if (!v.allFinite()) throw InputError("image '" + path + "' holds NaN or infinite values");
  return v;
}

Eigen::Matrix3Xd read_lights_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError("lights file '" + path + "' cannot be opened");
  std::vector<Eigen::Vector3d> lights;
  std::string line;
  long expected = -1;
  for (int number = 1; std::getline(in, line); ++number) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    std::istringstream s(line);
    std::vector<double> v;
    for (double x; s >> x;) v.push_back(x);
    if (!s.eof()) throw InputError(concat("lights file '", path, "' line ", number, ": expected numbers, got '", line, "'"));
    if (v.empty()) continue;
    if (v.size() == 1 && lights.empty() && expected < 0 && v[0] >= 1 && v[0] == std::floor(v[0])) {
      expected = long(v[0]);
      continue;
    }
    if (v.size() != 3) throw InputError(concat("lights file '", path, "' line ", number, ": ", v.size(), " numbers, expected x y z"));
    const Eigen::Vector3d d(v[0], v[1], v[2]);
    const double length = d.allFinite() ? d.stableNorm() : 0.0;  // stable: 1e300 or 1e-200 are directions too
    if (!(length > 0) || !std::isfinite(length))
      throw InputError(concat("lights file '", path, "' line ", number, ": '", line, "' is not a direction"));
    lights.push_back(d / length);
  }
  if (lights.empty()) throw InputError("lights file '" + path + "' holds no directions");
  if (expected >= 0 && long(lights.size()) != expected)
    throw InputError(concat("lights file '", path, "' announces ", expected, " lights and holds ", lights.size()));
  Eigen::Matrix3Xd out(3, Index(lights.size()));
  for (std::size_t i = 0; i < lights.size(); ++i) out.col(Index(i)) = lights[i];
  return out;
}

void write_lights_file(const std::string& path, const Eigen::Matrix3Xd& lights) {
  write_file_atomically(path, [&](std::ostream& out) {
    out << lights.cols() << "\n";
    out.precision(9);
    for (Index j = 0; j < lights.cols(); ++j) out << lights(0, j) << " " << lights(1, j) << " " << lights(2, j) << "\n";
  });
}

ImageSet read_image_set(const std::string& source, const ImageSetOptions& o) {
  ImageSet set;
  std::string mask_file = o.mask;
  fs::path base;
  std::error_code ec;
  if (fs::is_directory(source, ec)) {
    base = source;
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(source))
      if (e.is_regular_file() && is_image_file(e.path())) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end(), natural_less);
    for (const auto& n : names) {
      if (names_a_mask(n)) {
        if (mask_file.empty()) mask_file = (base / n).string();
      } else {
        set.files.push_back((base / n).string());
      }
    }
    if (set.files.empty()) throw InputError("folder '" + source + "' holds no images (.png, .pfm, .exr)");
  } else {
    std::ifstream in(source);
    if (!in) throw InputError("image list '" + source + "' cannot be opened (expected a list file or a folder)");
    base = fs::path(source).parent_path();
    std::vector<std::string> names;
    std::string line;
    long expected = -1;
    for (int number = 1; std::getline(in, line); ++number) {
      if (std::any_of(line.begin(), line.end(), [](char c) { return c != '\t' && c != '\r' && static_cast<unsigned char>(c) < 0x20; }))
        throw InputError(concat("image list '", source, "' line ", number,
                                ": holds binary data; expected a text file of image names (an HDF5 file or an image is no list)"));
      const auto a = line.find_first_not_of(" \t\r"), b = line.find_last_not_of(" \t\r");
      if (a == std::string::npos || line[a] == '#') continue;
      line = line.substr(a, b - a + 1);
      if (names.empty() && expected < 0 && std::all_of(line.begin(), line.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); })) {
        expected = std::stol(line);
        continue;
      }
      names.push_back(line);
    }
    if (expected >= 0) {
      if (long(names.size()) < expected)
        throw InputError(concat("image list '", source, "' announces ", expected, " images and names ", names.size()));
      if (long(names.size()) > expected + 1)
        throw InputError(concat("image list '", source, "' announces ", expected, " images and names ", names.size(),
                                " files (the images and at most a mask)"));
      if (long(names.size()) == expected + 1) {
        if (mask_file.empty()) mask_file = (base / names.back()).string();
        names.pop_back();
      }
    }
    if (expected < 0 && !names.empty() && names_a_mask(names.back())) {  // no count: a last file named *mask* is the mask
      if (mask_file.empty()) mask_file = (base / names.back()).string();
      names.pop_back();
    }
    // A mask's file among the images (a count that does not leave room for it, or no count)
    // would be read as one more light's image.
    for (const auto& n : names)
      if (names_a_mask(n))
        throw InputError(concat("image list '", source, "': '", n, "' is named as a mask but stands among the images (",
                                expected >= 0 ? concat("the list announces ", expected, " images") : std::string("no count given"),
                                "); expected the count of images on the first line and the mask after them"));
    for (const auto& n : names) set.files.push_back(fs::path(n).is_absolute() ? n : (base / n).string());
    if (set.files.empty()) throw InputError("image list '" + source + "' names no images");
  }
  // Lights: given, else lights.txt beside the images or one folder up.
  set.lights_file = o.read_lights ? o.lights : std::string();
  if (o.read_lights && set.lights_file.empty())
    for (const fs::path& p : {base / "lights.txt", base.parent_path() / "lights.txt"})
      if (fs::is_regular_file(p, ec)) {
        set.lights_file = p.string();
        break;
      }
  if (o.read_lights && set.lights_file.empty())
    throw InputError("no lights for '" + source + "': give a lights file (no lights.txt beside the images or above them)");
  if (o.read_lights) set.images.lights = read_lights_file(set.lights_file);
  if (o.read_lights && Index(set.files.size()) != set.images.lights.cols())
    throw InputError(concat("'", source, "' has ", set.files.size(), " images but '", set.lights_file, "' ",
                            set.images.lights.cols(), " lights"));

  for (std::size_t i = 0; i < set.files.size(); ++i) {
    Decoded d = read_decoded(set.files[i]);
    Image& img = d.image;
    if (i == 0) {
      set.width = img.width;
      set.height = img.height;
      set.images.noise.code_bits = d.bits;
    } else if (img.width != set.width || img.height != set.height) {
      throw InputError(concat("image '", set.files[i], "' is ", img.width, " x ", img.height, ", expected ", set.width,
                              " x ", set.height, " as '", set.files[0], "'"));
    } else if (d.bits != set.images.noise.code_bits) {
      // One noise model (and under Auto one decoding) serves the whole set.
      const auto coding = [](int bits) { return bits > 0 ? concat(bits, "-bit PNG") : std::string("floating point"); };
      throw InputError(concat("image '", set.files[i], "' is ", coding(d.bits), ", expected ", coding(set.images.noise.code_bits),
                              " as '", set.files[0], "' (the images of one set must be coded alike)"));
    }
    const bool srgb = o.encoding == ImageEncoding::Srgb || (o.encoding == ImageEncoding::Auto && d.bits == 8);
    if (srgb) decode_srgb(img);
    if (i == 0) set.images.noise.srgb = srgb;
    const Image rgb = to_rgb(img);
    Eigen::MatrixX3d r(Index(rgb.width) * rgb.height, 3);
    for (Index p = 0; p < r.rows(); ++p)
      for (int c = 0; c < 3; ++c) r(p, c) = rgb.pixels[std::size_t(p) * std::size_t(rgb.channels) + std::size_t(c)];
    if (!r.allFinite()) throw InputError("image '" + set.files[i] + "' holds NaN or infinite values");
    set.images.radiance.push_back(std::move(r));
  }
  set.images.views = Eigen::Matrix3Xd::Zero(3, Index(set.files.size()));
  set.images.views.row(2).setOnes();
  set.mask_file = mask_file;
  set.mask = mask_file.empty() ? std::vector<char>(std::size_t(set.width) * std::size_t(set.height), 1)
                               : read_mask_image(mask_file, set.height, set.width);
  return set;
}

void write_photometric_stereo(h5::File& f, const PhotometricStereoResult& r, const ImageSet& set) {
  const ShapeGeometry& g = r.geometry;
  const std::size_t h = std::size_t(g.height), w = std::size_t(g.width), P = h * w;
  write_shape_geometry(f, g);
  Tensor<double> albedo({h, w, 3}, {"y", "x", "channel"}), depth({h, w}, {"y", "x"}), residual({h, w}, {"y", "x"});
  Tensor<std::int64_t> used({h, w}, {"y", "x"});
  for (std::size_t p = 0; p < P; ++p) {
    for (int c = 0; c < 3; ++c) albedo[p * 3 + std::size_t(c)] = r.albedo(Index(p), c);
    depth[p] = r.depth(Index(p));
    residual[p] = r.residual(Index(p));
    used[p] = r.lights_used(Index(p));
  }
  f.write("/albedo", albedo);
  f.write("/depth", depth);
  f.write("/residual", residual);
  f.write("/lights_used", used);
  // The images as if every light were uniform with intensity 1: what the geometry was solved for.
  write_shape_images(f, r.equalized(set.images), g.height, g.width);
  Tensor<double> e({std::size_t(r.intensities.size())}, {"light"});
  for (Index j = 0; j < r.intensities.size(); ++j) e[std::size_t(j)] = r.intensities(j);
  f.write("/light_intensities", e);
  Tensor<double> gradients({std::size_t(r.light_gradients.rows()), 2}, {"light", "uv"});
  gradients.matrix(1) = r.light_gradients;
  f.write("/light_gradients", gradients);
  f.set_attribute("/light_gradients", "meaning",
                  "light j's irradiance at a pixel is light_intensities[j] * exp(g_u u + g_v v), u = (x + 1/2 - W/2) / "
                  "max(W, H), v = (H/2 - y - 1/2) / max(W, H), x the column and y the row");
  f.set_attribute("/images", "divided_by", "/light_intensities and /light_gradients");
  write_summary(f, "/geometry", r.summary);
}

void write_basis_brdf_stereo(h5::File& f, const BasisBrdfStereoResult& r, int height, int width) {
  const std::size_t h = std::size_t(height), w = std::size_t(width), P = h * w, K = r.materials.size();
  if (std::size_t(r.weights.rows()) != P || std::size_t(r.weights.cols()) != 3 * (K + 1))
    throw InputError(concat("basis-BRDF stereo result: ", r.weights.rows(), " x ", r.weights.cols(), " weights for ", P,
                            " pixels and ", K, " materials"));
  Tensor<double> weights({h, w, K + 1, 3}, {"y", "x", "material", "channel"}), residual({h, w}, {"y", "x"}),
      lambertian({h, w}, {"y", "x"});
  for (std::size_t p = 0; p < P; ++p) {
    for (std::size_t k = 0; k < 3 * (K + 1); ++k) weights[p * 3 * (K + 1) + k] = r.weights(Index(p), Index(k));
    residual[p] = r.residual(Index(p));
    lambertian[p] = r.lambertian_residual(Index(p));
  }
  f.write("/basis/weights", weights);
  f.write("/basis/residual", residual);
  f.write("/basis/lambertian_residual", lambertian);
  for (std::size_t k = 0; k < K; ++k) {
    const std::string ds = "/basis/materials/" + std::to_string(k);
    f.write_vector(ds, Eigen::Map<const Eigen::VectorXd>(r.materials[k].data(), Index(r.materials[k].size())));
    f.set_attribute(ds, "model", r.model.spec());
  }
  write_history(f, "/basis/history", r.history);
  write_summary(f, "/basis", r.summary);
}

}  // namespace aptk
