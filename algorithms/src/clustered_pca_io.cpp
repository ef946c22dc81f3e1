#include "aptk/algorithms/clustered_pca_io.h"

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

void write_clustered_pca(h5::File& f, const ClusteredPcaResult& r) {
  const std::size_t m = r.labels.size(), C = r.means.size();
  const Index n = C ? r.means.front().size() : 0;
  Tensor<std::int64_t> labels({m});
  for (std::size_t i = 0; i < m; ++i) labels[i] = r.labels[i];
  f.write("/labels", labels);
  f.write_matrix("/coefficients", r.coefficients);
  Eigen::MatrixXd means(Index(C), n);
  for (std::size_t c = 0; c < C; ++c) means.row(Index(c)) = r.means[c];
  f.write_matrix("/means", means);
  for (std::size_t c = 0; c < C; ++c) f.write_matrix("/bases/" + std::to_string(c), r.bases[c]);
  f.set_attribute("/", "relative_error", r.relative_error);
  f.set_attribute("/", "storage", std::int64_t(r.storage));
  f.set_attribute("/", "compression_ratio", double(m) * double(n) / double(std::max<std::size_t>(r.storage, 1)));
  write_summary(f, "/", r.summary);
}

ClusteredPcaResult read_clustered_pca(const h5::File& f) {
  if (!f.is_dataset("/labels") || !f.is_dataset("/means") || !f.is_dataset("/coefficients"))
    throw InputError(concat("file '", f.path(), "' is not a clustered PCA model (no /labels, /means, /coefficients)"));
  ClusteredPcaResult r;
  const Tensor<std::int64_t> labels = f.read<std::int64_t>("/labels");
  const Eigen::MatrixXd means = f.read_matrix("/means");
  r.coefficients = f.read_matrix("/coefficients");
  if (std::size_t(r.coefficients.rows()) != labels.size())
    throw InputError(concat(f.where("/coefficients"), ": ", r.coefficients.rows(), " rows for ", labels.size(), " labels"));
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0 || labels[i] >= means.rows())
      throw InputError(concat(f.where("/labels"), ": entry ", i, " = ", labels[i], ", expected 0..", means.rows() - 1));
    r.labels.push_back(int(labels[i]));
  }
  for (Index c = 0; c < means.rows(); ++c) {
    r.means.push_back(means.row(c));
    const std::string ds = "/bases/" + std::to_string(c);
    r.bases.push_back(f.read_matrix(ds));
    if (r.bases.back().size() && (r.bases.back().cols() != means.cols() || r.bases.back().rows() > r.coefficients.cols()))
      throw InputError(concat(f.where(ds), ": ", r.bases.back().rows(), " x ", r.bases.back().cols(), ", expected at most ",
                              r.coefficients.cols(), " rows of ", means.cols()));
  }
  r.relative_error = f.number_attribute("/", "relative_error").value_or(0);
  r.storage = std::size_t(f.integer_attribute("/", "storage", 0, INT64_MAX / 2).value_or(0));
  r.summary = read_summary(f, "/");
  return r;
}

}  // namespace aptk
