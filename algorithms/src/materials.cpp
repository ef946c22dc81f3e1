#include "aptk/algorithms/materials.h"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <limits>

#include "aptk/algorithms/nnls.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

void LenschOptions::validate(Index texels) const {
  if (clusters < 1 || clusters > texels)
    throw InputError(concat("LenschOptions::clusters = ", clusters, ": must be in 1..", texels, " (the texels)"));
  if (refinement_iterations < 0)
    throw InputError(concat("LenschOptions::refinement_iterations = ", refinement_iterations, ": must be >= 0"));
  if (!(split_scale > 0)) throw InputError(concat("LenschOptions::split_scale = ", split_scale, ": must be > 0"));
  if (fit_starts < 1) throw InputError(concat("LenschOptions::fit_starts = ", fit_starts, ": must be >= 1"));
}

OptionValues LenschOptions::describe() const {
  return {{"clusters", std::to_string(clusters)},
          {"model", model.spec()},
          {"refinement_iterations", std::to_string(refinement_iterations)},
          {"split_scale", concat(split_scale)},
          {"fit_starts", std::to_string(fit_starts)},
          {"space", std::string(to_string(space))},
          {"seed", std::to_string(seed)}};
}

namespace {

/// Values in the space errors are measured in: as they are, or log(1 + v cos th_i) (v < 0 as 0).
MatrixXd to_space(MatrixXd V, const Eigen::Matrix3Xd& wi, FitSpace space) {
  if (space == FitSpace::Linear) return V;
  for (Index s = 0; s < wi.cols(); ++s)
    V.middleCols(3 * s, 3) = (wi(2, s) * V.middleCols(3 * s, 3).array().max(0.0)).log1p().matrix();
  return V;
}

struct Problem {
  const Eigen::Matrix3Xd& wi;
  const Eigen::Matrix3Xd& wo;
  const MatrixXd& V;  // texels x 3S, in the options' space
  const LenschOptions& o;
  VectorXd v2;        // squared norm of every texel row
};

/// The model's values at the shared directions (3S, RGB fastest), in the options' space.
VectorXd evaluate(const Problem& p, const std::vector<double>& params) {
  MatrixXd f(1, p.V.cols());
  for (Index s = 0; s < p.wi.cols(); ++s)
    p.o.model.eval(params.data(), p.wi.col(s).data(), p.wo.col(s).data(), f.data() + 3 * s);
  return to_space(std::move(f), p.wi, p.o.space).row(0).transpose();
}

/// Samples whose values, taken to the options' space, are `row` (3S, already in that space).
BrdfSamples samples_of(const Problem& p, const VectorXd& row) {
  BrdfSamples s{p.wi, p.wo, Eigen::Matrix3Xd(3, p.wi.cols()), {}};
  for (Index k = 0; k < p.wi.cols(); ++k) {
    s.values.col(k) = row.segment(3 * k, 3);
    if (p.o.space == FitSpace::Log) s.values.col(k) = s.values.col(k).array().expm1() / p.wi(2, k);
  }
  return s;
}

BrdfSamples mean_samples(const Problem& p, const std::vector<int>& labels, int cluster, Index* count) {
  VectorXd mean = VectorXd::Zero(p.V.cols());
  Index n = 0;
  for (Index t = 0; t < p.V.rows(); ++t)
    if (labels[std::size_t(t)] == cluster) {
      mean += p.V.row(t).transpose();
      ++n;
    }
  if (n) mean /= double(n);
  *count = n;
  return samples_of(p, mean);
}

std::vector<double> fit_cluster(const Problem& p, const std::vector<int>& labels, int cluster,
                                const std::vector<double>* start, std::uint64_t seed) {
  Index n = 0;
  const BrdfSamples s = mean_samples(p, labels, cluster, &n);
  BrdfFitOptions fo;
  fo.model = p.o.model;
  fo.starts = p.o.fit_starts;
  fo.seed = seed;
  fo.space = p.o.space;
  if (start) fo.initial = *start;
  return fit_brdf(s, fo).params;
}

/// Squared error of every texel under every cluster BRDF (texels x K), in the options' space.
MatrixXd errors(const Problem& p, const std::vector<std::vector<double>>& materials) {
  const Index K = Index(materials.size());
  MatrixXd F(p.V.cols(), K);
  for (Index k = 0; k < K; ++k) F.col(k) = evaluate(p, materials[std::size_t(k)]);
  MatrixXd D = -2.0 * (p.V * F);
  D.colwise() += p.v2;
  D.rowwise() += F.colwise().squaredNorm();
  return D.cwiseMax(0.0);
}

}  // namespace

LenschResult lensch_materials(const Eigen::Matrix3Xd& wi, const Eigen::Matrix3Xd& wo, const MatrixXd& values,
                              const LenschOptions& o) {
  o.validate(values.rows());
  if (values.cols() != 3 * wi.cols())
    throw InputError(concat("material clustering: values have ", values.cols(), " columns, expected 3 x ", wi.cols(),
                            " samples"));
  require_finite(values, "material clustering input");
  BrdfSamples probe{wi, wo, Eigen::Matrix3Xd::Zero(3, wi.cols()), {}};
  probe.validate("material clustering directions");
  ThreadScope threads(o.threads);
  Stopwatch clock;
  ProgressReporter progress(o.progress, "material clustering", std::size_t(o.clusters));
  // Linear errors use the values as they are (no copy of a large SVBRDF).
  const MatrixXd compressed = o.space == FitSpace::Log ? to_space(values, wi, o.space) : MatrixXd();
  const MatrixXd& V = o.space == FitSpace::Log ? compressed : values;
  const Problem p{wi, wo, V, o, V.rowwise().squaredNorm()};
  const Index texels = values.rows();

  LenschResult r;
  r.model = o.model;
  r.labels.assign(std::size_t(texels), 0);
  std::vector<std::vector<double>> materials{fit_cluster(p, r.labels, 0, nullptr, o.seed)};
  auto cluster_errors = [&](const MatrixXd& D) {
    VectorXd e = VectorXd::Zero(Index(materials.size()));
    for (Index t = 0; t < texels; ++t) e(r.labels[std::size_t(t)]) += D(t, r.labels[std::size_t(t)]);
    return e;
  };
  MatrixXd D = errors(p, materials);
  r.history.push_back({1, cluster_errors(D).sum(), 0, clock.seconds()});

  // Splits cluster `a` of (labels, mats) into a and a new last cluster.
  auto split = [&](int a, const MatrixXd& Dcur, std::vector<int>& labels, std::vector<std::vector<double>>& mats) {
    const int b = int(mats.size());
    VectorXd ce = VectorXd::Zero(Index(mats.size()));
    for (Index t = 0; t < texels; ++t) ce(labels[std::size_t(t)]) += Dcur(t, labels[std::size_t(t)]);
    // Split along the principal direction of the fit's parameter uncertainty.
    Index n = 0;
    const BrdfSamples mean = mean_samples(p, labels, a, &n);
    const double dof = std::max(1.0, double(n) * double(values.cols()) - double(o.model.parameter_count()));
    const MatrixXd cov = parameter_covariance(o.model, mats[std::size_t(a)], mean, ce(a) / dof, o.space) / double(n);
    Eigen::SelfAdjointEigenSolver<MatrixXd> eig(cov);
    const VectorXd e = eig.eigenvectors().col(eig.eigenvalues().size() - 1);
    const double d = o.split_scale * std::sqrt(std::max(0.0, eig.eigenvalues().maxCoeff()));
    std::vector<double> q = to_internal_parameters(o.model, mats[std::size_t(a)]);
    std::vector<double> qa = q, qb = q;
    for (std::size_t i = 0; i < q.size(); ++i) {
      qa[i] += d * e(Index(i));
      qb[i] -= d * e(Index(i));
    }
    const auto info = o.model.parameters();
    auto clamp_params = [&](std::vector<double> v) {
      for (std::size_t i = 0; i < v.size(); ++i) v[i] = std::clamp(v[i], info[i].lower, info[i].upper);
      return v;
    };
    mats[std::size_t(a)] = clamp_params(from_internal_parameters(o.model, qa));
    mats.push_back(clamp_params(from_internal_parameters(o.model, qb)));
    // Reassign the split cluster's texels between its two halves.
    const MatrixXd Ds = errors(p, mats);
    Index moved = 0, kept = 0;
    for (Index t = 0; t < texels; ++t)
      if (labels[std::size_t(t)] == a) {
        if (Ds(t, b) < Ds(t, a)) {
          labels[std::size_t(t)] = b;
          ++moved;
        } else {
          ++kept;
        }
      }
    if (moved == 0 || kept == 0) {  // degenerate split: seed b with the worst-explained texel of a
      for (Index t = 0; t < texels; ++t)
        if (labels[std::size_t(t)] == b) labels[std::size_t(t)] = a;
      Index far = -1;
      double fe = -1;
      for (Index t = 0; t < texels; ++t)
        if (labels[std::size_t(t)] == a && Dcur(t, a) > fe) {
          fe = Dcur(t, a);
          far = t;
        }
      labels[std::size_t(far)] = b;
      const BrdfSamples single = samples_of(p, V.row(far).transpose());
      BrdfFitOptions fo;
      fo.model = o.model;
      fo.starts = o.fit_starts;
      fo.space = o.space;
      fo.seed = o.seed + std::uint64_t(b);
      mats[std::size_t(b)] = fit_brdf(single, fo).params;
      mats[std::size_t(a)] = fit_cluster(p, labels, a, &mats[std::size_t(a)], o.seed);
    }
  };

  while (int(materials.size()) < o.clusters) {
    const VectorXd ce = cluster_errors(D);
    Index worst = 0;
    ce.maxCoeff(&worst);
    split(int(worst), D, r.labels, materials);
    // Lloyd-like refinement over all clusters.
    for (int it = 0; it <= o.refinement_iterations; ++it) {
      for (std::size_t k = 0; k < materials.size(); ++k) {
        Index count = 0;
        mean_samples(p, r.labels, int(k), &count);
        if (count > 0) materials[k] = fit_cluster(p, r.labels, int(k), &materials[k], o.seed + k);
      }
      D = errors(p, materials);
      Index changed = 0;
      for (Index t = 0; t < texels; ++t) {
        Index best = 0;
        D.row(t).minCoeff(&best);
        if (best != r.labels[std::size_t(t)]) {
          r.labels[std::size_t(t)] = int(best);
          ++changed;
        }
      }
      if (changed == 0) break;
    }
    D = errors(p, materials);
    r.history.push_back({int(materials.size()), cluster_errors(D).sum(), 0, clock.seconds()});
    if (!progress.update(materials.size(), concat("squared error ", r.history.back().objective))) {
      r.summary.status = Status::Cancelled;
      break;
    }
  }

  // Projection: every texel as a non-negative combination of the cluster BRDFs (linear
  // blending, so in linear values whatever space the clustering measured errors in).
  MatrixXd F(values.cols(), Index(materials.size()));
  for (std::size_t k = 0; k < materials.size(); ++k)
    for (Index s = 0; s < wi.cols(); ++s)
      o.model.eval(materials[k].data(), wi.col(s).data(), wo.col(s).data(), F.col(Index(k)).data() + 3 * s);
  const MatrixXd Q = F.transpose() * F;
  const MatrixXd q = F.transpose() * values.transpose();  // K x texels
  r.weights.resize(texels, F.cols());
  r.projection_rms.resize(texels);
#pragma omp parallel for schedule(static)
  for (Index t = 0; t < texels; ++t) {
    const VectorXd x = nnls_normal(Q, q.col(t)).x;
    r.weights.row(t) = x.transpose();
    r.projection_rms(t) = std::sqrt((values.row(t).transpose() - F * x).squaredNorm() / double(values.cols()));
  }
  r.cluster_error = cluster_errors(D);
  r.materials = std::move(materials);
  const double x2 = V.squaredNorm();
  for (auto& h : r.history) h.relative_error = x2 > 0 ? std::sqrt(h.objective / x2) : 0.0;
  r.summary.method = "lensch-" + o.model.spec();
  if (r.summary.status != Status::Cancelled) r.summary.status = Status::Success;
  r.summary.iterations = int(r.history.size());
  r.summary.total_seconds = clock.seconds();
  r.summary.threads_requested = o.threads;
  r.summary.threads_used = ThreadScope::current();
  r.summary.options = o.describe();
  r.summary.message = concat(r.materials.size(), " clusters, squared error ", r.cluster_error.sum());
  return r;
}

}  // namespace aptk
