// aptk materials: Lensch-style clustering into component materials, compared with k-means.
#include <iostream>

#include "aptk/algorithms.h"
#include "aptk/core.h"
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
  check_writable_output(a.output);
  const SvbrdfInput s = load_svbrdf_input(a.input);
  LenschOptions o;
  o.clusters = a.clusters;
  o.model = BrdfModel::parse(a.model);
  o.refinement_iterations = a.refinements;
  o.fit_starts = a.starts;
  o.seed = a.seed;
  o.threads = a.common.threads;
  ProgressBar bar(a.common.quiet);
  o.progress = bar.callback();
  const LenschResult r = lensch_materials(s.wi, s.wo, s.values, o);
  bar.finish();
  if (r.summary.status == Status::Cancelled) throw Cancelled("interrupted; no output was written");

  KmeansOptions ko;
  ko.clusters = a.clusters;
  ko.restarts = 4;
  ko.seed = a.seed;
  ko.threads = a.common.threads;
  const Factorization km = kmeans(s.values, ko);

  const std::size_t H = std::size_t(s.height), W = std::size_t(s.width), K = r.materials.size();
  {
    AtomicOutput out(a.output);
    h5::File f = h5::File::create(out.temporary_string());
    Tensor<std::int64_t> labels({H, W}, {"y", "x"}), klabels({H, W}, {"y", "x"});
    for (std::size_t t = 0; t < H * W; ++t) {
      labels[t] = r.labels[t];
      klabels[t] = km.labels[t];
    }
    f.write("/labels", labels);
    f.write("/kmeans/labels", klabels);
    Tensor<double> weights({H, W, K}, {"y", "x", "material"});
    weights.matrix(2) = r.weights;
    f.write("/weights", weights);
    for (std::size_t k = 0; k < K; ++k) {
      const std::string ds = "/materials/" + std::to_string(k);
      f.write_vector(ds, Eigen::Map<const Eigen::VectorXd>(r.materials[k].data(), Eigen::Index(r.materials[k].size())));
      f.set_attribute(ds, "model", r.model.spec());
    }
    std::vector<std::string> pnames;
    for (const auto& pi : r.model.parameters()) pnames.push_back(pi.name);
    f.write_strings("/parameter_names", pnames);
    f.write_vector("/cluster_error", r.cluster_error);
    f.set_attribute("/", "method", r.summary.method);
    f.set_attribute("/", "message", r.summary.message);
    f.set_attribute("/", "grid", std::vector<std::int64_t>{s.height, s.width});
    for (const auto& [k, v] : r.summary.options) f.set_attribute("/", "option." + k, v);
    write_provenance(f, "/", make_provenance(command_line(), {a.input}));
    f.close();
    out.commit();
  }
  std::vector<std::string> pictures;
  const std::string maps = sibling_path(a.output, "clusters.png");
  write_png(maps, montage({with_caption(label_map(r.labels, int(K), s.height, s.width), "Lensch clusters"),
                           with_caption(label_map(km.labels, int(K), s.height, s.width), "k-means clusters")},
                          2, 6, 1.0f));
  pictures.push_back(maps);
  const std::string wpic = sibling_path(a.output, "weights.png");
  write_png(wpic, weight_map_montage(r.weights, s.height, s.width, false, "material "));
  pictures.push_back(wpic);
  std::vector<Image> spheres;
  PngOptions srgb;
  srgb.srgb = true;
  for (std::size_t k = 0; k < K; ++k) {
    SphereOptions so;
    so.size = 160;
    Image img = render_sphere(AnalyticBrdf(r.model, r.materials[k]), so);
    for (auto& v : img.pixels) v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(std::min(v, 1.0f), 1 / 2.4f) - 0.055f;
    spheres.push_back(with_caption(img, "material " + std::to_string(k)));
  }
  const std::string spic = sibling_path(a.output, "spheres.png");
  write_png(spic, montage(spheres, int(K), 6, 1.0f));
  pictures.push_back(spic);

  nlohmann::json j = {{"method", r.summary.method}, {"clusters", K}, {"seconds", r.summary.total_seconds},
                      {"squared_error", r.cluster_error.sum()}, {"kmeans_inertia", km.inertia},
                      {"projection_rms", r.projection_rms.mean()}, {"output", a.output}, {"pictures", pictures}};
  if (!s.truth_labels.empty()) {
    j["lensch_accuracy"] = matched_accuracy(r.labels, int(K), s.truth_labels, s.truth_materials);
    j["kmeans_accuracy"] = matched_accuracy(km.labels, int(K), s.truth_labels, s.truth_materials);
  }
  if (a.common.json) {
    print_json(j);
    return;
  }
  std::cout << r.summary.brief() << "\n";
  std::cout << "squared error: Lensch " << r.cluster_error.sum() << ", k-means inertia " << km.inertia << "\n";
  if (j.contains("lensch_accuracy"))
    std::cout << "label accuracy against the truth (best matching): Lensch " << j["lensch_accuracy"].get<double>()
              << ", k-means " << j["kmeans_accuracy"].get<double>() << "\n";
  std::cout << "wrote " << a.output << "\n";
  for (const auto& p : pictures) std::cout << "wrote " << p << "\n";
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
