#include "aptk/algorithms/tucker.h"

#include <cmath>
#include <limits>
#include <optional>
#include <numeric>

#include "aptk/algorithms/factorization_io.h"
#include "aptk/algorithms/multilinear.h"
#include "aptk/core/error.h"
#include "short_side_svd.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string_view to_string(TuckerMethod m) noexcept {
  switch (m) {
    case TuckerMethod::Hosvd: return "hosvd";
    case TuckerMethod::StHosvd: return "sthosvd";
    case TuckerMethod::Hooi: return "hooi";
    case TuckerMethod::Nonnegative: return "ntucker";
  }
  return "?";
}

TuckerMethod parse_tucker_method(std::string_view s) {
  for (TuckerMethod m : {TuckerMethod::Hosvd, TuckerMethod::StHosvd, TuckerMethod::Hooi, TuckerMethod::Nonnegative})
    if (to_string(m) == s) return m;
  throw InputError(concat("tensor method '", s, "' is unknown; expected hosvd, sthosvd, hooi or ntucker"));
}

void TuckerOptions::validate(const Shape& shape) const {
  const std::size_t N = shape.size();
  if (N < 2) throw InputError(concat("a Tucker decomposition needs a tensor of order >= 2, got shape ", shape_to_string(shape)));
  if (ranks.empty()) {
    if (!(tolerance > 0 && tolerance < 1))
      throw InputError(concat("TuckerOptions: give ranks or a tolerance in (0, 1); tolerance = ", tolerance));
  } else {
    if (ranks.size() != N)
      throw InputError(concat("ranks ", ranks.size() == 0 ? "" : "", "have ", ranks.size(), " entries but the tensor of shape ",
                              shape_to_string(shape), " has ", N, " modes"));
    for (std::size_t n = 0; n < N; ++n)
      if (ranks[n] < 1 || std::size_t(ranks[n]) > shape[n])
        throw InputError(concat("rank ", ranks[n], " for mode ", n, " is outside 1..", shape[n], " (the mode's size)"));
  }
  if (!mode_order.empty()) {
    std::vector<std::size_t> sorted = mode_order;
    std::sort(sorted.begin(), sorted.end());
    std::vector<std::size_t> expected(N);
    std::iota(expected.begin(), expected.end(), 0);
    if (sorted != expected) throw InputError(concat("TuckerOptions::mode_order must be a permutation of 0..", N - 1));
  }
  stop.validate("TuckerOptions::stop");
  if (mode_svd.method != SvdMethod::Exact) {
    if (ranks.empty())
      throw InputError(concat("TuckerOptions::mode_svd.method = ", to_string(mode_svd.method),
                              " finds only the leading singular vectors: give the ranks (or "
                              "TuckerOptions::mode_svd.method = exact)"));
    // The options themselves; a mode whose rank the truncated SVD cannot take (ST-HOSVD's later
    // steps see fewer columns) takes the Gram matrix.
    SvdOptions m = mode_svd;
    m.rank = 1;
    m.center = false;
    m.validate(1, 1);
  }
}

OptionValues TuckerOptions::describe() const {
  std::string r;
  for (int v : ranks) r += (r.empty() ? "" : ",") + std::to_string(v);
  OptionValues v{{"method", std::string(to_string(method))}, {"ranks", r}, {"target_error", concat(tolerance)},
                 {"threads", std::to_string(threads)}, {"mode_svd", std::string(to_string(mode_svd.method))}};
  if (mode_svd.method != SvdMethod::Exact)
    for (const auto& [name, value] : mode_svd.describe())
      if (name != "rank" && name != "svd_method" && name != "center" && name != "threads") v.push_back({"mode_svd_" + name, value});
  stop.describe(v);
  return v;
}

std::vector<int> ranks_for_tolerance(const std::vector<VectorXd>& sigma, double norm2, double tolerance) {
  const double budget = tolerance * tolerance * norm2 / double(sigma.size());
  std::vector<int> ranks;
  for (const auto& s : sigma) {
    // Smallest r with sum_{i > r} sigma_i^2 <= budget.
    double tail = 0;
    Index r = s.size();
    while (r > 1 && tail + s(r - 1) * s(r - 1) <= budget) {
      tail += s(r - 1) * s(r - 1);
      --r;
    }
    ranks.push_back(int(r));
  }
  return ranks;
}

Shape TuckerModel::shape() const {
  Shape s;
  for (const auto& U : factors) s.push_back(std::size_t(U.rows()));
  return s;
}

std::size_t TuckerModel::storage() const {
  std::size_t n = core.size();
  for (const auto& U : factors) n += std::size_t(U.size());
  return n;
}

Tensor<double> TuckerModel::reconstruct() const {
  return reconstruct_slice(std::vector<long>(factors.size(), -1));
}

Tensor<double> TuckerModel::reconstruct_slice(const std::vector<long>& fixed) const {
  APTK_CHECK_EQ(fixed.size(), factors.size());
  Tensor<double> Y = core;
  Shape kept;
  std::vector<std::string> kept_axes;
  for (std::size_t n = 0; n < factors.size(); ++n) {
    if (fixed[n] >= 0) {
      if (fixed[n] >= factors[n].rows())
        throw InputError(concat("index ", fixed[n], " on mode ", n, " is outside 0..", factors[n].rows() - 1));
      Y = mode_product(Y, factors[n].row(fixed[n]), n);
    } else {
      Y = mode_product(Y, factors[n], n);
      kept.push_back(std::size_t(factors[n].rows()));
      if (axes.size() == factors.size()) kept_axes.push_back(axes[n]);
    }
  }
  if (kept.empty()) kept.push_back(1);
  return std::move(Y).reshaped(kept, kept_axes.size() == kept.size() ? kept_axes : std::vector<std::string>{});
}

double TuckerModel::entry(const std::vector<std::size_t>& index) const {
  std::vector<long> f(index.begin(), index.end());
  return reconstruct_slice(f)[0];
}

namespace {

/// T x_m U_m^T for every m in `modes`, largest reduction first.
template <class S>
Tensor<double> contract(const Tensor<S>& T, const std::vector<MatrixXd>& U, std::vector<std::size_t> modes) {
  std::sort(modes.begin(), modes.end(), [&](std::size_t a, std::size_t b) {
    return double(U[a].rows()) / double(U[a].cols()) > double(U[b].rows()) / double(U[b].cols());
  });
  if (modes.empty()) return T.template cast<double>();
  // The first product reads T directly: no copy of the (large) input.
  Tensor<double> Y = mode_product_transposed(T, U[modes[0]], modes[0]);
  for (std::size_t i = 1; i < modes.size(); ++i) Y = mode_product_transposed(Y, U[modes[i]], modes[i]);
  return Y;
}

std::vector<std::size_t> all_but(std::size_t N, std::size_t skip) {
  std::vector<std::size_t> v;
  for (std::size_t m = 0; m < N; ++m)
    if (m != skip) v.push_back(m);
  return v;
}

/// Whether mode n's leading r vectors are cheaper by the truncated SVD than by the Gram matrix:
/// its thin products (2q + 3 of width w, short_side_svd.h) cost w I_n J multiply-adds each, the
/// Gram matrix I_n^2 J / 2;
/// the truncated SVD is taken where it saves at least half (a small mode, or a rank near the
/// mode's size, takes the Gram matrix: cheaper, and exact).
bool truncated_mode_svd_pays(const SvdOptions& o, int r, std::size_t In, std::size_t J) {
  if (o.method == SvdMethod::Exact || std::size_t(r) > std::min(In, J)) return false;
  if (o.method == SvdMethod::Lanczos) return true;
  const bool randomized = o.method == SvdMethod::Randomized;
  const double products = 2.0 * (randomized ? o.power_iterations : o.krylov_iterations) + 3;
  const double width = r + (randomized ? o.oversampling : o.krylov_oversampling);
  return products * width <= double(In) / 4;
}

/// The leading r left singular vectors U of T's mode-n unfolding and its singular values: all
/// I_n of them from the Gram matrix (mode_svd Exact), or the leading r by a truncated SVD of the
/// unfolding (the randomized HOSVD; randomized and block Krylov on the unfolding's short side).
/// Returns whether the truncated SVD ran (false: the Gram matrix's eigenvectors).
template <class S>
bool mode_singular_vectors(const Tensor<S>& T, std::size_t n, int r, const TuckerOptions& o,
                           std::optional<double> norm2, MatrixXd& U, VectorXd& s) {
  if (!truncated_mode_svd_pays(o.mode_svd, r, T.dim(n), T.size() / std::max<std::size_t>(1, T.dim(n)))) {
    leading_singular_vectors(unfolding_gram(T, n), r, U, s);
    return false;
  }
  SvdOptions so = o.mode_svd;
  so.rank = r;
  so.seed = o.mode_svd.seed + n;
  const UnfoldingOperator<S> unfolding(T, n, norm2);
  if (so.method == SvdMethod::Lanczos) {
    so.center = false;
    so.threads = 0;  // the caller's ThreadScope holds
    so.progress = nullptr;
    const Factorization f = truncated_svd(unfolding, so);
    s = f.singular_values;
    U = f.W * s.cwiseMax(std::numeric_limits<double>::min()).cwiseInverse().asDiagonal();  // W = U S
  } else {  // randomized and block Krylov on the unfolding's short side: no J-long block
    detail::GramProducts p;
    p.dim = unfolding.rows();
    p.cap = std::min(unfolding.rows(), unfolding.cols());
    p.gram = [&](const MatrixXd& X) { return unfolding.gram_times(X, so.float_sketches); };
    p.projected_gram = [&](const MatrixXd& K) { return unfolding.projected_gram(K); };
    detail::ShortSideResult e = detail::short_side_svd(p, r, so);
    U = std::move(e.V);
    s = std::move(e.sigma);
  }
  largest_entry_positive(U);  // the Gram path's signs
  return true;
}

/// "; exact Gram matrices for modes 2, 3 (cheaper than the truncated SVD)" where a truncated
/// mode SVD was asked for and some modes did not take it.
std::string gram_modes_note(const TuckerOptions& o, const std::vector<std::size_t>& gram_modes) {
  if (o.mode_svd.method == SvdMethod::Exact || gram_modes.empty()) return "";
  std::string list;
  for (std::size_t n : gram_modes) list += (list.empty() ? "" : ", ") + std::to_string(n);
  return concat("; exact Gram matrices for mode", gram_modes.size() > 1 ? "s " : " ", list,
                " (cheaper than the truncated SVD's passes)");
}

/// Where this process's slab lies along the split mode (the whole mode on one process).
struct Slab {
  std::size_t mode = 0;
  RowLayout layout;
};

template <class S>
double orthonormal_error(const Tensor<S>& T, double norm2, const TuckerModel& model, const Slab& slab,
                         const Communicator& comm) {
  double e2 = std::max(0.0, norm2 - squared_norm(model.core));
  if (comm.agree(e2 < 1e-12 * norm2 && T.size() <= (std::size_t(1) << 27))) {
    TuckerModel mine = model;  // this slab's part of the approximation
    mine.factors[slab.mode] = model.factors[slab.mode].middleRows(Index(slab.layout.first), Index(slab.layout.count));
    const Tensor<double> R = mine.reconstruct();
    e2 = 0;
    for (std::size_t i = 0; i < T.size(); ++i) e2 += (T[i] - R[i]) * (T[i] - R[i]);
    e2 = comm.sum(e2);
  }
  return norm2 > 0 ? std::sqrt(e2 / norm2) : 0.0;
}

struct Sthosvd {
  TuckerModel model;
  std::vector<VectorXd> sigma;
  std::vector<std::size_t> gram_modes;  // modes whose vectors came from the Gram matrix
  bool cancelled = false;  // by the progress callback, after a step: the model is incomplete
};

/// Y x_n U^T for U's rows of this slab, summed over the slabs (the split mode's contraction).
template <class S>
Tensor<double> contract_split_mode(const Tensor<S>& Y, const MatrixXd& U, const Slab& slab,
                                   const Communicator& comm) {
  Tensor<double> core =
      mode_product_transposed(Y, U.middleRows(Index(slab.layout.first), Index(slab.layout.count)), slab.mode);
  comm.sum(core.data(), core.size());
  return core;
}

template <class S>
Sthosvd st_hosvd(const Tensor<S>& T, const TuckerOptions& o, double norm2, ProgressReporter& progress,
                 const Slab& slab, const Communicator& comm) {
  const std::size_t N = T.order();
  std::vector<std::size_t> order = o.mode_order;
  if (order.empty()) {
    order.resize(N);
    std::iota(order.begin(), order.end(), 0);
  }
  Sthosvd r;
  r.model.factors.resize(N);
  r.sigma.resize(N);
  r.model.axes = T.axes();
  const double budget = o.tolerance * o.tolerance * norm2 / double(N);
  // The first step reads T itself (float32 as stored): a copy of a large tensor costs more than
  // the step (fresh pages are expensive to fault in).
  Tensor<double> Y;
  std::size_t step = 0;
  auto truncate = [&](const auto& cur, std::size_t n) {  // cur: T for the first mode, then Y
    MatrixXd U;
    VectorXd s;
    // With the rank given only its leading vectors are needed (all eigenvalues are kept).
    const int wanted = o.ranks.empty() ? int(n == slab.mode ? slab.layout.total : cur.dim(n)) : o.ranks[n];
    const bool split = comm.size() > 1 && n == slab.mode;  // the last step, by distributed_mode()
    if (split) {  // the other modes are truncated by now: gather the slabs' unfoldings
      const MatrixXd whole = gather_all_rows(comm, MatrixXd(cur.unfold(n).template cast<double>()));
      leading_singular_vectors(whole * whole.transpose(), wanted, U, s);
    } else if (comm.size() > 1) {
      MatrixXd G = unfolding_gram(cur, n);
      comm.sum(G);
      leading_singular_vectors(G, wanted, U, s);
    } else {
      if (!mode_singular_vectors(cur, n, wanted, o, step == 0 ? std::optional<double>(norm2) : std::nullopt, U, s))
        r.gram_modes.push_back(n);
    }
    r.sigma[n] = s;
    int rank = o.ranks.empty() ? int(s.size()) : o.ranks[n];
    if (o.ranks.empty()) {  // this step's own share of the error budget
      double tail = 0;
      Index k = s.size();
      while (k > 1 && tail + s(k - 1) * s(k - 1) <= budget) {
        tail += s(k - 1) * s(k - 1);
        --k;
      }
      rank = int(k);
    }
    r.model.factors[n] = U.leftCols(rank);
    if (split)
      Y = contract_split_mode(cur, r.model.factors[n], slab, comm);
    else
      Y = mode_product_transposed(cur, r.model.factors[n], n);
    return rank;
  };
  for (std::size_t n : order) {
    const int rank = step == 0 ? truncate(T, n) : truncate(Y, n);
    // Rank 0's callback decides for every process.
    if (!comm.agree(progress.update(++step, concat("mode ", n, " rank ", rank)))) {
      r.cancelled = true;
      return r;
    }
  }
  r.model.core = std::move(Y);
  return r;
}

}  // namespace

std::size_t distributed_mode(const TuckerOptions& o, std::size_t order) {
  return o.mode_order.empty() ? order - 1 : o.mode_order.back();
}

namespace {

template <class S>
TuckerResult tucker_of(const Tensor<S>& T, const TuckerOptions& o, const Communicator& comm) {
  Slab slab;
  collectively(comm, [&] {
    if (T.order() < 2) o.validate(T.shape());  // the order-1 message
    slab.mode = distributed_mode(o, T.order());
    if (slab.mode >= T.order()) o.validate(T.shape());  // the mode-order message
  });
  slab.layout = row_layout(comm, T.dim(slab.mode));
  require_rows_on_every_process(comm, slab.layout, concat("Tucker: mode ", slab.mode, ", split across processes,"),
                                "put a larger mode last in TuckerOptions::mode_order");
  collectively(comm, [&] {
    Shape whole = T.shape();
    whole[slab.mode] = slab.layout.total;
    o.validate(whole);
    if (comm.size() > 1 && o.method != TuckerMethod::StHosvd && o.method != TuckerMethod::Hooi)
      throw InputError(concat("tensor method ", to_string(o.method),
                              " runs on one process; distributed Tucker is sthosvd or hooi"));
    if (comm.size() > 1 && o.mode_svd.method != SvdMethod::Exact)
      throw InputError(concat("TuckerOptions::mode_svd.method = ", to_string(o.mode_svd.method),
                              " runs on one process; distributed Tucker takes exact"));
    T.require_finite(comm.size() > 1 ? "Tucker input (this process's slab)" : "Tucker input");
  });
  ThreadScope threads(o.threads);
  Stopwatch clock;
  const std::size_t N = T.order();
  const double norm2 = comm.sum(squared_norm(T));
  ProgressReporter progress(o.progress, "tucker-" + std::string(to_string(o.method)), N);
  TuckerResult r;
  r.summary.method = "tucker-" + std::string(to_string(o.method));
  r.summary.status = Status::Success;

  auto cancelled = [&] {
    r.summary.status = Status::Cancelled;
    r.summary.message = "cancelled by the progress callback";
    r.summary.total_seconds = clock.seconds();
    r.summary.options = o.describe();
    return r;
  };
  std::vector<std::size_t> gram_modes;
  if (o.method == TuckerMethod::Hosvd) {
    r.model.factors.resize(N);
    r.model.axes = T.axes();
    std::vector<MatrixXd> full(N);
    r.singular_values.resize(N);
    // Exact: all vectors, for ranks chosen from the tolerance; a truncated SVD: the ranks'.
    const bool truncated = o.mode_svd.method != SvdMethod::Exact;
    for (std::size_t n = 0; n < N; ++n) {
      if (!mode_singular_vectors(T, n, truncated ? o.ranks[n] : int(T.dim(n)), o, norm2, full[n], r.singular_values[n]))
        gram_modes.push_back(n);
      if (!progress.update(n + 1, concat("mode ", n))) return cancelled();
    }
    const std::vector<int> ranks = o.ranks.empty() ? ranks_for_tolerance(r.singular_values, norm2, o.tolerance) : o.ranks;
    for (std::size_t n = 0; n < N; ++n) r.model.factors[n] = full[n].leftCols(ranks[n]);
    std::vector<std::size_t> modes(N);
    std::iota(modes.begin(), modes.end(), 0);
    r.model.core = contract(T, r.model.factors, modes);
  } else {
    Sthosvd start = st_hosvd(T, o, norm2, progress, slab, comm);
    if (start.cancelled) return cancelled();
    r.model = std::move(start.model);
    r.singular_values = std::move(start.sigma);
    gram_modes = std::move(start.gram_modes);
  }
  r.relative_error = orthonormal_error(T, norm2, r.model, slab, comm);
  r.history.push_back({0, r.relative_error * r.relative_error * norm2, r.relative_error, clock.seconds()});
  r.summary.init_seconds = clock.seconds();

  if (o.method == TuckerMethod::Hooi) {
    ProgressReporter sweeps(o.progress, "hooi sweeps", std::size_t(o.stop.max_iterations));
    r.summary.status = Status::NoConvergence;
    r.summary.message = concat("reached max_iterations = ", o.stop.max_iterations);
    const bool split = comm.size() > 1;
    const Index first = Index(slab.layout.first), count = Index(slab.layout.count);
    for (int it = 1; it <= o.stop.max_iterations; ++it) {
      Tensor<double> Y;
      for (std::size_t n = 0; n < N; ++n) {
        // Distributed, the split mode's factor contracts this slab with its own rows;
        // the products summed over the slabs are the whole tensor's.
        std::vector<MatrixXd> mine;
        if (split) {
          mine = r.model.factors;
          mine[slab.mode] = r.model.factors[slab.mode].middleRows(first, count);
        }
        Y = contract(T, split ? mine : r.model.factors, all_but(N, n));
        MatrixXd G;
        if (split && n == slab.mode) {  // Y is this slab of T x_{m != d} U_m^T
          const MatrixXd whole = gather_all_rows(comm, Y.unfold(n));
          G = whole * whole.transpose();
        } else {
          if (split) comm.sum(Y.data(), Y.size());
          G = unfolding_gram(Y, n);
        }
        MatrixXd U;
        VectorXd s;
        leading_singular_vectors(G, int(r.model.factors[n].cols()), U, s);
        r.model.factors[n] = U;
      }
      r.model.core = split && slab.mode == N - 1 ? contract_split_mode(Y, r.model.factors[N - 1], slab, comm)
                                                  : mode_product_transposed(Y, r.model.factors[N - 1], N - 1);
      const double prev = r.history.back().objective;
      r.relative_error = orthonormal_error(T, norm2, r.model, slab, comm);
      const double f = r.relative_error * r.relative_error * norm2;
      r.history.push_back({it, f, r.relative_error, clock.seconds()});
      r.summary.iterations = it;
      // Rank 0's progress callback decides for every process.
      if (!comm.agree(sweeps.update(std::size_t(it), concat("rel. error ", r.relative_error)))) {
        r.summary.status = Status::Cancelled;
        r.summary.message = "cancelled";
        break;
      }
      if (prev <= 0 || (prev - f) / prev < o.stop.tolerance) {
        r.summary.status = Status::Success;
        r.summary.message = concat("relative improvement ", prev > 0 ? (prev - f) / prev : 0.0, " < tolerance ",
                                   o.stop.tolerance);
        break;
      }
    }
  } else if (o.method == TuckerMethod::Nonnegative) {
    for (std::size_t i = 0; i < T.size(); ++i)
      if (T[i] < 0) {
        std::string where;
        for (std::size_t k : unravel_index(i, T.shape())) where += (where.empty() ? "" : ", ") + std::to_string(k);
        throw InputError(concat("non-negative Tucker input: entry (", where, ") is ", T[i], ", expected >= 0"));
      }
    for (auto& U : r.model.factors) U = U.cwiseAbs();
    for (auto& v : r.model.core.storage()) v = std::fabs(v);
    constexpr double kEps = 1e-16;
    auto error2 = [&] {
      std::vector<std::size_t> modes(N);
      std::iota(modes.begin(), modes.end(), 0);
      const Tensor<double> P = contract(T, r.model.factors, modes);  // <T, T_hat> = <P, G>
      std::vector<MatrixXd> grams(N);
      for (std::size_t m = 0; m < N; ++m) grams[m] = r.model.factors[m].transpose() * r.model.factors[m];
      Tensor<double> Q = r.model.core;
      for (std::size_t m = 0; m < N; ++m) Q = mode_product(Q, grams[m], m);
      double cross = 0, quad = 0;
      for (std::size_t i = 0; i < Q.size(); ++i) {
        cross += P[i] * r.model.core[i];
        quad += Q[i] * r.model.core[i];
      }
      return std::max(0.0, norm2 - 2 * cross + quad);
    };
    double f_prev = error2();
    r.history.back() = {0, f_prev, std::sqrt(f_prev / norm2), clock.seconds()};
    r.summary.status = Status::NoConvergence;
    r.summary.message = concat("reached max_iterations = ", o.stop.max_iterations);
    ProgressReporter sweeps(o.progress, "ntucker sweeps", std::size_t(o.stop.max_iterations));
    for (int it = 1; it <= o.stop.max_iterations; ++it) {
      for (std::size_t n = 0; n < N; ++n) {
        std::vector<MatrixXd> grams(N);
        for (std::size_t m = 0; m < N; ++m) grams[m] = r.model.factors[m].transpose() * r.model.factors[m];
        const MatrixXd Gn = r.model.core.unfold(n);  // R_n x prod R_m
        const MatrixXd num = contract(T, r.model.factors, all_but(N, n)).unfold(n) * Gn.transpose();
        Tensor<double> Q = r.model.core;
        for (std::size_t m : all_but(N, n)) Q = mode_product(Q, grams[m], m);
        const MatrixXd den = r.model.factors[n] * (Q.unfold(n) * Gn.transpose());
        r.model.factors[n].array() *= num.array() / (den.array() + kEps);
      }
      std::vector<std::size_t> modes(N);
      std::iota(modes.begin(), modes.end(), 0);
      const Tensor<double> num = contract(T, r.model.factors, modes);
      Tensor<double> den = r.model.core;
      for (std::size_t m = 0; m < N; ++m)
        den = mode_product(den, MatrixXd(r.model.factors[m].transpose() * r.model.factors[m]), m);
      for (std::size_t i = 0; i < den.size(); ++i) r.model.core[i] *= num[i] / (den[i] + kEps);
      const double f = error2();
      r.relative_error = std::sqrt(f / norm2);
      r.history.push_back({it, f, r.relative_error, clock.seconds()});
      r.summary.iterations = it;
      if (!sweeps.update(std::size_t(it), concat("rel. error ", r.relative_error))) {
        r.summary.status = Status::Cancelled;
        break;
      }
      if (f_prev <= 0 || (f_prev - f) / f_prev < o.stop.tolerance) {
        r.summary.status = Status::Success;
        r.summary.message = concat("relative improvement below ", o.stop.tolerance);
        break;
      }
      f_prev = f;
    }
  } else {
    r.summary.message = concat("relative error ", r.relative_error);
  }
  r.summary.message += gram_modes_note(o, gram_modes);
  r.summary.total_seconds = clock.seconds();
  r.summary.threads_requested = o.threads;
  r.summary.threads_used = ThreadScope::current();
  r.summary.options = o.describe();
  return r;
}

}  // namespace

TuckerResult tucker(const Tensor<double>& T, const TuckerOptions& o) { return tucker_of(T, o, serial_communicator()); }
TuckerResult tucker(const Tensor<float>& T, const TuckerOptions& o) { return tucker_of(T, o, serial_communicator()); }
TuckerResult tucker(const Tensor<double>& T, const TuckerOptions& o, const Communicator& comm) {
  return tucker_of(T, o, comm);
}
TuckerResult tucker(const Tensor<float>& T, const TuckerOptions& o, const Communicator& comm) {
  return tucker_of(T, o, comm);
}

void write_tucker(h5::File& file, const TuckerResult& r) {
  const TuckerModel& m = r.model;
  Tensor<double> core = m.core;
  // The core's axes are the modes' names whether the model was computed in or out of core.
  if (m.axes.size() == m.factors.size()) core = Tensor<double>(core.shape(), std::vector<double>(core.data(), core.data() + core.size()), m.axes);
  file.write("/core", core);
  for (std::size_t n = 0; n < m.factors.size(); ++n) {
    const std::string ds = "/factors/" + std::to_string(n);
    file.write_matrix(ds, m.factors[n]);
    if (m.axes.size() == m.factors.size()) file.set_attribute(ds, "axis", m.axes[n]);
    if (n < r.singular_values.size()) file.write_vector("/singular_values/" + std::to_string(n), r.singular_values[n]);
  }
  if (m.axes.size() == m.factors.size()) file.set_attribute("/", "axes", join_axes(m.axes));
  std::vector<std::int64_t> shape, ranks;
  for (auto v : m.shape()) shape.push_back(std::int64_t(v));
  for (auto v : m.ranks()) ranks.push_back(std::int64_t(v));
  file.set_attribute("/", "shape", shape);
  file.set_attribute("/", "ranks", ranks);
  write_summary(file, "/", r.summary);
  file.set_attribute("/", "relative_error", r.relative_error);
  file.set_attribute("/", "storage", std::int64_t(m.storage()));
  file.set_attribute("/", "compression_ratio", double(shape_product(m.shape())) / double(m.storage()));
  write_history(file, "/history", r.history);
}

TuckerModel read_tucker(const h5::File& file) {
  TuckerModel m;
  if (!file.is_dataset("/core"))
    throw InputError(concat("file '", file.path(), "' is not a Tucker model: it has no /core"));
  m.core = file.read<double>("/core");
  for (std::size_t n = 0; n < m.core.order(); ++n) {
    const std::string ds = "/factors/" + std::to_string(n);
    m.factors.push_back(file.read_matrix(ds));
    if (m.factors.back().cols() != Index(m.core.dim(n)))
      throw InputError(concat(file.where(ds), ": has ", m.factors.back().cols(), " columns but the core's mode ", n,
                              " has ", m.core.dim(n)));
  }
  if (auto a = file.string_attribute("/", "axes")) m.axes = split_axes(*a);
  if (m.axes.size() != m.factors.size()) m.axes.clear();
  return m;
}

TuckerResult read_tucker_result(const h5::File& file) {
  TuckerResult r;
  r.model = read_tucker(file);
  for (std::size_t n = 0; n < r.model.order(); ++n) {
    const std::string ds = "/singular_values/" + std::to_string(n);
    r.singular_values.push_back(file.exists(ds) ? file.read_vector(ds) : Eigen::VectorXd());
  }
  r.relative_error = file.number_attribute("/", "relative_error").value_or(0);
  r.history = read_history(file, "/history");
  r.summary = read_summary(file, "/");
  return r;
}

}  // namespace aptk
