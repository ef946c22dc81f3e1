// A transport in aptk view: relight with a painted pattern, the dual image under painted
// camera-side light, the pattern as a 16-bit PNG. The same calls as aptk relight and aptk dual.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>

#include "aptk/acquisition/transport_io.h"
#include "aptk/core/error.h"
#include "aptk/core/image.h"
#include "aptk/core/pictures.h"
#include "contents.h"

namespace aptk::view {

using acquisition::TransportFile;
using detail::concat;

namespace {

/// What a projector shows: the value clamped to [0, 1] and rounded to a 16-bit level, exactly
/// as the saved 16-bit pattern PNG is read back (so the page's image is aptk relight's).
Eigen::VectorXd projector_levels(const Eigen::VectorXd& v) {
  Eigen::VectorXd q(v.size());
  for (Eigen::Index i = 0; i < v.size(); ++i)
    q(i) = double(float(std::lround(std::clamp(v(i), 0.0, 1.0) * 65535.0)) / 65535.0f);
  return q;
}

std::string float32_bytes(const Eigen::VectorXd& v) {
  std::string out(std::size_t(v.size()) * sizeof(float), '\0');
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    const float x = float(v(i));
    std::memcpy(out.data() + std::size_t(i) * sizeof(float), &x, sizeof(float));
  }
  return out;
}

/// Figures of a light image for the page; `picture_scale` is what its PNG picture multiplies
/// the values by (aptk relight --exposure S makes the same picture).
std::string image_stats(const Eigen::VectorXd& v, double picture_scale) {
  Eigen::Index negative = 0;
  for (Eigen::Index i = 0; i < v.size(); ++i) negative += v(i) < 0;
  return nlohmann::json{{"negative_pixels", negative},
                        {"most_negative", std::min(0.0, v.size() ? v.minCoeff() : 0.0)},
                        {"largest", v.size() ? v.maxCoeff() : 0.0},
                        {"picture_scale", picture_scale}}
      .dump();
}

class TransportContent final : public Content {
 public:
  explicit TransportContent(TransportFile t) : t_(std::move(t)) {}

  std::string kind() const override { return "transport"; }

  nlohmann::json info() const override {
    nlohmann::json j{{"format", std::string(acquisition::to_string(t_.format))},
                     {"projector", {{"width", t_.projector_width}, {"height", t_.projector_height}, {"views", t_.projector_views}}},
                     {"camera", {{"width", t_.camera_width}, {"height", t_.camera_height}, {"views", t_.camera_views}}},
                     {"coaxial", t_.coaxial}};
    if (const auto* S = t_.sparse()) j["entries"] = S->nonZeros();
    return j;
  }

  Response handle(const Request& r) override {
    if (r.method == "POST" && r.path == "transport/relight") return relight(r);
    if (r.method == "POST" && r.path == "transport/dual") return dual(r);
    if (r.method == "POST" && r.path == "transport/pattern.png") {
      const Eigen::VectorXd p = projector_levels(float32_body(r.body, t_.projector_pixels(), "pattern"));
      Image img(t_.projector_width, t_.projector_height, 1);
      for (Eigen::Index i = 0; i < p.size(); ++i) img.pixels[std::size_t(i)] = float(p(i));
      return Response::png(encode_png(img, PngOptions{16, false}), "pattern.png");
    }
    if (r.method == "POST" && r.path == "transport/decode") return decode(r);
    return not_found(r);
  }

 private:
  Response relight(const Request& r) {
    const int pv = r.integer("projector_view", 0), cv = r.integer("camera_view", 0);
    const double exposure = r.number("exposure", 1.0);
    const Eigen::VectorXd y = t_.relight_view(projector_levels(float32_body(r.body, t_.projector_pixels(), "pattern")), pv, cv);
    // aptk relight --exposure E -o image.pfm
    return light_response(r, y, t_.camera_width, t_.camera_height, exposure, exposure * primal_scale(pv, cv), "relit");
  }

  Response dual(const Request& r) {
    const int pv = r.integer("projector_view", 0), cv = r.integer("camera_view", 0);
    const double exposure = r.number("exposure", 1.0);
    const Eigen::VectorXd light = float32_body(r.body, t_.camera_pixels(), "camera light");
    for (Eigen::Index i = 0; i < light.size(); ++i)
      if (light(i) < 0) throw InputError(concat("camera light: value ", i, " is ", light(i), ", expected >= 0"));
    const Eigen::VectorXd d = t_.dual_view(light, cv, pv);
    // aptk dual --exposure E -o image.pfm: the brightest pixel normalized to 1
    return light_response(r, d, t_.projector_width, t_.projector_height, exposure / std::max(1e-12, d.maxCoeff()),
                       exposure * dual_scale(pv, cv), "dual");
  }

  /// A light image as the page asks for it: linear PFM scaled by `linear` (format=pfm), else the
  /// sRGB picture scaled by `picture`; its figures in X-Aptk-Stats either way. An RGB
  /// transport's images are colour.
  Response light_response(const Request& r, const Eigen::VectorXd& v, int w, int h, double linear, double picture,
                          const std::string& stem) const {
    Response out;
    if (r.query.count("format") && r.query.at("format") == "pfm") {
      out.content_type = "application/octet-stream";
      out.body = encode_pfm(light_image(v, w, h, t_.channels, linear));
      out.filename = stem + ".pfm";
    } else {
      out = Response::png(encode_picture_png(light_image(v, w, h, t_.channels, picture)), r.query.count("download") ? stem + ".png" : "");
    }
    out.headers["X-Aptk-Stats"] = image_stats(v, picture);
    return out;
  }

  /// A picture file (PNG, PFM, EXR) as a plane of `width` x `height`, channels averaged, as
  /// aptk relight --pattern reads it.
  Response decode(const Request& r) {
    const int w = r.integer("width", 0), h = r.integer("height", 0);
    const std::string name = r.query.count("name") ? r.query.at("name") : "";
    const std::string ext = std::filesystem::path(name).extension().string();
    if (ext != ".png" && ext != ".pfm" && ext != ".exr")
      throw InputError(concat("load '", name, "': expected a .png, .pfm or .exr picture"));
    // The image readers take paths: the bytes go to a temporary file, removed on every way out.
    std::random_device device;
    struct Temporary {
      std::filesystem::path path;
      ~Temporary() {
        std::error_code ec;
        std::filesystem::remove(path, ec);
      }
    } tmp{std::filesystem::temp_directory_path() / concat("aptk-view-", device(), device(), ext)};
    {
      std::ofstream f(tmp.path, std::ios::binary);
      f.write(r.body.data(), std::streamsize(r.body.size()));
      if (!f) throw IoError(concat("load '", name, "': cannot write a temporary file"));
    }
    Image img;
    try {
      img = read_image(tmp.path.string());
    } catch (const InputError& e) {
      // The reader names the temporary; the user knows the file by its own name.
      std::string why = e.what();
      for (std::size_t at; (at = why.find(tmp.path.string())) != std::string::npos;) why.replace(at, tmp.path.string().size(), name);
      throw InputError(concat("load: ", why));
    }
    if (img.width != w || img.height != h)
      throw InputError(concat("load '", name, "': the picture is ", img.width, " x ", img.height, ", expected ", w, " x ", h));
    Response out;
    out.content_type = "application/octet-stream";
    out.body = float32_bytes(channel_mean(img));
    return out;
  }

  /// The picture scale of a view pair: the floodlit image's display_scale (a fixed scale, so
  /// that painting more light makes the picture brighter), like the acquisition's pictures.
  double primal_scale(int pv, int cv) {
    auto [it, fresh] = primal_scales_.try_emplace({pv, cv}, 1.0);
    if (fresh) it->second = display_scale(t_.relight_view(Eigen::VectorXd::Ones(t_.projector_pixels()), pv, cv));
    return it->second;
  }
  double dual_scale(int pv, int cv) {
    auto [it, fresh] = dual_scales_.try_emplace({pv, cv}, 1.0);
    if (fresh) it->second = display_scale(t_.dual_view(Eigen::VectorXd::Ones(t_.camera_pixels()), cv, pv));
    return it->second;
  }

  TransportFile t_;
  std::map<std::pair<int, int>, double> primal_scales_, dual_scales_;
};

}  // namespace

std::unique_ptr<Content> transport_content(const h5::File& file) {
  return std::make_unique<TransportContent>(acquisition::read_transport(file));
}

}  // namespace aptk::view
