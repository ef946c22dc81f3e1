#include "aptk/algorithms/kmeans.h"

#include <flann/flann.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>

#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string_view to_string(KmeansInit i) noexcept {
  switch (i) {
    case KmeansInit::KmeansPlusPlus: return "k-means++";
    case KmeansInit::Random: return "random";
    case KmeansInit::Custom: return "custom";
  }
  return "?";
}

std::string_view to_string(KmeansAssign a) noexcept {
  switch (a) {
    case KmeansAssign::Auto: return "auto";
    case KmeansAssign::Gemm: return "gemm";
    case KmeansAssign::KdTree: return "kdtree";
    case KmeansAssign::Hamerly: return "hamerly";
  }
  return "?";
}

KmeansInit parse_kmeans_init(std::string_view s) {
  if (s == "k-means++" || s == "kmeans++" || s == "kmeanspp") return KmeansInit::KmeansPlusPlus;
  if (s == "random") return KmeansInit::Random;
  if (s == "custom") return KmeansInit::Custom;
  throw InputError(concat("k-means initialization '", s, "' is unknown; expected k-means++, random or custom"));
}

KmeansAssign parse_kmeans_assign(std::string_view s) {
  for (KmeansAssign a : {KmeansAssign::Auto, KmeansAssign::Gemm, KmeansAssign::KdTree, KmeansAssign::Hamerly})
    if (to_string(a) == s) return a;
  throw InputError(concat("k-means assignment '", s, "' is unknown; expected auto, gemm, kdtree or hamerly"));
}

void KmeansOptions::validate(const MatrixXd& X) const {
  if (clusters < 1 || clusters > X.rows())
    throw InputError(concat("KmeansOptions::clusters = ", clusters, ", must be in 1..", X.rows(),
                            " (the number of rows)"));
  stop.validate("KmeansOptions::stop");
  if (restarts < 1) throw InputError(concat("KmeansOptions::restarts = ", restarts, ", must be >= 1"));
  if (init == KmeansInit::Custom) {
    if (!initial_centers) throw InputError("KmeansOptions::init = custom needs initial_centers");
    if (initial_centers->rows() != clusters || initial_centers->cols() != X.cols())
      throw InputError(concat("KmeansOptions::initial_centers is ", initial_centers->rows(), "x",
                              initial_centers->cols(), ", expected ", clusters, "x", X.cols()));
    require_finite(*initial_centers, "KmeansOptions::initial_centers");
  }
}

OptionValues KmeansOptions::describe() const {
  OptionValues v{{"clusters", std::to_string(clusters)},
                 {"init", std::string(to_string(init))},
                 {"assign", std::string(to_string(assign))},
                 {"restarts", std::to_string(restarts)},
                 {"seed", std::to_string(seed)},
                 {"threads", std::to_string(threads)}};
  stop.describe(v);
  return v;
}

namespace {

constexpr Index kBlock = 4096;  // points per block: fixed, so sums do not depend on the thread count

/// Points as columns (n x m), with squared norms.
struct Points {
  MatrixXd P;
  VectorXd norm2;
  Index count() const { return P.cols(); }
  Index dim() const { return P.rows(); }

  /// Transposes in cache-sized tiles (a plain strided copy of a tall matrix
  /// thrashes the cache), in parallel.
  static Points from_rows(const MatrixXd& X) {
    Points p;
    const Index m = X.rows(), n = X.cols();
    constexpr Index kTile = 64;
    p.P.resize(n, m);
#pragma omp parallel for schedule(static)
    for (Index i0 = 0; i0 < m; i0 += kTile)
      for (Index j0 = 0; j0 < n; j0 += kTile) {
        const Index i1 = std::min(m, i0 + kTile), j1 = std::min(n, j0 + kTile);
        for (Index j = j0; j < j1; ++j)
          for (Index i = i0; i < i1; ++i) p.P(j, i) = X(i, j);
      }
    p.norm2 = p.P.colwise().squaredNorm().transpose();
    return p;
  }
};

/// Squared distances from every point to candidate points `C` (n x t), min-reduced into `best`
/// per candidate: returns the t x m matrix of squared distances computed blockwise.
MatrixXd squared_distances(const Points& X, const MatrixXd& C) {
  const VectorXd c2 = C.colwise().squaredNorm().transpose();
  MatrixXd D(C.cols(), X.count());
  const Index blocks = (X.count() + kBlock - 1) / kBlock;
#pragma omp parallel for schedule(static)
  for (Index b = 0; b < blocks; ++b) {
    const Index i0 = b * kBlock, nb = std::min(kBlock, X.count() - i0);
    auto Db = D.middleCols(i0, nb);
    Db.noalias() = -2.0 * C.transpose() * X.P.middleCols(i0, nb);
    Db.colwise() += c2;
    Db.rowwise() += X.norm2.segment(i0, nb).transpose();
    Db = Db.cwiseMax(0.0);
  }
  return D;
}

}  // namespace

Eigen::MatrixXd kmeans_plusplus_points(const Points& X, int k, Rng& rng) {
  const Index m = X.count();
  MatrixXd centers(X.dim(), k);
  const int trials = 2 + int(std::log(double(k)));
  Index first = Index(rng.index(std::uint64_t(m)));
  centers.col(0) = X.P.col(first);
  VectorXd closest = squared_distances(X, centers.col(0)).row(0).transpose();
  double potential = closest.sum();
  std::vector<double> cumulative(static_cast<std::size_t>(m));
  for (int c = 1; c < k; ++c) {
    std::partial_sum(closest.data(), closest.data() + m, cumulative.begin());
    MatrixXd cand(X.dim(), trials);
    std::vector<Index> ids(static_cast<std::size_t>(trials));
    for (int t = 0; t < trials; ++t) {
      const double r = rng.uniform() * potential;
      Index id = Index(std::upper_bound(cumulative.begin(), cumulative.end(), r) - cumulative.begin());
      id = std::min(id, m - 1);
      ids[std::size_t(t)] = id;
      cand.col(t) = X.P.col(id);
    }
    const MatrixXd D = squared_distances(X, cand);
    int best = 0;
    double best_pot = std::numeric_limits<double>::infinity();
    for (int t = 0; t < trials; ++t) {
      const double pot = D.row(t).transpose().cwiseMin(closest).sum();
      if (pot < best_pot) {
        best_pot = pot;
        best = t;
      }
    }
    centers.col(c) = cand.col(best);
    closest = closest.cwiseMin(D.row(best).transpose());
    potential = best_pot;
  }
  return centers;
}

namespace {

struct Assignment {
  std::vector<int> labels;
  VectorXd dist2;  // squared distance to the assigned center
};

class Assigner {
 public:
  virtual ~Assigner() = default;
  /// Assigns every point to its nearest center; returns the number of labels that changed.
  virtual Index assign(const Points& X, const MatrixXd& C, Assignment& a) = 0;
  /// Called after the centers moved from `before` to `after` (Hamerly keeps bounds).
  virtual void centers_moved(const MatrixXd& /*before*/, const MatrixXd& /*after*/) {}
  virtual void reset() {}
};

class GemmAssigner final : public Assigner {
 public:
  Index assign(const Points& X, const MatrixXd& C, Assignment& a) override {
    const VectorXd c2 = C.colwise().squaredNorm().transpose();
    const Index blocks = (X.count() + kBlock - 1) / kBlock;
    std::vector<Index> changed(std::size_t(blocks), 0);
#pragma omp parallel for schedule(static)
    for (Index b = 0; b < blocks; ++b) {
      const Index i0 = b * kBlock, nb = std::min(kBlock, X.count() - i0);
      MatrixXd G = C.transpose() * X.P.middleCols(i0, nb);  // k x nb
      Index ch = 0;
      for (Index i = 0; i < nb; ++i) {
        Index best = 0;
        double bd = std::numeric_limits<double>::infinity();
        for (Index j = 0; j < G.rows(); ++j) {
          const double d = c2(j) - 2.0 * G(j, i);
          if (d < bd) {
            bd = d;
            best = j;
          }
        }
        const Index p = i0 + i;
        if (a.labels[std::size_t(p)] != int(best)) ++ch;
        a.labels[std::size_t(p)] = int(best);
        a.dist2(p) = std::max(0.0, bd + X.norm2(p));
      }
      changed[std::size_t(b)] = ch;
    }
    return std::accumulate(changed.begin(), changed.end(), Index(0));
  }
};

class KdTreeAssigner final : public Assigner {
 public:
  Index assign(const Points& X, const MatrixXd& C, Assignment& a) override {
    MatrixXd centers = C;  // FLANN reads rows: a column-major n x k matrix is k rows of n
    flann::Matrix<double> data(centers.data(), std::size_t(C.cols()), std::size_t(C.rows()));
    flann::Index<flann::L2<double>> index(data, flann::KDTreeSingleIndexParams(8));
    index.buildIndex();
    const Index blocks = (X.count() + kBlock - 1) / kBlock;
    std::vector<Index> changed(std::size_t(blocks), 0);
#pragma omp parallel for schedule(static)
    for (Index b = 0; b < blocks; ++b) {
      const Index i0 = b * kBlock, nb = std::min(kBlock, X.count() - i0);
      flann::Matrix<double> q(const_cast<double*>(X.P.col(i0).data()), std::size_t(nb), std::size_t(X.dim()));
      std::vector<int> idx(static_cast<std::size_t>(nb));
      std::vector<double> d(static_cast<std::size_t>(nb));
      flann::Matrix<int> mi(idx.data(), std::size_t(nb), 1);
      flann::Matrix<double> md(d.data(), std::size_t(nb), 1);
      flann::SearchParams sp(flann::FLANN_CHECKS_UNLIMITED);
      sp.cores = 1;
      index.knnSearch(q, mi, md, 1, sp);
      Index ch = 0;
      for (Index i = 0; i < nb; ++i) {
        const Index p = i0 + i;
        if (a.labels[std::size_t(p)] != idx[std::size_t(i)]) ++ch;
        a.labels[std::size_t(p)] = idx[std::size_t(i)];
        a.dist2(p) = d[std::size_t(i)];
      }
      changed[std::size_t(b)] = ch;
    }
    return std::accumulate(changed.begin(), changed.end(), Index(0));
  }
};

/// Hamerly (2010): an upper bound u on the distance to the assigned center and a
/// lower bound l on the distance to every other center; a point whose u is below
/// max(l, half the distance from its center to the nearest other center) keeps
/// its label without computing any distance.
class HamerlyAssigner final : public Assigner {
 public:
  void reset() override {
    initialized_ = false;
    recomputed_ = 0;
  }

  Index assign(const Points& X, const MatrixXd& C, Assignment& a) override {
    const Index m = X.count(), k = C.cols();
    if (!initialized_) {
      upper_.resize(m);
      lower_.resize(m);
    }
    // s(j): half the distance from center j to its nearest other center.
    VectorXd s = VectorXd::Constant(k, std::numeric_limits<double>::infinity());
    for (Index j = 0; j < k; ++j)
      for (Index l = 0; l < k; ++l)
        if (l != j) s(j) = std::min(s(j), 0.5 * (C.col(j) - C.col(l)).norm());
    const Index blocks = (m + kBlock - 1) / kBlock;
    std::vector<Index> changed(std::size_t(blocks), 0);
    // Every distance, by GEMM blocks, on the first pass and whenever the bounds
    // let most points through anyway (early iterations, when centers move far).
    if (!initialized_ || recomputed_ > m / 3) {
      const VectorXd c2 = C.colwise().squaredNorm().transpose();
#pragma omp parallel for schedule(static)
      for (Index b = 0; b < blocks; ++b) {
        const Index i0 = b * kBlock, nb = std::min(kBlock, m - i0);
        const MatrixXd G = C.transpose() * X.P.middleCols(i0, nb);
        Index ch = 0;
        for (Index i = 0; i < nb; ++i) {
          double d1 = std::numeric_limits<double>::infinity(), d2 = d1;
          Index best = 0;
          for (Index j = 0; j < k; ++j) {
            const double d = c2(j) - 2.0 * G(j, i);
            if (d < d1) {
              d2 = d1;
              d1 = d;
              best = j;
            } else if (d < d2) {
              d2 = d;
            }
          }
          const Index p = i0 + i;
          int& label = a.labels[std::size_t(p)];
          if (label != int(best)) ++ch;
          label = int(best);
          // Bounds must hold for the true distances: shade them by the expansion's rounding.
          const double x2 = X.norm2(p), slack = 1e-12 * (x2 + c2.maxCoeff());
          upper_(p) = std::sqrt(std::max(0.0, d1 + x2 + slack));
          lower_(p) = std::sqrt(std::max(0.0, d2 + x2 - slack));
          a.dist2(p) = std::max(0.0, d1 + x2);
        }
        changed[std::size_t(b)] = ch;
      }
      initialized_ = true;
      recomputed_ = 0;
      return std::accumulate(changed.begin(), changed.end(), Index(0));
    }
    const bool full = false;
    std::vector<Index> recomputed(std::size_t(blocks), 0);
#pragma omp parallel for schedule(dynamic)
    for (Index b = 0; b < blocks; ++b) {
      const Index i0 = b * kBlock, i1 = std::min(m, i0 + kBlock);
      Index ch = 0;
      for (Index i = i0; i < i1; ++i) {
        int& label = a.labels[std::size_t(i)];
        if (!full) {
          const double bound = std::max(s(label), lower_(i));
          if (upper_(i) <= bound) continue;
          upper_(i) = (X.P.col(i) - C.col(label)).norm();
          if (upper_(i) <= bound) {
            a.dist2(i) = upper_(i) * upper_(i);
            continue;
          }
        }
        ++recomputed[std::size_t(b)];
        double d1 = std::numeric_limits<double>::infinity(), d2 = d1;
        Index best = 0;
        for (Index j = 0; j < k; ++j) {
          const double d = (X.P.col(i) - C.col(j)).squaredNorm();
          if (d < d1) {
            d2 = d1;
            d1 = d;
            best = j;
          } else if (d < d2) {
            d2 = d;
          }
        }
        if (label != int(best)) ++ch;
        label = int(best);
        upper_(i) = std::sqrt(d1);
        lower_(i) = std::sqrt(d2);
        a.dist2(i) = d1;
      }
      changed[std::size_t(b)] = ch;
    }
    initialized_ = true;
    recomputed_ = std::accumulate(recomputed.begin(), recomputed.end(), Index(0));
    return std::accumulate(changed.begin(), changed.end(), Index(0));
  }

  void centers_moved(const MatrixXd& before, const MatrixXd& after) override {
    if (!initialized_) return;
    const Index k = before.cols();
    VectorXd p(k);
    for (Index j = 0; j < k; ++j) p(j) = (after.col(j) - before.col(j)).norm();
    Index jmax = 0;
    const double pmax = p.maxCoeff(&jmax);
    double psecond = 0;
    for (Index j = 0; j < k; ++j)
      if (j != jmax) psecond = std::max(psecond, p(j));
    for (Index i = 0; i < upper_.size(); ++i) {
      const int label = (*labels_)[std::size_t(i)];
      upper_(i) += p(label);
      lower_(i) -= (label == jmax ? psecond : pmax);
    }
  }

  void bind(const std::vector<int>* labels) { labels_ = labels; }

 private:
  bool initialized_ = false;
  Index recomputed_ = 0;  // points whose distances the last pass computed in full
  VectorXd upper_, lower_;
  const std::vector<int>* labels_ = nullptr;
};

/// Exact squared distances of every point to its assigned center (refreshing the
/// bounds-based values Hamerly leaves stale); returns their sum, the inertia.
double refresh_distances(const Points& X, const MatrixXd& C, Assignment& a) {
  const Index m = X.count();
  const Index blocks = (m + kBlock - 1) / kBlock;
  std::vector<double> partial(std::size_t(blocks), 0.0);
#pragma omp parallel for schedule(static)
  for (Index b = 0; b < blocks; ++b) {
    const Index i0 = b * kBlock, i1 = std::min(m, i0 + kBlock);
    double s = 0;
    for (Index i = i0; i < i1; ++i) {
      a.dist2(i) = (X.P.col(i) - C.col(a.labels[std::size_t(i)])).squaredNorm();
      s += a.dist2(i);
    }
    partial[std::size_t(b)] = s;
  }
  return std::accumulate(partial.begin(), partial.end(), 0.0);
}

struct Run {
  MatrixXd centers;  // n x k
  Assignment assignment;
  double inertia = 0;
  int iterations = 0;
  Status status = Status::NoConvergence;
  std::string message;
  std::vector<IterationRecord> history;
};

/// New centers = means of their points, summed in fixed blocks. Empty clusters
/// take the points farthest from their current centers (as scikit-learn).
MatrixXd update_centers(const Points& X, const Assignment& a, const MatrixXd& old, int& relocated) {
  const Index n = X.dim(), k = old.cols(), m = X.count();
  const Index blocks = (m + kBlock - 1) / kBlock;
  std::vector<MatrixXd> sums(std::size_t(blocks), MatrixXd::Zero(n, k));
  std::vector<VectorXd> counts(std::size_t(blocks), VectorXd::Zero(k));
#pragma omp parallel for schedule(static)
  for (Index b = 0; b < blocks; ++b) {
    const Index i0 = b * kBlock, i1 = std::min(m, i0 + kBlock);
    for (Index i = i0; i < i1; ++i) {
      const int l = a.labels[std::size_t(i)];
      sums[std::size_t(b)].col(l) += X.P.col(i);
      counts[std::size_t(b)](l) += 1;
    }
  }
  MatrixXd total = MatrixXd::Zero(n, k);
  VectorXd count = VectorXd::Zero(k);
  for (Index b = 0; b < blocks; ++b) {
    total += sums[std::size_t(b)];
    count += counts[std::size_t(b)];
  }
  relocated = 0;
  std::vector<Index> far;
  for (Index j = 0; j < k; ++j) {
    if (count(j) > 0) continue;
    if (far.empty()) {
      far.resize(std::size_t(m));
      std::iota(far.begin(), far.end(), Index(0));
      std::stable_sort(far.begin(), far.end(), [&](Index p, Index q) { return a.dist2(p) > a.dist2(q); });
    }
    total.col(j) = X.P.col(far[std::size_t(relocated)]);
    count(j) = 1;
    ++relocated;
  }
  for (Index j = 0; j < k; ++j) total.col(j) /= count(j);
  return total;
}

Run lloyd(const Points& X, MatrixXd centers, Assigner& assigner, const KmeansOptions& o, double shift_tolerance,
          const Stopwatch& clock, ProgressReporter& progress) {
  Run run;
  run.assignment.labels.assign(std::size_t(X.count()), -1);
  run.assignment.dist2 = VectorXd::Zero(X.count());
  if (auto* h = dynamic_cast<HamerlyAssigner*>(&assigner)) h->bind(&run.assignment.labels);
  assigner.reset();
  bool strict = false;
  run.message = concat("reached max_iterations = ", o.stop.max_iterations);
  for (int it = 1; it <= o.stop.max_iterations; ++it) {
    const Index changed = assigner.assign(X, centers, run.assignment);
    const double inertia = refresh_distances(X, centers, run.assignment);
    run.iterations = it;
    if (it > 1 && changed == 0) {
      strict = true;
      run.status = Status::Success;
      run.message = "labels unchanged";
      run.history.push_back({it, inertia, 0, clock.seconds()});
      break;
    }
    int relocated = 0;
    MatrixXd next = update_centers(X, run.assignment, centers, relocated);
    const double shift = (next - centers).squaredNorm();
    if (relocated > 0) assigner.reset();
    else assigner.centers_moved(centers, next);
    centers = std::move(next);
    run.history.push_back({it, inertia, 0, clock.seconds()});
    if (!progress.update(std::size_t(it), concat("inertia ", inertia))) {
      run.status = Status::Cancelled;
      run.message = "cancelled by the progress callback";
      break;
    }
    if (shift <= shift_tolerance) {
      run.status = Status::Success;
      run.message = concat("center shift ", shift, " <= tolerance ", shift_tolerance);
      break;
    }
    if (o.stop.time_budget_seconds > 0 && clock.seconds() >= o.stop.time_budget_seconds) {
      run.message = concat("time budget of ", o.stop.time_budget_seconds, " s used");
      break;
    }
  }
  if (!strict) {  // labels consistent with the final centers
    assigner.reset();
    assigner.assign(X, centers, run.assignment);
  }
  run.centers = std::move(centers);
  run.inertia = refresh_distances(X, run.centers, run.assignment);
  return run;
}

}  // namespace

Eigen::MatrixXd kmeans_plusplus(const MatrixXd& X, int k, std::uint64_t seed) {
  if (k < 1 || k > X.rows()) throw InputError(concat("k-means++: k = ", k, ", must be in 1..", X.rows()));
  const Points P = Points::from_rows(X);
  Rng rng(seed);
  return kmeans_plusplus_points(P, k, rng).transpose();
}

Factorization kmeans(const MatrixXd& X, const KmeansOptions& o) {
  o.validate(X);
  require_finite(X, "k-means input");
  ThreadScope threads(o.threads);
  Stopwatch clock;
  ProgressReporter progress(o.progress, "k-means", std::size_t(o.stop.max_iterations) * o.restarts);

  const Points P = Points::from_rows(X);
  // scikit-learn's scale: tolerance times the mean variance of the columns,
  // var_j = mean(x_j^2) - mean(x_j)^2, from one contiguous pass over X's columns.
  double mean_variance = 0;
  for (Index j = 0; j < X.cols(); ++j) {
    const double mu = X.col(j).mean();
    mean_variance += std::max(0.0, X.col(j).squaredNorm() / double(X.rows()) - mu * mu);
  }
  mean_variance /= double(X.cols());
  const double shift_tolerance = o.stop.tolerance * mean_variance;

  KmeansAssign assign = o.assign;
  if (assign == KmeansAssign::Auto) assign = X.cols() <= 64 ? KmeansAssign::Hamerly : KmeansAssign::Gemm;
  std::unique_ptr<Assigner> assigner;
  switch (assign) {
    case KmeansAssign::KdTree: assigner = std::make_unique<KdTreeAssigner>(); break;
    case KmeansAssign::Hamerly: assigner = std::make_unique<HamerlyAssigner>(); break;
    default: assigner = std::make_unique<GemmAssigner>(); break;
  }

  Run best;
  best.inertia = std::numeric_limits<double>::infinity();
  double init_seconds = 0;
  for (int r = 0; r < o.restarts; ++r) {
    Stopwatch init_clock;
    Rng rng(o.seed, std::uint64_t(r));
    MatrixXd centers;
    if (o.init == KmeansInit::Custom) {
      centers = o.initial_centers->transpose();
    } else if (o.init == KmeansInit::Random) {
      centers.resize(X.cols(), o.clusters);
      std::vector<Index> idx(static_cast<std::size_t>(X.rows()));
      std::iota(idx.begin(), idx.end(), Index(0));
      for (int j = 0; j < o.clusters; ++j) {  // partial Fisher-Yates: distinct points
        std::swap(idx[std::size_t(j)], idx[std::size_t(j) + rng.index(idx.size() - std::size_t(j))]);
        centers.col(j) = P.P.col(idx[std::size_t(j)]);
      }
    } else {
      centers = kmeans_plusplus_points(P, o.clusters, rng);
    }
    init_seconds += init_clock.seconds();
    Run run = lloyd(P, std::move(centers), *assigner, o, shift_tolerance, clock, progress);
    if (run.inertia < best.inertia) best = std::move(run);
    if (best.status == Status::Cancelled) break;
  }

  Factorization f;
  f.H = best.centers.transpose();
  f.labels = std::move(best.assignment.labels);
  f.inertia = best.inertia;
  if (o.one_hot_w) {
    f.W = MatrixXd::Zero(X.rows(), o.clusters);
    for (Index i = 0; i < X.rows(); ++i) f.W(i, f.labels[std::size_t(i)]) = 1.0;
  }
  const double x2 = X.squaredNorm();
  for (auto& h : best.history) h.relative_error = x2 > 0 ? std::sqrt(h.objective / x2) : 0.0;
  f.history = std::move(best.history);
  f.summary.method = "kmeans-" + std::string(to_string(assign));
  f.summary.status = best.status;
  f.summary.message = best.message + concat(", inertia ", best.inertia);
  f.summary.iterations = best.iterations;
  f.summary.init_seconds = init_seconds;
  f.summary.total_seconds = clock.seconds();
  f.summary.threads_requested = o.threads;
  f.summary.threads_used = ThreadScope::current();
  f.summary.options = o.describe();
  return f;
}

}  // namespace aptk
