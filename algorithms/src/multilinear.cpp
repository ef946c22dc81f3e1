#include "aptk/algorithms/multilinear.h"


#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"
#include "aptk/core/skinny_products.h"

#include <vector>

namespace aptk {
template <typename... A>
std::string concat_error(const A&... a) { return detail::concat(a...); }
}  // namespace aptk

namespace aptk {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMap = Eigen::Map<RowMatrix>;
using ConstRowMap = Eigen::Map<const RowMatrix>;

namespace {

struct Split {
  Index A, In, B;
};

Split split(const Shape& s, std::size_t mode) {
  return {Index(shape_product(s, 0, mode)), Index(s[mode]), Index(shape_product(s, mode + 1))};
}

template <class S>
using ConstRowMapT = Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

/// Rows (columns) of a float32 unfolding converted to double this many at a time, so that a
/// float tensor is never copied whole at double precision.
constexpr Index kCastBlock = 4096;

/// How many rows (or columns) of length `length` to widen at once: about 8 MiB of doubles.
Index widen_count(Index length) { return std::max<Index>(64, (Index(1) << 20) / std::max<Index>(1, length)); }

/// Y = T x_n M with M given as J x I_n (transposed = false) or I_n x J (true). float data are
/// widened block by block; every product and sum is double.
template <class S>
Tensor<double> product(const Tensor<S>& T, const MatrixXd& M, std::size_t mode, bool transposed) {
  APTK_CHECK(mode < T.order(), "mode ", mode, " of a tensor of order ", T.order());
  const Split p = split(T.shape(), mode);
  const Index J = transposed ? M.cols() : M.rows();
  APTK_CHECK((transposed ? M.rows() : M.cols()) == p.In, "matrix of ", M.rows(), "x", M.cols(), " for mode ", mode,
             " of size ", p.In);
  Shape ys = T.shape();
  ys[mode] = std::size_t(J);
  const MatrixXd Mt = transposed ? M : MatrixXd(M.transpose());  // I_n x J
  Tensor<double> Y(ys, T.axes());
  constexpr bool wide = std::is_same_v<S, double>;
  if ((p.A == 1 || p.B == 1) && (J <= detail::kSkinnyMaxWidth || !wide)) {
    // A thin projection of the first or last mode (or any of float32 data): Y_(n)^T = T_(n)^T M^T,
    // one product of the unfolding operator over T as stored (thin: the skinny kernels; float32
    // wider: widened blocks), laid out as Y.
    MatrixXd Z;
    UnfoldingOperator<S>(T, mode).apply_transpose(Mt, Z);  // (A B) x J
    if (p.A == 1) RowMap(Y.data(), J, p.B) = Z.transpose();
    else RowMap(Y.data(), p.A, J) = Z;
    return Y;
  }
  if constexpr (wide) {  // wide products of float64 data: GEMM straight into Y
    if (p.B == 1) {
      RowMap(Y.data(), p.A, J).noalias() = ConstRowMap(T.data(), p.A, p.In) * Mt;
      return Y;
    }
    if (p.A == 1) {
      RowMap(Y.data(), J, p.B).noalias() = Mt.transpose() * ConstRowMap(T.data(), p.In, p.B);
      return Y;
    }
  }
  const MatrixXd Mj = Mt.transpose();  // J x I_n
#pragma omp parallel for schedule(static) if (p.A > 1)
  for (Index a = 0; a < p.A; ++a) {
    ConstRowMapT<S> t(T.data() + a * p.In * p.B, p.In, p.B);
    RowMap y(Y.data() + a * J * p.B, J, p.B);
    if constexpr (std::is_same_v<S, double>) {
      y.noalias() = Mj * t;
    } else {
      const Index w = widen_count(p.In);
      for (Index b0 = 0; b0 < p.B; b0 += w) {
        const Index nb = std::min(w, p.B - b0);
        y.middleCols(b0, nb).noalias() = Mj * MatrixXd(t.middleCols(b0, nb).template cast<double>());
      }
    }
  }
  return Y;
}

}  // namespace

Tensor<double> mode_product(const Tensor<double>& T, const MatrixXd& M, std::size_t mode) {
  return product(T, M, mode, false);
}

Tensor<double> mode_product_transposed(const Tensor<double>& T, const MatrixXd& M, std::size_t mode) {
  return product(T, M, mode, true);
}

Tensor<double> mode_product_transposed(const Tensor<float>& T, const MatrixXd& M, std::size_t mode) {
  return product(T, M, mode, true);
}

namespace {
// dsyrk_ is declared by Eigen's blas.h (EIGEN_USE_BLAS); LAPACK's dsyevr_ is not.
extern "C" {
void dsyevr_(const char* jobz, const char* range, const char* uplo, const int* n, double* a, const int* lda,
             const double* vl, const double* vu, const int* il, const int* iu, const double* abstol, int* m, double* w,
             double* z, const int* ldz, int* isuppz, double* work, const int* lwork, int* iwork, const int* liwork,
             int* info);
void dsyevd_(const char* jobz, const char* uplo, const int* n, double* a, const int* lda, double* w, double* work,
             const int* lwork, int* iwork, const int* liwork, int* info);
}

/// G (lower) += beta-accumulated M^T M (trans = 'T', M is k x n column-major) or M M^T ('N', n x k).
void syrk(MatrixXd& G, const double* M, int n, int k, int ld, char trans, double beta) {
  const double alpha = 1.0;
  const char uplo = 'L';
  const int ldc = int(G.rows());
  dsyrk_(&uplo, &trans, &n, &k, &alpha, M, &ld, &beta, G.data(), &ldc);
}
}  // namespace

namespace {

template <class S>
MatrixXd gram(const Tensor<S>& T, std::size_t mode) {
  APTK_CHECK(mode < T.order(), "mode ", mode, " of a tensor of order ", T.order());
  const Split p = split(T.shape(), mode);
  const int In = int(p.In);
  MatrixXd G = MatrixXd::Zero(p.In, p.In);
  constexpr bool wide = std::is_same_v<S, double>;  // read in place; float is widened in blocks
  if (p.A == 1) {
    // T_(n) is the row-major I_n x B matrix, i.e. the column-major B x I_n matrix M: G = M^T M.
    if constexpr (wide) {
      syrk(G, T.data(), In, int(p.B), int(p.B), 'T', 0.0);
    } else {
      const Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>, 0, Eigen::OuterStride<>> m(
          T.data(), p.B, p.In, Eigen::OuterStride<>(p.B));
      for (Index r0 = 0; r0 < p.B; r0 += kCastBlock) {
        const Index w = std::min(kCastBlock, p.B - r0);
        const MatrixXd block = m.middleRows(r0, w).template cast<double>();
        syrk(G, block.data(), In, int(w), int(w), 'T', 1.0);
      }
    }
  } else if (p.B == 1) {
    // Row-major A x I_n is the column-major I_n x A matrix M: G = M M^T.
    if constexpr (wide) {
      syrk(G, T.data(), In, int(p.A), In, 'N', 0.0);
    } else {
      const Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>> m(T.data(), p.In, p.A);
      for (Index c0 = 0; c0 < p.A; c0 += kCastBlock) {
        const Index w = std::min(kCastBlock, p.A - c0);
        const MatrixXd block = m.middleCols(c0, w).template cast<double>();
        syrk(G, block.data(), In, int(w), In, 'N', 1.0);
      }
    }
  } else {
    // Sum over the slices T_a (row-major I_n x B = column-major B x I_n). Slices are
    // gathered side by side into panels wide enough for an efficient rank-k update.
    const Index per_panel = std::max<Index>(1, Index(2048) / p.B);
    MatrixXd S_(p.In, std::min(p.A, per_panel) * p.B);
    for (Index a0 = 0; a0 < p.A; a0 += per_panel) {
      const Index a1 = std::min(p.A, a0 + per_panel);
      if (a1 - a0 == 1 && p.B >= 2048) {
        if constexpr (wide) {
          syrk(G, T.data() + a0 * p.In * p.B, In, int(p.B), int(p.B), 'T', 1.0);
        } else {  // the slice widened 2048 columns at a time
          const ConstRowMapT<S> slice(T.data() + a0 * p.In * p.B, p.In, p.B);
          for (Index b0 = 0; b0 < p.B; b0 += 2048) {
            const Index nb = std::min<Index>(2048, p.B - b0);
            S_.leftCols(nb) = slice.middleCols(b0, nb).template cast<double>();
            syrk(G, S_.data(), In, int(nb), In, 'N', 1.0);
          }
        }
        continue;
      }
      const Index width = (a1 - a0) * p.B;
#pragma omp parallel for schedule(static)
      for (Index a = a0; a < a1; ++a)
        S_.middleCols((a - a0) * p.B, p.B) = ConstRowMapT<S>(T.data() + a * p.In * p.B, p.In, p.B).template cast<double>();
      syrk(G, S_.data(), In, int(width), In, 'N', 1.0);
    }
  }
  return G.selfadjointView<Eigen::Lower>();
}

}  // namespace

MatrixXd unfolding_gram(const Tensor<double>& T, std::size_t mode) { return gram(T, mode); }
MatrixXd unfolding_gram(const Tensor<float>& T, std::size_t mode) { return gram(T, mode); }

double squared_norm(const Tensor<float>& T) {
  // In double, in fixed blocks: the same sum for any thread count.
  const Index n = Index(T.size()), blocks = (n + kCastBlock * 16 - 1) / (kCastBlock * 16);
  std::vector<double> partial(std::size_t(std::max<Index>(blocks, 1)), 0.0);
#pragma omp parallel for schedule(static)
  for (Index b = 0; b < blocks; ++b) {
    const Index first = b * kCastBlock * 16, count = std::min(kCastBlock * 16, n - first);
    partial[std::size_t(b)] = Eigen::Map<const Eigen::VectorXf>(T.data() + first, count).template cast<double>().squaredNorm();
  }
  double sum = 0;
  for (double v : partial) sum += v;
  return sum;
}

template <class S>
UnfoldingOperator<S>::UnfoldingOperator(const Tensor<S>& T, std::size_t mode, std::optional<double> squared_norm)
    : T_(T), mode_(mode), squared_norm_(squared_norm) {
  APTK_CHECK(mode < T.order(), "mode ", mode, " of a tensor of order ", T.order());
  const Split p = split(T.shape(), mode);
  A_ = p.A;
  In_ = p.In;
  B_ = p.B;
}

template <class S>
void UnfoldingOperator<S>::apply(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, cols(), "T_(n) X");
  // The first and last modes' unfoldings are the transposes of tall matrices in T's storage
  // (column-major B x I_n, row-major A x I_n): the skinny kernels' shape.
  if constexpr (std::is_same_v<S, float>) {
    if ((A_ == 1 || B_ == 1) && X.cols() > detail::kSkinnyMaxWidth) {
      // Wider than the skinny kernels: Y = M^T X over the tall view M's rows, widened in blocks
      // and summed in block order.
      const Index R = A_ * B_, w = widen_count(In_);
      Y = MatrixXd::Zero(In_, X.cols());
      for (Index r0 = 0; r0 < R; r0 += w)
        Y.noalias() += tall_rows(r0, std::min(w, R - r0)).transpose() * X.middleRows(r0, std::min(w, R - r0));
      return;
    }
  }
  if (A_ == 1) return DenseOperator<S>(T_.data(), B_, In_, nullptr).apply_transpose(X, Y);
  if (B_ == 1) return RowMajorOperator<S>(T_.data(), A_, In_, nullptr).apply_transpose(X, Y);
  // Y = sum_a T_a X_a over the row-major In x B slices T_a, in chunks of consecutive slices whose
  // partial sums are added in chunk order: the same sums on any number of threads.
  const Index chunks = std::min<Index>(A_, 16), p = X.cols();
  std::vector<MatrixXd> partial(std::size_t(chunks), MatrixXd::Zero(In_, p));
#pragma omp parallel for schedule(static)
  for (Index c = 0; c < chunks; ++c)
    for (Index a = c * A_ / chunks; a < (c + 1) * A_ / chunks; ++a) {
      const ConstRowMapT<S> slice(T_.data() + a * In_ * B_, In_, B_);
      if constexpr (std::is_same_v<S, double>) {
        partial[std::size_t(c)].noalias() += slice * X.middleRows(a * B_, B_);
      } else {  // widened a few columns of the slice at a time
        const Index w = widen_count(In_);
        for (Index b0 = 0; b0 < B_; b0 += w) {
          const Index nb = std::min(w, B_ - b0);
          partial[std::size_t(c)].noalias() +=
              MatrixXd(slice.middleCols(b0, nb).template cast<double>()) * X.middleRows(a * B_ + b0, nb);
        }
      }
    }
  Y = std::move(partial[0]);
  for (Index c = 1; c < chunks; ++c) Y += partial[std::size_t(c)];
}

template <class S>
void UnfoldingOperator<S>::apply_transpose(const Eigen::Ref<const MatrixXd>& X, MatrixXd& Y) const {
  require_rows(X, rows(), "T_(n)^T X");
  if constexpr (std::is_same_v<S, float>) {
    if ((A_ == 1 || B_ == 1) && X.cols() > detail::kSkinnyMaxWidth) {  // M X, block by block
      const Index R = A_ * B_, w = widen_count(In_);
      Y.resize(R, X.cols());
#pragma omp parallel for schedule(static)
      for (Index r0 = 0; r0 < R; r0 += w)
        Y.middleRows(r0, std::min(w, R - r0)).noalias() = tall_rows(r0, std::min(w, R - r0)) * X;
      return;
    }
  }
  if (A_ == 1) return DenseOperator<S>(T_.data(), B_, In_, nullptr).apply(X, Y);
  if (B_ == 1) return RowMajorOperator<S>(T_.data(), A_, In_, nullptr).apply(X, Y);
  Y.resize(cols(), X.cols());
#pragma omp parallel for schedule(static)
  for (Index a = 0; a < A_; ++a) {
    const ConstRowMapT<S> slice(T_.data() + a * In_ * B_, In_, B_);
    if constexpr (std::is_same_v<S, double>) {
      Y.middleRows(a * B_, B_).noalias() = slice.transpose() * X;
    } else {
      const Index w = widen_count(In_);
      for (Index b0 = 0; b0 < B_; b0 += w) {
        const Index nb = std::min(w, B_ - b0);
        Y.middleRows(a * B_ + b0, nb).noalias() = MatrixXd(slice.middleCols(b0, nb).template cast<double>()).transpose() * X;
      }
    }
  }
}

namespace {

/// T_(n)'s columns are visited in this many fixed chunks (in parallel), each chunk's blocks in
/// order; the chunks' partial results, added in chunk order, are the same on any thread count.
constexpr Index kColumnChunks = 16;

/// Visits T_(n) a block of columns at a time, each block transposed, M_b (count x I_n), as it
/// lies in T: a column-major view with T's stride, or row-major rows of the last mode's
/// A x I_n matrix, detail::gram_block_rows(I_n) of them: the two products of a Gram pass find
/// the block in cache, so T is read once. visit(chunk, M_b).
template <class S, class Visit>
void visit_column_blocks(const S* data, Index A, Index In, Index B, Visit&& visit) {
  const Index nb = detail::gram_block_rows(In);
  // Work items: blocks of columns within a slice (row-major I_n x B); with B = 1, blocks of
  // rows of the row-major A x I_n matrix.
  const Index per_slice = B > 1 ? (B + nb - 1) / nb : 1;
  const Index items = B > 1 ? A * per_slice : (A + nb - 1) / nb;
  const Index chunks = std::min(kColumnChunks, items);
#pragma omp parallel for schedule(static)
  for (Index c = 0; c < chunks; ++c)
    for (Index item = c * items / chunks; item < (c + 1) * items / chunks; ++item) {
      if (B > 1) {
        const Index a = item / per_slice, b0 = (item % per_slice) * nb;
        const Eigen::Map<const detail::MatrixT<S>, 0, Eigen::OuterStride<>> slice(data + a * In * B, B, In,
                                                                                  Eigen::OuterStride<>(B));
        visit(c, Eigen::Ref<const detail::MatrixT<S>>(slice.middleRows(b0, std::min(nb, B - b0))));
      } else {
        const Index first = item * nb;
        visit(c, Eigen::Ref<const detail::RowMatrixT<S>>(
                     ConstRowMapT<S>(data, A, In).middleRows(first, std::min(nb, A - first))));
      }
    }
}

MatrixXd sum_in_order(std::vector<MatrixXd>& partial) {
  MatrixXd sum = std::move(partial[0]);
  for (std::size_t c = 1; c < partial.size(); ++c) sum += partial[c];
  return sum;
}

}  // namespace

template <class S>
MatrixXd UnfoldingOperator<S>::gram_times(const Eigen::Ref<const MatrixXd>& X, bool sketch) const {
  require_rows(X, rows(), "T_(n) T_(n)^T X");
  const detail::Sums sums = sketch ? detail::Sums::FloatChunks : detail::Sums::Double;
  // Summed as (X^T T_(n) T_(n)^T)^T: the skinny kernels' Z^T M_b.
  std::vector<MatrixXd> partial(std::size_t(kColumnChunks), MatrixXd::Zero(X.cols(), In_));
  visit_column_blocks(T_.data(), A_, In_, B_,
                      [&](Index c, const auto& Mb) { detail::add_block_gram<S>(Mb, X, partial[std::size_t(c)], sums); });
  return sum_in_order(partial).transpose();
}

template <class S>
MatrixXd UnfoldingOperator<S>::projected_gram(const Eigen::Ref<const MatrixXd>& X) const {
  require_rows(X, rows(), "(T_(n)^T X)^T (T_(n)^T X)");
  std::vector<MatrixXd> partial(std::size_t(kColumnChunks), MatrixXd::Zero(X.cols(), X.cols()));
  visit_column_blocks(T_.data(), A_, In_, B_, [&](Index c, const auto& Mb) {
    detail::add_block_projected_gram<S>(Mb, X, partial[std::size_t(c)]);
  });
  return sum_in_order(partial);
}

template <class S>
MatrixXd UnfoldingOperator<S>::tall_rows(Index first, Index count) const {
  // The first mode's unfolding transposed is column-major B x I_n, the last's row-major A x I_n.
  if (A_ == 1)
    return Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>>(T_.data(), B_, In_)
        .middleRows(first, count)
        .template cast<double>();
  return ConstRowMapT<S>(T_.data(), A_, In_).middleRows(first, count).template cast<double>();
}

template <class S>
std::optional<double> UnfoldingOperator<S>::squared_norm() const {
  return squared_norm_ ? *squared_norm_ : aptk::squared_norm(T_);
}

template <class S>
std::string UnfoldingOperator<S>::describe() const {
  return detail::concat("the mode-", mode_, " unfolding (", In_, " x ", A_ * B_, ") of a ",
                        std::is_same_v<S, float> ? "float32" : "float64", " tensor of shape ",
                        shape_to_string(T_.shape()));
}

template class UnfoldingOperator<float>;
template class UnfoldingOperator<double>;

double squared_norm(const Tensor<double>& T) {
  return Eigen::Map<const Eigen::VectorXd>(T.data(), Index(T.size())).squaredNorm();
}

void leading_singular_vectors(const MatrixXd& gram, int r, MatrixXd& U, Eigen::VectorXd& sigma) {
  const int n = int(gram.rows());
  APTK_CHECK(r >= 0 && r <= n, "rank ", r, " of a ", n, "x", n, " Gram matrix");
  // LAPACK's reductions of a small matrix run faster on one thread (n = 200: 2.2 ms against
  // 4.3 ms on two).
  ThreadScope one(n <= 1024 ? 1 : 0);
  const char uplo = 'L';
  const double abstol = 0, vl = 0, vu = 0;
  int m = 0, info = 0, lwork = -1, liwork = -1, iwork_query = 0;
  double work_query = 0;
  std::vector<int> isuppz(std::size_t(2 * std::max(1, n)));
  auto fail = [&] {
    throw NumericalError(concat_error("eigen-decomposition of a Gram matrix failed (LAPACK info ", info, ")"));
  };
  // MRRR (dsyevr): the eigenvalues alone, or with the eigenvectors il..iu.
  auto run = [&](char jobz, char range, int il, int iu, VectorXd& w, MatrixXd* z) {
    MatrixXd A = gram;
    w.resize(n);
    const int ldz = std::max(1, n);
    MatrixXd Z(z ? n : 1, z ? std::max(1, iu - il + 1) : 1);
    lwork = -1;
    liwork = -1;
    dsyevr_(&jobz, &range, &uplo, &n, A.data(), &n, &vl, &vu, &il, &iu, &abstol, &m, w.data(), Z.data(), &ldz,
            isuppz.data(), &work_query, &lwork, &iwork_query, &liwork, &info);
    lwork = int(work_query);
    liwork = iwork_query;
    std::vector<double> work(std::size_t(std::max(1, lwork)));
    std::vector<int> iwork(std::size_t(std::max(1, liwork)));
    dsyevr_(&jobz, &range, &uplo, &n, A.data(), &n, &vl, &vu, &il, &iu, &abstol, &m, w.data(), Z.data(), &ldz,
            isuppz.data(), work.data(), &lwork, iwork.data(), &liwork, &info);
    if (info != 0) fail();
    if (z) *z = Z.leftCols(m);
  };
  if (4 * r >= n && n > 0) {
    // Most of the vectors: one divide-and-conquer call (dsyevd) for all pairs.
    const char jobz = 'V';
    MatrixXd A = gram;
    VectorXd w(n);
    lwork = -1;
    liwork = -1;
    dsyevd_(&jobz, &uplo, &n, A.data(), &n, w.data(), &work_query, &lwork, &iwork_query, &liwork, &info);
    lwork = int(work_query);
    liwork = iwork_query;
    std::vector<double> work(std::size_t(std::max(1, lwork)));
    std::vector<int> iwork(std::size_t(std::max(1, liwork)));
    dsyevd_(&jobz, &uplo, &n, A.data(), &n, w.data(), work.data(), &lwork, iwork.data(), &liwork, &info);
    if (info != 0) fail();
    sigma = w.reverse().cwiseMax(0.0).cwiseSqrt();  // decreasing
    U = A.rightCols(r).rowwise().reverse();
  } else {
    VectorXd all;
    run('N', 'A', 1, n, all, nullptr);
    sigma = all.head(m).reverse().cwiseMax(0.0).cwiseSqrt();  // decreasing
    U.resize(n, r);
    if (r > 0) {
      VectorXd w;
      MatrixXd Z;
      run('V', 'I', n - r + 1, n, w, &Z);  // ascending: the last column is the leading vector
      U = Z.rowwise().reverse();
    }
  }
  largest_entry_positive(U);
}

void largest_entry_positive(MatrixXd& U) {
  for (Index j = 0; j < U.cols(); ++j) {
    Index i = 0;
    U.col(j).cwiseAbs().maxCoeff(&i);
    if (U(i, j) < 0) U.col(j) *= -1;
  }
}

}  // namespace aptk
