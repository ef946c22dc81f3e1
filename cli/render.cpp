// aptk render sphere: lit-sphere pictures of any BRDF.

#include "aptk/core.h"
#include "common.h"
#include "verbs.h"

namespace aptk::cli {

namespace {
struct SphereArgs {
  std::string brdf, output, light = "1,1,1", view = "0,0,1";
  int size = 256;
  double exposure = 1.0;
  CommonFlags common;
};

void run_sphere(const SphereArgs& a) {
  check_writable_output(a.output, {a.brdf});
  const BrdfPtr brdf = load_brdf(a.brdf);
  SphereOptions o;
  o.size = a.size;
  o.light = parse_direction(a.light, "--light");
  o.view = parse_direction(a.view, "--view");
  o.exposure = a.exposure;
  write_picture(a.output, render_sphere(*brdf, o));
  report(a.common, {{"brdf", brdf->name()}, {"output", a.output}}, "wrote " + a.output + " (" + brdf->name() + ")");
}
}  // namespace

void add_render_command(CLI::App& app) {
  CLI::App* c = app.add_subcommand("render", "Render pictures of BRDFs");
  c->require_subcommand(1);
  auto a = std::make_shared<SphereArgs>();
  CLI::App* s = c->add_subcommand("sphere", "A lit sphere of a BRDF (measured, fitted or analytic)");
  s->footer("--brdf: MODEL=p1,p2,... | FILE.binary (MERL) | TABLE.h5 | FIT.h5 | FILE.h5:/params-dataset\n"
            "Directions: x,y,z or theta,phi in degrees. PNG output is sRGB-encoded; .pfm/.exr stay linear.\n"
            "Example: aptk render sphere --brdf lambertian+ward=0.3,0.3,0.3,0.2,0.2,0.2,0.1 --light 40,0 -o s.png");
  s->add_option("--brdf", a->brdf, "The BRDF")->required();
  s->add_option("--light", a->light, "Direction toward the light")->capture_default_str();
  s->add_option("--view", a->view, "Direction toward the camera")->capture_default_str();
  s->add_option("--size", a->size, "Pixels across")->capture_default_str();
  s->add_option("--exposure", a->exposure, "Radiance scale")->check(positive_finite())->capture_default_str();
  s->add_option("-o,--output", a->output, "Output image (.png, .pfm, .exr)")->required();
  add_common_flags(s, a->common, false);
  s->callback([a] { run_sphere(*a); });
}

}  // namespace aptk::cli
