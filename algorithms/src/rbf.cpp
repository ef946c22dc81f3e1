#include <atomic>
#include "aptk/algorithms/rbf.h"

#include <flann/flann.hpp>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

#include "aptk/core/parallel.h"
#include "aptk/algorithms/factorization.h"

namespace aptk {

using detail::concat;
using Eigen::ArrayXXd;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::RowVectorXd;
using Eigen::VectorXd;

namespace {

/// Squared distances between points must be finite: coordinates (times the axis scale)
/// beyond 1e150 would make them infinite, and the neighbour search meaningless.
void require_measurable(const MatrixXd& points, const char* what) {
  constexpr double kLimit = 1e150;
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    if (!(points.row(i).cwiseAbs().maxCoeff() <= kLimit))
      throw InputError(concat("RBF: ", what, " ", i, " has a coordinate of ", points.row(i).cwiseAbs().maxCoeff(),
                              " (times RbfOptions::axis_scale); coordinates must stay within +-1e150"));
}


struct KernelName {
  RbfKernel kernel;
  std::string_view name;
};
constexpr KernelName kKernels[] = {
    {RbfKernel::Linear, "linear"},
    {RbfKernel::ThinPlateSpline, "thin_plate_spline"},
    {RbfKernel::Cubic, "cubic"},
    {RbfKernel::Quintic, "quintic"},
    {RbfKernel::Multiquadric, "multiquadric"},
    {RbfKernel::InverseMultiquadric, "inverse_multiquadric"},
    {RbfKernel::InverseQuadratic, "inverse_quadratic"},
    {RbfKernel::Gaussian, "gaussian"},
    {RbfKernel::Wendland, "wendland"},
};

/// phi of epsilon-scaled squared distances, in place (vectorized by Eigen).
void apply_kernel(RbfKernel k, Index dim, ArrayXXd& r2) {
  switch (k) {
    case RbfKernel::Linear:
      r2 = -r2.sqrt();
      return;
    case RbfKernel::ThinPlateSpline: {  // r^2 log r = 1/2 r^2 log r^2, and 0 * log(1e-300) = 0 at r = 0
      const ArrayXXd logs = r2.max(1e-300).log();  // vectorized (a select() would not be)
      r2 *= 0.5 * logs;
      return;
    }
    case RbfKernel::Cubic:
      r2 = r2 * r2.sqrt();
      return;
    case RbfKernel::Quintic:
      r2 = -(r2 * r2) * r2.sqrt();
      return;
    case RbfKernel::Multiquadric:
      r2 = -(1 + r2).sqrt();
      return;
    case RbfKernel::InverseMultiquadric:
      r2 = (1 + r2).rsqrt();
      return;
    case RbfKernel::InverseQuadratic:
      r2 = (1 + r2).inverse();
      return;
    case RbfKernel::Gaussian:
      r2 = (-r2).exp();
      return;
    case RbfKernel::Wendland: {
      const int l = int(dim / 2 + 2);
      const ArrayXXd r = r2.sqrt(), t = (1 - r).max(0.0);
      ArrayXXd tp = t;
      for (int i = 0; i < l; ++i) tp *= t;  // t^(l+1)
      r2 = tp * ((l + 1) * r + 1);
      return;
    }
  }
}

/// Squared distances between the rows of A (n x d) and B (m x d), n x m, computed
/// coordinate by coordinate so that coincident points give exactly 0.
ArrayXXd squared_distances(const MatrixXd& A, const MatrixXd& B) {
  ArrayXXd D = ArrayXXd::Zero(A.rows(), B.rows());
  for (Index k = 0; k < A.cols(); ++k)
    for (Index j = 0; j < B.rows(); ++j) D.col(j) += (A.col(k).array() - B(j, k)).square();
  return D;
}

MatrixXd kernel_matrix(const RbfOptions& o, const MatrixXd& A, const MatrixXd& B) {
  ArrayXXd D = squared_distances(A, B) * (o.epsilon * o.epsilon);
  apply_kernel(o.kernel, A.cols(), D);
  return D.matrix();
}

/// Exponents of the monomials of degree <= degree in dim variables, graded.
std::vector<std::vector<int>> monomials(Index dim, int degree) {
  std::vector<std::vector<int>> out;
  std::vector<int> e(static_cast<std::size_t>(dim), 0);
  for (int total = 0; total <= degree; ++total) {
    // All exponent vectors summing to `total`, by recursion over the coordinates.
    auto rec = [&](auto&& self, Index axis, int left) -> void {
      if (axis == dim - 1) {
        e[std::size_t(axis)] = left;
        out.push_back(e);
        return;
      }
      for (int v = left; v >= 0; --v) {
        e[std::size_t(axis)] = v;
        self(self, axis + 1, left - v);
      }
    };
    if (dim > 0) rec(rec, 0, total);
  }
  return out;
}

/// The tail's design matrix at points X (n x d) mapped by (x - shift) / scale.
MatrixXd tail_matrix(const MatrixXd& X, const std::vector<std::vector<int>>& exps, const RowVectorXd& shift,
                     const RowVectorXd& scale) {
  MatrixXd P(X.rows(), Index(exps.size()));
  const MatrixXd Y = (X.rowwise() - shift).array().rowwise() / scale.array();
  for (std::size_t l = 0; l < exps.size(); ++l) {
    VectorXd c = VectorXd::Ones(X.rows());
    for (Index k = 0; k < X.cols(); ++k)
      for (int p = 0; p < exps[l][std::size_t(k)]; ++p) c.array() *= Y.col(k).array();
    P.col(Index(l)) = c;
  }
  return P;
}

/// Centre (x - shift) / scale in [-1, 1] over the points, as scipy does (scale 1 on flat axes).
void tail_map(const MatrixXd& Y, RowVectorXd& shift, RowVectorXd& scale) {
  const RowVectorXd lo = Y.colwise().minCoeff(), hi = Y.colwise().maxCoeff();
  shift = 0.5 * (lo + hi);
  scale = 0.5 * (hi - lo);
  for (Index k = 0; k < scale.size(); ++k)
    if (!(scale(k) > 0)) scale(k) = 1;
}

/// Solves [Phi + s I, P; P^T, 0] [lambda; c] = [f; 0]; false when singular.
bool solve_system(const RbfOptions& o, const MatrixXd& Y, const MatrixXd& F, const MatrixXd& P, MatrixXd& coef,
                  double* rcond) {
  const Index n = Y.rows(), p = P.cols();
  MatrixXd A = MatrixXd::Zero(n + p, n + p);
  A.topLeftCorner(n, n) = kernel_matrix(o, Y, Y);
  A.topLeftCorner(n, n).diagonal().array() += o.smoothing;
  A.topRightCorner(n, p) = P;
  A.bottomLeftCorner(p, n) = P.transpose();
  MatrixXd rhs = MatrixXd::Zero(n + p, F.cols());
  rhs.topRows(n) = F;
  const Eigen::PartialPivLU<MatrixXd> lu(A);
  // The global solve estimates the condition number (a few extra triangular solves);
  // the many small local ones use the pivots' spread, which is free.
  double rc;
  if (rcond) {
    rc = lu.rcond();
    *rcond = rc;
  } else {
    const auto pivots = lu.matrixLU().diagonal().cwiseAbs();
    rc = pivots.maxCoeff() > 0 ? pivots.minCoeff() / pivots.maxCoeff() : 0.0;
  }
  // Kernel matrices are often this badly conditioned and still interpolate well (a wide
  // Gaussian): refuse only what is singular to working precision, as LAPACK's dgesv would.
  if (!(rc > 1e-2 * std::numeric_limits<double>::epsilon())) return false;
  coef = lu.solve(rhs);
  return coef.allFinite();
}

/// Query order along a Morton (Z-order) curve over the points' bounding box: nearby
/// queries walk the same branches of the kd-tree, about 1.4x faster than random order.
std::vector<Index> morton_order(const MatrixXd& X) {
  const Index n = X.rows(), d = X.cols();
  const int bits = int(std::min<Index>(63 / std::max<Index>(d, 1), 16));
  const RowVectorXd lo = X.colwise().minCoeff(), span = (X.colwise().maxCoeff() - lo).cwiseMax(1e-300);
  const double cells = double((1u << bits) - 1);
  std::vector<std::pair<std::uint64_t, Index>> key(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) {
    std::uint64_t code = 0;
    for (int b = bits - 1; b >= 0; --b)
      for (Index a = 0; a < d; ++a) {
        const auto q = std::uint64_t((X(i, a) - lo(a)) / span(a) * cells);
        code = (code << 1) | ((q >> b) & 1u);
      }
    key[std::size_t(i)] = {code, i};
  }
  std::sort(key.begin(), key.end());
  std::vector<Index> order(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) order[std::size_t(i)] = key[std::size_t(i)].second;
  return order;
}

}  // namespace

struct RbfInterpolator::KdTree {
  MatrixXd rows;  // row-major copy for FLANN (d x N column-major = N rows of d)
  std::unique_ptr<flann::Index<flann::L2<double>>> tree;
};

std::string_view to_string(RbfKernel k) noexcept {
  for (const auto& e : kKernels)
    if (e.kernel == k) return e.name;
  return "?";
}

RbfKernel parse_rbf_kernel(std::string_view name) {
  if (name == "tps") return RbfKernel::ThinPlateSpline;
  for (const auto& e : kKernels)
    if (e.name == name) return e.kernel;
  std::string all;
  for (const auto& e : kKernels) all += (all.empty() ? "" : ", ") + std::string(e.name);
  throw InputError(concat("RBF kernel '", name, "' is unknown; expected one of ", all));
}

int rbf_minimum_degree(RbfKernel k) noexcept {
  switch (k) {
    case RbfKernel::Linear:
    case RbfKernel::Multiquadric:
      return 0;
    case RbfKernel::ThinPlateSpline:
    case RbfKernel::Cubic:
      return 1;
    case RbfKernel::Quintic:
      return 2;
    default:
      return -1;
  }
}

int RbfOptions::tail_degree() const noexcept { return degree == -2 ? std::max(rbf_minimum_degree(kernel), 0) : degree; }

Eigen::Index rbf_tail_terms(Eigen::Index dim, int degree) {
  if (degree < 0) return 0;
  // C(dim + degree, degree)
  double t = 1;
  for (int i = 1; i <= degree; ++i) t = t * double(dim + i) / double(i);
  return Eigen::Index(std::llround(t));
}

void RbfOptions::validate(Eigen::Index dim) const {
  if (!(epsilon > 0) || !std::isfinite(epsilon))
    throw InputError(concat("RbfOptions::epsilon = ", epsilon, ": must be a finite number > 0"));
  if (degree < -2) throw InputError(concat("RbfOptions::degree = ", degree, ": must be >= -1 (or -2 for the default)"));
  if (tail_degree() < rbf_minimum_degree(kernel))
    throw InputError(concat("RbfOptions::degree = ", degree, ": the ", to_string(kernel), " kernel needs degree >= ",
                            rbf_minimum_degree(kernel), " to be well posed"));
  if (!(smoothing >= 0) || !std::isfinite(smoothing))
    throw InputError(concat("RbfOptions::smoothing = ", smoothing, ": must be a finite number >= 0"));
  if (neighbors < 0) throw InputError(concat("RbfOptions::neighbors = ", neighbors, ": must be >= 0 (0 = global)"));
  if (std::isnan(range_margin)) throw InputError("RbfOptions::range_margin is NaN: give a fraction >= 0, or < 0 for none");
  if (axis_scale.size() != 0) {
    if (axis_scale.size() != dim)
      throw InputError(concat("RbfOptions::axis_scale has ", axis_scale.size(), " entries for ", dim, "-dimensional points"));
    for (Eigen::Index k = 0; k < dim; ++k)
      if (!(axis_scale(k) > 0) || !std::isfinite(axis_scale(k)))
        throw InputError(concat("RbfOptions::axis_scale[", k, "] = ", axis_scale(k), ": must be a finite number > 0"));
  }
  if (threads < 0) throw InputError(concat("RbfOptions::threads = ", threads, ": must be >= 0"));
}

OptionValues RbfOptions::describe() const {
  std::string scale;
  for (Eigen::Index k = 0; k < axis_scale.size(); ++k) scale += (k ? "," : "") + concat(axis_scale(k));
  return {{"kernel", std::string(to_string(kernel))}, {"epsilon", concat(epsilon)}, {"degree", std::to_string(degree)},
          {"smoothing", concat(smoothing)}, {"neighbors", std::to_string(neighbors)}, {"range_margin", concat(range_margin)},
          {"axis_scale", scale.empty() ? "1" : scale}, {"threads", std::to_string(threads)}};
}

RbfInterpolator::RbfInterpolator(const MatrixXd& centers, const MatrixXd& values, RbfOptions o)
    : centers_(centers), values_(values), options_(std::move(o)) {
  const RbfOptions& opt = options_;
  const Eigen::Index n = centers.rows(), d = centers.cols();
  if (n == 0 || d == 0) throw InputError(concat("RBF: ", n, " centres of dimension ", d, "; need at least one point"));
  if (values.rows() != n)
    throw InputError(concat("RBF: ", n, " centres but ", values.rows(), " value rows; expected one row per centre"));
  opt.validate(d);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!centers.row(i).allFinite()) throw InputError(concat("RBF: centre ", i, " has a non-finite coordinate"));
    if (!values.row(i).allFinite()) throw InputError(concat("RBF: the value at centre ", i, " is not finite"));
  }
  const int deg = opt.tail_degree();
  exponents_ = monomials(d, deg);
  const Eigen::Index p = Eigen::Index(exponents_.size());
  const Eigen::Index used = opt.neighbors > 0 ? std::min<Eigen::Index>(opt.neighbors, n) : n;
  if (used < p)
    throw InputError(concat("RBF: a degree-", deg, " tail in ", d, " dimensions has ", p, " terms, but ",
                            opt.neighbors > 0 ? "each local system has " : "there are only ", used,
                            opt.neighbors > 0 ? " neighbours" : " centres", "; use more points or a lower RbfOptions::degree"));
  scaled_ = opt.axis_scale.size() ? MatrixXd(centers * opt.axis_scale.asDiagonal()) : centers;
  require_measurable(scaled_, "centre");

  // Duplicate sites make the interpolation conditions contradictory (or the system singular).
  auto index = std::make_shared<KdTree>();
  index->rows = scaled_.transpose();
  flann::Matrix<double> data(index->rows.data(), std::size_t(n), std::size_t(d));
  index->tree = std::make_unique<flann::Index<flann::L2<double>>>(data, flann::KDTreeSingleIndexParams(32));
  index->tree->buildIndex();
  if (n > 1 && opt.smoothing == 0) {
    std::vector<int> idx(static_cast<std::size_t>(2 * n));
    std::vector<double> dist(static_cast<std::size_t>(2 * n));
    flann::Matrix<int> mi(idx.data(), std::size_t(n), 2);
    flann::Matrix<double> md(dist.data(), std::size_t(n), 2);
    flann::SearchParams sp;
    sp.cores = 0;
    index->tree->knnSearch(data, mi, md, 2, sp);
    for (Eigen::Index i = 0; i < n; ++i)
      for (int c = 0; c < 2; ++c) {
        const int j = idx[std::size_t(2 * i + c)];
        if (j != int(i) && dist[std::size_t(2 * i + c)] == 0)
          throw InputError(concat("RBF: centres ", std::min<Eigen::Index>(i, j), " and ", std::max<Eigen::Index>(i, j),
                                  " coincide; remove duplicates or set smoothing > 0"));
      }
  }
  index_ = index;
  summary_.method = opt.neighbors > 0 ? "rbf-local" : "rbf-global";
  summary_.options = opt.describe();
  summary_.set_used("degree", std::to_string(deg));
  summary_.message = concat(n, " centres in ", d, "D, ", values.cols(), " channel(s), degree-", deg, " tail");
  if (opt.neighbors > 0) return;  // local systems are solved per query

  tail_map(scaled_, shift_, scale_);
  const MatrixXd P = tail_matrix(scaled_, exponents_, shift_, scale_);
  ThreadScope threads(opt.threads);
  double rcond = 0;
  const bool solved = solve_system(opt, scaled_, values, P, coefficients_, &rcond);
  rcond_ = rcond;
  summary_.iterations = 1;
  if (!solved) {
    summary_.status = Status::NumericalIssue;
    summary_.message = concat("the ", n + p, " x ", n + p, " ", to_string(opt.kernel),
                              " system is singular or ill-posed (reciprocal condition ", rcond,
                              "); raise RbfOptions::smoothing (e.g. to 1e-8) or change RbfOptions::epsilon");
    coefficients_.setConstant(n + p, values.cols(), std::numeric_limits<double>::quiet_NaN());
  }
}

MatrixXd RbfInterpolator::evaluate(const MatrixXd& queries, Summary* summary) const {
  const RbfOptions& o = options_;
  const Eigen::Index d = dim(), q = queries.rows(), c = channels();
  if (queries.cols() != d)
    throw InputError(concat("RBF: queries have ", queries.cols(), " coordinates, the interpolator ", d));
  for (Eigen::Index i = 0; i < q; ++i)
    if (!queries.row(i).allFinite()) throw InputError(concat("RBF: query ", i, " has a non-finite coordinate"));
  const MatrixXd X = o.axis_scale.size() ? MatrixXd(queries * o.axis_scale.asDiagonal()) : queries;
  require_measurable(X, "query");
  MatrixXd out(q, c);
  ThreadScope threads(o.threads);
  constexpr Eigen::Index kBlock = 512;
  const Eigen::Index blocks = (q + kBlock - 1) / kBlock, n = centers_.rows();
  if (o.neighbors == 0) {
    const Eigen::Index p = Eigen::Index(exponents_.size());
    FirstError errors;
#pragma omp parallel for schedule(dynamic)
    for (Eigen::Index b = 0; b < blocks; ++b) errors.run([&] {
      const Eigen::Index i0 = b * kBlock, nb = std::min(kBlock, q - i0);
      const MatrixXd Xb = X.middleRows(i0, nb);
      MatrixXd v = kernel_matrix(o, Xb, scaled_) * coefficients_.topRows(n);
      if (p > 0) v += tail_matrix(Xb, exponents_, shift_, scale_) * coefficients_.bottomRows(p);
      out.middleRows(i0, nb) = v;
    });
    errors.rethrow();
    if (summary) {
      *summary = summary_;
      summary->message = concat(q, " queries; ", summary_.message);
    }
    return out;
  }

  // Local: the k nearest centres of every query; one solve per distinct neighbourhood.
  const int k = int(std::min<Eigen::Index>(o.neighbors, n));
  std::vector<int> nbr(static_cast<std::size_t>(q * k));
  {
    const std::vector<Eigen::Index> z = morton_order(X);
    MatrixXd rows(d, q);  // column j: the j-th query in Morton order
    for (Eigen::Index j = 0; j < q; ++j) rows.col(j) = X.row(z[std::size_t(j)]).transpose();
    std::vector<int> found(nbr.size());
    std::vector<double> dist(nbr.size());
    flann::Matrix<double> qm(rows.data(), std::size_t(q), std::size_t(d));
    flann::Matrix<int> mi(found.data(), std::size_t(q), std::size_t(k));
    flann::Matrix<double> md(dist.data(), std::size_t(q), std::size_t(k));
    flann::SearchParams sp;
    sp.cores = 0;
    sp.sorted = false;
    index_->tree->knnSearch(qm, mi, md, std::size_t(k), sp);
    // FLANN leaves a neighbour it could not find unset; none may index past the centres.
    for (int id : found)
      if (id < 0 || id >= n) throw NumericalError(concat("RBF: the neighbour search returned centre ", id, " of ", n));
    for (Eigen::Index j = 0; j < q; ++j)
      std::copy_n(found.begin() + j * k, k, nbr.begin() + z[std::size_t(j)] * k);
  }
  for (Eigen::Index i = 0; i < q; ++i) std::sort(nbr.begin() + i * k, nbr.begin() + (i + 1) * k);
  std::vector<Eigen::Index> order(static_cast<std::size_t>(q));
  std::iota(order.begin(), order.end(), Eigen::Index(0));
  auto row = [&](Eigen::Index i) { return nbr.begin() + i * k; };
  std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
    return std::lexicographical_compare(row(a), row(a) + k, row(b), row(b) + k);
  });
  std::vector<Eigen::Index> group_start;  // into order
  for (Eigen::Index g = 0; g < q; ++g)
    if (g == 0 || !std::equal(row(order[std::size_t(g)]), row(order[std::size_t(g)]) + k, row(order[std::size_t(g - 1)])))
      group_start.push_back(g);
  group_start.push_back(q);
  const Eigen::Index groups = Eigen::Index(group_start.size()) - 1;
  std::atomic<Eigen::Index> failed{0};  // queries whose local system was singular
  FirstError errors;
#pragma omp parallel for schedule(dynamic, 16)
  for (Eigen::Index g = 0; g < groups; ++g) errors.run([&] {
    const Eigen::Index g0 = group_start[std::size_t(g)], g1 = group_start[std::size_t(g + 1)];
    const auto ids = row(order[std::size_t(g0)]);
    MatrixXd Y(k, d), F(k, c);
    for (int j = 0; j < k; ++j) {
      Y.row(j) = scaled_.row(ids[j]);
      F.row(j) = values_.row(ids[j]);
    }
    RowVectorXd shift, scale;
    tail_map(Y, shift, scale);
    // A neighbourhood flat along some axis (samples on a slice of the domain, as every
    // image is in reflectance sharing) cannot determine the tail along it: keep the
    // monomials of the axes it spans, as the tail of that slice.
    const double extent = scale.maxCoeff();
    std::vector<std::vector<int>> local_exps;
    for (const auto& e : exponents_) {
      bool spanned = true;
      for (Eigen::Index a = 0; a < d; ++a)
        if (e[std::size_t(a)] > 0 && !(scale(a) > 1e-8 * extent && (Y.col(a).maxCoeff() - Y.col(a).minCoeff()) > 0))
          spanned = false;
      if (spanned) local_exps.push_back(e);
    }
    const MatrixXd P = tail_matrix(Y, local_exps, shift, scale);
    MatrixXd coef;
    if (!solve_system(o, Y, F, P, coef, nullptr)) {
      for (Eigen::Index i = g0; i < g1; ++i) out.row(order[std::size_t(i)]).setConstant(std::numeric_limits<double>::quiet_NaN());
      failed.fetch_add(g1 - g0, std::memory_order_relaxed);
      return;
    }
    MatrixXd Xg(g1 - g0, d);
    for (Eigen::Index i = g0; i < g1; ++i) Xg.row(i - g0) = X.row(order[std::size_t(i)]);
    MatrixXd v = kernel_matrix(o, Xg, Y) * coef.topRows(k);
    if (P.cols() > 0) v += tail_matrix(Xg, local_exps, shift, scale) * coef.bottomRows(P.cols());
    if (o.range_margin >= 0)
      for (Eigen::Index ch = 0; ch < c; ++ch) {
        const double lo = F.col(ch).minCoeff(), hi = F.col(ch).maxCoeff(), pad = o.range_margin * (hi - lo);
        v.col(ch) = v.col(ch).cwiseMax(lo - pad).cwiseMin(hi + pad);
      }
    for (Eigen::Index i = g0; i < g1; ++i) out.row(order[std::size_t(i)]) = v.row(i - g0);
  });
  errors.rethrow();
  if (summary) {
    *summary = summary_;
    summary->iterations = int(groups);
    summary->message = concat(q, " queries, ", groups, " local solves of ", k, " neighbours");
    if (failed > 0) {
      summary->status = Status::NumericalIssue;
      summary->message += concat("; ", failed.load(), " queries had a singular local system and got NaN (raise "
                                 "RbfOptions::smoothing or RbfOptions::neighbors)");
    }
  }
  return out;
}

}  // namespace aptk
