// aptk compare: PCA, NMF, k-means and ACLS on one SVBRDF, the comparison of the
// monograph's Fig. 3.5 - blending-weight maps side by side and a table of errors.
#include <cmath>
#include <fstream>
#include <iomanip>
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

struct CompareArgs {
  std::string input, output;
  int materials = 0;
  double sparsity = -1;
  std::uint64_t seed = 0;
  CommonFlags common;
};

struct Row {
  std::string method;
  Factorization f;
  bool signed_maps = false;
  double rms = 0, relative = 0, weight_error = NAN, seconds = 0;
};

std::string fixed(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  std::ostringstream os;
  os << std::setprecision(digits) << v;
  return os.str();
}

void run_compare(const CompareArgs& a) {
  require_png_name(a.output, "-o");
  Outputs out(a.output, {a.input});
  const datasets::SvbrdfMatrix s = datasets::read_svbrdf_matrix(a.input);
  const Eigen::MatrixXd& V = s.values;
  const int K = a.materials > 0 ? a.materials : (s.truth_materials > 0 ? s.truth_materials : 4);
  if (K > std::min(V.rows(), V.cols()))
    throw InputError(concat("--materials ", K, ": the data support at most ", std::min(V.rows(), V.cols())));
  ProgressBar bar(a.common.quiet);
  std::vector<Row> rows;
  auto add = [&](std::string name, bool signed_maps, auto&& run) {
    Stopwatch clock;
    Row r{std::move(name), run(), signed_maps};
    r.seconds = clock.seconds();
    require_usable(r.f.summary);
    const double residual = residual_norm2(V, r.f.W, r.f.H, r.f.mean);  // PCA adds its mean back
    r.rms = std::sqrt(residual / double(V.size()));
    r.relative = std::sqrt(residual) / V.norm();
    if (s.truth_weights.size()) r.weight_error = matched_weight_error(r.f.W, s.truth_weights);
    rows.push_back(std::move(r));
  };
  add("PCA", true, [&] {
    SvdOptions o;
    o.rank = K;
    o.seed = a.seed;
    o.threads = a.common.threads;
    return pca(V, o);
  });
  add("NMF", false, [&] {
    NmfOptions o;
    o.rank = K;
    o.seed = a.seed;
    o.threads = a.common.threads;
    o.progress = bar.callback();
    return nmf(V, o);
  });
  add("k-means", false, [&] {
    KmeansOptions o;
    o.clusters = K;
    o.restarts = 4;
    o.seed = a.seed;
    o.threads = a.common.threads;
    o.progress = bar.callback();
    return kmeans(V, o);
  });
  TreeShape shape;
  shape.materials = K;
  if (a.sparsity >= 0) shape.sparsity = a.sparsity;
  add("ACLS", false, [&] {
    AclsOptions o = shade_tree_level1_options(V, shape, svbrdf_energy_groups(s.lights, s.views));
    o.seed = a.seed;
    o.threads = a.common.threads;
    o.progress = bar.callback();
    return acls(V, o);
  });
  bar.finish();

  // The picture: one row of maps per method (the truth first), columns matched to the truth.
  std::vector<Image> bands;
  std::vector<std::string> names = s.truth_names;
  if (s.truth_weights.size())
    bands.push_back(with_caption(weight_map_montage(s.truth_weights, s.height, s.width, false, "", 0, names),
                                 "ground truth", 2));
  for (const Row& r : rows) {
    const Eigen::MatrixXd W = align_components(r.f.W, s.truth_weights);
    const std::string title =
        r.method + (r.signed_maps ? " (green +, red -)" : "") +
        (std::isfinite(r.weight_error) ? concat(": weight error ", fixed(r.weight_error, 3)) : std::string()) +
        concat(", RMS ", fixed(r.rms, 3));
    bands.push_back(with_caption(weight_map_montage(W, s.height, s.width, r.signed_maps, "k=", K), title, 2));
  }
  write_map(out.result(), montage(bands, 1, 8, 1.0f));

  // The table, as Markdown next to the picture.
  std::ostringstream md;
  md << "| method | RMS error | relative error | weight-map error | seconds |\n|---|---|---|---|---|\n";
  for (const Row& r : rows)
    md << "| " << r.method << " | " << fixed(r.rms, 4) << " | " << fixed(r.relative, 4) << " | "
       << fixed(r.weight_error, 3) << " | " << fixed(r.seconds, 3) << " |\n";
  {
    std::ofstream f(out.sibling("table.md"));
    f << "Comparison on " << a.input << " at K = " << K
      << " (weight-map error: after the best matching and scaling of components, 0 = exact; see docs)\n\n"
      << md.str();
    f.close();
    if (!f) throw IoError(concat("cannot write '", sibling_path(a.output, "table.md"), "'"));
  }
  out.commit();
  const std::string table = out.siblings().front();
  nlohmann::json j = nlohmann::json::array();
  for (const Row& r : rows)
    j.push_back({{"method", r.method}, {"rms", r.rms}, {"relative_error", r.relative},
                 {"weight_error", std::isfinite(r.weight_error) ? nlohmann::json(r.weight_error) : nlohmann::json()},
                 {"seconds", r.seconds}});
  report(a.common, {{"materials", K}, {"methods", j}, {"picture", a.output}, {"table", table}},
         md.str() + "wrote " + a.output + "\nwrote " + table + "\n");
}

}  // namespace

void add_compare_command(CLI::App& app) {
  auto a = std::make_shared<CompareArgs>();
  CLI::App* c = app.add_subcommand("compare", "PCA, NMF, k-means and ACLS on one SVBRDF: weight maps and errors");
  c->footer(
      "Writes OUT.png (the weight maps of each method side by side, matched to the ground truth when the file\n"
      "has /truth/weights) and OUT-table.md (RMS reconstruction error and weight-map error per method).\n"
      "ACLS runs as level 1 of 'aptk tree build': weights >= 0 summing to 1, pairwise sparsity, energy-conserving\n"
      "basis BRDFs.\n"
      "Example: aptk compare svbrdf.h5 -o compare.png");
  c->add_option("input", a->input, "SVBRDF.h5")->required();
  c->add_option("-o,--output", a->output, "Output PNG")->required();
  c->add_option("--materials", a->materials, "Components K (default: the ground truth's count, else 4)")
      ->check(integer_range(1, 100000, "components"));
  c->add_option("--sparsity", a->sparsity, "ACLS sparsity relative to the data (default 0.004)")
      ->check(non_negative_finite());
  c->add_option("--seed", a->seed, "Random seed")->capture_default_str();
  add_common_flags(c, a->common);
  c->callback([a] { run_compare(*a); });
}

}  // namespace aptk::cli
