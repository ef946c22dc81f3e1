#include "aptk/algorithms/hmatrix/hmatrix_lu.h"

#include <array>
#include <cmath>

#include <Eigen/Cholesky>

#include "aptk/algorithms/factorization.h"
#include "block_tree.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Mat = Eigen::Ref<MatrixXd>;
using CMat = Eigen::Ref<const MatrixXd>;


void HLuOptions::validate() const {
  if (!(eps > 0 && eps < 1)) throw InputError(concat("HLuOptions::eps = ", eps, ": must be in (0, 1)"));
  if (!std::isfinite(shift)) throw InputError(concat("HLuOptions::shift = ", shift, ": must be finite"));
}

OptionValues HLuOptions::describe() const {
  return {{"kind", kind == HFactorization::Lu ? "lu" : "cholesky"},
          {"eps", concat(eps)},
          {"shift", concat(shift)},
          {"threads", std::to_string(threads)}};
}

namespace {

using Node = detail::BlockNode;
using Kind = Node::Kind;
using detail::add_dense;
using detail::add_low_rank;
using detail::addmul;
using detail::mul;
using detail::to_dense;

/// A factorization that cannot go on (a zero pivot, a matrix not positive definite).
struct Breakdown {
  std::string what;
};

/// C += alpha U W^T on C's lower half only (C a diagonal block, U W^T symmetric): the blocks
/// above a split C's diagonal are skipped; a leaf takes the whole product.
void add_low_rank_lower(Node& c, const CMat& U, const CMat& W, double alpha, double eps) {
  if (U.cols() == 0) return;
  if (c.kind != Kind::Split) return add_low_rank(c, U, W, alpha, eps);
  const Index r1 = c.r1, r2 = c.rows - c.r1;
  add_low_rank_lower(c.at(0, 0), U.topRows(r1), W.topRows(r1), alpha, eps);
  add_low_rank(c.at(1, 0), U.bottomRows(r2), W.topRows(r1), alpha, eps);
  add_low_rank_lower(c.at(1, 1), U.bottomRows(r2), W.bottomRows(r2), alpha, eps);
}

/// C += alpha A A^T on C's lower half only, A dense (C's rows x any).
void syrk_lower_dense(Node& c, double alpha, const CMat& A, double eps) {
  if (c.kind != Kind::Split) return add_dense(c, A * A.transpose(), alpha, eps);
  const Index r1 = c.r1, r2 = c.rows - c.r1;
  syrk_lower_dense(c.at(0, 0), alpha, A.topRows(r1), eps);
  add_dense(c.at(1, 0), A.bottomRows(r2) * A.topRows(r1).transpose(), alpha, eps);
  syrk_lower_dense(c.at(1, 1), alpha, A.bottomRows(r2), eps);
}

/// C += alpha A A^T on C's lower half only (C a diagonal block; Cholesky's Schur update):
/// the blocks above C's diagonal are never read, so they are not updated either, down to
/// the leaves: a low-rank A = U V^T adds U (V^T V) U^T, a dense A its product, lower half only.
void syrk_lower(Node& c, double alpha, const Node& a, double eps) {
  if (c.kind != Kind::Split) return addmul(c, alpha, a, a, true, eps);
  if (a.kind == Kind::LowRank) {
    if (a.L.rank() == 0) return;
    const MatrixXd W = a.L.U * (a.L.V.transpose() * a.L.V);
    return add_low_rank_lower(c, a.L.U, W, alpha, eps);
  }
  if (a.kind == Kind::Dense) return syrk_lower_dense(c, alpha, a.D, eps);
  // C00 += A00 A00^T + A01 A01^T; C10 += A10 A00^T + A11 A01^T; C11 += A10 A10^T + A11 A11^T.
  syrk_lower(c.at(0, 0), alpha, a.at(0, 0), eps);
  syrk_lower(c.at(0, 0), alpha, a.at(0, 1), eps);
  addmul(c.at(1, 0), alpha, a.at(1, 0), a.at(0, 0), true, eps);
  addmul(c.at(1, 0), alpha, a.at(1, 1), a.at(0, 1), true, eps);
  syrk_lower(c.at(1, 1), alpha, a.at(1, 0), eps);
  syrk_lower(c.at(1, 1), alpha, a.at(1, 1), eps);
}

/// X = M^-1 X for M = T or T^T, T triangular (lower with a unit or stored diagonal, or upper).
void tri_solve(const Node& t, bool lower, bool unit, bool trans, Mat X) {
  if (t.kind == Kind::Dense) {
    if (lower && unit) {
      if (trans) t.D.triangularView<Eigen::UnitLower>().transpose().solveInPlace(X);
      else t.D.triangularView<Eigen::UnitLower>().solveInPlace(X);
    } else if (lower) {
      if (trans) t.D.triangularView<Eigen::Lower>().transpose().solveInPlace(X);
      else t.D.triangularView<Eigen::Lower>().solveInPlace(X);
    } else {
      if (trans) t.D.triangularView<Eigen::Upper>().transpose().solveInPlace(X);
      else t.D.triangularView<Eigen::Upper>().solveInPlace(X);
    }
    return;
  }
  if (t.kind != Kind::Split) throw Breakdown{"a diagonal block is low-rank"};
  auto X0 = X.topRows(t.r1);
  auto X1 = X.bottomRows(t.rows - t.r1);
  // M's off-diagonal block below the diagonal (M lower) or above it (M upper).
  const bool m_lower = lower != trans;
  if (m_lower) {
    tri_solve(t.at(0, 0), lower, unit, trans, X0);
    if (trans) mul(t.at(0, 1), true, -1.0, X0, X1);  // M10 = T01^T
    else mul(t.at(1, 0), false, -1.0, X0, X1);
    tri_solve(t.at(1, 1), lower, unit, trans, X1);
  } else {
    tri_solve(t.at(1, 1), lower, unit, trans, X1);
    if (trans) mul(t.at(1, 0), true, -1.0, X1, X0);  // M01 = T10^T
    else mul(t.at(0, 1), false, -1.0, X1, X0);
    tri_solve(t.at(0, 0), lower, unit, trans, X0);
  }
}

/// B = L^-1 B for L unit lower (LU's U12 = L11^-1 A12), B a block of the same rows.
void solve_left(const Node& l, Node& b, double eps) {
  switch (b.kind) {
    case Kind::Dense: tri_solve(l, true, true, false, b.D); return;
    case Kind::LowRank:
      tri_solve(l, true, true, false, b.L.U);
      b.L_recompressed = false;
      return;
    case Kind::Split: break;
  }
  if (l.kind != Kind::Split) {  // a dense diagonal over a split block: solve it whole
    MatrixXd D = to_dense(b);
    tri_solve(l, true, true, false, D);
    for (auto& k : b.kid) k.reset();
    b.D = std::move(D);
    b.kind = Kind::Dense;
    return;
  }
  for (int j = 0; j < 2; ++j) {
    solve_left(l.at(0, 0), b.at(0, j), eps);
    addmul(b.at(1, j), -1.0, l.at(1, 0), b.at(0, j), false, eps);
    solve_left(l.at(1, 1), b.at(1, j), eps);
  }
}

/// B = B M^-1 for M upper: U (trans = false, LU's L21 = A21 U11^-1) or L^T (trans = true,
/// Cholesky's L21 = A21 L11^-T, with T the stored lower factor).
void solve_right(const Node& t, bool trans, Node& b, double eps) {
  const bool lower = trans, unit = false;
  switch (b.kind) {
    case Kind::Dense: {  // X M = B  <=>  M^T X^T = B^T
      MatrixXd Bt = b.D.transpose();
      tri_solve(t, lower, unit, !trans, Bt);
      b.D = Bt.transpose();
      return;
    }
    case Kind::LowRank:  // U (M^-T V)^T
      tri_solve(t, lower, unit, !trans, b.L.V);
      b.L_recompressed = false;
      return;
    case Kind::Split: break;
  }
  if (t.kind != Kind::Split) {
    MatrixXd Bt = to_dense(b).transpose();
    tri_solve(t, lower, unit, !trans, Bt);
    for (auto& k : b.kid) k.reset();
    b.D = Bt.transpose();
    b.kind = Kind::Dense;
    return;
  }
  // M upper: X_i0 M00 = B_i0, then B_i1 -= X_i0 M01 and X_i1 M11 = B_i1; M01 = T01 or T10^T.
  for (int i = 0; i < 2; ++i) {
    solve_right(t.at(0, 0), trans, b.at(i, 0), eps);
    if (trans) addmul(b.at(i, 1), -1.0, b.at(i, 0), t.at(1, 0), true, eps);
    else addmul(b.at(i, 1), -1.0, b.at(i, 0), t.at(0, 1), false, eps);
    solve_right(t.at(1, 1), trans, b.at(i, 1), eps);
  }
}

struct Factorizer {
  HFactorization kind;
  double eps;
  double tiny;  ///< Pivots at or below this end the factorization.
  ProgressReporter& progress;
  Index total, done = 0;

  void dense_factor(MatrixXd& D) {
    const Index n = D.rows();
    if (kind == HFactorization::Cholesky) {
      Eigen::LLT<Eigen::Ref<MatrixXd>> llt(D);
      if (llt.info() != Eigen::Success) throw Breakdown{"the matrix is not positive definite (a Cholesky pivot <= 0)"};
      for (Index k = 0; k < n; ++k)
        if (D(k, k) <= std::sqrt(tiny)) throw Breakdown{concat("Cholesky pivot ", D(k, k), " is too small")};
      return;
    }
    for (Index k = 0; k < n; ++k) {  // unpivoted LU in place: unit L below, U on and above the diagonal
      const double p = D(k, k);
      if (!(std::fabs(p) > tiny)) throw Breakdown{concat("LU pivot ", p, " (at a diagonal block's row ", k, ") is below ", tiny)};
      D.col(k).tail(n - k - 1) /= p;
      D.bottomRightCorner(n - k - 1, n - k - 1).noalias() -= D.col(k).tail(n - k - 1) * D.row(k).tail(n - k - 1);
    }
  }

  void factor(Node& a) {
    if (a.kind == Kind::LowRank) {  // a coarsened diagonal block: factorize it dense
      a.D = a.L.U * a.L.V.transpose();
      a.L = {};
      a.L_recompressed = false;
      a.kind = Kind::Dense;
    }
    if (a.kind == Kind::Dense) {
      dense_factor(a.D);
      done += a.rows;
      if (!progress.update(std::size_t(done))) throw Cancelled("H-matrix factorization cancelled");
      return;
    }
    factor(a.at(0, 0));
    if (kind == HFactorization::Lu) {
      solve_left(a.at(0, 0), a.at(0, 1), eps);          // U01 = L00^-1 A01
      solve_right(a.at(0, 0), false, a.at(1, 0), eps);  // L10 = A10 U00^-1
      addmul(a.at(1, 1), -1.0, a.at(1, 0), a.at(0, 1), false, eps);
    } else {
      solve_right(a.at(0, 0), true, a.at(1, 0), eps);  // L10 = A10 L00^-T
      syrk_lower(a.at(1, 1), -1.0, a.at(1, 0), eps);
      a.kid[1] = std::make_unique<Node>();  // the upper half is not needed: L alone is kept
      a.kid[1]->kind = Kind::LowRank;
      a.kid[1]->rows = a.r1;
      a.kid[1]->cols = a.cols - a.c1;
      a.kid[1]->L = LowRank{MatrixXd(a.r1, 0), MatrixXd(a.cols - a.c1, 0)};
    }
    factor(a.at(1, 1));
  }
};

void diagonal_sum(const Node& a, double& log_abs, int& sign, bool cholesky) {
  if (a.kind == Kind::Split) {
    diagonal_sum(a.at(0, 0), log_abs, sign, cholesky);
    diagonal_sum(a.at(1, 1), log_abs, sign, cholesky);
    return;
  }
  for (Index k = 0; k < a.D.rows(); ++k) {
    const double d = a.D(k, k);
    log_abs += (cholesky ? 2.0 : 1.0) * std::log(std::fabs(d));
    if (d < 0 && !cholesky) sign = -sign;
  }
}

}  // namespace

HLu::HLu() = default;
HLu::~HLu() = default;
HLu::HLu(HLu&&) noexcept = default;
HLu& HLu::operator=(HLu&&) noexcept = default;

HLu HLu::factorize(const HMatrix& A, const HLuOptions& o) {
  o.validate();
  const ClusterTree& rt = A.row_tree();
  const ClusterTree& ct = A.col_tree();
  if (A.rows() != A.cols() || rt.perm() != ct.perm() || rt.nodes().size() != ct.nodes().size())
    throw InputError(concat("H-LU: the ", A.rows(), " x ", A.cols(),
                            " H-matrix must be square with one cluster tree for its rows and columns"));
  if (A.rows() == 0) throw InputError("H-LU: the H-matrix is empty");
  ThreadScope threads(o.threads);
  Stopwatch clock;
  HLu f;
  f.kind_ = o.kind;
  f.perm_ = rt.perm();
  f.root_ = detail::block_tree(A, o.shift, "H-LU", true);  // the factors start as a copy of A
  Summary& s = f.summary_;
  s.method = o.kind == HFactorization::Lu ? "h-lu" : "h-cholesky";
  s.options = o.describe();
  s.threads_requested = o.threads;
  s.threads_used = ThreadScope::current();
  const double scale = A.frobenius_norm() / std::sqrt(double(A.rows())) + std::fabs(o.shift);
  ProgressReporter progress(o.progress, s.method, std::size_t(A.rows()));
  Factorizer fz{o.kind, o.eps, 1e-14 * scale, progress, A.rows()};
  try {
    fz.factor(*f.root_);
    s.status = Status::Success;
    s.message = concat("factors store ", f.storage(), " numbers (", double(f.storage()) / double(std::max<std::size_t>(1, A.storage())),
                       " of the matrix's)");
  } catch (const Breakdown& b) {
    s.status = Status::NumericalIssue;
    s.message = b.what;
  }
  s.iterations = 1;
  s.total_seconds = clock.seconds();
  return f;
}

Index HLu::size() const { return root_ ? root_->rows : 0; }

MatrixXd HLu::solve(const Eigen::Ref<const MatrixXd>& b) const {
  if (!root_) throw InputError("H-LU: solve before factorize");
  if (!summary_.usable()) throw InputError(concat("H-LU: the factorization failed (", summary_.message, ")"));
  if (b.rows() != size()) throw InputError(concat("H-LU solve: ", b.rows(), " rows for a ", size(), " x ", size(), " matrix"));
  MatrixXd X(b.rows(), b.cols());
  for (Index i = 0; i < X.rows(); ++i) X.row(i) = b.row(perm_[std::size_t(i)]);
  try {
    if (kind_ == HFactorization::Lu) {
      tri_solve(*root_, true, true, false, X);
      tri_solve(*root_, false, false, false, X);
    } else {
      tri_solve(*root_, true, false, false, X);
      tri_solve(*root_, true, false, true, X);
    }
  } catch (const Breakdown& e) {
    throw InputError(concat("H-LU solve: ", e.what));
  }
  MatrixXd out(X.rows(), X.cols());
  for (Index i = 0; i < X.rows(); ++i) out.row(perm_[std::size_t(i)]) = X.row(i);
  return out;
}

double HLu::log_abs_determinant() const {
  double l = 0;
  int sign = 1;
  if (root_) diagonal_sum(*root_, l, sign, kind_ == HFactorization::Cholesky);
  return l;
}

int HLu::determinant_sign() const {
  double l = 0;
  int sign = 1;
  if (root_) diagonal_sum(*root_, l, sign, kind_ == HFactorization::Cholesky);
  return sign;
}

std::size_t HLu::storage() const { return root_ ? detail::storage(*root_) : 0; }

}  // namespace aptk
