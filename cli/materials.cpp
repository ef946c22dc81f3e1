// aptk materials: Lensch-style clustering into component materials, compared with k-means.
// The input is an SVBRDF (texels) or a collection of measured BRDFs (each material a texel).

#include <filesystem>

#include "aptk/algorithms.h"
#include "aptk/core.h"
#include "aptk/datasets/brdf_collection.h"
#include "aptk/datasets/svbrdf.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace aptk::cli {

namespace {
struct MaterialsArgs {
  std::string input, output, model = "lambertian+lafortune", space = "auto";
  int clusters = 3, refinements = 10, starts = 3;
  std::uint64_t seed = 0;
  bool no_pictures = false;
  datasets::BrdfSamplingOptions sampling;
  CommonFlags common;
};

bool is_svbrdf_file(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".h5" || ext == ".hdf5";
}

/// Every cluster on its own rows: its fitted BRDF first, then the measured BRDFs it holds.
Image cluster_members(const LenschResult& r, const datasets::BrdfCollection& c) {
  constexpr int kColumns = 10;
  SphereOptions so;
  so.size = 88;
  std::vector<Image> tiles;
  for (std::size_t k = 0; k < r.materials.size(); ++k) {
    std::vector<Image> row{with_caption(render_sphere(AnalyticBrdf(r.model, r.materials[k]), so),
                                        "fit " + std::to_string(k))};
    for (std::size_t t = 0; t < r.labels.size(); ++t)
      if (r.labels[t] == int(k)) {
        std::string name = c.names[t].substr(c.names[t].rfind('/') + 1);
        if (name.size() > 4 && name.ends_with("_rgb")) name.resize(name.size() - 4);
        if (name.size() > 11) name.resize(11);
        row.push_back(with_caption(render_sphere(*c.brdfs[t], so), name));
      }
    const Image pad(row.front().width, row.front().height, 3, so.background);
    while (row.size() % kColumns) row.push_back(pad);
    tiles.insert(tiles.end(), row.begin(), row.end());
  }
  return montage(tiles, kColumns, 4, 0.15f);
}

void run_materials(const MaterialsArgs& a) {
  name_flags({{"LenschOptions::clusters", "--clusters"}, {"LenschOptions::refinement_iterations", "--refinements"},
              {"LenschOptions::fit_starts", "--starts"}, {"KmeansOptions::clusters", "--clusters"},
              {"BrdfSamplingOptions::max_theta", "--max-theta"}});
  Outputs out(a.output, {a.input});
  const bool svbrdf = is_svbrdf_file(a.input);
  datasets::BrdfCollection collection;
  datasets::SvbrdfMatrix s;
  if (svbrdf) {
    s = datasets::read_svbrdf_matrix(a.input);
  } else {
    collection = datasets::read_brdf_collection(a.input);
    s = datasets::sample_brdf_collection(collection, a.sampling);
  }
  LenschOptions o;
  o.clusters = a.clusters;
  o.model = BrdfModel::parse(a.model);
  o.refinement_iterations = a.refinements;
  o.fit_starts = a.starts;
  // A measured collection spans orders of magnitude (see materials.h): compressed errors.
  o.space = a.space == "auto" ? (svbrdf ? FitSpace::Linear : FitSpace::Log) : parse_fit_space(a.space);
  o.seed = a.seed;
  o.threads = a.common.threads;
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();
  LenschResult r = lensch_materials(s.wi, s.wo, s.values, o);
  bar.finish();
  require_usable(r.summary);
  r.height = s.height;
  r.width = s.width;

  // Plain k-means on an SVBRDF's texels, for comparison (the file keeps its labels).
  Factorization km;
  if (svbrdf) {
    KmeansOptions ko;
    ko.clusters = a.clusters;
    ko.restarts = 4;
    ko.seed = a.seed;
    ko.threads = a.common.threads;
    km = kmeans(s.values, ko);
  }
  const int K = int(r.materials.size());
  h5::write_atomically(out.result(), [&](h5::File& f) {
    write_lensch_materials(f, r, km.labels);
    f.set_attribute("/cluster_error", "space", std::string(to_string(o.space)));
    if (!svbrdf) f.write_strings("/names", collection.names);
    write_provenance(f, "/", provenance({a.input}));
  });
  if (!a.no_pictures) {
    if (svbrdf) {
      out.map("clusters.png", montage({with_caption(label_map(r.labels, K, s.height, s.width), "Lensch clusters"),
                                       with_caption(label_map(km.labels, K, s.height, s.width), "k-means clusters")},
                                      2, 6, 1.0f));
      out.map("weights.png", weight_map_montage(r.weights, s.height, s.width, false, "material "));
    } else {
      out.picture("members.png", cluster_members(r, collection));
    }
    std::vector<Image> spheres;
    for (int k = 0; k < K; ++k) {
      SphereOptions so;
      so.size = 160;
      spheres.push_back(with_caption(render_sphere(AnalyticBrdf(r.model, r.materials[std::size_t(k)]), so),
                                     "material " + std::to_string(k)));
    }
    out.picture("spheres.png", montage(spheres, K, 6, 1.0f));
  }
  out.commit();
  const std::vector<std::string>& pictures = out.siblings();

  nlohmann::json j = {{"method", r.summary.method}, {"clusters", K}, {"seconds", r.summary.total_seconds},
                      {"space", to_string(o.space)}, {"squared_error", r.cluster_error.sum()},
                      {"projection_rms", r.projection_rms.mean()}, {"output", a.output}, {"pictures", pictures}};
  std::string text = detail::concat(r.summary.brief(), "\nsquared error (", to_string(o.space), " values): Lensch ",
                                    r.cluster_error.sum());
  if (svbrdf) {
    j["kmeans_inertia"] = km.inertia;
    text += detail::concat(", k-means inertia ", km.inertia);
  }
  text += "\n";
  if (!svbrdf) {
    nlohmann::json members = nlohmann::json::array();
    for (int k = 0; k < K; ++k) {
      nlohmann::json names = nlohmann::json::array();
      const auto n = std::count(r.labels.begin(), r.labels.end(), k);
      std::string line = detail::concat("cluster ", k, " (", n, " materials, squared error ", r.cluster_error(k), "):");
      for (std::size_t t = 0; t < r.labels.size(); ++t)
        if (r.labels[t] == k) {
          names.push_back(collection.names[t]);
          line += " " + collection.names[t];
        }
      members.push_back({{"materials", names}, {"squared_error", r.cluster_error(k)}});
      text += line + "\n";
    }
    j["members"] = members;
  }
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
  CLI::App* c = app.add_subcommand("materials", "Cluster an SVBRDF, or a collection of measured BRDFs, into component materials (Lensch et al.)");
  c->footer("Writes cluster labels, per-texel non-negative weights over the cluster BRDFs, the BRDF parameters,\n"
            "and pictures: cluster maps (beside plain k-means), weight maps and lit spheres of the materials.\n"
            "A collection (neural BRDFs in JSON, a folder of MERL .binary files, a list of BRDF specs) is sampled\n"
            "on a half/difference grid, each material a texel; its picture shows every cluster's members.");
  c->add_option("input", a->input, "SVBRDF.h5 (/svbrdf, /lights, /views), or a BRDF collection")->required();
  c->add_option("-o,--output", a->output, "Output HDF5 file")->required();
  c->add_option("-k,--clusters", a->clusters, "Number of materials")->capture_default_str();
  c->add_option("--model", a->model, "BRDF model of each material")->capture_default_str();
  c->add_option("--refinements", a->refinements, "Reassign/refit rounds after each split")->capture_default_str();
  c->add_option("--starts", a->starts, "Multi-start count of each fit")->capture_default_str();
  c->add_option("--space", a->space,
                "Errors in linear values or log(1 + f cos): auto = log for a collection, linear for an SVBRDF")
      ->check(CLI::IsMember({"auto", "linear", "log"}))
      ->capture_default_str();
  c->add_option("--seed", a->seed, "Random seed")->capture_default_str();
  c->add_option("--max-theta", a->sampling.max_theta, "Collections: degrees from the normal sampled")
      ->capture_default_str();
  c->add_flag("--no-pictures", a->no_pictures, "Do not write PNG pictures");
  add_common_flags(c, a->common);
  c->callback([a] { run_materials(*a); });
}

}  // namespace aptk::cli
