// aptk separate interreflections: the direct and interreflected parts of camera images,
// by inverse light transport (aptk/acquisition/interreflections.h).
#include "aptk/acquisition.h"
#include "aptk/core.h"
#include "common.h"
#include "progress_bar.h"
#include "transport_common.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;
using namespace aptk::acquisition;

namespace {

struct InterreflectionArgs {
  std::string transport, image, output;
  InterreflectionOptions options;
  CommonFlags common;
};

/// views x h x w, the camera's images of every view; channels x views x h x w in colour
/// (T's row order, channel first).
Tensor<double> camera_images(const TransportFile& t, const Eigen::VectorXd& v) {
  Shape shape{std::size_t(t.camera_views), std::size_t(t.camera_height), std::size_t(t.camera_width)};
  std::vector<std::string> dims{"view", "y", "x"};
  if (t.channels > 1) shape.insert(shape.begin(), std::size_t(t.channels)), dims.insert(dims.begin(), "channel");
  Tensor<double> out(shape, dims);
  for (Eigen::Index i = 0; i < v.size(); ++i) out[std::size_t(i)] = v(i);
  return out;
}

/// View 0's values of every channel (the planes of its pixels).
Eigen::VectorXd first_view(const TransportFile& t, const Eigen::VectorXd& v) {
  const Eigen::Index nc = t.camera_pixels(), rows = t.channel_rows();
  Eigen::VectorXd out(nc * t.channels);
  for (int k = 0; k < t.channels; ++k) out.segment(k * nc, nc) = v.segment(k * rows, nc);
  return out;
}

void run_interreflections(InterreflectionArgs& a) {
  name_flags({{"InterreflectionOptions::lu_eps", "--lu-eps"}, {"InterreflectionOptions::batch", "--batch"}});
  std::vector<std::string> inputs{a.transport};
  if (!a.image.empty()) inputs.push_back(a.image);
  Outputs out(a.output, inputs);
  const TransportFile t = read_transport(h5::File::open(a.transport));
  Eigen::VectorXd image;
  if (a.image.empty()) {
    image = t.relight(Eigen::VectorXd::Ones(t.cols()));  // every projector pixel on
  } else {
    if (t.camera_views != 1)
      throw InputError(concat("--image: the transport has ", t.camera_views,
                              " camera views; leave --image out to separate their flood-lit images"));
    image = read_planes(a.image, t.camera_width, t.camera_height, t.channels, "--image");
  }
  ProgressBar bar(a.common.quiet || a.common.json);
  a.options.progress = bar.callback();
  a.options.threads = a.common.threads;
  const InterreflectionSplit s = cancel_interreflections(t, image, a.options);
  bar.finish();
  require_usable(s.summary);
  h5::write_atomically(out.result(), [&](h5::File& f) {
    f.write("/image", camera_images(t, image));
    f.write("/direct", camera_images(t, s.direct));
    f.write("/indirect", camera_images(t, s.indirect));
    f.write("/direct_transport", camera_images(t, s.direct_transport));
    f.set_attribute("/", "indirect_fraction", s.indirect_fraction);
    f.set_attribute("/", "negative_direct", std::int64_t(s.negative_direct));
    write_summary(f, "/", s.summary);
    write_provenance(f, "/", provenance(inputs));
  });
  // View 0: the image, its direct and its interreflected part, at one scale.
  const double k = display_scale(first_view(t, image));
  auto tile = [&](const Eigen::VectorXd& v, const std::string& caption) {
    Image img = light_image(first_view(t, v), t.camera_width, t.camera_height, t.channels, k);
    while (img.width < 160 && img.height < 160) img = enlarged(img);
    return with_caption(img, caption);
  };
  out.picture("interreflections.png", montage({tile(image, "image"), tile(s.direct, "direct"),
                                               tile(s.indirect, concat("interreflected: ", std::lround(1000 * s.indirect_fraction) / 10.0, "%"))},
                                              3));
  out.commit();
  nlohmann::json j = {{"output", a.output},
                      {"pictures", out.siblings()},
                      {"indirect_fraction", s.indirect_fraction},
                      {"negative_direct", s.negative_direct},
                      {"seconds", s.summary.total_seconds}};
  std::string text = concat("interreflections: ", std::lround(1000 * s.indirect_fraction) / 10.0,
                            "% of the image is interreflected light; ", s.summary.brief(), "\nwrote ", a.output, "\n");
  for (const auto& p : out.siblings()) text += "wrote " + p + "\n";
  if (s.negative_direct > 0)
    warn(a.common, concat(s.negative_direct, " of ", s.direct.size(),
                          " pixels have a negative direct part: there the pixels' footprints overlap, or noise, "
                          "and the first bounce is not diagonal as inverse light transport assumes"));
  report(a.common, j, text);
}

}  // namespace

void add_interreflections_command(CLI::App& app) {
  auto a = std::make_shared<InterreflectionArgs>();
  CLI::App* c = app.get_subcommand("separate")->add_subcommand(
      "interreflections", "Direct and interreflected light apart, by inverse light transport (Seitz et al. 2005)");
  c->add_option("transport", a->transport,
                "T.h5: a square (coaxial) transport, grey or RGB (split per channel), H-matrix or at most 8192 pixels")
      ->required();
  c->add_option("--image", a->image, "Camera image to separate (default: the flood-lit image T 1); RGB for a colour transport");
  c->add_option("--lu-eps", a->options.lu_eps, "H-LU truncation tolerance")->capture_default_str();
  c->add_option("--batch", a->options.batch, "Columns of the identity solved at once for diag(T^-1)")->capture_default_str();
  c->add_option("-o,--output", a->output,
                "Output SEP.h5 (/image, /direct, /indirect, /direct_transport: views x h x w, channels first in colour)")
      ->required();
  add_common_flags(c, a->common);
  c->callback([a] { run_interreflections(*a); });
}

}  // namespace aptk::cli
