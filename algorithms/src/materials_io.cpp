#include "aptk/algorithms/materials_io.h"

#include "aptk/algorithms/factorization_io.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

namespace {

Tensor<std::int64_t> label_image(const std::vector<int>& labels, std::size_t H, std::size_t W) {
  Tensor<std::int64_t> t({H, W}, {"y", "x"});
  for (std::size_t i = 0; i < H * W; ++i) t[i] = labels[i];
  return t;
}

}  // namespace

void write_lensch_materials(h5::File& f, const LenschResult& r, const std::vector<int>& kmeans_labels) {
  const std::size_t H = std::size_t(r.height), W = std::size_t(r.width), K = r.materials.size();
  if (r.labels.size() != H * W || std::size_t(r.weights.rows()) != H * W)
    throw InputError(concat("Lensch materials: ", r.labels.size(), " texels for a ", r.width, " x ", r.height,
                            " grid; set LenschResult::height and width"));
  f.write("/labels", label_image(r.labels, H, W));
  if (!kmeans_labels.empty()) {
    if (kmeans_labels.size() != H * W)
      throw InputError(concat("Lensch materials: ", kmeans_labels.size(), " k-means labels for ", H * W, " texels"));
    f.write("/kmeans/labels", label_image(kmeans_labels, H, W));
  }
  Tensor<double> weights({H, W, K}, {"y", "x", "material"});
  weights.matrix(2) = r.weights;
  f.write("/weights", weights);
  for (std::size_t k = 0; k < K; ++k) {
    const std::string ds = "/materials/" + std::to_string(k);
    f.write_vector(ds, Eigen::Map<const Eigen::VectorXd>(r.materials[k].data(), Index(r.materials[k].size())));
    f.set_attribute(ds, "model", r.model.spec());
  }
  std::vector<std::string> names;
  for (const auto& p : r.model.parameters()) names.push_back(p.name);
  f.write_strings("/parameter_names", names);
  f.write_vector("/cluster_error", r.cluster_error);
  if (r.projection_rms.size() == Index(H * W)) {
    Tensor<double> rms({H, W}, {"y", "x"});
    for (std::size_t t = 0; t < H * W; ++t) rms[t] = r.projection_rms(Index(t));
    f.write("/projection_rms", rms);
  }
  write_history(f, "/history", r.history);
  f.set_attribute("/", "model", r.model.spec());
  f.set_attribute("/", "grid", std::vector<std::int64_t>{r.height, r.width});
  write_summary(f, "/", r.summary);
}

LenschResult read_lensch_materials(const h5::File& f) {
  LenschResult r;
  const auto spec = f.string_attribute("/", "model");
  if (!spec || !f.is_dataset("/labels") || !f.is_dataset("/weights"))
    throw InputError(concat("file '", f.path(), "' is not an aptk material clustering (no /labels, /weights, model)"));
  r.model = BrdfModel::parse(*spec);
  const Tensor<std::int64_t> labels = f.read<std::int64_t>("/labels");
  if (labels.order() != 2) throw InputError(concat(f.where("/labels"), ": shape ", labels.shape_string(), ", expected H x W"));
  r.height = int(labels.dim(0));
  r.width = int(labels.dim(1));
  const Tensor<double> w = f.read<double>("/weights");
  if (w.order() != 3 || w.dim(0) * w.dim(1) != labels.size())
    throw InputError(concat(f.where("/weights"), ": shape ", w.shape_string(), ", expected ", r.height, " x ", r.width,
                            " x materials"));
  r.weights = w.matrix(2);
  for (std::size_t k = 0; k < w.dim(2); ++k) {
    const Eigen::VectorXd p = f.read_vector("/materials/" + std::to_string(k));
    if (p.size() != r.model.parameter_count())
      throw InputError(concat(f.where("/materials/" + std::to_string(k)), ": ", p.size(), " parameters, the model ",
                              r.model.spec(), " has ", r.model.parameter_count()));
    r.materials.emplace_back(p.data(), p.data() + p.size());
  }
  for (std::size_t i = 0; i < labels.size(); ++i) {  // checked as stored, before narrowing
    if (labels[i] < 0 || labels[i] >= std::int64_t(r.materials.size()))
      throw InputError(concat(f.where("/labels"), ": label ", labels[i], " at index ", i, ", expected 0..",
                              std::int64_t(r.materials.size()) - 1));
    r.labels.push_back(int(labels[i]));
  }
  if (f.is_dataset("/cluster_error")) r.cluster_error = f.read_vector("/cluster_error");
  if (f.is_dataset("/projection_rms")) {
    const Tensor<double> rms = f.read<double>("/projection_rms");
    r.projection_rms = Eigen::Map<const Eigen::VectorXd>(rms.data(), Index(rms.size()));
  }
  r.history = read_history(f, "/history");
  r.summary = read_summary(f, "/");
  return r;
}

}  // namespace aptk
