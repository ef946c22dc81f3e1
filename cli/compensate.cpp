// aptk compensate: the projector pattern that makes the camera see a target image
// through a measured transport (aptk/acquisition/compensation.h).
#include <iostream>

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

struct CompensateArgs {
  std::string transport, target, output;
  double target_scale = 1.0;
  CompensationOptions options;
  CommonFlags common;
};

void run_compensate(CompensateArgs& a) {
  name_flags({{"CompensationOptions::black", "--black"},
              {"CompensationOptions::white", "--white"},
              {"BoundedLeastSquaresOptions::regularization", "--regularization"},
              {"BoundedLeastSquaresOptions::max_iterations", "--max-iterations"},
              {"BoundedLeastSquaresOptions::tolerance", "--tolerance"}});
  Outputs out(a.output, {a.transport, a.target});
  const bool png = a.output.size() > 4 && a.output.compare(a.output.size() - 4, 4, ".png") == 0;
  if (png && (a.options.black < 0 || a.options.white > 1))
    throw InputError(concat("a PNG pattern holds values in [0, 1]; the range [", a.options.black, ", ", a.options.white,
                            "] needs a .pfm or .exr output"));
  const TransportFile t = read_transport(h5::File::open(a.transport));
  check_view(a.options.projector_view, t.projector_views, "--projector-view");
  check_view(a.options.camera_view, t.camera_views, "--camera-view");
  if (!(a.target_scale > 0) || !std::isfinite(a.target_scale))
    throw InputError(concat("--target-scale ", a.target_scale, ": expected a finite number > 0"));
  const Eigen::VectorXd target = a.target_scale * read_planes(a.target, t.camera_width, t.camera_height, t.channels, "--target");
  ProgressBar bar(a.common.quiet || a.common.json);
  a.options.progress = bar.callback();
  a.options.threads = a.common.threads;
  const Compensation c = compensate(t, target, a.options);
  bar.finish();
  require_usable(c.summary);

  // The pattern itself, as `aptk relight --pattern` reads it back: 16-bit linear PNG or PFM/EXR.
  const Image pattern = gray_image(c.pattern, t.projector_width, t.projector_height, 1.0);
  if (png) {
    write_png(out.result(), pattern, PngOptions{16, false});
  } else {
    write_image(out.result(), pattern);
  }
  // Target and predictions share one display scale (from all three: a uniform target alone
  // would map to white), so they compare by eye.
  Eigen::VectorXd shown(target.size() + c.predicted.size() + c.uniform_predicted.size());
  shown << target, c.predicted, c.uniform_predicted;
  const double k = display_scale(shown);
  auto big = [](Image img) {
    while (img.width < 160 && img.height < 160) img = enlarged(img);
    return img;
  };
  out.picture("compensation.png",
              montage({with_caption(big(light_image(target, t.camera_width, t.camera_height, t.channels, k)), "target"),
                       with_caption(big(gray_image((c.pattern.array() - a.options.black) / (a.options.white - a.options.black),
                                                   t.projector_width, t.projector_height, 1.0)),
                                    "pattern"),
                       with_caption(big(light_image(c.predicted, t.camera_width, t.camera_height, t.channels, k)),
                                    concat("seen: error ", std::lround(1000 * c.relative_error) / 10.0, "%",
                                           c.unreachable_pixels ? concat(" (", std::lround(1000 * c.reachable_relative_error) / 10.0, "% reachable)") : std::string())),
                       with_caption(big(light_image(c.uniform_predicted, t.camera_width, t.camera_height, t.channels, k)),
                                    "uniform grey")},
                      4));
  out.commit();

  nlohmann::json j = {{"output", a.output},
                      {"pictures", out.siblings()},
                      {"relative_error", c.relative_error},
                      {"reachable_relative_error", c.reachable_relative_error},
                      {"uniform_relative_error", c.uniform_relative_error},
                      {"uniform_level", c.uniform_level},
                      {"unreachable_pixels", c.unreachable_pixels},
                      {"at_black", c.at_black},
                      {"at_white", c.at_white},
                      {"iterations", c.summary.iterations},
                      {"status", std::string(to_string(c.summary.status))},
                      {"message", c.summary.message},
                      {"seconds", c.summary.total_seconds}};
  std::string text = concat("compensation: relative error ", c.relative_error, ", ", c.reachable_relative_error,
                            " where the projector reaches (the best uniform pattern, level ", c.uniform_level, ": ",
                            c.uniform_relative_error, "); ", c.at_black, " projector pixels at black, ", c.at_white,
                            " at white\n", c.summary.brief(), "\nwrote ", a.output, "\n");
  for (const auto& p : out.siblings()) text += "wrote " + p + "\n";
  if (c.unreachable_pixels > 0)
    warn(a.common, concat(c.unreachable_pixels, " of ", target.size(),
                          " camera pixels ask for more light than a white pattern gives there (or less than a black one): "
                          "no pattern can show them; lower --target-scale to bring the target within the projector's range"));
  report(a.common, j, text);
}

}  // namespace

void add_compensate_command(CLI::App& app) {
  auto a = std::make_shared<CompensateArgs>();
  CLI::App* c = app.add_subcommand(
      "compensate", "The projector pattern that makes the camera see a target image, through a measured transport");
  c->add_option("transport", a->transport, "T.h5 (CSR, H-matrix or dense)")->required();
  c->add_option("--target", a->target,
                "Target camera image (camera size; read as aptk relight reads a pattern: PNG code values, PFM/EXR linear)")
      ->required();
  c->add_option("--target-scale", a->target_scale, "Scale of the target's values (into the transport's radiance units)")
      ->capture_default_str();
  c->add_option("--projector-view", a->options.projector_view, "Projector that shows the pattern")->capture_default_str();
  c->add_option("--camera-view", a->options.camera_view, "Camera that should see the target")->capture_default_str();
  c->add_option("--black", a->options.black, "The projector's darkest pixel value")->capture_default_str();
  c->add_option("--white", a->options.white, "The projector's brightest pixel value")->capture_default_str();
  c->add_option("--regularization", a->options.regularization,
                "Tikhonov weight on the pattern, in units of ||T||_F^2 / projector pixels")
      ->capture_default_str();
  c->add_option("--max-iterations", a->options.max_iterations, "Projected-gradient iterations at most")->capture_default_str();
  c->add_option("--tolerance", a->options.tolerance, "Stop when the projected gradient falls below this fraction of its start")
      ->capture_default_str();
  c->add_option("-o,--output", a->output, "The pattern (.png 16-bit, .pfm/.exr linear); a -compensation.png beside it")
      ->required();
  add_common_flags(c, a->common);
  c->callback([a] { run_compensate(*a); });
}

}  // namespace aptk::cli
