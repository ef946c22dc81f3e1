// aptk tree: build, render and edit inverse shade trees.
#include <charconv>
#include <cmath>
#include <fstream>
#include <iostream>
#include <numbers>
#include <sstream>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "aptk/datasets/svbrdf.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

using detail::concat;

namespace {

Image scaled(Image img, double exposure) {
  for (float& v : img.pixels) v = float(v * exposure);
  return img;
}

// ---------------------------------------------------------------------------
// build

struct BuildArgs {
  std::string input, output, shape;
  int materials = 0, terms = 0, curve_terms = 0;
  double sparsity = -1;
  double exposure = 1.0;
  bool no_pictures = false;
  CommonFlags common;
};

void run_build(const BuildArgs& a) {
  name_flags({{"TreeShape::materials", "--materials"}, {"TreeShape::terms", "--terms"},
              {"TreeShape::curve_terms", "--curve-terms"}, {"TreeShape::sparsity", "--sparsity"}});
  Outputs out(a.output, {a.input, a.shape});
  TreeShape shape;
  if (!a.shape.empty()) {
    std::ifstream in(a.shape);
    if (!in) throw InputError(concat("--shape '", a.shape, "': cannot be read"));
    std::stringstream text;
    text << in.rdbuf();
    shape = TreeShape::from_json(text.str(), a.shape);
  }
  if (a.materials > 0) shape.materials = a.materials;
  if (a.terms > 0) shape.terms = a.terms;
  if (a.curve_terms > 0) shape.curve_terms = a.curve_terms;
  if (a.sparsity >= 0) shape.sparsity = a.sparsity;
  shape.validate();
  const datasets::SvbrdfMatrix s = datasets::read_svbrdf_matrix(a.input);
  ProgressBar bar(a.common.quiet);
  ShadeTreeOptions o;
  o.shape = shape;
  o.threads = a.common.threads;
  o.progress = bar.callback();
  const ShadeTree tree = build_shade_tree(s.values, s.lights, s.views, s.height, s.width, o);
  bar.finish();
  require_usable(tree.summary);
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_shade_tree(f, tree);
    f.set_attribute("/", "input", a.input);
    write_provenance(f, "/", provenance({a.input}));
  });
  if (!a.no_pictures) {
    out.map("weights.png", weight_map_montage(tree.weights, tree.height, tree.width, false, "material "));
    out.picture("spheres.png", shade_tree_spheres(tree, 160, a.exposure));
    out.map("curves.png", shade_tree_curve_plot(tree));
  }
  out.commit();
  const std::vector<std::string>& pictures = out.siblings();
  const double e1 = tree.level_errors.at(0), e = tree.level_errors.at(1);
  if (const std::size_t at = tree.summary.message.find("energy bounds are active"); at != std::string::npos)
    warn(a.common, tree.summary.message.substr(tree.summary.message.find("; level 1: ") + 11));
  std::string text = concat("shade tree of ", shape.materials, " materials in ", tree.summary.total_seconds,
                            " s: relative error ", e1, " after level 1 (weights x basis BRDFs), ", e,
                            " for the whole tree (1D curves)\nwrote ", a.output, "\n");
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common,
         {{"materials", shape.materials}, {"level1_relative_error", e1}, {"tree_relative_error", e},
          {"seconds", tree.summary.total_seconds}, {"message", tree.summary.message},
          {"shape", nlohmann::json::parse(shape.to_json())}, {"output", a.output}, {"pictures", pictures}},
         text);
}

// ---------------------------------------------------------------------------
// render

struct RenderArgs {
  std::string input, output, light = "30,0", view = "0,0,1";
  int sphere = -1, size = 256;
  double exposure = 1.0;
  CommonFlags common;
};

void run_render(const RenderArgs& a, bool sphere_given) {
  check_writable_output(a.output, {a.input});
  const ShadeTree t = read_shade_tree(h5::File::open(a.input));
  Image img;
  if (sphere_given) {
    if (a.sphere < 0 || a.sphere >= int(t.basis.size()))
      throw InputError(concat("--sphere ", a.sphere, ": the tree has materials 0..", t.basis.size() - 1));
    SphereOptions so;
    so.size = a.size;
    so.light = parse_direction(a.light, "--light");
    so.view = parse_direction(a.view, "--view");
    so.exposure = a.exposure;
    img = render_sphere(*t.basis_brdf(a.sphere), so);
  } else {
    img = scaled(t.render(parse_direction(a.light, "--light"), parse_direction(a.view, "--view")), a.exposure);
  }
  write_picture(a.output, img);
  report(a.common, {{"output", a.output}}, "wrote " + a.output);
}

// ---------------------------------------------------------------------------
// edit

struct EditArgs {
  std::string input, output;
  std::vector<std::string> curves, weights, warps, swaps;
  bool no_pictures = false;
  double exposure = 1.0;
  CommonFlags common;
};

std::pair<std::string, std::string> split_assignment(const std::string& s, const char* flag) {
  const std::size_t eq = s.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == s.size())
    throw InputError(concat(flag, " '", s, "': expected TARGET=VALUE"));
  return {s.substr(0, eq), s.substr(eq + 1)};
}

int parse_index(const std::string& s, const std::string& what, const char* flag) {
  int v = -1;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size() || v < 0)
    throw InputError(concat(flag, ": ", what, " '", s, "' is not a non-negative integer"));
  return v;
}

/// A curve from FILE.h5:/dataset or a text file of numbers (whitespace or commas).
Eigen::VectorXd read_curve(const std::string& spec) {
  const auto file_dataset = h5::parse_dataset_spec(spec);  // no structured binding: clang 16 cannot capture one with OpenMP
  std::string file = file_dataset.first, dataset = file_dataset.second;
  if (!dataset.empty()) return h5::File::open(file).read_vector(dataset);
  std::ifstream in(spec);
  if (!in) throw InputError(concat("--curve: '", spec, "' cannot be read"));
  std::vector<double> v;
  std::string token;
  int line = 1;
  char c;
  auto flush = [&] {
    if (token.empty()) return;
    double x = 0;
    const auto r = std::from_chars(token.data(), token.data() + token.size(), x);
    if (r.ec != std::errc() || r.ptr != token.data() + token.size() || !std::isfinite(x))
      throw InputError(concat("--curve: '", spec, "' line ", line, ": '", token, "' is not a finite number"));
    v.push_back(x);
    token.clear();
  };
  while (in.get(c)) {
    if (c == '#') {  // comment to the end of the line
      flush();
      while (in.get(c) && c != '\n') {}
      ++line;
    } else if (std::isspace(static_cast<unsigned char>(c)) || c == ',') {
      flush();
      if (c == '\n') ++line;
    } else {
      token.push_back(c);
    }
  }
  flush();
  return Eigen::Map<Eigen::VectorXd>(v.data(), Eigen::Index(v.size()));
}

void run_edit(const EditArgs& a) {
  std::vector<std::string> inputs{a.input};
  for (const auto* list : {&a.curves, &a.weights})
    for (const std::string& e : *list) inputs.push_back(e.substr(e.find('=') + 1));
  Outputs out(a.output, inputs);
  const ShadeTree original = read_shade_tree(h5::File::open(a.input));
  std::vector<ShadeTreeEdit> edits;
  for (const std::string& c : a.curves) {
    auto [target, file] = split_assignment(c, "--curve");
    // K/J/h: the theta_h curve of term J; K/J/L: the theta_d curve of its curve term L.
    const std::size_t s1 = target.find('/'), s2 = s1 == std::string::npos ? s1 : target.find('/', s1 + 1);
    if (s2 == std::string::npos) throw InputError(concat("--curve '", c, "': expected K/J/h=FILE or K/J/L=FILE"));
    ShadeTreeEdit e;
    e.kind = ShadeTreeEdit::Kind::Curve;
    e.material = parse_index(target.substr(0, s1), "material", "--curve");
    e.term = parse_index(target.substr(s1 + 1, s2 - s1 - 1), "term", "--curve");
    const std::string last = target.substr(s2 + 1);
    e.curve_term = last == "h" ? -1 : parse_index(last, "curve term", "--curve");
    e.values = read_curve(file);
    edits.push_back(std::move(e));
  }
  for (const std::string& w : a.warps) {
    auto [target, value] = split_assignment(w, "--shinier");
    ShadeTreeEdit e;
    e.kind = ShadeTreeEdit::Kind::Shinier;
    const auto r = std::from_chars(value.data(), value.data() + value.size(), e.factor);
    if (r.ec != std::errc() || r.ptr != value.data() + value.size())
      throw InputError(concat("--shinier '", w, "': '", value, "' is not a number"));
    e.material = parse_index(target, "material", "--shinier");
    edits.push_back(std::move(e));
  }
  for (const std::string& w : a.weights) {
    auto [target, file] = split_assignment(w, "--weights");
    ShadeTreeEdit e;
    e.kind = ShadeTreeEdit::Kind::Weights;
    e.material = parse_index(target, "material", "--weights");
    const Image img = read_image(file);
    if (img.width != original.width || img.height != original.height)
      throw InputError(concat("--weights '", w, "': the picture is ", img.width, "x", img.height,
                              ", the tree's texel grid is ", original.width, "x", original.height));
    e.values.resize(Eigen::Index(original.width) * original.height);
    for (int y = 0; y < original.height; ++y)
      for (int x = 0; x < original.width; ++x) e.values(Eigen::Index(y) * original.width + x) = img.at(x, y, 0);
    edits.push_back(std::move(e));
  }
  for (const std::string& s : a.swaps) {
    const std::size_t comma = s.find(',');
    if (comma == std::string::npos) throw InputError(concat("--swap '", s, "': expected K1,K2"));
    ShadeTreeEdit e;
    e.kind = ShadeTreeEdit::Kind::Swap;
    e.material = parse_index(s.substr(0, comma), "material", "--swap");
    e.other = parse_index(s.substr(comma + 1), "material", "--swap");
    edits.push_back(std::move(e));
  }
  if (edits.empty()) throw InputError("tree edit: nothing to do; give --curve, --shinier, --weights or --swap");
  const ShadeTree t = apply_edits(original, edits);
  save_edited_shade_tree(out.result(), t, a.input, provenance({a.input}));
  if (!a.no_pictures) out.picture("spheres.png", shade_tree_spheres(t, 160, a.exposure));
  out.commit();
  const std::vector<std::string>& pictures = out.siblings();
  std::string text;
  std::vector<std::string> done;
  for (const auto& e : edits) {
    done.push_back(e.describe());
    text += "edited " + done.back() + "\n";
  }
  text += "wrote " + a.output + "\n";
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common, {{"edits", done}, {"output", a.output}, {"pictures", pictures}}, text);
}

}  // namespace

void add_tree_command(CLI::App& app) {
  CLI::App* c = app.add_subcommand("tree", "Inverse shade trees: build, render and edit");
  c->require_subcommand(1);

  auto b = std::make_shared<BuildArgs>();
  CLI::App* build = c->add_subcommand("build", "Factor an SVBRDF into weight maps, basis BRDFs and 1D curves");
  build->footer(
      "Level 1: ACLS (weights >= 0 summing to 1, pairwise sparsity, energy-conserving basis BRDFs).\n"
      "Level 2: each basis BRDF in the half/difference domain ~ sum_j f_j(theta_h) g_j(theta_d, phi_d).\n"
      "Level 3: each g_j ~ sum_l a_l(theta_d) b_l(phi_d). The shape JSON takes the keys materials, terms,\n"
      "curve_terms, theta_h_bins, theta_d_bins, phi_d_bins, monotone_theta_h, weight_sum (equal|at_most|none),\n"
      "sparsity, energy_conservation, iterations, curve_ridge; flags override it.\n"
      "Writes TREE.h5 and TREE-weights.png, TREE-spheres.png, TREE-curves.png.\n"
      "Example: aptk tree build svbrdf.h5 --materials 4 -o tree.h5");
  build->add_option("input", b->input, "SVBRDF.h5 (/svbrdf with /lights and /views)")->required();
  build->add_option("-o,--output", b->output, "Output TREE.h5")->required();
  build->add_option("--materials", b->materials, "Basis materials K (default 4)")->check(integer_range(1, 100000, "materials"));
  build->add_option("--shape", b->shape, "Tree shape as a JSON file");
  build->add_option("--terms", b->terms, "2D factors per material (default 6)")->check(integer_range(1, 100000, "factors"));
  build->add_option("--curve-terms", b->curve_terms, "1D terms per 2D factor (default 2)")->check(integer_range(1, 100000, "terms"));
  build->add_option("--sparsity", b->sparsity, "Level-1 sparsity relative to the data (default 0.004)")
      ->check(non_negative_finite());
  build->add_option("--exposure", b->exposure, "Radiance scale of the sphere pictures")->check(positive_finite())->capture_default_str();
  build->add_flag("--no-pictures", b->no_pictures, "Do not write PNG pictures");
  add_common_flags(build, b->common);
  build->callback([b] { run_build(*b); });

  auto r = std::make_shared<RenderArgs>();
  CLI::App* render = c->add_subcommand("render", "Render a lit sphere of one material, or the whole sample");
  render->footer("Directions: x,y,z or theta,phi in degrees. PNG output is sRGB-encoded; .pfm/.exr stay linear.\n"
                 "Example: aptk tree render tree.h5 --sphere 2 -o m2.png\n"
                 "Example: aptk tree render tree.h5 --light 40,90 --view 0,0,1 -o sample.png");
  render->add_option("input", r->input, "TREE.h5")->required();
  render->add_option("-o,--output", r->output, "Output image (.png, .pfm, .exr)")->required();
  auto* sphere = render->add_option("--sphere", r->sphere, "Material K as a lit sphere");
  render->add_option("--light", r->light, "Direction toward the light")->capture_default_str();
  render->add_option("--view", r->view, "Direction toward the camera")->capture_default_str();
  render->add_option("--size", r->size, "Sphere pixels across")->capture_default_str();
  render->add_option("--exposure", r->exposure, "Radiance scale")->check(positive_finite())->capture_default_str();
  add_common_flags(render, r->common, false);
  render->callback([r, sphere] { run_render(*r, sphere->count() > 0); });

  auto e = std::make_shared<EditArgs>();
  CLI::App* edit = c->add_subcommand("edit", "Edit curves or weight maps and write a new tree");
  edit->footer(
      "--curve K/J/h=FILE replaces f_KJ(theta_h); --curve K/J/L=FILE replaces a_KJL(theta_d). FILE holds one\n"
      "value per bin (text: numbers separated by spaces, commas or lines; or FILE.h5:/dataset), >= 0.\n"
      "--shinier K=S warps material K's highlight: f(theta_h) -> f(S theta_h) (S > 1 sharper).\n"
      "--weights K=MAP.png replaces material K's weight map (the first channel, 0..1, the tree's grid).\n"
      "Example: aptk tree edit tree.h5 --shinier 1=2 -o shiny.h5");
  edit->add_option("input", e->input, "TREE.h5")->required();
  edit->add_option("-o,--output", e->output, "Output TREE.h5")->required();
  edit->add_option("--curve", e->curves, "K/J/h=FILE or K/J/L=FILE");
  edit->add_option("--shinier", e->warps, "K=S");
  edit->add_option("--weights", e->weights, "K=MAP.png");
  edit->add_option("--swap", e->swaps, "K1,K2: exchange two weight maps");
  edit->add_option("--exposure", e->exposure, "Radiance scale of the sphere pictures")->check(positive_finite())->capture_default_str();
  edit->add_flag("--no-pictures", e->no_pictures, "Do not write PNG pictures");
  add_common_flags(edit, e->common, false);
  edit->callback([e] { run_edit(*e); });
}

}  // namespace aptk::cli
