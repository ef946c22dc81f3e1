// H²-matrices from H-matrices: the error bound of the conversion, nested orthonormal bases,
// products against the dense form, rectangular and coarsened inputs, thread independence, and
// the H²-matrix file: a round trip that multiplies to the same bits, and corrupt files refused.
#include <gtest/gtest.h>

#include <array>

#include "../test_util.h"

#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/hmatrix.h"
#include "aptk/core/error.h"
#include "aptk/core/h5file.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

MatrixXd dense_of(const KernelOracle& K) {
  MatrixXd D(K.rows(), K.cols());
  for (Eigen::Index j = 0; j < K.cols(); ++j)
    for (Eigen::Index i = 0; i < K.rows(); ++i) D(i, j) = K.entry(i, j);
  return D;
}

HMatrix kernel_hmatrix(const MatrixXd& rows, const MatrixXd& cols, Kernel kernel, double h, double eps, bool coarsen) {
  const KernelOracle K(rows, cols, kernel, h);
  HMatrixOptions o;
  o.eps = eps;
  o.coarsen = coarsen;
  return HMatrix::from_oracle(K, cluster_points(rows, 32), cluster_points(cols, 32), o);
}

TEST(H2Matrix, StaysWithinEpsOfTheHMatrixAndStoresLess) {
  const MatrixXd P = unit_grid(40);
  const HMatrix H = kernel_hmatrix(P, P, Kernel::Cauchy, 0.05, 1e-9, false);
  const MatrixXd Hd = H.to_dense();
  double previous_error = 1, previous_storage = 0;
  for (double eps : {1e-3, 1e-5, 1e-7}) {
    H2Options o;
    o.eps = eps;
    const H2Matrix A = H2Matrix::from_hmatrix(H, o);
    const double error = (A.to_dense() - Hd).norm() / Hd.norm();
    // The bound of the conversion: every discarded singular value is counted in eps^2 ||H||^2.
    EXPECT_LE(error, eps) << eps;
    EXPECT_GT(error, 1e-3 * eps) << eps << ": the budget is not used";
    EXPECT_LT(error, previous_error);
    EXPECT_GT(double(A.storage()), previous_storage);
    previous_error = error;
    previous_storage = double(A.storage());
    if (eps == 1e-5) {
      EXPECT_LT(A.storage(), H.storage() * 3 / 4);
    }
    EXPECT_NE(A.summary().message.find("rows by one threshold, columns by one threshold"), std::string::npos)
        << A.summary().message;
    const H2Stats s = A.stats();
    EXPECT_EQ(s.storage, s.basis_storage + s.coupling_storage + s.near_storage);
    EXPECT_EQ(s.coupling_blocks + s.dense_blocks, H.blocks().size());
  }
}

TEST(H2Matrix, BasesAreOrthonormalAndNested) {
  const MatrixXd P = unit_grid(32);
  const HMatrix H = kernel_hmatrix(P, P, Kernel::Exponential, 0.1, 1e-8, false);
  const H2Matrix A = H2Matrix::from_hmatrix(H, {1e-6});
  for (const auto* side : {&A.row_basis(), &A.col_basis()}) {
    const ClusterTree& tree = side == &A.row_basis() ? A.row_tree() : A.col_tree();
    for (int t = 0; t < int(tree.nodes().size()); ++t) {
      const MatrixXd Q = side->expanded(tree, t);
      ASSERT_EQ(Q.rows(), tree.node(t).size());
      ASSERT_EQ(Q.cols(), side->rank[std::size_t(t)]);
      if (Q.cols() > 0) {
        EXPECT_LT((Q.transpose() * Q - MatrixXd::Identity(Q.cols(), Q.cols())).norm(), 1e-12) << t;
      }
      const ClusterNode& nd = tree.node(t);
      if (!nd.leaf() && Q.cols() > 0) {  // the parent's basis lies in the span of its children's
        for (int c : {nd.left, nd.right}) {
          const MatrixXd Qc = side->expanded(tree, c);
          const auto part = Q.middleRows(tree.node(c).begin - nd.begin, tree.node(c).size());
          EXPECT_LT((part - Qc * (Qc.transpose() * part)).norm(), 1e-12) << t;
          EXPECT_EQ(side->parent[std::size_t(c)], t);
        }
      }
    }
  }
  // Each block is its H-matrix block projected onto the two bases, to eps of ||H||.
  double worst = 0;
  for (std::size_t b = 0; b < H.blocks().size(); ++b) {
    const HBlock& hb = H.blocks()[b];
    const H2Block& cb = A.blocks()[b];
    ASSERT_EQ(hb.row_node, cb.row_node);
    ASSERT_EQ(hb.low_rank, cb.coupling);
    if (!hb.low_rank) {
      EXPECT_EQ(hb.dense, cb.matrix);
      continue;
    }
    const MatrixXd approx =
        A.row_basis().expanded(A.row_tree(), cb.row_node) * cb.matrix * A.col_basis().expanded(A.col_tree(), cb.col_node).transpose();
    worst = std::max(worst, (approx - hb.lr.dense()).norm());
  }
  EXPECT_LE(worst, 1e-6 * H.frobenius_norm());
}

TEST(H2Matrix, ProductsEqualItsDenseFormForRectangularAndCoarsenedMatrices) {
  MatrixXd rows = unit_grid(30), cols = unit_grid(20);
  cols.array() = 0.5 * cols.array() + 0.7;  // a second, partly overlapping point set
  const KernelOracle K(rows, cols, Kernel::Cauchy, 0.05);
  const MatrixXd D = dense_of(K);
  for (bool coarsen : {false, true}) {
    const HMatrix H = kernel_hmatrix(rows, cols, Kernel::Cauchy, 0.05, 1e-7, coarsen);
    const H2Matrix A = H2Matrix::from_hmatrix(H, {1e-6});
    const MatrixXd Ad = A.to_dense();
    EXPECT_LT((Ad - D).norm() / D.norm(), 1.5e-6) << coarsen;
    const MatrixXd X = MatrixXd::Random(D.cols(), 3), Z = MatrixXd::Random(D.rows(), 3);
    EXPECT_LT((A.apply(X) - Ad * X).norm(), 1e-12 * (Ad * X).norm()) << coarsen;
    EXPECT_LT((A.apply_transpose(Z) - Ad.transpose() * Z).norm(), 1e-12 * (Ad.transpose() * Z).norm()) << coarsen;
    const VectorXd x = X.col(1), z = Z.col(2);
    EXPECT_LT((A.apply(x) - Ad * x).norm(), 1e-12 * (Ad * x).norm()) << coarsen;
    EXPECT_LT((A.apply_transpose(z) - Ad.transpose() * z).norm(), 1e-12 * (Ad.transpose() * z).norm()) << coarsen;
    MatrixXd Y;
    A.apply(X, Y);  // the LinearOperator interface
    EXPECT_EQ(Y, A.apply(X));
  }
  const H2Matrix A = H2Matrix::from_hmatrix(kernel_hmatrix(rows, cols, Kernel::Cauchy, 0.05, 1e-6, false));
  EXPECT_THROW(A.apply(VectorXd(VectorXd::Ones(D.rows()))), InputError);  // rows of the wrong side
  EXPECT_THROW(H2Matrix::from_hmatrix(kernel_hmatrix(rows, cols, Kernel::Cauchy, 0.05, 1e-6, false), {0.0}), InputError);
  EXPECT_THROW(H2Matrix::from_hmatrix(kernel_hmatrix(rows, cols, Kernel::Cauchy, 0.05, 1e-6, false), {1e-8}), InputError);
}

TEST(H2Matrix, AnHMatrixReadFromItsFileGivesTheSameH2Matrix) {
  // Trees from files are used by their structure (preorder, depths), not by their node numbering.
  const MatrixXd P = unit_grid(24);
  const HMatrix H = kernel_hmatrix(P, P, Kernel::Exponential, 0.1, 1e-8, false);
  const std::string path = ::testing::TempDir() + "h2_from_file.h5";
  {
    h5::File f = h5::File::create(path);
    write_hmatrix(f, H);
  }
  const HMatrix back = read_hmatrix(h5::File::open(path));
  const H2Matrix A = H2Matrix::from_hmatrix(H, {1e-6}), B = H2Matrix::from_hmatrix(back, {1e-6});
  EXPECT_EQ(A.storage(), B.storage());
  const VectorXd x = VectorXd::LinSpaced(P.cols(), 0, 1);
  EXPECT_LT((A.apply(x) - B.apply(x)).norm(), 1e-14 * A.apply(x).norm());
}

TEST(H2Matrix, FileRoundTripGivesTheSameProductsAndCorruptionIsRefused) {
  // Rectangular, so that a row basis read as a column basis (or a swapped tree) could not fit.
  const MatrixXd P = unit_grid(24), Q = unit_grid(20);
  const HMatrix H = kernel_hmatrix(P, Q, Kernel::Cauchy, 0.05, 1e-8, false);
  const H2Matrix A = H2Matrix::from_hmatrix(H, {1e-6});
  test::TempDir dir;
  const std::string path = dir.file("h2.h5");
  auto write = [&] {
    h5::File f = h5::File::create(path);
    write_h2matrix(f, A);
  };
  write();
  EXPECT_EQ(hierarchical_matrix_kind(h5::File::open(path)), "h2matrix");
  const H2Matrix B = read_h2matrix(h5::File::open(path));
  EXPECT_EQ(B.storage(), A.storage());
  EXPECT_EQ(B.eps(), 1e-6);
  const MatrixXd X = MatrixXd::Random(Q.cols(), 3), Z = MatrixXd::Random(P.cols(), 2);
  EXPECT_EQ(B.apply(X), A.apply(X));  // the same numbers in the same order: the same bits
  EXPECT_EQ(B.apply_transpose(Z), A.apply_transpose(Z));

  // Each corruption is refused with an InputError that names what is wrong.
  auto expect_refused = [&](const std::string& what, auto&& corrupt) {
    write();
    {
      h5::File f = h5::File::open(path, h5::File::Mode::ReadWrite);
      corrupt(f);
    }
    try {
      read_h2matrix(h5::File::open(path));
      ADD_FAILURE() << "read a file with " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expect_refused("/row_basis/data': node", [](h5::File& f) {  // a basis past its data
    Tensor<std::int64_t> off = f.read<std::int64_t>("/row_basis/offsets");
    off[off.size() - 1] = 1 << 30;
    f.write("/row_basis/offsets", off);
  });
  expect_refused("has rank 1048576, expected 0..", [](h5::File& f) {  // a rank larger than its node
    Tensor<std::int64_t> ranks = f.read<std::int64_t>("/col_basis/ranks");
    ranks[ranks.size() - 1] = 1 << 20;
    f.write("/col_basis/ranks", ranks);
  });
  expect_refused("the ranks do not match", [](h5::File& f) {  // a rank changed since writing
    Tensor<std::int64_t> ranks = f.read<std::int64_t>("/row_basis/ranks");
    std::size_t t = 1;
    while (t < ranks.size() && ranks[t] == 0) ++t;
    ranks[t] -= 1;
    f.write("/row_basis/ranks", ranks);
  });
  expect_refused("/data': block 0 needs", [](h5::File& f) {  // a block past the data
    Tensor<std::int64_t> off = f.read<std::int64_t>("/offsets");
    off[0] = 1 << 30;
    f.write("/offsets", off);
  });
  expect_refused("the blocks cover", [](h5::File& f) {  // one block moved onto another's place
    Tensor<std::int64_t> blocks = f.read<std::int64_t>("/blocks");
    for (std::size_t b = 1; b < blocks.dim(0); ++b)
      if (blocks.at({b, 2}) == blocks.at({0, 2}) && blocks.at({b, 0}) != blocks.at({0, 0})) {
        blocks.at({0, 0}) = blocks.at({b, 0});
        blocks.at({0, 1}) = blocks.at({b, 1});
        break;
      }
    f.write("/blocks", blocks);
  });
  expect_refused("has nan at (0, 0), expected finite values", [](h5::File& f) {
    Tensor<double> data = f.read<double>("/row_basis/data");
    data[0] = std::nan("");
    f.write("/row_basis/data", data);
  });
  expect_refused("is an H-matrix, not an H²-matrix", [](h5::File& f) { f.set_attribute("/", "kind", "hmatrix"); });
  expect_refused("attribute eps is nan", [](h5::File& f) { f.set_attribute("/", "eps", std::nan("")); });
}

/// A tree of n = 4 indices on a line from its nodes (begin, end, left, right, level).
ClusterTree line_tree(const std::vector<std::array<int, 5>>& nodes) {
  std::vector<ClusterNode> parts;
  for (const auto& v : nodes)
    parts.push_back({v[0], v[1], v[2], v[3], v[4], Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1)});
  return ClusterTree::from_parts(parts, {0, 1, 2, 3});
}

TEST(H2Matrix, PartsThatAreNotATreeOrNotNestedAreRefused) {
  auto refused = [](const std::string& what, auto&& make) {
    try {
      make();
      ADD_FAILURE() << "accepted: " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << "expected: " << what << "\n got: " << e.what();
    }
  };
  // A node outside the tree, and a node with two parents: walks from the root would miss them.
  refused("node 3 does not hang from the root", [] { line_tree({{0, 4, 1, 2, 0}, {0, 2, -1, -1, 1}, {2, 4, -1, -1, 1}, {0, 2, -1, -1, 1}}); });
  refused("node 1 is a child of both nodes 0 and 3",
          [] { line_tree({{0, 4, 1, 2, 0}, {0, 2, -1, -1, 1}, {2, 4, -1, -1, 1}, {0, 4, 1, 2, 1}}); });
  // A root of rank 1 over leaves of rank 0: a nested basis spans no more than its children's
  // (a file could otherwise claim ranks, and so coefficient vectors, that no stored value backs).
  const ClusterTree t = line_tree({{0, 4, 1, 2, 0}, {0, 2, -1, -1, 1}, {2, 4, -1, -1, 1}});
  ClusterBasis wide;
  wide.rank = {1, 0, 0};
  wide.leaf = {MatrixXd(), MatrixXd(2, 0), MatrixXd(2, 0)};
  wide.transfer = {MatrixXd(), MatrixXd(0, 1), MatrixXd(0, 1)};
  ClusterBasis empty = wide;
  empty.rank = {0, 0, 0};
  empty.transfer = {MatrixXd(), MatrixXd(0, 0), MatrixXd(0, 0)};
  refused("node 0 of the row basis has rank 1, expected 0..0 (its children's ranks together)", [&] {
    H2Matrix::from_parts(t, t, wide, empty, {H2Block{0, 0, true, MatrixXd(1, 0)}}, 1e-4);
  });
  // The same parts with consistent ranks are a (zero) H²-matrix.
  const H2Matrix zero = H2Matrix::from_parts(t, t, empty, empty, {H2Block{0, 0, true, MatrixXd(0, 0)}}, 1e-4);
  EXPECT_EQ(zero.to_dense(), MatrixXd::Zero(4, 4));
}

TEST(H2Matrix, ResultsDoNotDependOnTheThreadCount) {
  const MatrixXd P = unit_grid(48);
  const HMatrix H = kernel_hmatrix(P, P, Kernel::Cauchy, 0.05, 1e-6, false);
  H2Options one{1e-5, 1}, two{1e-5, 2};
  const H2Matrix A1 = H2Matrix::from_hmatrix(H, one), A2 = H2Matrix::from_hmatrix(H, two);
  EXPECT_EQ(A1.storage(), A2.storage());
  const VectorXd x = VectorXd::LinSpaced(P.cols(), -1, 1);
  const MatrixXd X = MatrixXd::Random(P.cols(), 4);
  VectorXd y1, y2;
  MatrixXd Y1, Y2;
  {
    ThreadScope s(1);
    y1 = A1.apply(x);
    Y1 = A1.apply_transpose(X);
  }
  {
    ThreadScope s(2);
    y2 = A2.apply(x);
    Y2 = A2.apply_transpose(X);
  }
  EXPECT_EQ(y1, y2);
  EXPECT_EQ(Y1, Y2);
}

}  // namespace
}  // namespace aptk
