#include "aptk/algorithms/hmatrix/low_rank.h"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <vector>

#include "../lapack.h"
#include "aptk/core/error.h"
#include "aptk/core/rng.h"

namespace aptk {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
Index truncation_rank(const VectorXd& s, double eps, Index max_rank) {
  const double total = s.squaredNorm();
  Index r = s.size();
  double tail = 0;
  while (r > 0 && tail + s(r - 1) * s(r - 1) <= eps * eps * total) {
    tail += s(r - 1) * s(r - 1);
    --r;
  }
  if (max_rank > 0) r = std::min(r, max_rank);
  return r;
}

/// Below this tolerance a core's truncation takes an SVD (see truncate_core).
constexpr double kGramCoreEps = 1e-5;

/// The truncated SVD W diag(S) Z^T of a small core C (recompress's R_U R_V^T), r columns each.
/// From eps = 1e-5 up, the smaller Gram matrix of C is diagonalized instead of an SVD (twice as
/// fast at ranks 16-64): its eigenvalues are off by about u ||C||^2, so singular values at the
/// truncation threshold eps ||C|| / sqrt(k) or above are known to u k / eps^2 <= 1e-4. The
/// eigenvectors' side is orthonormal to the last digit, the other side's vectors (C^T W / S)
/// to about u k / eps^2, which moves a later truncation's error estimate by that fraction only.
Index truncate_core(const MatrixXd& C, double eps, Index max_rank, MatrixXd& W, VectorXd& S, MatrixXd& Z) {
  if (eps < kGramCoreEps || C.size() == 0) {
    detail::thin_svd(C, W, S, Z);
    return truncation_rank(S, eps, max_rank);
  }
  const bool wide = C.rows() <= C.cols();
  const MatrixXd G = wide ? MatrixXd(C * C.transpose()) : MatrixXd(C.transpose() * C);
  const Eigen::SelfAdjointEigenSolver<MatrixXd> es(G);
  if (es.info() != Eigen::Success) throw NumericalError("recompression: the eigensolver failed on a core's Gram matrix");
  S = es.eigenvalues().reverse().cwiseMax(0.0).cwiseSqrt();
  Index r = truncation_rank(S, eps, max_rank);
  while (r > 0 && !(S(r - 1) > 0)) --r;
  const MatrixXd E = es.eigenvectors().rightCols(r).rowwise().reverse();  // leading r, decreasing
  const VectorXd inv = S.head(r).cwiseInverse();
  if (wide) {
    W = E;
    Z = (C.transpose() * E) * inv.asDiagonal();
  } else {
    Z = E;
    W = (C * E) * inv.asDiagonal();
  }
  return r;
}
}  // namespace

LowRank recompress(const LowRank& a, double eps, Index max_rank) {
  LowRank copy = a;
  return recompress(std::move(copy), eps, max_rank);
}

LowRank recompress(LowRank&& a, double eps, Index max_rank) {
  const Index k = a.rank(), m = a.rows(), n = a.cols();
  if (k == 0) return std::move(a);
  // In-place QR of both factors; Q is applied to the small result, never formed.
  VectorXd tu, tv;
  detail::householder_qr(a.U, tu);
  detail::householder_qr(a.V, tv);
  const Index ku = std::min(k, m), kv = std::min(k, n);
  const MatrixXd Ru = a.U.topRows(ku).triangularView<Eigen::Upper>();
  const MatrixXd Rv = a.V.topRows(kv).triangularView<Eigen::Upper>();
  MatrixXd W, Z;
  VectorXd S;
  const Index r = truncate_core(Ru * Rv.transpose(), eps, max_rank, W, S, Z);
  LowRank out{MatrixXd::Zero(m, r), MatrixXd::Zero(n, r)};
  out.U.topRows(ku) = W.leftCols(r) * S.head(r).asDiagonal();
  out.V.topRows(kv) = Z.leftCols(r);
  detail::apply_householder_q(a.U, tu, out.U);
  detail::apply_householder_q(a.V, tv, out.V);
  return out;
}

LowRank recompress_sum(const LowRank& a, const Eigen::Ref<const MatrixXd>& U2, const Eigen::Ref<const MatrixXd>& V2,
                       double alpha, double eps, Index max_rank) {
  LowRank joint{MatrixXd(a.rows(), a.rank() + U2.cols()), MatrixXd(a.cols(), a.rank() + V2.cols())};
  joint.U << a.U, alpha * U2;
  joint.V << a.V, V2;
  return recompress(std::move(joint), eps, max_rank);
}

LowRank recompress_update(const LowRank& a, const Eigen::Ref<const MatrixXd>& U2, const Eigen::Ref<const MatrixXd>& V2,
                          double alpha, double eps, Index max_rank) {
  const Index m = a.rows(), n = a.cols(), k1 = a.rank(), k2 = U2.cols();
  const VectorXd s = a.U.colwise().norm().transpose();
  // The bases and the update's rest must fit beside each other; a column without length
  // cannot be normalized. Otherwise: recompress the joint factors.
  if (k1 == 0 || k2 == 0 || k1 + k2 > std::min(m, n) || !(s.minCoeff() > 0))
    return recompress_sum(a, U2, V2, alpha, eps, max_rank);
  const MatrixXd Q1 = a.U * s.cwiseInverse().asDiagonal();  // a's column basis, orthonormal
  // The update's part outside a basis B: X = B P + rest, block Gram-Schmidt twice ("twice is
  // enough", Giraud et al. 2005), so the rest is orthogonal to B to rounding.
  const auto split_off = [](const MatrixXd& B, MatrixXd& X, MatrixXd& P) {
    P.noalias() = B.transpose() * X;
    X.noalias() -= B * P;
    const MatrixXd P2 = B.transpose() * X;
    X.noalias() -= B * P2;
    P += P2;
  };
  MatrixXd Xu = alpha * U2, Xv = V2, Pu, Pv;
  split_off(Q1, Xu, Pu);
  split_off(a.V, Xv, Pv);
  VectorXd tu, tv;
  detail::householder_qr(Xu, tu);
  detail::householder_qr(Xv, tv);
  // [a.U, alpha U2] = [Q1, Qu] Ru, Ru = [diag(s) Pu; 0 Ru2], and [a.V, V2] = [a.V, Qv] [I Pv; 0 Rv2].
  const Index K = k1 + k2;
  MatrixXd Ru = MatrixXd::Zero(K, K), Rv = MatrixXd::Zero(K, K);
  Ru.topLeftCorner(k1, k1).diagonal() = s;
  Ru.topRightCorner(k1, k2) = Pu;
  Ru.bottomRightCorner(k2, k2) = Xu.topRows(k2).triangularView<Eigen::Upper>();
  Rv.topLeftCorner(k1, k1).setIdentity();
  Rv.topRightCorner(k1, k2) = Pv;
  Rv.bottomRightCorner(k2, k2) = Xv.topRows(k2).triangularView<Eigen::Upper>();
  MatrixXd W, Z;
  VectorXd S;
  const Index r = truncate_core(Ru * Rv.transpose(), eps, max_rank, W, S, Z);
  // U = [Q1, Qu] W S: Q1's rows of W S by a product, Qu's by its reflectors; V likewise.
  const MatrixXd WS = W.leftCols(r) * S.head(r).asDiagonal();
  LowRank out{MatrixXd::Zero(m, r), MatrixXd::Zero(n, r)};
  out.U.topRows(k2) = WS.bottomRows(k2);
  detail::apply_householder_q(Xu, tu, out.U);
  out.U.noalias() += Q1 * WS.topRows(k1);
  out.V.topRows(k2) = Z.leftCols(r).bottomRows(k2);
  detail::apply_householder_q(Xv, tv, out.V);
  out.V.noalias() += a.V * Z.leftCols(r).topRows(k1);
  return out;
}

bool in_recompressed_form(const LowRank& a, double tol) {
  const Index k = a.rank();
  if (k == 0) return false;
  const MatrixXd gv = a.V.transpose() * a.V;
  if (!((gv - MatrixXd::Identity(k, k)).cwiseAbs().maxCoeff() <= tol)) return false;
  const MatrixXd gu = a.U.transpose() * a.U;
  const VectorXd s = gu.diagonal().cwiseSqrt();
  if (!(s.minCoeff() > 0)) return false;
  const MatrixXd rel = s.cwiseInverse().asDiagonal() * gu * s.cwiseInverse().asDiagonal();
  return (rel - MatrixXd::Identity(k, k)).cwiseAbs().maxCoeff() <= tol;
}

LowRank svd_truncate(const MatrixXd& block, double eps, Index max_rank) {
  MatrixXd U, V;
  VectorXd S;
  detail::thin_svd(block, U, S, V);
  const Index r = truncation_rank(S, eps, max_rank);
  return {U.leftCols(r) * S.head(r).asDiagonal(), V.leftCols(r)};
}

LowRank aca_full_pivoting(MatrixXd R, double eps, Index give_up_rank) {
  const Index m = R.rows(), n = R.cols();
  const double total = R.squaredNorm();
  const Index cap = std::min(m, n);
  std::vector<VectorXd> us, vs;
  double rest = total;
  bool converged = true;
  while (rest > 0.25 * eps * eps * total) {
    if (Index(us.size()) >= cap) break;  // exact: every row or column was a pivot
    if (give_up_rank > 0 && Index(us.size()) >= give_up_rank) {
      converged = false;
      break;
    }
    Index i = 0, j = 0;
    const double pivot = R.cwiseAbs().maxCoeff(&i, &j);
    if (pivot == 0) break;
    VectorXd u = R.col(j), v = R.row(i).transpose() / R(i, j);
    R.noalias() -= u * v.transpose();
    rest = R.squaredNorm();
    us.push_back(std::move(u));
    vs.push_back(std::move(v));
  }
  LowRank lr{MatrixXd(m, Index(us.size())), MatrixXd(n, Index(us.size()))};
  for (std::size_t l = 0; l < us.size(); ++l) {
    lr.U.col(Index(l)) = us[l];
    lr.V.col(Index(l)) = vs[l];
  }
  if (!converged) {
    lr.converged = false;
    return lr;
  }
  return recompress(std::move(lr), 0.5 * eps);  // the two errors add at most (triangle inequality)
}

namespace {

/// Shared bookkeeping of ACA and ACA+: the terms u_l v_l^T and ||S_k||_F^2.
struct Cross {
  std::vector<VectorXd> u, v;
  double norm2 = 0;
  void add(VectorXd uk, VectorXd vk) {
    double cross = 0;
    for (std::size_t l = 0; l < u.size(); ++l) cross += u[l].dot(uk) * v[l].dot(vk);
    norm2 += 2 * cross + uk.squaredNorm() * vk.squaredNorm();
    u.push_back(std::move(uk));
    v.push_back(std::move(vk));
  }
  /// Residual row i: A(i, :) - sum u_l(i) v_l.
  void residual_row(const BlockAccess& b, Index i, VectorXd& r) const {
    b.row(i, r);
    for (std::size_t l = 0; l < u.size(); ++l) r -= u[l](i) * v[l];
  }
  void residual_column(const BlockAccess& b, Index j, VectorXd& c) const {
    b.column(j, c);
    for (std::size_t l = 0; l < u.size(); ++l) c -= v[l](j) * u[l];
  }
  LowRank result(const BlockAccess& b) const {
    LowRank r{MatrixXd(b.rows, Index(u.size())), MatrixXd(b.cols, Index(v.size()))};
    for (std::size_t l = 0; l < u.size(); ++l) {
      r.U.col(Index(l)) = u[l];
      r.V.col(Index(l)) = v[l];
    }
    return r;
  }
};

/// The stopping test ||u_k|| ||v_k|| <= eps ||S_k|| is blind to parts of the block the
/// pivots never visited (a fast-decaying kernel makes the next pivot row look empty). Before
/// accepting it, residuals of a few rows chosen at random estimate ||A - S_k||_F; returns
/// the row with the largest residual when the estimate fails the tolerance, else -1.
Index sampled_residual_check(const Cross& c, const BlockAccess& b, double eps, const std::vector<char>& used_rows,
                             Rng& rng, int samples = 8) {
  std::vector<Index> free;
  for (Index q = 0; q < b.rows; ++q)
    if (!used_rows[std::size_t(q)]) free.push_back(q);
  if (free.empty()) return -1;
  double sum2 = 0, worst = -1;
  Index worst_row = -1;
  VectorXd r, col;
  const int n = std::min<int>(samples, int(free.size()));
  for (int s = 0; s < n; ++s) {
    const Index i = free[std::size_t(rng.index(free.size()))];
    c.residual_row(b, i, r);
    const double r2 = r.squaredNorm();
    sum2 += r2;
    if (r2 > worst) {
      worst = r2;
      worst_row = i;
    }
  }
  // Columns too: a residual concentrated in a few columns hides from row samples.
  double csum2 = 0;
  Index worst_col_row = -1;
  double worst_col = -1;
  for (int s = 0; s < std::min<int>(samples, int(b.cols)); ++s) {
    const Index j = Index(rng.index(std::uint64_t(b.cols)));
    c.residual_column(b, j, col);
    csum2 += col.squaredNorm();
    Index im = 0;
    const double m = col.cwiseAbs().maxCoeff(&im);
    if (m > worst_col && !used_rows[std::size_t(im)]) {
      worst_col = m;
      worst_col_row = im;
    }
  }
  const double row_estimate = sum2 * double(free.size()) / double(n);
  const double col_estimate = csum2 * double(b.cols) / double(std::min<int>(samples, int(b.cols)));
  // A safety factor of 4 on the squared tolerance: the samples estimate, they do not bound.
  const double limit = 0.25 * eps * eps * c.norm2;
  if (row_estimate > limit) return worst_row;
  if (col_estimate > limit) return worst_col_row >= 0 ? worst_col_row : worst_row;
  return -1;
}

Index crossover_rank(const BlockAccess& b, Index max_rank) {
  // Beyond k = m n / (m + n) a dense block is cheaper: never go further.
  Index k = std::max<Index>(1, (b.rows * b.cols) / (b.rows + b.cols));
  if (max_rank > 0) k = std::min(k, max_rank);
  return std::min(k, std::min(b.rows, b.cols));
}

}  // namespace

LowRank aca(const BlockAccess& b, double eps, Index max_rank) {
  Cross c;
  Rng rng(std::uint64_t(b.rows) * 1000003u + std::uint64_t(b.cols));
  const Index kmax = crossover_rank(b, max_rank);
  std::vector<char> used_rows(std::size_t(b.rows), 0), used_cols(std::size_t(b.cols), 0);
  Index i = 0;
  VectorXd r, col;
  int zero_rows = 0;
  bool converged = false;
  while (Index(c.u.size()) < kmax) {
    used_rows[std::size_t(i)] = 1;
    c.residual_row(b, i, r);
    Index j = -1;
    double best = 0;
    for (Index q = 0; q < b.cols; ++q)
      if (!used_cols[std::size_t(q)] && std::fabs(r(q)) > best) {
        best = std::fabs(r(q));
        j = q;
      }
    if (j < 0 || best == 0) {  // a zero residual row: try another row
      if (++zero_rows > 3) {
        converged = sampled_residual_check(c, b, eps, used_rows, rng) < 0;
        break;
      }
      Index next = -1;
      for (Index q = 0; q < b.rows; ++q)
        if (!used_rows[std::size_t(q)]) {
          next = q;
          break;
        }
      if (next < 0) break;
      i = next;
      continue;
    }
    used_cols[std::size_t(j)] = 1;
    VectorXd vk = r / r(j);
    c.residual_column(b, j, col);
    VectorXd uk = col;
    const double step = uk.norm() * vk.norm();
    c.add(std::move(uk), std::move(vk));
    if (step <= eps * std::sqrt(c.norm2)) {
      const Index again = sampled_residual_check(c, b, eps, used_rows, rng);
      if (again < 0) {
        converged = true;
        break;
      }
      i = again;
      continue;
    }
    // Next pivot row: largest entry of the new column among unused rows.
    Index ni = -1;
    best = -1;
    for (Index q = 0; q < b.rows; ++q)
      if (!used_rows[std::size_t(q)] && std::fabs(c.u.back()(q)) > best) {
        best = std::fabs(c.u.back()(q));
        ni = q;
      }
    if (ni < 0) {
      converged = true;  // every row was a pivot: the approximation is exact
      break;
    }
    i = ni;
  }
  LowRank out = recompress(c.result(b), eps, max_rank);
  out.converged = converged || (max_rank > 0 && out.rank() >= max_rank);
  return out;
}

LowRank aca_plus(const BlockAccess& b, double eps, Index max_rank, std::uint64_t seed) {
  Cross c;
  const Index kmax = crossover_rank(b, max_rank);
  std::vector<char> used_rows(std::size_t(b.rows), 0), used_cols(std::size_t(b.cols), 0);
  Rng rng(seed);
  auto pick_unused = [&](std::vector<char>& used, Index n) -> Index {
    std::vector<Index> free;
    for (Index q = 0; q < n; ++q)
      if (!used[std::size_t(q)]) free.push_back(q);
    if (free.empty()) return -1;
    return free[std::size_t(rng.index(free.size()))];
  };
  // Reference row and column of the residual, kept current.
  Index iref = pick_unused(used_rows, b.rows), jref = pick_unused(used_cols, b.cols);
  VectorXd rref, cref, r, col;
  c.residual_row(b, iref, rref);
  c.residual_column(b, jref, cref);
  bool converged = false;
  while (Index(c.u.size()) < kmax && iref >= 0 && jref >= 0) {
    Index js = -1, is = -1;
    double bj = -1, bi = -1;
    for (Index q = 0; q < b.cols; ++q)
      if (!used_cols[std::size_t(q)] && std::fabs(rref(q)) > bj) {
        bj = std::fabs(rref(q));
        js = q;
      }
    for (Index q = 0; q < b.rows; ++q)
      if (!used_rows[std::size_t(q)] && std::fabs(cref(q)) > bi) {
        bi = std::fabs(cref(q));
        is = q;
      }
    if (js < 0 || is < 0 || (bj == 0 && bi == 0)) {  // both references are exhausted
      converged = sampled_residual_check(c, b, eps, used_rows, rng) < 0;
      break;
    }
    Index pi, pj;
    if (bi > bj) {  // pivot from the reference column: row is*, then its largest column
      pi = is;
      c.residual_row(b, pi, r);
      pj = -1;
      double best = -1;
      for (Index q = 0; q < b.cols; ++q)
        if (!used_cols[std::size_t(q)] && std::fabs(r(q)) > best) {
          best = std::fabs(r(q));
          pj = q;
        }
      c.residual_column(b, pj, col);
    } else {  // from the reference row: column js*, then its largest row
      pj = js;
      c.residual_column(b, pj, col);
      pi = -1;
      double best = -1;
      for (Index q = 0; q < b.rows; ++q)
        if (!used_rows[std::size_t(q)] && std::fabs(col(q)) > best) {
          best = std::fabs(col(q));
          pi = q;
        }
      c.residual_row(b, pi, r);
    }
    used_rows[std::size_t(pi)] = used_cols[std::size_t(pj)] = 1;
    const double pivot = r(pj);
    if (pivot == 0) break;
    VectorXd vk = r / pivot;
    VectorXd uk = col;
    const double step = uk.norm() * vk.norm();
    rref -= uk(iref) * vk;
    cref -= vk(jref) * uk;
    c.add(std::move(uk), std::move(vk));
    if (step <= eps * std::sqrt(c.norm2)) {
      // The references estimate the residual of the rows and columns they stand for.
      const double est2 = std::max(rref.squaredNorm() * double(b.rows), cref.squaredNorm() * double(b.cols));
      const Index again = est2 > eps * eps * c.norm2 ? iref : sampled_residual_check(c, b, eps, used_rows, rng);
      if (again < 0) {
        converged = true;
        break;
      }
      if (again != iref) {  // a sampled row is the new reference: the next pivot comes from it
        iref = again;
        c.residual_row(b, iref, rref);
      }
      continue;
    }
    // A reference that became a pivot (or is numerically exhausted) is replaced.
    if (used_rows[std::size_t(iref)] || rref.cwiseAbs().maxCoeff() == 0) {
      iref = pick_unused(used_rows, b.rows);
      if (iref >= 0) c.residual_row(b, iref, rref);
    }
    if (used_cols[std::size_t(jref)] || cref.cwiseAbs().maxCoeff() == 0) {
      jref = pick_unused(used_cols, b.cols);
      if (jref >= 0) c.residual_column(b, jref, cref);
    }
  }
  if (iref < 0 || jref < 0) converged = true;  // every row or column was a pivot: exact
  LowRank out = recompress(c.result(b), eps, max_rank);
  out.converged = converged || (max_rank > 0 && out.rank() >= max_rank);
  return out;
}

LowRank randomized_low_rank(Index rows, Index cols, const std::function<MatrixXd(const MatrixXd&)>& times,
                            const std::function<MatrixXd(const MatrixXd&)>& transpose_times, double eps,
                            Index max_rank, std::uint64_t seed) {
  // Adaptive range finder: grow the sketch in steps of 8 columns until the
  // estimated remainder ||(I - Q Q^T) A Omega|| is below eps ||A Omega||.
  Rng rng(seed);
  const Index limit = std::min(rows, cols);
  Index cap = max_rank > 0 ? std::min(max_rank, limit) : limit;
  MatrixXd Q(rows, 0);
  double total2 = 0;
  for (Index k = 0; k < cap;) {
    const Index step = std::min<Index>(8, cap - k);
    MatrixXd Om(cols, step);
    for (Index j = 0; j < step; ++j)
      for (Index i = 0; i < cols; ++i) Om(i, j) = rng.normal();
    MatrixXd Y = times(Om);
    total2 += Y.squaredNorm();
    if (Q.cols()) Y -= Q * (Q.transpose() * Y);
    if (Q.cols()) Y -= Q * (Q.transpose() * Y);  // twice is enough (Kahan-Parlett)
    const double rest2 = Y.squaredNorm();
    Eigen::HouseholderQR<MatrixXd> qr(Y);
    const MatrixXd Qn = qr.householderQ() * MatrixXd::Identity(rows, step);
    MatrixXd Qb(rows, Q.cols() + step);
    Qb << Q, Qn;
    Q = std::move(Qb);
    k += step;
    // The sketch columns are samples of A's range: their unexplained part estimates the error.
    if (rest2 <= eps * eps * total2 / double(k / step)) break;
  }
  const MatrixXd B = transpose_times(Q);  // cols x q = (Q^T A)^T
  return recompress({Q, B}, eps, max_rank);
}

}  // namespace aptk
