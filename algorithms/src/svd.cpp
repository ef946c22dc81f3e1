#include "aptk/algorithms/svd.h"

#include <Eigen/Eigenvalues>

#include <Eigen/QR>
#include <Spectra/SymEigsSolver.h>

#include <cmath>
#include <tuple>
#include <optional>

#include "aptk/core/error.h"
#include "aptk/core/rng.h"
#include "lapack.h"
#include "short_side_svd.h"
#include "aptk/core/skinny_products.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string_view to_string(SvdMethod m) noexcept {
  switch (m) {
    case SvdMethod::Auto: return "auto";
    case SvdMethod::Exact: return "exact";
    case SvdMethod::Lanczos: return "lanczos";
    case SvdMethod::Randomized: return "randomized";
    case SvdMethod::BlockKrylov: return "krylov";
  }
  return "?";
}

SvdMethod parse_svd_method(std::string_view s) {
  for (SvdMethod m : {SvdMethod::Auto, SvdMethod::Exact, SvdMethod::Lanczos, SvdMethod::Randomized, SvdMethod::BlockKrylov})
    if (to_string(m) == s) return m;
  throw InputError(concat("SVD method '", s, "' is unknown; expected auto, exact, lanczos, randomized or krylov"));
}

void SvdOptions::validate(Index rows, Index cols) const {
  require_rank(rank, rows, cols, "SvdOptions");
  if (oversampling < 0) throw InputError(concat("SvdOptions::oversampling = ", oversampling, ": must be >= 0"));
  if (power_iterations < 0)
    throw InputError(concat("SvdOptions::power_iterations = ", power_iterations, ": must be >= 0"));
  if (krylov_oversampling < 0)
    throw InputError(concat("SvdOptions::krylov_oversampling = ", krylov_oversampling, ": must be >= 0"));
  if (krylov_iterations < 1)
    throw InputError(concat("SvdOptions::krylov_iterations = ", krylov_iterations, ": must be >= 1"));
  if (!(lanczos_tolerance > 0))
    throw InputError(concat("SvdOptions::lanczos_tolerance = ", lanczos_tolerance, ": must be > 0"));
  if (lanczos_max_iterations < 1)
    throw InputError(concat("SvdOptions::lanczos_max_iterations = ", lanczos_max_iterations, ": must be >= 1"));
}

OptionValues SvdOptions::describe() const {
  return {{"rank", std::to_string(rank)},
          {"svd_method", std::string(to_string(method))},
          {"center", center ? "true" : "false"},
          {"oversampling", std::to_string(oversampling)},
          {"power_iterations", std::to_string(power_iterations)},
          {"krylov_oversampling", std::to_string(krylov_oversampling)},
          {"krylov_iterations", std::to_string(krylov_iterations)},
          {"lanczos_tolerance", concat(lanczos_tolerance)},
          {"lanczos_max_iterations", std::to_string(lanczos_max_iterations)},
          {"seed", std::to_string(seed)},
          {"float_sketches", float_sketches ? "true" : "false"},
          {"threads", std::to_string(threads)}};
}

namespace {

/// A or A - 1 mean, applied without forming the centered copy. Distributed, A is
/// this process's block of rows: products A B keep the block's rows, and products
/// A^T Q are summed over the blocks.
struct DataOperator {
  const LinearOperator& A;
  const Eigen::RowVectorXd* mean;  // nullptr: not centered
  const Communicator& comm;
  Index total_rows;

  Index cols() const { return A.cols(); }
  MatrixXd times(const Eigen::Ref<const MatrixXd>& B) const {  // (m x n) (n x l)
    MatrixXd Y;
    A.apply(B, Y);
    if (mean) Y.rowwise() -= (*mean) * B;
    return Y;
  }
  MatrixXd transpose_times(const Eigen::Ref<const MatrixXd>& Q) const {  // (n x m) (m x l)
    MatrixXd Z;
    A.apply_transpose(Q, Z);
    if (mean) Z -= mean->transpose() * Q.colwise().sum();
    comm.sum(Z);
    return Z;
  }
};

/// A^T from A's products, for a wide matrix whose backend has no transposed view: its
/// sketches are then taken on its short side, at two products per Gram step.
class Transposed final : public LinearOperator {
 public:
  explicit Transposed(const LinearOperator& A) : A_(A) {}
  Index rows() const override { return A_.cols(); }
  Index cols() const override { return A_.rows(); }
  void apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { A_.apply_transpose(X, Y); }
  void apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const override { A_.apply(X, Y); }
  std::optional<double> squared_norm() const override { return A_.squared_norm(); }
  std::string describe() const override { return "the transpose of " + A_.describe(); }

 private:
  const LinearOperator& A_;
};

/// Gram operator G = A^T A (or A A^T) for Spectra, A = X or X - 1 mean.
class GramOperator {
 public:
  using Scalar = double;
  GramOperator(const DataOperator& op, bool columns, ProgressReporter* progress = nullptr)
      : op_(op), columns_(columns), progress_(progress) {}
  Index rows() const { return columns_ ? op_.cols() : op_.total_rows; }
  Index cols() const { return rows(); }
  void perform_op(const double* x_in, double* y_out) const {
    // Spectra's iteration has no partial result to return: a cancel ends it (every process
    // agrees, so all leave the same product).
    if (progress_ && !op_.comm.agree(progress_->update(++products_, "Gram products")))
      throw Cancelled("Lanczos SVD cancelled");
    Eigen::Map<const VectorXd> x(x_in, rows());
    Eigen::Map<VectorXd> y(y_out, rows());
    if (columns_) {
      const MatrixXd t = op_.times(x);
      y = op_.transpose_times(t);
    } else {
      const MatrixXd t = op_.transpose_times(x);
      y = op_.times(t);
    }
  }

 private:
  const DataOperator& op_;
  bool columns_;
  ProgressReporter* progress_;
  mutable std::size_t products_ = 0;
};

struct Triplets {
  MatrixXd U;
  VectorXd S;
  MatrixXd V;
  Status status = Status::Success;
  std::string problem;  // why the status is not Success
  int iterations = 1;   // power iterations or Krylov blocks run
  std::string note;     // what the message should say besides the error
};

Triplets exact_svd(const DataOperator& op, int k) {
  // Distributed, every process gathers the (small) matrix and computes the same SVD.
  const MatrixXd local = op.A.to_dense();
  MatrixXd A = op.comm.size() > 1 ? gather_all_rows(op.comm, local) : local;
  if (op.mean) A.rowwise() -= *op.mean;
  // LAPACK's level-2 BLAS calls round differently with different thread counts;
  // this path serves small problems, so one thread costs little and keeps
  // results independent of the thread count.
  const ThreadScope single(1);
  MatrixXd U, V;
  VectorXd S;
  detail::thin_svd(A, U, S, V);
  const RowLayout rows = row_layout(op.comm, std::size_t(local.rows()));
  Triplets t;
  t.U = U.block(Index(rows.first), 0, local.rows(), k);
  t.S = S.head(k);
  t.V = V.leftCols(k);
  return t;
}

Triplets lanczos_svd(const DataOperator& op, const SvdOptions& o, ProgressReporter& progress) {
  const Index m = op.total_rows, n = op.cols();
  const bool columns = n <= m;  // eigen-decompose the smaller Gram matrix
  if (!columns && op.comm.size() > 1)
    throw InputError(concat("distributed Lanczos SVD works on the columns' Gram matrix and needs rows >= columns (",
                            m, " rows, ", n, " columns here); set SvdOptions::method = randomized"));
  progress.set_total(0);  // Spectra decides how many products it needs
  GramOperator gram(op, columns, &progress);
  const Index dim = gram.rows();
  const int k = o.rank;
  if (k >= dim) {  // Spectra needs nev < dim: fall back to the exact path
    return exact_svd(op, k);
  }
  const Index ncv = std::min<Index>(dim, std::max<Index>(2 * k + 1, k + 20));
  Spectra::SymEigsSolver<GramOperator> eigs(gram, k, ncv);
  eigs.init();
  eigs.compute(Spectra::SortRule::LargestAlge, o.lanczos_max_iterations, o.lanczos_tolerance,
               Spectra::SortRule::LargestAlge);
  // Spectra returns the converged pairs only: the others stay zero, and the status says so.
  VectorXd lambda = VectorXd::Zero(k);
  MatrixXd E = MatrixXd::Zero(dim, k);
  const VectorXd converged = eigs.eigenvalues();
  lambda.head(converged.size()) = converged;
  E.leftCols(converged.size()) = eigs.eigenvectors();
  Triplets t;
  if (eigs.info() != Spectra::CompInfo::Successful) {
    t.status = Status::NumericalIssue;
    t.problem = concat("Lanczos found ", converged.size(), " of ", k, " singular triplets in SvdOptions::lanczos_max_iterations = ",
                       o.lanczos_max_iterations, " restarts (the others are zero); raise it or set SvdOptions::method = randomized");
  }
  t.S = lambda.cwiseMax(0.0).cwiseSqrt();
  if (columns) {
    t.V = E;
    t.U = op.times(E);
    for (int j = 0; j < k; ++j) t.U.col(j) /= (t.S(j) > 0 ? t.S(j) : 1.0);
  } else {
    t.U = E;
    t.V = op.transpose_times(E);
    for (int j = 0; j < k; ++j) t.V.col(j) /= (t.S(j) > 0 ? t.S(j) : 1.0);
  }
  return t;
}

/// Block Krylov and randomized SVDs from op's column side (short_side_svd.h; a wide matrix comes
/// here as its transpose): every basis has n rows, each step is one fused product of
/// (A - 1 mean)^T (A - 1 mean), summed over the processes, and U = A V / sigma is the one
/// m-long block.
Triplets short_side_triplets(const DataOperator& op, const SvdOptions& o, ProgressReporter& progress) {
  const Index n = op.cols(), small = std::min(op.total_rows, n);
  const bool krylov = o.method == SvdMethod::BlockKrylov;
  detail::GramProducts p;
  p.dim = n;
  p.cap = small;
  p.gram = [&](const MatrixXd& X) {
    MatrixXd Y;
    if (o.float_sketches) op.A.apply_gram_sketch(X, Y);
    else op.A.apply_gram(X, Y);
    op.comm.sum(Y);
    // (A - 1 mu)^T (A - 1 mu) X = A^T A X - m mu^T (mu X), as 1^T A = m mu.
    if (op.mean) Y.noalias() -= double(op.total_rows) * op.mean->transpose() * ((*op.mean) * X);
    return Y;
  };
  p.projected_gram = [&](const MatrixXd& K) {
    const MatrixXd Z = op.times(K);
    MatrixXd H = Z.transpose() * Z;
    op.comm.sum(H);
    return H;
  };
  progress.set_total(std::size_t(detail::short_side_steps(o, o.rank, small)));
  // Rank 0's callback decides for every process; a cancelled run ends with the space it has.
  p.keep_going = [&](int i) {
    return op.comm.agree(progress.update(std::size_t(i), krylov ? "Krylov block" : "power iteration"));
  };
  detail::ShortSideResult e = detail::short_side_svd(p, o.rank, o);
  Triplets t;
  t.S = std::move(e.sigma);
  t.V = std::move(e.V);
  t.U = op.times(t.V);
  for (Index j = 0; j < t.U.cols(); ++j) t.U.col(j) /= (t.S(j) > 0 ? t.S(j) : 1.0);
  t.iterations = e.iterations;
  if (e.cancelled) {
    t.status = Status::Cancelled;
    t.problem = "cancelled by the progress callback";
  } else if (krylov && t.iterations < o.krylov_iterations) {
    t.note = concat("block Krylov stopped after ", t.iterations, " of ", o.krylov_iterations, " blocks: ",
                    e.invariant ? "the space is invariant (exact)" : "the space fills min(m, n)");
  }
  return t;
}

void fix_signs(Triplets& t) {
  for (Index j = 0; j < t.V.cols(); ++j) {
    Index i = 0;
    t.V.col(j).cwiseAbs().maxCoeff(&i);
    if (t.V(i, j) < 0) {
      t.V.col(j) *= -1;
      t.U.col(j) *= -1;
    }
  }
}


/// Columns [c0, c0 + nc) of a dense operator (either precision and layout) at double
/// precision; nullopt for the others.
std::optional<MatrixXd> dense_columns(const LinearOperator& A, Index c0, Index nc) {
  if (const auto* d = dynamic_cast<const DenseOperator<double>*>(&A)) return MatrixXd(d->matrix().middleCols(c0, nc));
  if (const auto* d = dynamic_cast<const DenseOperator<float>*>(&A)) return d->matrix().middleCols(c0, nc).cast<double>();
  if (const auto* d = dynamic_cast<const RowMajorOperator<double>*>(&A)) return MatrixXd(d->matrix().middleCols(c0, nc));
  if (const auto* d = dynamic_cast<const RowMajorOperator<float>*>(&A)) return d->matrix().middleCols(c0, nc).cast<double>();
  return std::nullopt;
}

/// ||A - W H (- 1 mean)||_F^2 by blocks of columns (exact), summed over the processes: a
/// dense matrix's own columns, another operator's by one product per 256 columns.
double operator_residual_norm2(const LinearOperator& A, const MatrixXd& W, const MatrixXd& H,
                               const Eigen::RowVectorXd& mean, const Communicator& comm) {
  constexpr Index kBlock = 256;
  double e2 = 0;
  MatrixXd R;
  for (Index c0 = 0; c0 < A.cols(); c0 += kBlock) {
    const Index nc = std::min(kBlock, A.cols() - c0);
    if (std::optional<MatrixXd> columns = dense_columns(A, c0, nc)) {
      R = std::move(*columns);
    } else {
      MatrixXd E = MatrixXd::Zero(A.cols(), nc);
      for (Index j = 0; j < nc; ++j) E(c0 + j, j) = 1;
      A.apply(E, R);
    }
    R.noalias() -= W * H.middleCols(c0, nc);
    if (mean.size()) R.rowwise() -= mean.segment(c0, nc);
    e2 += R.squaredNorm();
  }
  return comm.sum(e2);
}

}  // namespace

Factorization truncated_svd(const MatrixXd& X, const SvdOptions& options) {
  return truncated_svd(X, options, serial_communicator());
}

Factorization truncated_svd(const MatrixXd& X, const SvdOptions& options, const Communicator& comm) {
  const RowLayout rows = row_layout(comm, std::size_t(X.rows()));
  collectively(comm, [&] { require_finite(X, "SVD input", Index(rows.first)); });
  return truncated_svd(DenseOperator<double>(X), options, comm);
}

Factorization truncated_svd(const LinearOperator& A, const SvdOptions& options) {
  return truncated_svd(A, options, serial_communicator());
}

Factorization truncated_svd(const LinearOperator& A, const SvdOptions& options, const Communicator& comm) {
  const RowLayout rows = row_layout(comm, std::size_t(A.rows()));
  const Index m = Index(rows.total), n = A.cols();
  require_rows_on_every_process(comm, rows, options.center ? "PCA" : "SVD");
  collectively(comm, [&] { options.validate(m, n); });
  ThreadScope threads(options.threads);
  Stopwatch clock;
  ProgressReporter progress(options.progress, "svd", std::size_t(options.power_iterations));

  Factorization f;
  Eigen::RowVectorXd mean;
  if (options.center) {
    mean = A.transpose_times(VectorXd::Ones(A.rows())).transpose();
    comm.sum(mean.data(), std::size_t(mean.size()));
    mean /= double(m);
  }
  const DataOperator op{A, options.center ? &mean : nullptr, comm, m};

  const Index small = std::min(m, n);
  SvdMethod method = options.method;
  if (method == SvdMethod::Auto) {
    const double entries = double(m) * double(n);
    method = (entries <= 2.5e6 || options.rank > small / 4) ? SvdMethod::Exact : SvdMethod::BlockKrylov;
  }

  // The randomized methods build their spaces on the columns' side (n-row bases); a wide
  // matrix's short side is its rows, so it is taken as its transpose (a 200 x 40000 unfolding:
  // bases of 200 rows). Centered or distributed, the columns' side serves.
  const bool transpose = (method == SvdMethod::Randomized || method == SvdMethod::BlockKrylov) && !options.center &&
                         comm.size() == 1 && m < n;
  // A transposed view (a dense matrix; an HDF5 dataset) reads A once per Gram step,
  // in float sums for float32 data.
  const std::shared_ptr<const LinearOperator> view = transpose ? A.transposed_view() : nullptr;
  const Transposed At(A);
  const DataOperator op_t{view ? *view : static_cast<const LinearOperator&>(At), nullptr, comm, n};
  const DataOperator& sketched = transpose ? op_t : op;
  Triplets t;
  try {
    switch (method) {
      case SvdMethod::Exact: t = exact_svd(op, options.rank); break;
      case SvdMethod::Lanczos: t = lanczos_svd(op, options, progress); break;
      case SvdMethod::BlockKrylov:
      case SvdMethod::Randomized:
      case SvdMethod::Auto: {  // (Auto is resolved above)
        SvdOptions chosen = options;
        chosen.method = method;
        t = short_side_triplets(sketched, chosen, progress);
        break;
      }
    }
  } catch (const Cancelled&) {
    throw;
  } catch (const Error&) {
    // A NaN or an infinity in the data fails LAPACK or a sketch: name the entry where the
    // backend holds its entries (one more pass, on the error path only).
    if (const auto e = A.smallest_entry(); e && !std::isfinite(e->value))
      throw InputError(concat("SVD: entry (", e->row, ", ", e->col, ") is ", e->value, "; expected finite data"));
    throw;
  }
  if (transpose) std::swap(t.U, t.V);
  fix_signs(t);

  f.W = std::move(t.U);  // scaled in place: no second m x k block
  f.W *= t.S.asDiagonal();
  f.H = t.V.transpose();
  f.singular_values = t.S;
  if (options.center) f.mean = mean;

  // ||A - U S V^T||^2 = ||A||^2 - sum sigma_i^2 for the returned (orthonormal) triplets;
  // recompute explicitly when cancellation would dominate. An operator that does not know
  // its norm (a procedural scene) has both estimated with Gaussian probes.
  std::string error_note;
  double x2 = 0, a2 = 0, e2 = 0;
  // ||A G||^2 and ||(A - 1 mean - W H) G||^2 over 16 Gaussian probes G, divided by 16: unbiased
  // estimates of ||A||^2 and of the squared error at the cost of one product.
  auto probe = [&] {
    constexpr int kProbes = 16;
    MatrixXd G(n, kProbes);
    Rng rng(options.seed, 0x9B0B);
    for (Index j = 0; j < kProbes; ++j)
      for (Index i = 0; i < n; ++i) G(i, j) = rng.normal();
    MatrixXd AG = A.times(G);
    double sums[2] = {AG.squaredNorm(), 0};
    if (options.center) AG.rowwise() -= mean * G;
    AG.noalias() -= f.W * (f.H * G);
    sums[1] = AG.squaredNorm();
    comm.sum(sums, 2);
    return std::pair{sums[0] / kProbes, sums[1] / kProbes};
  };
  if (const std::optional<double> local2 = A.squared_norm()) {
    x2 = comm.sum(*local2);
    // ||A - 1 mean||^2 = ||A||^2 - m ||mean||^2 (one pass over A instead of two).
    a2 = options.center ? std::max(0.0, x2 - double(m) * mean.squaredNorm()) : x2;
    e2 = std::max(0.0, a2 - t.S.squaredNorm());
    if (e2 < 1e-12 * a2) {
      // Explicit residual blocks where A's columns are at hand or few (an operator applied to
      // identity blocks costs n / 256 products: a tensor's unfolding has n in the 10^5); else
      // the probes.
      if (dense_columns(A, 0, std::min<Index>(n, 1)) || n <= 4096) {
        e2 = operator_residual_norm2(A, f.W, f.H, f.mean, comm);
      } else {
        e2 = probe().second;
        error_note = " (the residual, below 1e-6 of ||A||, estimated with 16 Gaussian probes)";
      }
    }
  } else {
    std::tie(x2, e2) = probe();
    a2 = options.center ? std::max(0.0, x2 - double(m) * mean.squaredNorm()) : x2;
    error_note = " (estimated with 16 Gaussian probes)";
  }
  if (options.center && a2 > 0) f.explained_variance_ratio = t.S.array().square() / a2;

  const double rel = x2 > 0 ? std::sqrt(e2 / x2) : 0.0;
  f.summary.method = options.center ? "pca" : "svd";
  f.summary.method += "-" + std::string(to_string(method));
  f.summary.status = t.status;
  f.summary.iterations = t.iterations;
  f.summary.total_seconds = clock.seconds();
  f.summary.threads_requested = options.threads;
  f.summary.threads_used = ThreadScope::current();
  f.summary.options = options.describe();
  if (options.method != method) f.summary.set_used("svd_method", std::string(to_string(method)));
  f.summary.message = concat("rank ", options.rank, ", relative error ", rel, error_note);
  if (!t.note.empty()) f.summary.message += "; " + t.note;
  if (!t.problem.empty()) f.summary.message = t.problem + "; " + f.summary.message;
  f.history.push_back({1, 0.5 * e2, rel, f.summary.total_seconds});
  return f;
}

Factorization pca(const MatrixXd& X, SvdOptions options) { return pca(X, options, serial_communicator()); }

Factorization pca(const MatrixXd& X, SvdOptions options, const Communicator& comm) {
  options.center = true;
  return truncated_svd(X, options, comm);
}

Factorization pca(const LinearOperator& A, SvdOptions options) { return pca(A, options, serial_communicator()); }

Factorization pca(const LinearOperator& A, SvdOptions options, const Communicator& comm) {
  options.center = true;
  return truncated_svd(A, options, comm);
}

}  // namespace aptk
