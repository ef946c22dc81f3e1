#include "aptk/algorithms/clustered_pca.h"

#include <Eigen/SVD>

#include <cmath>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;

void ClusteredPcaOptions::validate(const MatrixXd& X) const {
  if (clusters < 1 || clusters > X.rows())
    throw InputError(concat("ClusteredPcaOptions::clusters = ", clusters, ": must be in 1..", X.rows()));
  if (rank < 1 || rank > std::min(X.rows(), X.cols()))
    throw InputError(concat("ClusteredPcaOptions::rank = ", rank, ": must be in 1..", std::min(X.rows(), X.cols())));
}

OptionValues ClusteredPcaOptions::describe() const {
  OptionValues v{{"clusters", std::to_string(clusters)}, {"rank", std::to_string(rank)}};
  // The k-means runs with `clusters` clusters whatever kmeans.clusters says: do not record that field.
  for (auto& kv : kmeans.describe())
    if (kv.first != "clusters") v.push_back({"kmeans." + kv.first, kv.second});
  return v;
}

MatrixXd ClusteredPcaResult::reconstruct() const {
  const Index n = means.empty() ? 0 : means.front().size();
  MatrixXd X(Index(labels.size()), n);
  for (Index t = 0; t < X.rows(); ++t) {
    const int c = labels[std::size_t(t)];
    const MatrixXd& B = bases[std::size_t(c)];
    X.row(t) = means[std::size_t(c)] + coefficients.row(t).head(B.rows()) * B;
  }
  return X;
}

ClusteredPcaResult clustered_pca(const MatrixXd& X, const ClusteredPcaOptions& o) {
  o.validate(X);
  require_finite(X, "clustered PCA input");
  ThreadScope threads(o.threads);
  Stopwatch clock;
  KmeansOptions ko = o.kmeans;
  ko.clusters = o.clusters;
  ko.one_hot_w = false;
  ko.progress = o.progress;
  const Factorization km = kmeans(X, ko);
  ClusteredPcaResult r;
  r.labels = km.labels;
  r.means.resize(std::size_t(o.clusters));
  r.bases.resize(std::size_t(o.clusters));
  r.coefficients = MatrixXd::Zero(X.rows(), o.rank);
  std::vector<std::vector<Index>> members(std::size_t(o.clusters));
  for (Index t = 0; t < X.rows(); ++t) members[std::size_t(r.labels[std::size_t(t)])].push_back(t);
  double err2 = 0;
  for (int c = 0; c < o.clusters; ++c) {
    const auto& idx = members[std::size_t(c)];
    MatrixXd Xc(Index(idx.size()), X.cols());
    for (std::size_t i = 0; i < idx.size(); ++i) Xc.row(Index(i)) = X.row(idx[i]);
    r.means[std::size_t(c)] = idx.empty() ? Eigen::RowVectorXd::Zero(X.cols()) : Eigen::RowVectorXd(Xc.colwise().mean());
    if (idx.empty()) {
      r.bases[std::size_t(c)].resize(0, X.cols());
      continue;
    }
    Xc.rowwise() -= r.means[std::size_t(c)];
    const Index k = std::min<Index>(o.rank, std::min<Index>(Xc.rows(), Xc.cols()));
    SvdOptions so;
    so.rank = int(k);
    so.threads = 0;
    const Factorization f = truncated_svd(Xc, so);  // W = U S (coefficients), H = V^T (basis)
    r.bases[std::size_t(c)] = f.H;
    for (std::size_t i = 0; i < idx.size(); ++i) r.coefficients.row(idx[i]).head(k) = f.W.row(Index(i));
    err2 += (Xc - f.W * f.H).squaredNorm();
  }
  const double x2 = X.squaredNorm();
  r.relative_error = x2 > 0 ? std::sqrt(err2 / x2) : 0.0;
  r.storage = std::size_t(X.rows()) * (1 + std::size_t(o.rank)) +
              std::size_t(o.clusters) * (std::size_t(o.rank) + 1) * std::size_t(X.cols());
  r.summary.method = "cpca";
  r.summary.status = km.summary.status == Status::Cancelled ? Status::Cancelled : Status::Success;
  r.summary.iterations = km.summary.iterations;
  r.summary.total_seconds = clock.seconds();
  r.summary.threads_requested = o.threads;
  r.summary.threads_used = ThreadScope::current();
  r.summary.options = o.describe();
  r.summary.message = concat(o.clusters, " clusters x rank ", o.rank, ", relative error ", r.relative_error,
                             ", compression ", double(X.size()) / double(r.storage), "x");
  return r;
}

}  // namespace aptk
