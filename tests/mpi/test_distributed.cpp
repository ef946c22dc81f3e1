// The distributed algorithms against the serial ones, run by ctest under
// mpirun -np 2 and -np 3 (tests/CMakeLists.txt). Every process builds the same
// seeded data, keeps its block of rows (or its slab of a tensor), runs the
// distributed algorithm and compares its part of the result with the serial
// algorithm on the whole data. The row counts are chosen not to divide by 2 or 3.
#include <gtest/gtest.h>

#include "../test_util.h"
#include "aptk/algorithms/acls.h"
#include "aptk/algorithms/kmeans.h"
#include "aptk/algorithms/multilinear.h"
#include "aptk/algorithms/nmf.h"
#include "aptk/algorithms/svd.h"
#include "aptk/algorithms/tucker.h"
#include "aptk/core/error.h"
#include "aptk/core/mpi.h"

namespace aptk {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;

const Communicator* world = nullptr;

/// Agreement to round-off: the distributed sums run in another order.
constexpr double kRoundOff = 1e-9;

double relative_difference(const MatrixXd& a, const MatrixXd& b) {
  EXPECT_EQ(a.rows(), b.rows());
  EXPECT_EQ(a.cols(), b.cols());
  if (a.rows() != b.rows() || a.cols() != b.cols()) return 1;
  return (a - b).norm() / std::max(1e-300, b.norm());
}

MatrixXd my_rows(const MatrixXd& X) {
  const RowBlock b = row_block(std::size_t(X.rows()), world->rank(), world->size());
  return X.middleRows(Index(b.first), Index(b.count));
}

/// Non-negative data of rank k plus a little noise (so that iterations matter).
MatrixXd nonnegative_data(Index m, Index n, int k, unsigned seed) {
  return test::uniform(m, k, seed) * test::uniform(k, n, seed + 1) + 0.01 * test::uniform(m, n, seed + 2);
}

TEST(Distributed, CommunicatorSumsGathersAndPartitions) {
  const int P = world->size(), r = world->rank();
  EXPECT_EQ(world->sum(double(r + 1)), P * (P + 1) / 2.0);
  EXPECT_EQ(world->max(double(r)), P - 1.0);
  const RowLayout layout = row_layout(*world, row_block(10, r, P).count);
  EXPECT_EQ(layout.total, 10u);
  EXPECT_EQ(layout.first, row_block(10, r, P).first);
  const MatrixXd X = test::gaussian(10, 3, 7);
  EXPECT_EQ(gather_all_rows(*world, my_rows(X)), X);
  const MatrixXd root = gather_rows(*world, my_rows(X), 0);
  if (world->is_root()) {
    EXPECT_EQ(root, X);
  }
  if (P > 1) {
    EXPECT_GT(world->bytes_sent(), 0u);
  }
}

struct NmfCase {
  NmfSolver solver;
  NmfInit init;
};

class DistributedNmf : public testing::TestWithParam<NmfCase> {};

TEST_P(DistributedNmf, EqualsTheSerialResult) {
  const MatrixXd X = nonnegative_data(103, 37, 4, 11);
  NmfOptions o;
  o.rank = 4;
  o.solver = GetParam().solver;
  o.init = GetParam().init;
  o.stop.max_iterations = 60;
  o.stop.tolerance = 0;
  o.l1_h = 0.01;
  const Factorization serial = nmf(X, o);
  const Factorization dist = nmf(my_rows(X), o, *world);
  EXPECT_LT(relative_difference(dist.W, my_rows(serial.W)), kRoundOff);
  EXPECT_LT(relative_difference(dist.H, serial.H), kRoundOff);
  EXPECT_EQ(dist.summary.iterations, serial.summary.iterations);
  EXPECT_NEAR(dist.history.back().objective, serial.history.back().objective,
              kRoundOff * serial.history.back().objective);
  EXPECT_NEAR(dist.relative_error(my_rows(X), *world), serial.relative_error(X), kRoundOff);
}

INSTANTIATE_TEST_SUITE_P(Solvers, DistributedNmf,
                         testing::Values(NmfCase{NmfSolver::Hals, NmfInit::Nndsvda},
                                         NmfCase{NmfSolver::Hals, NmfInit::Random},
                                         NmfCase{NmfSolver::MultiplicativeUpdate, NmfInit::Nndsvd},
                                         NmfCase{NmfSolver::MultiplicativeUpdate, NmfInit::Random}));

TEST(Distributed, NmfStopsOnTheSameIterationByTolerance) {
  const MatrixXd X = nonnegative_data(97, 29, 3, 5);
  NmfOptions o;
  o.rank = 3;
  o.stop.tolerance = 1e-6;
  const Factorization serial = nmf(X, o);
  const Factorization dist = nmf(my_rows(X), o, *world);
  EXPECT_EQ(dist.summary.iterations, serial.summary.iterations);
  EXPECT_EQ(dist.summary.status, serial.summary.status);
  EXPECT_LT(relative_difference(dist.H, serial.H), kRoundOff);
}

class DistributedSvd : public testing::TestWithParam<SvdMethod> {};

TEST_P(DistributedSvd, SvdAndPcaEqualTheSerialResults) {
  // Rank-6 signal plus noise, with a non-zero mean for PCA.
  const MatrixXd X = test::gaussian(131, 6, 3) * test::gaussian(6, 40, 4) + 0.01 * test::gaussian(131, 40, 5) +
                     MatrixXd::Constant(131, 40, 2.0);
  SvdOptions o;
  o.rank = 5;
  o.method = GetParam();
  o.power_iterations = 2;
  for (bool center : {false, true}) {
    o.center = center;
    const Factorization serial = truncated_svd(X, o);
    const Factorization dist = truncated_svd(my_rows(X), o, *world);
    EXPECT_LT(relative_difference(dist.W, my_rows(serial.W)), kRoundOff) << "center " << center;
    EXPECT_LT(relative_difference(dist.H, serial.H), kRoundOff) << "center " << center;
    EXPECT_LT(relative_difference(dist.singular_values, serial.singular_values), kRoundOff);
    if (center) {
      EXPECT_LT(relative_difference(dist.mean, serial.mean), kRoundOff);
      EXPECT_LT(relative_difference(dist.explained_variance_ratio, serial.explained_variance_ratio), kRoundOff);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, DistributedSvd,
                         testing::Values(SvdMethod::Randomized, SvdMethod::Exact, SvdMethod::Lanczos,
                                         SvdMethod::BlockKrylov));

TEST(Distributed, RandomizedSvdOfRankDeficientDataMatchesTheSerialOne) {
  // Rank 3 with a sketch of 3 + 10 columns: the sketch G W has rank 3 and its basis (on the
  // columns' side, the same on every process) is completed by Householder QR.
  const MatrixXd X = test::gaussian(89, 3, 8) * test::gaussian(3, 30, 9);
  SvdOptions o;
  o.rank = 3;
  o.method = SvdMethod::Randomized;
  const Factorization serial = truncated_svd(X, o);
  const Factorization dist = truncated_svd(my_rows(X), o, *world);
  EXPECT_LT(relative_difference(dist.singular_values, serial.singular_values), kRoundOff);
  EXPECT_LT(relative_difference(dist.W, my_rows(serial.W)), 1e-7);
  EXPECT_LT(dist.relative_error(my_rows(X), *world), 1e-10);
}

/// This process's slab of T along `mode`.
Tensor<double> my_slab(const Tensor<double>& T, std::size_t mode) {
  const RowBlock b = row_block(T.dim(mode), world->rank(), world->size());
  Shape shape = T.shape();
  shape[mode] = b.count;
  Tensor<double> slab(shape, T.axes());
  for (std::size_t i = 0; i < slab.size(); ++i) {
    Shape idx = unravel_index(i, shape);
    idx[mode] += b.first;
    std::size_t linear = 0;  // row-major index in T
    for (std::size_t d = 0; d < idx.size(); ++d) linear = linear * T.dim(d) + idx[d];
    slab[i] = T[linear];
  }
  return slab;
}

TEST(Distributed, SthosvdAndHooiEqualTheSerialResultForAnySplitMode) {
  // A planted Tucker tensor (ranks 3, 2, 4) plus noise.
  Tensor<double> G({3, 2, 4});
  const MatrixXd g = test::gaussian(24, 1, 21);
  for (std::size_t i = 0; i < G.size(); ++i) G[i] = g(Index(i));
  Tensor<double> T = mode_product(mode_product(mode_product(G, test::gaussian(11, 3, 22), 0),
                                               test::gaussian(8, 2, 23), 1),
                                  test::gaussian(13, 4, 24), 2);
  const MatrixXd noise = test::gaussian(Index(T.size()), 1, 25);
  Tensor<double> noisy = T;  // HOOI's sweeps must improve by more than round-off to stop alike
  for (std::size_t i = 0; i < T.size(); ++i) {
    T[i] += 1e-3 * noise(Index(i));
    noisy[i] += 0.5 * noise(Index(i));
  }
  for (const std::vector<std::size_t>& order : {std::vector<std::size_t>{}, {2, 0, 1}, {1, 2, 0}}) {
    for (int variant = 0; variant < 3; ++variant) {  // ranks, tolerance, HOOI
      TuckerOptions o;
      o.mode_order = order;
      if (variant == 1) o.tolerance = 0.01;
      else o.ranks = {3, 2, 4};
      if (variant == 2) {
        // Below the planted ranks every sweep still improves by 1e-10 or more: at the planted
        // ranks the third sweep's change is round-off, and where the sweeps stop is a coin flip.
        o.ranks = {2, 2, 3};
        o.method = TuckerMethod::Hooi;
        o.stop.max_iterations = 4;
        o.stop.tolerance = 0;
      }
      const std::size_t split = distributed_mode(o, 3);
      const Tensor<double>& X = variant == 2 ? noisy : T;
      const TuckerResult serial = tucker(X, o);
      const TuckerResult dist = tucker(my_slab(X, split), o, *world);
      ASSERT_EQ(dist.model.ranks(), serial.model.ranks()) << "split mode " << split;
      EXPECT_EQ(dist.summary.iterations, serial.summary.iterations);
      if (variant == 2) {
        EXPECT_GE(serial.summary.iterations, 3) << "HOOI should sweep";
      }
      for (std::size_t n = 0; n < 3; ++n)
        EXPECT_LT(relative_difference(dist.model.factors[n], serial.model.factors[n]), kRoundOff)
            << "mode " << n << ", split mode " << split;
      const Eigen::Map<const Eigen::VectorXd> a(dist.model.core.data(), Index(dist.model.core.size()));
      const Eigen::Map<const Eigen::VectorXd> b(serial.model.core.data(), Index(serial.model.core.size()));
      EXPECT_LT(relative_difference(a, b), kRoundOff);
      EXPECT_NEAR(dist.relative_error, serial.relative_error, kRoundOff);
    }
  }
}

struct KmeansCase {
  KmeansInit init;
  KmeansAssign assign;
};

class DistributedKmeans : public testing::TestWithParam<KmeansCase> {};

TEST_P(DistributedKmeans, EqualsTheSerialResult) {
  // Five blobs in 6 dimensions, and 7 clusters: two of them start empty or split.
  MatrixXd X = 0.3 * test::gaussian(157, 6, 71);
  const MatrixXd centers = 4 * test::gaussian(5, 6, 72);
  for (Index i = 0; i < X.rows(); ++i) X.row(i) += centers.row(i % 5);
  KmeansOptions o;
  o.clusters = 7;
  o.init = GetParam().init;
  o.assign = GetParam().assign;
  o.restarts = 2;
  const Factorization serial = kmeans(X, o);
  const Factorization dist = kmeans(my_rows(X), o, *world);
  EXPECT_LT(relative_difference(dist.H, serial.H), kRoundOff);
  EXPECT_NEAR(dist.inertia, serial.inertia, kRoundOff * serial.inertia);
  EXPECT_EQ(dist.summary.iterations, serial.summary.iterations);
  const RowBlock b = row_block(157, world->rank(), world->size());
  ASSERT_EQ(dist.labels.size(), b.count);
  for (std::size_t i = 0; i < b.count; ++i) EXPECT_EQ(dist.labels[i], serial.labels[b.first + i]) << "row " << b.first + i;
  EXPECT_EQ(dist.W, my_rows(serial.W));
}

INSTANTIATE_TEST_SUITE_P(Seeding, DistributedKmeans,
                         testing::Values(KmeansCase{KmeansInit::KmeansPlusPlus, KmeansAssign::Hamerly},
                                         KmeansCase{KmeansInit::KmeansPlusPlus, KmeansAssign::Gemm},
                                         KmeansCase{KmeansInit::Random, KmeansAssign::KdTree}));

TEST(Distributed, KmeansRelocatesEmptyClustersToTheFarthestPointsOfAllProcesses) {
  // Custom centers far from the data leave clusters empty on the first iteration.
  MatrixXd X = test::gaussian(61, 3, 81);
  X.topRows(5).array() += 20;  // a few far points, on the first process
  KmeansOptions o;
  o.clusters = 4;
  o.init = KmeansInit::Custom;
  o.initial_centers = MatrixXd::Zero(4, 3);
  o.initial_centers->row(1).setConstant(100);
  o.initial_centers->row(2).setConstant(-100);
  o.initial_centers->row(3).setConstant(200);
  const Factorization serial = kmeans(X, o);
  const Factorization dist = kmeans(my_rows(X), o, *world);
  EXPECT_LT(relative_difference(dist.H, serial.H), kRoundOff);
  EXPECT_EQ(dist.summary.iterations, serial.summary.iterations);
}

TEST(Distributed, AclsEqualsTheSerialResult) {
  const MatrixXd V = nonnegative_data(101, 24, 3, 31);
  const MatrixXd C = test::uniform(101, 24, 32).array() + 0.1;
  for (AclsInit init : {AclsInit::Random, AclsInit::Nndsvd, AclsInit::KMeans}) {
    for (bool confidence : {false, true}) {
      AclsOptions o;
      o.rank = 3;
      o.init = init;
      o.w.sum = SumConstraint::Equal;
      o.sparsity = 0.01;
      o.sparsity_form = SparsityForm::PairwiseProducts;
      o.stop.max_iterations = 15;
      o.stop.tolerance = 0;
      AclsOptions od = o;
      if (confidence) {
        o.confidence = C;
        od.confidence = my_rows(C);
      }
      const Factorization serial = acls(V, o);
      const Factorization dist = acls(my_rows(V), od, *world);
      EXPECT_LT(relative_difference(dist.W, my_rows(serial.W)), 1e-8) << "confidence " << confidence;
      EXPECT_LT(relative_difference(dist.H, serial.H), 1e-8) << "confidence " << confidence;
      EXPECT_EQ(dist.summary.iterations, serial.summary.iterations);
    }
  }
}

TEST(Distributed, BadDataOnOneProcessIsTheSameErrorOnEveryProcess) {
  MatrixXd X = nonnegative_data(40, 10, 2, 41);
  const RowBlock last = row_block(40, world->size() - 1, world->size());
  X(Index(last.first) + 1, 3) = -1;  // on the last process only
  NmfOptions o;
  o.rank = 2;
  try {
    nmf(my_rows(X), o, *world);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(detail::concat("entry (", last.first + 1, ", 3) is -1")), std::string::npos) << what;
    if (world->size() > 1) {
      EXPECT_NE(what.find(detail::concat("rank ", world->size() - 1, " of ", world->size())), std::string::npos)
          << what;
    }
  }
}

TEST(Distributed, MethodsThatRunOnOneProcessSaySo) {
  if (world->size() == 1) GTEST_SKIP() << "needs several processes";
  Tensor<double> T({4, 5, 6});
  for (std::size_t i = 0; i < T.size(); ++i) T[i] = double(i % 7);
  TuckerOptions t;
  t.method = TuckerMethod::Hosvd;
  t.ranks = {2, 2, 2};
  EXPECT_THROW(tucker(my_slab(T, 2), t, *world), InputError);
}

TEST(Distributed, MoreProcessesThanRowsIsTheSameErrorEverywhere) {
  if (world->size() < 3) GTEST_SKIP() << "needs 3 processes";
  const MatrixXd X = nonnegative_data(2, 9, 1, 61);  // one block is empty
  auto expect_error = [](auto&& run, const std::string& expect) {
    try {
      run();
      ADD_FAILURE() << "no error for " << expect;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
    }
  };
  const std::string rows = "2 rows over 3 processes leave a process without any; run at most 2 processes";
  NmfOptions no;
  no.rank = 1;
  expect_error([&] { nmf(my_rows(X), no, *world); }, "NMF: " + rows);
  SvdOptions so;
  so.rank = 1;
  expect_error([&] { truncated_svd(my_rows(X), so, *world); }, "SVD: " + rows);
  KmeansOptions ko;
  ko.clusters = 2;
  expect_error([&] { kmeans(my_rows(X), ko, *world); }, "k-means: " + rows);
  AclsOptions ao;
  ao.rank = 1;
  expect_error([&] { acls(my_rows(X), ao, *world); }, "ACLS: " + rows);
  Tensor<double> T({4, 3, 2});  // the split mode has 2 slices
  for (std::size_t i = 0; i < T.size(); ++i) T[i] = std::sin(double(i));
  TuckerOptions to;
  to.ranks = {2, 2, 2};
  expect_error([&] { tucker(my_slab(T, 2), to, *world); }, "TuckerOptions::mode_order");
}

}  // namespace
}  // namespace aptk

int main(int argc, char** argv) {
  aptk::mpi::Session mpi(argc, argv);
  aptk::world = &mpi.world();
  testing::InitGoogleTest(&argc, argv);
  // One report: the other processes' failures still fail the run through their exit codes.
  if (!aptk::world->is_root()) {
    auto& listeners = testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
  }
  return RUN_ALL_TESTS();
}
