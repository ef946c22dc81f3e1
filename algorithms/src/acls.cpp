#include "aptk/algorithms/acls.h"

#include <Eigen/Eigenvalues>

#include <atomic>
#include <cmath>
#include <numbers>
#include <sstream>

#include "aptk/algorithms/kmeans.h"
#include "aptk/algorithms/nmf.h"
#include "aptk/algorithms/nnls.h"
#include "aptk/core/error.h"
#include "aptk/core/linear_operator.h"
#include "aptk/core/parallel.h"
#include "aptk/core/rng.h"
#include "aptk/core/skinny_products.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string_view to_string(AclsInit i) noexcept {
  switch (i) {
    case AclsInit::KMeans: return "kmeans";
    case AclsInit::Nndsvd: return "nndsvd";
    case AclsInit::Random: return "random";
    case AclsInit::Custom: return "custom";
  }
  return "?";
}

AclsInit parse_acls_init(std::string_view s) {
  for (AclsInit i : {AclsInit::KMeans, AclsInit::Nndsvd, AclsInit::Random, AclsInit::Custom})
    if (to_string(i) == s) return i;
  throw InputError(concat("ACLS initialization '", s, "' is unknown; expected kmeans, nndsvd, random or custom"));
}

bool FactorConstraints::only_nonnegative() const {
  return nonnegative && !std::isfinite(upper) && sum == SumConstraint::None && fixed.empty() && A.rows() == 0 &&
         E.rows() == 0;
}

void FactorConstraints::validate(int K, std::string_view owner) const {
  if (A.rows() && (A.cols() != K || b.size() != A.rows()))
    throw InputError(concat(owner, ": inequality rows are ", A.rows(), "x", A.cols(), " with ", b.size(),
                            " bounds, expected r x ", K));
  if (E.rows() && (E.cols() != K || f.size() != E.rows()))
    throw InputError(concat(owner, ": equality rows are ", E.rows(), "x", E.cols(), " with ", f.size(),
                            " values, expected p x ", K));
  for (const auto& [k, v] : fixed)
    if (k < 0 || k >= K) throw InputError(concat(owner, ": fixed entry ", k, " outside 0..", K - 1));
}

QpConstraints FactorConstraints::build(int K) const {
  QpConstraints c;
  c.lower = VectorXd::Constant(K, nonnegative ? 0.0 : -std::numeric_limits<double>::infinity());
  c.upper = VectorXd::Constant(K, upper);
  std::vector<VectorXd> erows;
  std::vector<double> evals;
  std::vector<VectorXd> irows;
  std::vector<double> ivals;
  for (Index i = 0; i < E.rows(); ++i) {
    erows.push_back(E.row(i).transpose());
    evals.push_back(f(i));
  }
  for (const auto& [k, v] : fixed) {
    erows.push_back(VectorXd::Unit(K, k));
    evals.push_back(v);
  }
  if (sum == SumConstraint::Equal) {
    erows.push_back(VectorXd::Ones(K));
    evals.push_back(sum_value);
  }
  for (Index i = 0; i < A.rows(); ++i) {
    irows.push_back(A.row(i).transpose());
    ivals.push_back(b(i));
    c.names.push_back("constraint row " + std::to_string(i));
  }
  if (sum == SumConstraint::AtMost) {
    irows.push_back(VectorXd::Ones(K));
    ivals.push_back(sum_value);
    c.names.push_back("sum <= " + concat(sum_value));
  }
  c.E.resize(Index(erows.size()), K);
  c.f.resize(Index(erows.size()));
  for (std::size_t i = 0; i < erows.size(); ++i) {
    c.E.row(Index(i)) = erows[i].transpose();
    c.f(Index(i)) = evals[i];
  }
  c.A.resize(Index(irows.size()), K);
  c.b.resize(Index(irows.size()));
  for (std::size_t i = 0; i < irows.size(); ++i) {
    c.A.row(Index(i)) = irows[i].transpose();
    c.b(Index(i)) = ivals[i];
  }
  return c;
}

std::string FactorConstraints::describe() const {
  std::ostringstream os;
  os << (nonnegative ? ">=0" : "free");
  if (std::isfinite(upper)) os << ",<=" << upper;
  if (sum == SumConstraint::AtMost) os << ",sum<=" << sum_value;
  if (sum == SumConstraint::Equal) os << ",sum=" << sum_value;
  if (!fixed.empty()) os << "," << fixed.size() << " fixed";
  if (A.rows()) os << "," << A.rows() << " inequalities";
  if (E.rows()) os << "," << E.rows() << " equalities";
  return os.str();
}

void AclsOptions::validate(const MatrixXd& V) const { validate(V.rows(), V.cols(), V.rows()); }

void AclsOptions::validate(const MatrixXd& V, Index total_rows) const { validate(V.rows(), V.cols(), total_rows); }

void AclsOptions::validate(Index rows, Index cols, Index total_rows) const {
  struct Dims {
    Index r, c;
    Index rows() const { return r; }
    Index cols() const { return c; }
  } V{rows, cols};
  require_rank(rank, total_rows, V.cols(), "AclsOptions");
  w.validate(rank, "AclsOptions::w");
  h.validate(rank, "AclsOptions::h");
  stop.validate("AclsOptions::stop");
  if (!(sparsity >= 0)) throw InputError(concat("AclsOptions::sparsity = ", sparsity, ": must be >= 0"));
  if (restarts < 1) throw InputError(concat("AclsOptions::restarts = ", restarts, ": must be >= 1"));
  if (confidence) {
    if (confidence->rows() != V.rows() || confidence->cols() != V.cols())
      throw InputError(concat("AclsOptions::confidence is ", confidence->rows(), "x", confidence->cols(),
                              ", expected ", V.rows(), "x", V.cols()));
    require_finite(*confidence, "ACLS confidence");
    if (confidence->size() && confidence->minCoeff() < 0) throw InputError("ACLS confidence: entries must be >= 0");
  }
  if (energy) {
    if (energy->weights.size() != V.cols())
      throw InputError(concat("AclsOptions::energy has ", energy->weights.size(), " weights for ", V.cols(), " columns"));
    for (const auto& g : energy->groups)
      for (Index j : g)
        if (j < 0 || j >= V.cols()) throw InputError(concat("AclsOptions::energy: column ", j, " outside the data"));
    if (!(h.nonnegative && h.sum == SumConstraint::None && h.fixed.empty() && h.A.rows() == 0 && h.E.rows() == 0))
      throw InputError("AclsOptions: energy conservation combines with H >= 0 (and an upper bound) only");
    if (!(energy->bound > 0)) throw InputError("AclsOptions::energy.bound must be > 0");
  }
  if (init == AclsInit::Custom) {
    if (!initial_w || !initial_h) throw InputError("AclsOptions::init = custom needs initial_w and initial_h");
    if (initial_w->rows() != V.rows() || initial_w->cols() != rank || initial_h->rows() != rank ||
        initial_h->cols() != V.cols())
      throw InputError(concat("AclsOptions: initial factors of ", initial_w->rows(), "x", initial_w->cols(), " and ",
                              initial_h->rows(), "x", initial_h->cols(), " for data of ", V.rows(), "x", V.cols(),
                              " at rank ", rank));
  }
}

OptionValues AclsOptions::describe() const {
  OptionValues v{{"rank", std::to_string(rank)},
                 {"w_constraints", w.describe()},
                 {"h_constraints", h.describe()},
                 {"sparsity", concat(sparsity)},
                 {"sparsity_form", sparsity_form == SparsityForm::L1 ? "l1" : "pairwise"},
                 {"energy_conservation", energy ? concat(energy->groups.size(), " groups, bound ", energy->bound) : "off"},
                 {"confidence", confidence ? "given" : "uniform"},
                 {"init", std::string(to_string(init))},
                 {"restarts", std::to_string(restarts)},
                 {"seed", std::to_string(seed)}};
  stop.describe(v);
  return v;
}

EnergyConservation svbrdf_energy_groups(const Eigen::Matrix3Xd& lights, const Eigen::Matrix3Xd& views,
                                        double max_theta) {
  const Index L = lights.cols(), V = views.cols();
  if (max_theta < 0) {
    max_theta = 0;
    for (Index l = 0; l < L; ++l) max_theta = std::max(max_theta, std::acos(std::clamp(lights(2, l), -1.0, 1.0)));
    max_theta = std::min(max_theta * 1.02, std::numbers::pi / 2);
  }
  EnergyConservation e;
  e.weights.resize(L * V * 3);
  const double omega = 2 * std::numbers::pi * (1 - std::cos(max_theta)) / double(L);  // equal-area cells
  for (Index v = 0; v < V; ++v)
    for (int c = 0; c < 3; ++c) {
      std::vector<Index> g;
      for (Index l = 0; l < L; ++l) {
        const Index j = (l * V + v) * 3 + c;
        g.push_back(j);
        e.weights(j) = std::max(0.0, lights(2, l)) * omega;
      }
      e.groups.push_back(std::move(g));
    }
  return e;
}

namespace {

template <class S>
using DataT = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

/// Rows of float32 data widened to double this many at a time for wide products (no double copy).
constexpr Index kCastRows = 4096;

template <class S>
struct Problem {
  const DataT<S>& V;  // this process's rows
  const AclsOptions& o;
  const Communicator& comm;
  const MatrixXd* C;  // nullptr: uniform
  QpConstraints wc, hc;
  bool w_nnls, h_nnls;
  std::vector<char> grouped;  // columns under energy conservation
};

/// One K-vector sub-problem.
VectorXd solve_vector(const MatrixXd& Q, const VectorXd& q, const QpConstraints& c, bool nnls_path,
                      const char* what, Index index) {
  if (nnls_path) return nnls_normal(Q, q).x;
  QpResult r = solve_qp(Q, q, c);
  if (r.summary.status == Status::Infeasible)
    throw InputError(concat("ACLS: the constraints on ", what, " ", index, " are infeasible: ", r.summary.message));
  // A sub-problem that is not convex (it cannot be, by construction) leaves non-finite
  // entries, which end the run with Status::NumericalIssue ("non-finite factors").
  if (!r.summary.usable()) return VectorXd::Constant(q.size(), std::numeric_limits<double>::quiet_NaN());
  return r.x;
}

template <class S>
double objective(const Problem<S>& p, const MatrixXd& W, const MatrixXd& H, double* rel) {
  // Exact residuals (no trace identity: it cancels catastrophically near exact fits),
  // in cache-sized tiles with one buffer per thread, summed in a fixed order.
  constexpr Index kRows = 512, kCols = 256;
  const Index rb = (p.V.rows() + kRows - 1) / kRows, cb = (p.V.cols() + kCols - 1) / kCols, blocks = rb * cb;
  std::vector<double> fit(static_cast<std::size_t>(blocks)), data(static_cast<std::size_t>(blocks));
#pragma omp parallel
  {
    MatrixXd R;
#pragma omp for schedule(static)
    for (Index b = 0; b < blocks; ++b) {
      const Index r0 = (b / cb) * kRows, c0 = (b % cb) * kCols;
      const Index nr = std::min(kRows, p.V.rows() - r0), nc = std::min(kCols, p.V.cols() - c0);
      const auto Vb = p.V.block(r0, c0, nr, nc).template cast<double>();  // float32 widened here
      R.noalias() = W.middleRows(r0, nr) * H.middleCols(c0, nc);
      R -= Vb;
      if (p.C) {
        const auto Cb = p.C->block(r0, c0, nr, nc).array();
        fit[std::size_t(b)] = (R.array().square() * Cb).sum();
        data[std::size_t(b)] = (Vb.array().square() * Cb).sum();
      } else {
        fit[std::size_t(b)] = R.squaredNorm();
        data[std::size_t(b)] = Vb.squaredNorm();
      }
    }
  }
  double sums[3] = {0, 0, 0};  // fit, data, sparsity
  for (Index b = 0; b < blocks; ++b) {
    sums[0] += fit[std::size_t(b)];
    sums[1] += data[std::size_t(b)];
  }
  if (p.o.sparsity > 0) {
    if (p.o.sparsity_form == SparsityForm::L1)
      sums[2] = W.sum();
    else
      sums[2] = (W.rowwise().sum().array().square() - W.rowwise().squaredNorm().array()).sum();
  }
  p.comm.sum(sums, 3);
  const double f = sums[0], d = sums[1];
  if (rel) *rel = d > 0 ? std::sqrt(f / d) : 0.0;
  return 0.5 * f + p.o.sparsity * sums[2];
}

/// W-step: every row an exact constrained least-squares problem.
template <class S>
void update_w(const Problem<S>& p, MatrixXd& W, const MatrixXd& H, Index* skipped) {
  const Index m = W.rows(), K = W.cols();
  MatrixXd Qshared, VHt;
  if (!p.C) {
    Qshared = H * H.transpose();
    if (K <= detail::kSkinnyMaxWidth) {
      detail::times_skinny<S>(p.V, H.transpose(), VHt);
    } else if constexpr (std::is_same_v<S, double>) {
      VHt.noalias() = p.V * H.transpose();
    } else {
      VHt.resize(m, K);
      for (Index r0 = 0; r0 < m; r0 += kCastRows) {
        const Index nr = std::min(kCastRows, m - r0);
        VHt.middleRows(r0, nr).noalias() = MatrixXd(p.V.middleRows(r0, nr).template cast<double>()) * H.transpose();
      }
    }
  }
  const double lambda = p.o.sparsity;
  const bool pairwise = lambda > 0 && p.o.sparsity_form == SparsityForm::PairwiseProducts;
  // The pairwise form's cap on lambda keeps each row's QP convex: 0.45 lambda_min(Q).
  auto pairwise_cap = [](const MatrixXd& Q) {
    Eigen::SelfAdjointEigenSolver<MatrixXd> eig(Q, Eigen::EigenvaluesOnly);
    return 0.45 * std::max(0.0, eig.eigenvalues().minCoeff());
  };
  const double shared_cap = pairwise && !p.C ? pairwise_cap(Qshared) : 0.0;
  std::atomic<Index> skip = 0;
  FirstError errors;
#pragma omp parallel for schedule(dynamic, 64)
  for (Index i = 0; i < m; ++i) errors.run([&] {
    MatrixXd Q;
    VectorXd q;
    if (p.C) {
      const MatrixXd Hc = H.array().rowwise() * p.C->row(i).array();
      Q = Hc * H.transpose();
      q = Hc * p.V.row(i).transpose().template cast<double>();
    } else {
      Q = Qshared;
      q = VHt.row(i).transpose();
    }
    if (!(Q.trace() > 0)) {  // no observed entry: the minimum-norm feasible row
      ++skip;
      Q = MatrixXd::Identity(K, K);
      q = VectorXd::Zero(K);
    } else if (lambda > 0) {
      if (p.o.sparsity_form == SparsityForm::L1) {
        q.array() -= lambda;
      } else {
        const double l = std::min(lambda, p.C ? pairwise_cap(Q) : shared_cap);
        Q.array() += 2 * l;
        Q.diagonal().array() -= 2 * l;
      }
    }
    W.row(i) = solve_vector(Q, q, p.wc, p.w_nnls, "row", i).transpose();
  });
  errors.rethrow();
  if (skipped) *skipped += skip;
}

/// Exact minimizer of sum_j 1/2 a_j x_j^2 - b_j x_j over 0 <= x_j <= u,
/// sum_j w_j x_j <= B (a continuous quadratic knapsack), by bisection on the multiplier.
void knapsack(const VectorXd& a, const VectorXd& b, const VectorXd& w, double B, double u, VectorXd& x) {
  const Index n = a.size();
  auto at = [&](double mu) {
    double s = 0;
    for (Index j = 0; j < n; ++j) {
      x(j) = std::clamp((b(j) - mu * w(j)) / a(j), 0.0, u);
      s += w(j) * x(j);
    }
    return s;
  };
  x.resize(n);
  if (at(0.0) <= B) return;
  double lo = 0, hi = 1;
  while (at(hi) > B) hi *= 2;
  for (int it = 0; it < 200 && hi - lo > 1e-16 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (at(mid) > B ? lo : hi) = mid;
  }
  at(hi);  // the feasible side
}

/// H-step: columns independently, except energy groups, solved jointly.
template <class S>
void update_h(const Problem<S>& p, const MatrixXd& W, MatrixXd& H, Index* skipped) {
  const Index n = H.cols(), K = H.rows();
  MatrixXd Qshared, WtV;
  if (!p.C) {
    Qshared = W.transpose() * W;
    if (K <= detail::kSkinnyMaxWidth) {
      detail::transpose_times_skinny<S>(W, p.V, WtV);
    } else if constexpr (std::is_same_v<S, double>) {
      WtV.noalias() = W.transpose() * p.V;
    } else {  // summed over blocks of rows in order
      WtV = MatrixXd::Zero(K, n);
      for (Index r0 = 0; r0 < W.rows(); r0 += kCastRows) {
        const Index nr = std::min(kCastRows, W.rows() - r0);
        WtV.noalias() += W.middleRows(r0, nr).transpose() * MatrixXd(p.V.middleRows(r0, nr).template cast<double>());
      }
    }
    p.comm.sum_together(Qshared, WtV);
  }
  // Distributed with a confidence matrix: every column's Q (K x K) and q, summed at once.
  MatrixXd Qcols, qcols;
  if (p.C && p.comm.size() > 1) {
    Qcols.resize(K * K, n);
    qcols.resize(K, n);
#pragma omp parallel for schedule(dynamic, 16)
    for (Index j = 0; j < n; ++j) {
      const MatrixXd Wc = W.array().colwise() * p.C->col(j).array();
      Eigen::Map<MatrixXd>(Qcols.col(j).data(), K, K).noalias() = Wc.transpose() * W;
      qcols.col(j).noalias() = Wc.transpose() * p.V.col(j).template cast<double>();
    }
    p.comm.sum_together(Qcols, qcols);
  }
  auto column_problem = [&](Index j, MatrixXd& Q, VectorXd& q) {
    if (Qcols.size()) {
      Q = Eigen::Map<const MatrixXd>(Qcols.col(j).data(), K, K);
      q = qcols.col(j);
    } else if (p.C) {
      const MatrixXd Wc = W.array().colwise() * p.C->col(j).array();
      Q = Wc.transpose() * W;
      q = Wc.transpose() * p.V.col(j).template cast<double>();
    } else {
      Q = Qshared;
      q = WtV.col(j);
    }
  };
  std::atomic<Index> skip = 0;
  FirstError errors;
#pragma omp parallel for schedule(dynamic, 16)
  for (Index j = 0; j < n; ++j) errors.run([&] {
    if (!p.grouped.empty() && p.grouped[std::size_t(j)]) return;
    MatrixXd Q;
    VectorXd q;
    column_problem(j, Q, q);
    if (!(Q.trace() > 0)) {  // no observed entry: the minimum-norm feasible column
      ++skip;
      Q = MatrixXd::Identity(K, K);
      q = VectorXd::Zero(K);
    }
    H.col(j) = solve_vector(Q, q, p.hc, p.h_nnls, "column", j);
  });
  errors.rethrow();
  if (skipped) *skipped += skip;
  if (!p.o.energy) return;
  const EnergyConservation& e = *p.o.energy;
  const double u = p.o.h.upper;
#pragma omp parallel for schedule(dynamic)
  for (std::size_t g = 0; g < e.groups.size(); ++g) {
    const auto& cols = e.groups[g];
    const Index nc = Index(cols.size());
    std::vector<MatrixXd> Q(cols.size());
    std::vector<VectorXd> q(cols.size());
    for (Index c = 0; c < nc; ++c) column_problem(cols[std::size_t(c)], Q[std::size_t(c)], q[std::size_t(c)]);
    VectorXd wts(nc);
    for (Index c = 0; c < nc; ++c) wts(c) = e.weights(cols[std::size_t(c)]);
    const double ridge = 1e-12;
    VectorXd a(nc), bb(nc), x(nc);
    for (int sweep = 0; sweep < 1000; ++sweep) {
      double change = 0, size = 0;
      for (Index k = 0; k < K; ++k) {
        for (Index c = 0; c < nc; ++c) {
          const MatrixXd& Qc = Q[std::size_t(c)];
          const Index j = cols[std::size_t(c)];
          a(c) = std::max(Qc(k, k), ridge * (1 + Qc.diagonal().maxCoeff()));
          bb(c) = q[std::size_t(c)](k) - Qc.row(k).dot(H.col(j)) + Qc(k, k) * H(k, j);
        }
        knapsack(a, bb, wts, e.bound, u, x);
        for (Index c = 0; c < nc; ++c) {
          const Index j = cols[std::size_t(c)];
          change = std::max(change, std::fabs(x(c) - H(k, j)));
          size = std::max(size, std::fabs(x(c)));
          H(k, j) = x(c);
        }
      }
      if (change <= 1e-12 * std::max(size, 1e-300)) break;
    }
  }
}

}  // namespace

Index active_energy_bounds(const MatrixXd& H, const EnergyConservation& e) {
  Index active = 0;
  for (Index k = 0; k < H.rows(); ++k)
    for (const auto& g : e.groups) {
      double sum = 0;
      for (const Index j : g) sum += H(k, j) * e.weights(j);
      if (sum >= e.bound * (1 - 1e-6)) ++active;
    }
  return active;
}

namespace {

template <class S>
MatrixXd initial_h(const DataT<S>& V, const AclsOptions& o, std::uint64_t seed, MatrixXd& W, const Communicator& comm) {
  const Index m = V.rows(), n = V.cols(), K = o.rank;
  const RowLayout rows = row_layout(comm, std::size_t(m));
  switch (o.init) {
    case AclsInit::Custom:
      W = *o.initial_w;
      return *o.initial_h;
    case AclsInit::Nndsvd: {
      std::pair<MatrixXd, MatrixXd> WH;
      if constexpr (std::is_same_v<S, double>) {
        WH = nmf_initialize(V.cwiseMax(0.0), int(K), NmfInit::Nndsvda, seed, comm);
      } else if (V.size() == 0 || V.minCoeff() >= 0) {  // float32 read as stored
        WH = nmf_initialize(DenseOperator<float>(V.data(), V.rows(), V.cols(), nullptr), int(K), NmfInit::Nndsvda,
                            seed, comm);
      } else {  // the clipped data, in double: a copy
        WH = nmf_initialize(MatrixXd(V.template cast<double>().cwiseMax(0.0)), int(K), NmfInit::Nndsvda, seed, comm);
      }
      W = WH.first;
      return WH.second;
    }
    case AclsInit::Random: {
      Rng rng(seed, 7);
      W = MatrixXd(m, K);
      MatrixXd H(K, n);
      // The stream runs down the columns of the whole W; each block keeps its rows of it.
      const Index first = Index(rows.first), total = Index(rows.total);
      for (Index j = 0; j < K; ++j)
        for (Index i = 0; i < total; ++i) {
          const double v = rng.uniform();
          if (i >= first && i < first + m) W(i - first, j) = v;
        }
      const double scale =
          std::max(1e-12, comm.sum(V.template cast<double>().cwiseAbs().sum()) / (double(total) * double(n)));
      for (Index i = 0; i < H.size(); ++i) H.data()[i] = scale * rng.uniform();
      return H;
    }
    case AclsInit::KMeans: {
      KmeansOptions ko;
      ko.clusters = int(K);
      ko.restarts = 3;
      ko.seed = seed;
      ko.copy_points = false;  // no second copy of the data: ACLS's peak stays near its input
      Factorization km;
      if constexpr (std::is_same_v<S, double>) km = kmeans(V, ko, comm);
      else km = kmeans(DenseOperator<float>(V.data(), V.rows(), V.cols(), nullptr), ko, comm);
      W = km.W;
      return km.H.cwiseMax(0.0);
    }
  }
  return {};
}

}  // namespace

namespace {

template <class S>
Factorization acls_of(const DataT<S>& V, const AclsOptions& o, const Communicator& comm) {
  const RowLayout rows = row_layout(comm, std::size_t(V.rows()));
  require_rows_on_every_process(comm, rows, "ACLS");
  collectively(comm, [&] {
    o.validate(V.rows(), V.cols(), Index(rows.total));
    if (!V.allFinite()) require_finite(MatrixXd(V.template cast<double>()), "ACLS input", Index(rows.first));
  });
  ThreadScope threads(o.threads);
  Stopwatch clock;
  Problem<S> p{V, o, comm, o.confidence ? &*o.confidence : nullptr, o.w.build(o.rank), o.h.build(o.rank),
            o.w.only_nonnegative(), o.h.only_nonnegative(), {}};
  if (o.energy) {
    p.grouped.assign(std::size_t(V.cols()), 0);
    for (const auto& g : o.energy->groups)
      for (Index j : g) p.grouped[std::size_t(j)] = 1;
  }
  // The constraints are the same for every row (column): check them once, up front.
  for (const auto& [c, what] : {std::pair{&p.wc, "the rows of W"}, std::pair{&p.hc, "the columns of H"}}) {
    const QpResult r = solve_qp(MatrixXd::Identity(o.rank, o.rank), VectorXd::Zero(o.rank), *c);
    if (r.summary.status == Status::Infeasible)
      throw InputError(concat("ACLS: the constraints on ", what, " are infeasible: ", r.summary.message));
  }
  const bool scale_free = o.w.sum == SumConstraint::None && o.h.sum == SumConstraint::None && !o.energy &&
                          !std::isfinite(o.w.upper) && !std::isfinite(o.h.upper) && o.w.A.rows() == 0 &&
                          o.h.A.rows() == 0 && o.w.E.rows() == 0 && o.h.E.rows() == 0 && o.w.fixed.empty() &&
                          o.h.fixed.empty() && o.sparsity == 0;
  Factorization best;
  double best_f = std::numeric_limits<double>::infinity();
  for (int restart = 0; restart < o.restarts; ++restart) {
    ProgressReporter progress(o.progress, "acls", std::size_t(o.stop.max_iterations));
    const std::uint64_t seed = o.seed + std::uint64_t(restart) * 0x9E3779B97F4A7C15ull;
    MatrixXd W;
    MatrixXd H = initial_h(V, o, seed, W, comm);
    Factorization f;
    f.summary.method = "acls";
    f.summary.init_seconds = clock.seconds();
    Index w_skipped = 0, h_skipped = 0;  // W's rows are this process's own; H's the same everywhere
    double f_prev = std::numeric_limits<double>::infinity();
    Status status = Status::NoConvergence;
    std::string message = concat("reached max_iterations = ", o.stop.max_iterations);
    for (int it = 1; it <= o.stop.max_iterations; ++it) {
      collectively(comm, [&] { update_w(p, W, H, &w_skipped); });  // an infeasible row stops all
      update_h(p, W, H, &h_skipped);
      if (scale_free && o.renormalize) {  // W H = (W S)(S^-1 H): unit maxima in W's columns
        Eigen::VectorXd maxima = W.rows() ? Eigen::VectorXd(W.cwiseAbs().colwise().maxCoeff().transpose())
                                          : Eigen::VectorXd::Zero(W.cols());
        comm.max(maxima.data(), std::size_t(maxima.size()));
        for (Index k = 0; k < W.cols(); ++k) {
          const double s = maxima(k);
          if (s > 0) {
            W.col(k) /= s;
            H.row(k) *= s;
          }
        }
      }
      double rel = 0;
      const double fv = objective(p, W, H, &rel);
      f.history.push_back({it, fv, rel, clock.seconds()});
      f.summary.iterations = it;
      const bool cancelled = !progress.update(std::size_t(it), concat("rel. error ", rel));
      const double previous = it > 1 ? f_prev : std::numeric_limits<double>::infinity();
      // Exact sub-problems make f non-increasing, up to the QP ridge and the energy H-step's
      // 1e-12 sweeps; the pairwise sparsity form is not monotone (see acls.h).
      const bool monotone = !(o.sparsity > 0 && o.sparsity_form == SparsityForm::PairwiseProducts);
      const StoppingRule::Step step{previous, fv, clock.seconds(), 1e-9 * std::abs(previous), monotone};
      if (o.stop.ends_loop(comm, cancelled, step, status, message)) break;
      f_prev = fv;
    }
    if (comm.max(W.allFinite() && H.allFinite() ? 0.0 : 1.0) > 0) {
      status = Status::NumericalIssue;
      message = "non-finite factors";
    }
    if (o.energy) {
      const Index active = active_energy_bounds(H, *o.energy);
      if (active > 0)
        message += concat("; ", active, " of ", Index(o.rank) * Index(o.energy->groups.size()),
                          " energy bounds are active (too few lights for a glossy lobe?)");
    }
    if (const Index skipped = Index(comm.sum(double(w_skipped))) + h_skipped; skipped > 0)
      message += concat("; ", skipped, " row/column sub-problems had no observed entry and took the minimum-norm feasible value");
    f.W = std::move(W);
    f.H = std::move(H);
    f.summary.status = status;
    f.summary.message = message;
    const double final_f = f.history.empty() ? best_f : f.history.back().objective;
    const bool cancelled = status == Status::Cancelled;
    if (final_f < best_f || restart == 0) {
      best_f = final_f;
      best = std::move(f);
    }
    if (cancelled) {  // whichever restart was best so far, the call ends cancelled
      best.summary.status = Status::Cancelled;
      best.summary.message = "cancelled by the progress callback";
      break;
    }
  }
  best.summary.total_seconds = clock.seconds();
  best.summary.threads_requested = o.threads;
  best.summary.threads_used = ThreadScope::current();
  best.summary.options = o.describe();
  return best;
}

}  // namespace

Factorization acls(const MatrixXd& V, const AclsOptions& o) { return acls_of(V, o, serial_communicator()); }
Factorization detail::acls_float32(const Eigen::MatrixXf& V, const AclsOptions& o) {
  return acls_of(V, o, serial_communicator());
}
Factorization acls(const MatrixXd& V, const AclsOptions& o, const Communicator& comm) { return acls_of(V, o, comm); }

}  // namespace aptk
