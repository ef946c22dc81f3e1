// aptk materials: Lensch-style clustering into component materials, compared with k-means.

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "aptk/datasets/svbrdf.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {
struct MaterialsArgs {
  std::string input, output, model = "lambertian+lafortune";
  int clusters = 3, refinements = 10, starts = 3;
  std::uint64_t seed = 0;
  CommonFlags common;
};

void run_materials(const MaterialsArgs& a) {
  name_flags({{"LenschOptions::clusters", "--clusters"}, {"LenschOptions::refinement_iterations", "--refinements"},
              {"LenschOptions::fit_starts", "--starts"}, {"KmeansOptions::clusters", "--clusters"}});
  Outputs out(a.output, {a.input});
  const datasets::SvbrdfMatrix s = datasets::read_svbrdf_matrix(a.input);
  LenschOptions o;
  o.clusters = a.clusters;
  o.model = BrdfModel::parse(a.model);
  o.refinement_iterations = a.refinements;
  o.fit_starts = a.starts;
  o.seed = a.seed;
  o.threads = a.common.threads;
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();
  LenschResult r = lensch_materials(s.wi, s.wo, s.values, o);
  bar.finish();
  require_usable(r.summary);
  r.height = s.height;
  r.width = s.width;

  // Plain k-means on the texels, for comparison (the file keeps its labels).
  KmeansOptions ko;
  ko.clusters = a.clusters;
  ko.restarts = 4;
  ko.seed = a.seed;
  ko.threads = a.common.threads;
  const Factorization km = kmeans(s.values, ko);
  const int K = int(r.materials.size());
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_lensch_materials(f, r, km.labels);
    write_provenance(f, "/", provenance({a.input}));
  });
  out.map("clusters.png", montage({with_caption(label_map(r.labels, K, s.height, s.width), "Lensch clusters"),
                                   with_caption(label_map(km.labels, K, s.height, s.width), "k-means clusters")},
                                  2, 6, 1.0f));
  out.map("weights.png", weight_map_montage(r.weights, s.height, s.width, false, "material "));
  std::vector<Image> spheres;
  for (int k = 0; k < K; ++k) {
    SphereOptions so;
    so.size = 160;
    spheres.push_back(with_caption(render_sphere(AnalyticBrdf(r.model, r.materials[std::size_t(k)]), so),
                                   "material " + std::to_string(k)));
  }
  out.picture("spheres.png", montage(spheres, K, 6, 1.0f));
  out.commit();
  const std::vector<std::string>& pictures = out.siblings();

  nlohmann::json j = {{"method", r.summary.method}, {"clusters", K}, {"seconds", r.summary.total_seconds},
                      {"squared_error", r.cluster_error.sum()}, {"kmeans_inertia", km.inertia},
                      {"projection_rms", r.projection_rms.mean()}, {"output", a.output}, {"pictures", pictures}};
  std::string text = detail::concat(r.summary.brief(), "\nsquared error: Lensch ", r.cluster_error.sum(),
                                    ", k-means inertia ", km.inertia, "\n");
  if (!s.truth_labels.empty()) {
    j["lensch_accuracy"] = matched_accuracy(r.labels, K, s.truth_labels, s.truth_materials);
    j["kmeans_accuracy"] = matched_accuracy(km.labels, K, s.truth_labels, s.truth_materials);
    text += detail::concat("label accuracy against the truth (best matching): Lensch ", j["lensch_accuracy"].get<double>(),
                           ", k-means ", j["kmeans_accuracy"].get<double>(), "\n");
  }
  text += "wrote " + a.output + "\n";
  for (const auto& p : pictures) text += "wrote " + p + "\n";
  report(a.common, j, text);
}
}  // namespace

void add_materials_command(CLI::App& app) {
  auto a = std::make_shared<MaterialsArgs>();
  CLI::App* c = app.add_subcommand("materials", "Cluster an SVBRDF into component materials (Lensch et al.)");
  c->footer("Writes cluster labels, per-texel non-negative weights over the cluster BRDFs, the BRDF parameters,\n"
            "and pictures: cluster maps (beside plain k-means), weight maps and lit spheres of the materials.");
  c->add_option("input", a->input, "SVBRDF.h5 (/svbrdf, /lights, /views)")->required();
  c->add_option("-o,--output", a->output, "Output HDF5 file")->required();
  c->add_option("-k,--clusters", a->clusters, "Number of materials")->capture_default_str();
  c->add_option("--model", a->model, "BRDF model of each material")->capture_default_str();
  c->add_option("--refinements", a->refinements, "Reassign/refit rounds after each split")->capture_default_str();
  c->add_option("--starts", a->starts, "Multi-start count of each fit")->capture_default_str();
  c->add_option("--seed", a->seed, "Random seed")->capture_default_str();
  add_common_flags(c, a->common);
  c->callback([a] { run_materials(*a); });
}

}  // namespace aptk::cli
