// Every LinearOperator backend of aptk::core against the dense product it stands for.
#include <gtest/gtest.h>
#include <omp.h>

#include <limits>
#include <string>
#include <vector>

#include "../test_util.h"
#include "aptk/core/error.h"
#include "aptk/core/h5_matrix_operator.h"
#include "aptk/core/h5file.h"
#include "aptk/core/linear_operator.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;

/// A X, A^T X and A^T A X for widths 1 (a vector), 3, 13 and 26 (the skinny kernels' tile
/// shapes) and 40 (GEMM), against the dense matrix, to `tol` relative to the product's norm.
void expect_products(const LinearOperator& A, const MatrixXd& dense, double tol) {
  ASSERT_EQ(A.rows(), dense.rows());
  ASSERT_EQ(A.cols(), dense.cols());
  for (Eigen::Index p : {1, 3, 13, 26, 40}) {
    const MatrixXd X = test::gaussian(dense.cols(), p, unsigned(p)), Z = test::gaussian(dense.rows(), p, unsigned(p + 7));
    const MatrixXd AX = dense * X, AtZ = dense.transpose() * Z;
    EXPECT_LE((A.times(X) - AX).norm(), tol * AX.norm()) << A.describe() << ", width " << p;
    EXPECT_LE((A.transpose_times(Z) - AtZ).norm(), tol * AtZ.norm()) << A.describe() << ", width " << p;
    MatrixXd G;
    A.apply_gram(X, G);
    const MatrixXd AtAX = dense.transpose() * AX;
    EXPECT_LE((G - AtAX).norm(), tol * AtAX.norm()) << A.describe() << ", width " << p;
  }
  EXPECT_LE((A.to_dense() - dense).norm(), tol * dense.norm()) << A.describe();
  if (const auto n2 = A.squared_norm()) {
    EXPECT_NEAR(*n2, dense.squaredNorm(), tol * dense.squaredNorm()) << A.describe();
  }
  // A block of the wrong height is bad input, named.
  EXPECT_THROW(A.times(MatrixXd::Zero(dense.cols() + 1, 1)), InputError);
  EXPECT_THROW(A.transpose_times(MatrixXd::Zero(dense.rows() + 1, 1)), InputError);
  MatrixXd G;
  EXPECT_THROW(A.apply_gram(MatrixXd::Zero(dense.cols() + 1, 1), G), InputError);
}

TEST(LinearOperator, DenseDoubleIsAViewAndMatchesTheProduct) {
  const MatrixXd D = test::gaussian(137, 61, 1);
  const DenseOperator<double> view(D);
  EXPECT_EQ(view.matrix().data(), D.data());  // no copy
  expect_products(view, D, 1e-13);
  const DenseOperator<double> owned{MatrixXd(D)};
  EXPECT_NE(owned.matrix().data(), D.data());
  expect_products(owned, D, 1e-13);
}

TEST(LinearOperator, DenseFloatAccumulatesInDouble) {
  const Eigen::MatrixXf F = test::gaussian(300, 257, 2).cast<float>();  // several row and column blocks
  const MatrixXd D = F.cast<double>();
  // The float data are exact in double: products agree to double round-off, not float's.
  expect_products(DenseOperator<float>(F), D, 1e-13);
}

TEST(LinearOperator, RowMajorMatchesTheProduct) {
  // numpy's and HDF5's order, used where it lies: the row-major kernels stream each row.
  const MatrixXd D = test::gaussian(1500, 45, 13);
  const Eigen::Matrix<float, -1, -1, Eigen::RowMajor> F = D.cast<float>();
  expect_products(RowMajorOperator<float>(F), F.cast<double>(), 1e-13);
  const Eigen::Matrix<double, -1, -1, Eigen::RowMajor> R = D;
  expect_products(RowMajorOperator<double>(R), D, 1e-13);
  // A view of someone else's buffer, kept alive by its owner.
  auto buffer = std::make_shared<std::vector<double>>(R.data(), R.data() + R.size());
  const RowMajorOperator<double> view(buffer->data(), R.rows(), R.cols(), buffer);
  buffer.reset();
  expect_products(view, D, 1e-13);
  Eigen::Index r = 0, c = 0;
  const double low = D.minCoeff(&r, &c);
  EXPECT_EQ(view.smallest_entry()->value, low);
  EXPECT_EQ(view.smallest_entry()->row, r);
  EXPECT_EQ(view.smallest_entry()->col, c);
}

template <class Scalar, int Layout>
void expect_transposed_view(const Eigen::Matrix<Scalar, -1, -1, Layout>& M) {
  // A dense matrix's transpose is the other layout over the same entries: no copy, the
  // products of M^T, and the storage kept alive when the operator owned it.
  constexpr int other = Layout == Eigen::RowMajor ? Eigen::ColMajor : Eigen::RowMajor;
  const MatrixXd T = M.template cast<double>().transpose();
  const DenseOperator<Scalar, Layout> view(M);
  const auto t = view.transposed_view();
  ASSERT_NE(t, nullptr);
  const auto* dense = dynamic_cast<const DenseOperator<Scalar, other>*>(t.get());
  ASSERT_NE(dense, nullptr) << t->describe();
  EXPECT_EQ(dense->matrix().data(), M.data());
  expect_products(*t, T, 1e-13);
  auto owned = std::make_unique<DenseOperator<Scalar, Layout>>(Eigen::Matrix<Scalar, -1, -1, Layout>(M));
  const auto kept = owned->transposed_view();
  owned.reset();
  expect_products(*kept, T, 1e-13);
}

TEST(LinearOperator, DenseTransposedViewIsTheOtherLayoutOverTheSameEntries) {
  const MatrixXd D = test::gaussian(45, 700, 21);  // wide, as the SVD takes its transpose
  expect_transposed_view<double, Eigen::ColMajor>(D);
  expect_transposed_view<float, Eigen::ColMajor>(D.cast<float>());
  expect_transposed_view<double, Eigen::RowMajor>(D);
  expect_transposed_view<float, Eigen::RowMajor>(D.cast<float>());
  // Backends without such a view say so.
  const SparseOperator csr(D.sparseView());
  EXPECT_EQ(csr.transposed_view(), nullptr);
}

TEST(LinearOperator, FloatAndDoubleKernelsAgreeBitForBit) {
  // float entries are exact in double and the skinny kernels sum in the same order for
  // both types, so a float matrix and its double copy give identical products.
  const Eigen::MatrixXf F = test::gaussian(1000, 37, 9).cast<float>();
  const MatrixXd D = F.cast<double>(), X = test::gaussian(37, 6, 10), Z = test::gaussian(1000, 6, 11);
  EXPECT_EQ(DenseOperator<float>(F).times(X), DenseOperator<double>(D).times(X));
  EXPECT_EQ(DenseOperator<float>(F).transpose_times(Z), DenseOperator<double>(D).transpose_times(Z));
}

TEST(LinearOperator, FloatSumsStayWithinTheirErrorBound) {
  // apply_gram_sketch of float32 data sums in float, folding each sum into double every 64
  // terms: each of its two products (Z = D X, then D^T Z) is within 66 u (u = 2^-24, rounding
  // the thin side and 64 float additions) of the sum of its terms' magnitudes, so the sketch is
  // within twice that of |D|^T |D| |X| against the exact product of the same values. 300
  // columns and 1000 rows: several chunks and a partial one. Both layouts, and the tile widths
  // of both instruction sets.
  constexpr double u = 0x1p-24, bound = 2 * 66 * u;
  const Eigen::MatrixXf F = (test::gaussian(1000, 300, 21).array() + 0.5).matrix().cast<float>();
  const Eigen::Matrix<float, -1, -1, Eigen::RowMajor> R = F;
  const MatrixXd D = F.cast<double>(), Dabs = D.cwiseAbs();
  const DenseOperator<float> dense(F);
  const RowMajorOperator<float> rows(R);
  double largest = 0;  // of the error over its scale: float sums do round
  for (Eigen::Index p : {1, 6, 13, 26, 32}) {
    const MatrixXd X = test::gaussian(300, p, unsigned(p));
    const MatrixXd scale = Dabs.transpose() * (Dabs * X.cwiseAbs()), exact = D.transpose() * (D * X);
    MatrixXd G;
    for (const LinearOperator* A : {static_cast<const LinearOperator*>(&dense), static_cast<const LinearOperator*>(&rows)}) {
      A->apply_gram_sketch(X, G);
      EXPECT_TRUE(((G - exact).cwiseAbs().array() <= bound * scale.array()).all()) << A->describe() << ", width " << p;
      largest = std::max(largest, ((G - exact).cwiseAbs().array() / scale.array()).maxCoeff());
    }
    // float64 data ignore the request: the double product, as apply_gram gives it.
    MatrixXd G64;
    DenseOperator<double>(D).apply_gram_sketch(X, G);
    DenseOperator<double>(D).apply_gram(X, G64);
    EXPECT_EQ(G, G64);
  }
#if defined(__AVX2__) && defined(__FMA__)
  EXPECT_GT(largest, 1e-3 * u) << "the float sums ran in double";
#endif
}

TEST(LinearOperator, SmallestEntryNamesItsPlace) {
  MatrixXd D = test::uniform(30, 20, 12);
  D(17, 4) = -0.25;
  const auto e = DenseOperator<double>(D).smallest_entry();
  ASSERT_TRUE(e);
  EXPECT_EQ(e->value, -0.25);
  EXPECT_EQ(e->row, 17);
  EXPECT_EQ(e->col, 4);
  const Eigen::MatrixXf F = D.cast<float>();
  EXPECT_EQ(DenseOperator<float>(F).smallest_entry()->row, 17);
  D(3, 9) = std::nan("");  // a NaN wins, wherever it is
  EXPECT_TRUE(std::isnan(DenseOperator<double>(D).smallest_entry()->value));
  EXPECT_EQ(DenseOperator<double>(D).smallest_entry()->row, 3);
  // CSR: stored entries and the implicit zeros both count.
  MatrixXd S = MatrixXd::Constant(4, 5, 2.0);
  S(2, 3) = 0;
  SparseOperator::Csr csr = S.sparseView();
  auto s = SparseOperator(csr).smallest_entry();
  EXPECT_EQ(s->value, 0.0);
  EXPECT_EQ(s->row, 2);
  EXPECT_EQ(s->col, 3);
  S(1, 1) = -1;
  csr = S.sparseView();
  s = SparseOperator(csr).smallest_entry();
  EXPECT_EQ(s->value, -1.0);
  EXPECT_EQ(s->row, 1);
}

TEST(LinearOperator, CsrMatchesTheProduct) {
  MatrixXd D = test::uniform(90, 70, 3);
  D = (D.array() > 0.8).select(D, 0.0);
  const SparseOperator S{SparseOperator::Csr(D.sparseView())};
  EXPECT_EQ(S.matrix().nonZeros(), (D.array() != 0).count());
  expect_products(S, D, 1e-14);
}

TEST(LinearOperator, ResultsDoNotDependOnTheThreadCount) {
  const MatrixXd D = test::gaussian(700, 90, 4);
  const MatrixXd X = test::gaussian(90, 5, 5);
  const int before = omp_get_max_threads();
  // product(A, X, Y) on one thread and on two: the same bits.
  auto expect_same_bits = [&](const LinearOperator& A, auto product) {
    MatrixXd serial, parallel;
    omp_set_num_threads(1);
    product(A, X, serial);
    omp_set_num_threads(2);
    product(A, X, parallel);
    EXPECT_EQ(serial, parallel) << A.describe();
  };
  const auto apply = [](const LinearOperator& A, const MatrixXd& X, MatrixXd& Y) { A.apply(X, Y); };
  const auto gram = [](const LinearOperator& A, const MatrixXd& X, MatrixXd& Y) { A.apply_gram(X, Y); };
  const Eigen::MatrixXf F = D.cast<float>();
  expect_same_bits(DenseOperator<float>(F), apply);
  expect_same_bits(SparseOperator{SparseOperator::Csr(D.sparseView())}, apply);
  // A^T A X sums blocks of 364 rows in fixed chunks: 9 blocks, both layouts.
  const MatrixXd T = test::gaussian(3000, 90, 6);
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> R = T.cast<float>();
  expect_same_bits(DenseOperator<double>(T), gram);
  expect_same_bits(RowMajorOperator<float>(R.data(), R.rows(), R.cols(), nullptr), gram);
  // CSR's A^T X and A^T A X scatter each chunk of rows into its own sum, added in chunk order.
  const MatrixXd S = (test::uniform(3000, 90, 7).array() > 0.7).select(T, 0.0);
  const SparseOperator csr{SparseOperator::Csr(S.sparseView())};
  expect_same_bits(csr, gram);
  expect_same_bits(csr, apply);
  const MatrixXd Z = test::gaussian(3000, 5, 8);
  MatrixXd serial, parallel;
  omp_set_num_threads(1);
  csr.apply_transpose(Z, serial);
  omp_set_num_threads(2);
  csr.apply_transpose(Z, parallel);
  EXPECT_EQ(serial, parallel);
  omp_set_num_threads(before);
}

/// A float32 tensor of `shape` whose row-major unfolding (numpy's reshape) is `values`.
Tensor<float> unfolded_as_float(const Shape& shape, std::vector<std::string> axes, const MatrixXd& values) {
  Tensor<float> t(shape, std::move(axes));
  for (Eigen::Index i = 0; i < values.rows(); ++i)
    for (Eigen::Index j = 0; j < values.cols(); ++j) t[std::size_t(i * values.cols() + j)] = float(values(i, j));
  return t;
}

TEST(H5MatrixOperator, StreamsAnUnfoldedDatasetInBlocks) {
  test::TempDir dir;
  // 12 x 5 x 7 float32 with rows = the first two axes: 60 x 7, read 3 indices of axis 0 at a time.
  const MatrixXd values = test::gaussian(60, 7, 6);
  const Tensor<float> t = unfolded_as_float({12, 5, 7}, {"y", "x", "c"}, values);
  {
    h5::File f = h5::File::create(dir.file("t.h5"));
    f.write("/t", t);
  }
  H5MatrixOptions o;
  o.row_axes = 2;
  o.block_bytes = 3 * 5 * 7 * sizeof(float);  // as stored: read as float32
  const H5MatrixOperator A(dir.file("t.h5"), "/t", o);
  EXPECT_EQ(A.block_rows(), 15);
  expect_products(A, values.cast<float>().cast<double>(), 1e-13);
  Eigen::Index r = 0, c = 0;
  const double low = values.cast<float>().cast<double>().minCoeff(&r, &c);
  const auto e = A.smallest_entry();
  EXPECT_EQ(e->value, low);
  EXPECT_EQ(e->row, r);
  EXPECT_EQ(e->col, c);
  o.row_axes = 3;
  EXPECT_THROW(H5MatrixOperator(dir.file("t.h5"), "/t", o), InputError);  // no column axes left
  o.row_axes = 1;
  o.block_bytes = 8;
  EXPECT_THROW(H5MatrixOperator(dir.file("t.h5"), "/t", o), InputError);  // not one row
  EXPECT_THROW(H5MatrixOperator(dir.file("t.h5"), "/missing"), InputError);
}

TEST(H5MatrixOperator, NamesANonFiniteEntryByItsIndex) {
  test::TempDir dir;
  Tensor<double> t({4, 3});
  t[7] = std::nan("");
  {
    h5::File f = h5::File::create(dir.file("n.h5"));
    f.write("/n", t);
  }
  const H5MatrixOperator A(dir.file("n.h5"), "/n");
  try {
    A.times(MatrixXd::Ones(3, 1));
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("entry (2, 1) is nan"), std::string::npos) << e.what();
  }
}

TEST(H5MatrixOperator, TransposedViewReadsSlabsOfWholeColumnsAndWholeChunks) {
  test::TempDir dir;
  // 6 x 4 x 5 float32 with rows = the first axis: 6 x 20, its transpose read in slabs of
  // indices of axis 1 (5 columns of A each).
  const MatrixXd values = test::gaussian(6, 20, 9);
  const Tensor<float> t = unfolded_as_float({6, 4, 5}, {"c", "y", "x"}, values);
  h5::WriteOptions contiguous, whole_rows, small_chunks;
  contiguous.compress_above_bytes = std::numeric_limits<std::size_t>::max();
  whole_rows.compress_above_bytes = small_chunks.compress_above_bytes = 0;
  small_chunks.chunk_bytes = 2 * 5 * sizeof(float);  // chunks of 1 x 2 x 5: two indices of axis 1
  {
    h5::File f = h5::File::create(dir.file("w.h5"));
    f.write("/w", t, contiguous);
    f.write("/r", t, whole_rows);
    f.write("/k", t, small_chunks);
    ASSERT_EQ(f.info("/k").chunk, Shape({1, 2, 5}));
    ASSERT_EQ(f.info("/r").chunk, Shape({6, 4, 5}));
  }
  const MatrixXd D = values.cast<float>().cast<double>();
  const std::size_t index_bytes = 6 * 5 * sizeof(float);
  H5MatrixOptions o;
  o.row_axes = 1;
  for (const std::size_t indices : {1, 3}) {  // slabs of 1 (four), then of 3 and 1
    o.block_bytes = index_bytes * indices + index_bytes / 2;
    const H5MatrixOperator A(dir.file("w.h5"), "/w", o);
    const auto At = A.transposed_view();
    ASSERT_NE(At, nullptr);
    expect_products(*At, D.transpose(), 1e-13);
    MatrixXd sketched;
    const MatrixXd X = test::gaussian(6, 13, 3), exact = D * (D.transpose() * X);
    At->apply_gram_sketch(X, sketched);
    EXPECT_LE((sketched - exact).norm(), 1e-6 * exact.norm());
  }
  // Chunked: slabs of whole chunks (2 indices, rounded down from 3), or no view where one
  // chunk's column does not fit a block (aptk's own chunks hold whole rows).
  o.block_bytes = index_bytes * 3;
  expect_products(*H5MatrixOperator(dir.file("w.h5"), "/k", o).transposed_view(), D.transpose(), 1e-13);
  EXPECT_EQ(H5MatrixOperator(dir.file("w.h5"), "/r", o).transposed_view(), nullptr);
  o.block_bytes = index_bytes * 3 / 2;
  EXPECT_EQ(H5MatrixOperator(dir.file("w.h5"), "/k", o).transposed_view(), nullptr);
}

TEST(H5MatrixOperator, TransposedViewNamesANonFiniteEntryByItsIndex) {
  test::TempDir dir;
  Tensor<double> t({3, 4});
  t[6] = std::numeric_limits<double>::infinity();  // row 1, column 2
  {
    h5::File f = h5::File::create(dir.file("n.h5"));
    f.write("/n", t);
  }
  H5MatrixOptions o;
  o.block_bytes = 4 * sizeof(double);  // one row per block, one column per slab
  const H5MatrixOperator A(dir.file("n.h5"), "/n", o);
  MatrixXd G;
  try {
    A.transposed_view()->apply_gram(MatrixXd::Ones(3, 1), G);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("entry (1, 2) is inf"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace aptk
