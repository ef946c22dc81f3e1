#include "aptk/algorithms/nmf.h"

#include <cmath>

#include "aptk/algorithms/svd.h"
#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;

std::string_view to_string(NmfSolver s) noexcept {
  return s == NmfSolver::Hals ? "hals" : "mu";
}

std::string_view to_string(NmfInit i) noexcept {
  switch (i) {
    case NmfInit::Random: return "random";
    case NmfInit::Nndsvd: return "nndsvd";
    case NmfInit::Nndsvda: return "nndsvda";
    case NmfInit::Custom: return "custom";
  }
  return "?";
}

NmfSolver parse_nmf_solver(std::string_view s) {
  if (s == "hals" || s == "cd") return NmfSolver::Hals;
  if (s == "mu") return NmfSolver::MultiplicativeUpdate;
  throw InputError(concat("NMF solver '", s, "' is unknown; expected hals or mu"));
}

NmfInit parse_nmf_init(std::string_view s) {
  for (NmfInit i : {NmfInit::Random, NmfInit::Nndsvd, NmfInit::Nndsvda, NmfInit::Custom})
    if (to_string(i) == s) return i;
  throw InputError(concat("NMF initialization '", s, "' is unknown; expected random, nndsvd, nndsvda or custom"));
}

void NmfOptions::validate(const MatrixXd& X) const { validate(X.rows(), X.cols(), X.rows()); }

void NmfOptions::validate(const MatrixXd& X, Index total_rows) const { validate(X.rows(), X.cols(), total_rows); }

void NmfOptions::validate(Index rows, Index cols, Index total_rows) const {
  require_rank(rank, total_rows, cols, "NmfOptions");
  stop.validate("NmfOptions::stop");
  for (auto [name, v] : {std::pair{"l1_w", l1_w}, {"l1_h", l1_h}, {"l2_w", l2_w}, {"l2_h", l2_h}})
    if (!(v >= 0) || !std::isfinite(v)) throw InputError(concat("NmfOptions::", name, " = ", v, ": must be >= 0"));
  if (hals_inner_max < 1) throw InputError(concat("NmfOptions::hals_inner_max = ", hals_inner_max, ": must be >= 1"));
  if (!(hals_inner_ratio >= 0 && hals_inner_ratio <= 1))
    throw InputError(concat("NmfOptions::hals_inner_ratio = ", hals_inner_ratio, ": must be in [0, 1]"));
  if (init == NmfInit::Custom) {
    if (!initial_w || !initial_h) throw InputError("NmfOptions::init = custom needs initial_w and initial_h");
    if (initial_w->rows() != rows || initial_w->cols() != rank)
      throw InputError(concat("NmfOptions::initial_w is ", initial_w->rows(), "x", initial_w->cols(), ", expected ",
                              rows, "x", rank));
    if (initial_h->rows() != rank || initial_h->cols() != cols)
      throw InputError(concat("NmfOptions::initial_h is ", initial_h->rows(), "x", initial_h->cols(), ", expected ",
                              rank, "x", cols));
    require_finite(*initial_w, "NmfOptions::initial_w");
    require_finite(*initial_h, "NmfOptions::initial_h");
    require_nonnegative(*initial_w, "NmfOptions::initial_w");
    require_nonnegative(*initial_h, "NmfOptions::initial_h");
  }
}

OptionValues NmfOptions::describe() const {
  OptionValues v{{"rank", std::to_string(rank)},
                 {"solver", std::string(to_string(solver))},
                 {"init", std::string(to_string(init))},
                 {"l1_w", concat(l1_w)},
                 {"l1_h", concat(l1_h)},
                 {"l2_w", concat(l2_w)},
                 {"l2_h", concat(l2_h)},
                 {"hals_inner_max", std::to_string(hals_inner_max)},
                 {"hals_inner_ratio", concat(hals_inner_ratio)},
                 {"seed", std::to_string(seed)},
                 {"threads", std::to_string(threads)}};
  stop.describe(v);
  return v;
}

std::pair<MatrixXd, MatrixXd> nmf_initialize(const MatrixXd& X, int k, NmfInit init, std::uint64_t seed) {
  return nmf_initialize(DenseOperator<double>(X), k, init, seed, serial_communicator());
}

std::pair<MatrixXd, MatrixXd> nmf_initialize(const MatrixXd& X, int k, NmfInit init, std::uint64_t seed,
                                             const Communicator& comm) {
  return nmf_initialize(DenseOperator<double>(X), k, init, seed, comm);
}

std::pair<MatrixXd, MatrixXd> nmf_initialize(const LinearOperator& X, int k, NmfInit init, std::uint64_t seed,
                                             const Communicator& comm) {
  const RowLayout rows = row_layout(comm, std::size_t(X.rows()));
  const Index m = X.rows(), n = X.cols();
  const double mean = comm.sum(X.transpose_times(Eigen::VectorXd::Ones(m)).sum()) / (double(rows.total) * double(n));
  if (init == NmfInit::Random) {
    const double scale = std::sqrt(std::max(mean, 0.0) / k);
    MatrixXd W(m, k), H(k, n);
    Rng rh(seed, 0), rw(seed, 1);
    for (Index j = 0; j < n; ++j)
      for (Index i = 0; i < k; ++i) H(i, j) = scale * std::fabs(rh.normal());
    // W's stream runs down the columns of the whole W; each block keeps its rows of it.
    const Index first = Index(rows.first), total = Index(rows.total);
    for (Index j = 0; j < k; ++j)
      for (Index i = 0; i < total; ++i) {
        const double v = scale * std::fabs(rw.normal());
        if (i >= first && i < first + m) W(i - first, j) = v;
      }
    return {W, H};
  }
  APTK_CHECK(init == NmfInit::Nndsvd || init == NmfInit::Nndsvda, "no initialization for ", to_string(init));
  // Boutsidis and Gallopoulos (2008): split each singular pair into its
  // positive and negative parts and keep the dominant one.
  SvdOptions so;
  so.rank = k;
  so.seed = seed;
  // Sums in double: NMF of float32 data stays NMF of its float64 copy (nmf.h), start included.
  so.float_sketches = false;
  const Factorization svd = truncated_svd(X, so, comm);
  const Eigen::VectorXd& s = svd.singular_values;
  // Norms of the parts of u (distributed: summed over the blocks) and of v.
  Eigen::VectorXd u_norms(2 * k);
  for (int j = 0; j < k; ++j) {
    const Eigen::VectorXd u = svd.W.col(j) / (s(j) > 0 ? s(j) : 1.0);
    u_norms(2 * j) = u.cwiseMax(0.0).squaredNorm();
    u_norms(2 * j + 1) = (-u).cwiseMax(0.0).squaredNorm();
  }
  comm.sum(u_norms);
  MatrixXd W(m, k), H(k, n);
  for (int j = 0; j < k; ++j) {
    const Eigen::VectorXd u = svd.W.col(j) / (s(j) > 0 ? s(j) : 1.0);
    const Eigen::VectorXd v = svd.H.row(j).transpose();
    if (j == 0) {
      W.col(0) = std::sqrt(s(0)) * u.cwiseAbs();
      H.row(0) = std::sqrt(s(0)) * v.cwiseAbs().transpose();
      continue;
    }
    const Eigen::VectorXd up = u.cwiseMax(0.0), un = (-u).cwiseMax(0.0);
    const Eigen::VectorXd vp = v.cwiseMax(0.0), vn = (-v).cwiseMax(0.0);
    const double up_n = std::sqrt(u_norms(2 * j)), un_n = std::sqrt(u_norms(2 * j + 1));
    const double vp_n = vp.norm(), vn_n = vn.norm();
    const double mp = up_n * vp_n, mn = un_n * vn_n;
    Eigen::VectorXd a, b;
    double sigma;
    if (mp > mn) {
      a = up / up_n;
      b = vp / vp_n;
      sigma = mp;
    } else if (mn > 0) {
      a = un / un_n;
      b = vn / vn_n;
      sigma = mn;
    } else {
      a = Eigen::VectorXd::Zero(m);
      b = Eigen::VectorXd::Zero(n);
      sigma = 0;
    }
    const double scale = std::sqrt(s(j) * sigma);
    W.col(j) = scale * a;
    H.row(j) = scale * b.transpose();
  }
  constexpr double kZero = 1e-6;  // as scikit-learn: tiny entries are treated as zeros
  W = (W.array() < kZero).select(0.0, W);
  H = (H.array() < kZero).select(0.0, H);
  if (init == NmfInit::Nndsvda) {
    W = (W.array() == 0.0).select(mean, W);
    H = (H.array() == 0.0).select(mean, H);
  }
  return {W, H};
}

namespace {

constexpr Index kColumnBlock = 1024;  // fixed partition: results independent of the thread count

/// Exact coordinate descent on every column f of F (k x N) for
///   min_f 1/2 f^T B f - a^T f + l1 sum(f) + l2/2 ||f||^2,  f >= 0
/// with A = [a_1 ... a_N]. Repeats the sweep while it still moves F by more than
/// `ratio` of the first sweep's change (Gillis and Glineur 2012), at most `sweeps` times.
/// `comm` sums the change over the processes that share F's columns (W's rows when distributed).
void hals_update(MatrixXd& F, const MatrixXd& A, const MatrixXd& B, double l1, double l2, int sweeps,
                 double ratio, const Communicator& comm) {
  const Index k = F.rows(), N = F.cols();
  const Index blocks = (N + kColumnBlock - 1) / kColumnBlock;
  std::vector<double> change(static_cast<std::size_t>(blocks));
  std::vector<double> inv_h(static_cast<std::size_t>(k), 0.0);  // 0 marks a coordinate that cannot move
  for (Index j = 0; j < k; ++j) {
    const double h = B(j, j) + l2;
    inv_h[std::size_t(j)] = h > 0 ? 1.0 / h : 0.0;
  }
  double first = 0;
  for (int s = 0; s < sweeps; ++s) {
#pragma omp parallel for schedule(static)
    for (Index b = 0; b < blocks; ++b) {
      double c2 = 0;
      std::vector<double> g(static_cast<std::size_t>(k));
      const double* Bd = B.data();  // symmetric: column j is row j
      const Index i1 = std::min(N, (b + 1) * kColumnBlock);
      for (Index i = b * kColumnBlock; i < i1; ++i) {
        double* f = F.col(i).data();
        const double* a = A.col(i).data();
        // Gradient of the smooth part, kept current as coordinates move: g = B f - a.
        // Plain loops: k is small, and a BLAS call per row would cost more than the work.
        for (Index r = 0; r < k; ++r) g[std::size_t(r)] = -a[r];
        for (Index c = 0; c < k; ++c) {
          const double fc = f[c];
          const double* bc = Bd + c * k;
          for (Index r = 0; r < k; ++r) g[std::size_t(r)] += bc[r] * fc;
        }
        for (Index j = 0; j < k; ++j) {
          const double ih = inv_h[std::size_t(j)];
          if (ih == 0) continue;
          const double next = std::max(0.0, f[j] - (g[std::size_t(j)] + l1 + l2 * f[j]) * ih);
          const double delta = next - f[j];
          if (delta != 0) {
            const double* bj = Bd + j * k;
            for (Index r = 0; r < k; ++r) g[std::size_t(r)] += delta * bj[r];
            f[j] = next;
            c2 += delta * delta;
          }
        }
      }
      change[std::size_t(b)] = c2;
    }
    double total = 0;
    for (double c : change) total += c;
    total = comm.sum(total);
    if (s == 0) first = total;
    else if (total <= ratio * ratio * first) break;
    if (first == 0) break;
  }
}

/// Lee-Seung update of F (k x N) with numerator A and Gram B: F <- F .* A ./ (B F + l1 + l2 F).
void mu_update(MatrixXd& F, const MatrixXd& A, const MatrixXd& B, double l1, double l2) {
  constexpr double kEps = 1e-16;  // keeps the ratio finite; far below any data's resolution
  MatrixXd denom = B * F;
  denom.array() += l1 + l2 * F.array() + kEps;
  F.array() *= A.array() / denom.array();
}

}  // namespace

Factorization nmf(const MatrixXd& X, const NmfOptions& o) { return nmf(X, o, serial_communicator()); }

Factorization nmf(const MatrixXd& X, const NmfOptions& o, const Communicator& comm) {
  return nmf(DenseOperator<double>(X), o, comm);
}

Factorization nmf(const LinearOperator& X, const NmfOptions& o) { return nmf(X, o, serial_communicator()); }

Factorization nmf(const LinearOperator& X, const NmfOptions& o, const Communicator& comm) {
  const RowLayout rows = row_layout(comm, std::size_t(X.rows()));
  require_rows_on_every_process(comm, rows, "NMF");
  std::optional<double> local_x2;
  collectively(comm, [&] {
    o.validate(X.rows(), X.cols(), Index(rows.total));
    const std::optional<MatrixEntry> low = X.smallest_entry();
    local_x2 = X.squared_norm();
    if (!low || !local_x2)
      throw InputError(concat("NMF input (", X.describe(), ") does not hold its entries, so they cannot be checked to "
                              "be non-negative; NMF takes a dense, streamed or CSR matrix"));
    if (!std::isfinite(low->value))
      throw InputError(concat("NMF input: entry (", Index(rows.first) + low->row, ", ", low->col, ") is ", low->value,
                              ", expected finite values"));
    if (low->value < 0)
      throw InputError(concat("NMF input: entry (", Index(rows.first) + low->row, ", ", low->col, ") is ", low->value,
                              ", expected non-negative values"));
  });
  ThreadScope threads(o.threads);
  Stopwatch clock;
  const std::string method = "nmf-" + std::string(to_string(o.solver));
  ProgressReporter progress(o.progress, method, std::size_t(o.stop.max_iterations));

  MatrixXd W, H;
  if (o.init == NmfInit::Custom) {
    W = *o.initial_w;
    H = *o.initial_h;
  } else {
    std::tie(W, H) = nmf_initialize(X, o.rank, o.init, o.seed, comm);
  }
  MatrixXd Wt = W.transpose();  // k x m: each row of W contiguous for the row-parallel sweeps

  Factorization f;
  f.summary.method = method;
  f.summary.init_seconds = clock.seconds();
  f.summary.threads_requested = o.threads;
  f.summary.threads_used = ThreadScope::current();
  f.summary.options = o.describe();

  const double x2 = comm.sum(*local_x2);
  const int k = o.rank;
  const Index n = X.cols();
  // The two products with X dominate (one pass over X each; the operator picks the kernel).
  MatrixXd A, Wcols, Gt;
  MatrixXd G(k, n), C(k, k);
  Eigen::Vector2d w_sums;  // sum(W) and ||W||^2, for the penalties
  // The H step's data, summed over the row blocks in one allreduce:
  // G = W^T X, C = W^T W, sum(W), ||W||^2.
  auto reduce_w_products = [&] {
    Wcols = Wt.transpose();
    X.apply_transpose(Wcols, Gt);
    G = Gt.transpose();
    C.noalias() = Wt * Wt.transpose();
    w_sums << Wt.sum(), Wt.squaredNorm();
    comm.sum_together(G, C, w_sums);
  };
  auto compute_hxt = [&](MatrixXd& out) {  // out = H X^T, this block's columns
    X.apply(H.transpose(), A);
    out = A.transpose();
  };
  auto objective = [&](double e2) {
    return 0.5 * e2 + o.l1_w * w_sums(0) + 0.5 * o.l2_w * w_sums(1) + o.l1_h * H.sum() + 0.5 * o.l2_h * H.squaredNorm();
  };
  auto error2 = [&] {  // ||X - W H||^2 from W^T X, W^T W and the current H
    const double cross = (G.array() * H.array()).sum();
    const double quad = (C.array() * (H * H.transpose()).array()).sum();
    return std::max(0.0, x2 - 2 * cross + quad);
  };
  reduce_w_products();
  double f_prev = objective(error2());

  Status status = Status::NoConvergence;
  std::string message = concat("reached max_iterations = ", o.stop.max_iterations);
  MatrixXd At, B;
  for (int it = 1; it <= o.stop.max_iterations; ++it) {
    // W step (each block its own rows): the sub-problem's data are H X^T and H H^T.
    compute_hxt(At);
    B.noalias() = H * H.transpose();
    if (o.solver == NmfSolver::Hals)
      hals_update(Wt, At, B, o.l1_w, o.l2_w, o.hals_inner_max, o.hals_inner_ratio, comm);
    else
      mu_update(Wt, At, B, o.l1_w, o.l2_w);
    // H step (the same on every process): W^T X and W^T W.
    reduce_w_products();
    if (o.solver == NmfSolver::Hals)
      hals_update(H, G, C, o.l1_h, o.l2_h, o.hals_inner_max, o.hals_inner_ratio, serial_communicator());
    else
      mu_update(H, G, C, o.l1_h, o.l2_h);

    const double e2 = error2();
    const double fv = objective(e2);
    const double rel = x2 > 0 ? std::sqrt(e2 / x2) : 0.0;
    f.history.push_back({it, fv, rel, clock.seconds()});
    f.summary.iterations = it;
    const bool cancelled = !progress.update(std::size_t(it), concat("rel. error ", rel));
    // The objective comes from traces: accurate to a small multiple of eps ||X||^2.
    const StoppingRule::Step step{f_prev, fv, clock.seconds(), 1e-11 * x2, true};
    if (o.stop.ends_loop(comm, cancelled, step, status, message)) break;
    f_prev = fv;
  }
  if (comm.max(Wt.allFinite() && H.allFinite() ? 0.0 : 1.0) > 0) {
    status = Status::NumericalIssue;
    message = "non-finite factors";
  }
  f.W = Wt.transpose();
  f.H = std::move(H);
  f.summary.status = status;
  f.summary.message = message;
  f.summary.total_seconds = clock.seconds();
  return f;
}

}  // namespace aptk
