#include <gtest/gtest.h>

#include <map>
#include <set>

#include "../test_util.h"
#include "aptk/algorithms/kmeans.h"
#include "aptk/core/error.h"
#include "aptk/core/h5_matrix_operator.h"
#include "aptk/core/h5file.h"

namespace aptk {
namespace {

using Eigen::MatrixXd;

struct Blobs {
  MatrixXd X;
  std::vector<int> labels;
};

Blobs separated_blobs(int per, int k, int dim, double spread, unsigned seed) {
  const MatrixXd centers = 20.0 * test::gaussian(k, dim, seed);
  const MatrixXd noise = spread * test::gaussian(per * k, dim, seed + 1);
  Blobs b;
  b.X.resize(per * k, dim);
  for (int i = 0; i < per * k; ++i) {
    const int c = (i * 7 + i / 3) % k;
    b.X.row(i) = centers.row(c) + noise.row(i);
    b.labels.push_back(c);
  }
  return b;
}

/// True when the two labelings are the same partition up to renaming.
bool same_partition(const std::vector<int>& a, const std::vector<int>& b) {
  std::map<int, int> ab, ba;
  for (std::size_t i = 0; i < a.size(); ++i) {
    auto [it, fresh] = ab.emplace(a[i], b[i]);
    if (!fresh && it->second != b[i]) return false;
    auto [jt, fresh2] = ba.emplace(b[i], a[i]);
    if (!fresh2 && jt->second != a[i]) return false;
  }
  return true;
}

class KmeansAssignments : public ::testing::TestWithParam<KmeansAssign> {};

TEST_P(KmeansAssignments, RecoversSeparatedClusters) {
  const unsigned seed = test::test_seed();
  const Blobs b = separated_blobs(200, 6, 5, 0.5, seed);
  KmeansOptions o;
  o.clusters = 6;
  o.assign = GetParam();
  o.restarts = 3;
  const Factorization f = kmeans(b.X, o);
  EXPECT_TRUE(same_partition(f.labels, b.labels)) << "seed " << seed;
  EXPECT_EQ(f.summary.status, Status::Success);
  // W is the one-hot labelling and H the centers: W H puts every row on its center.
  ASSERT_EQ(f.W.rows(), b.X.rows());
  EXPECT_EQ(f.W.rowwise().sum().minCoeff(), 1.0);
  const double inertia = (b.X - f.W * f.H).squaredNorm();
  EXPECT_NEAR(inertia, f.inertia, 1e-8 * f.inertia);
}

INSTANTIATE_TEST_SUITE_P(All, KmeansAssignments,
                         ::testing::Values(KmeansAssign::Gemm, KmeansAssign::KdTree, KmeansAssign::Hamerly),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(Kmeans, Float32AndRowMajorDataGiveTheDoubleResult) {
  // float points are exact in double and every distance and sum is double: the same
  // iterates for float32 and float64 copies, in either layout and with every assigner.
  const Blobs b = separated_blobs(300, 6, 4, 5.0, 21);
  const Eigen::MatrixXf F = b.X.cast<float>();
  const MatrixXd D = F.cast<double>();
  const Eigen::Matrix<float, -1, -1, Eigen::RowMajor> Fr = F;
  const Eigen::Matrix<double, -1, -1, Eigen::RowMajor> Dr = D;
  KmeansOptions o;
  o.clusters = 6;
  o.stop.tolerance = 0;
  for (KmeansAssign a : {KmeansAssign::Gemm, KmeansAssign::KdTree, KmeansAssign::Hamerly}) {
    o.assign = a;
    const Factorization ref = kmeans(D, o);
    for (const Factorization& f : {kmeans(DenseOperator<float>(F), o), kmeans(RowMajorOperator<float>(Fr), o),
                                   kmeans(RowMajorOperator<double>(Dr), o), kmeans(DenseOperator<double>(D), o)}) {
      EXPECT_EQ(f.labels, ref.labels) << to_string(a);
      EXPECT_EQ(f.summary.iterations, ref.summary.iterations) << to_string(a);
      EXPECT_NEAR(f.inertia, ref.inertia, 1e-12 * ref.inertia) << to_string(a);
      EXPECT_LE((f.H - ref.H).norm(), 1e-12 * ref.H.norm()) << to_string(a);
    }
    // Column-major points transposed block by block on every pass (no copy): the same bits.
    KmeansOptions lean = o;
    lean.copy_points = false;
    for (const Factorization& f : {kmeans(D, lean), kmeans(DenseOperator<float>(F), lean)}) {
      EXPECT_EQ(f.labels, ref.labels) << to_string(a);
      EXPECT_EQ(f.summary.iterations, ref.summary.iterations) << to_string(a);
      EXPECT_EQ(f.inertia, ref.inertia) << to_string(a);
      EXPECT_EQ(f.H, ref.H) << to_string(a);
    }
  }
  // Not a dense matrix in memory: refused with what k-means takes.
  const SparseOperator S{SparseOperator::Csr(D.sparseView())};
  EXPECT_THROW(kmeans(S, o), InputError);
  Eigen::Matrix<float, -1, -1, Eigen::RowMajor> bad = Fr;
  bad(17, 2) = std::numeric_limits<float>::infinity();
  try {
    kmeans(RowMajorOperator<float>(bad), o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("entry (17, 2) is inf"), std::string::npos) << e.what();
  }
}

TEST(Kmeans, StreamedFromHdf5EqualsInMemory) {
  // 13288 points (three whole blocks of 4096 and a part) as a 151 x 88 x 4 float32 tensor:
  // streamed in chunks of one block, which start inside an index of axis 0, they give the
  // in-memory result bit for bit, with every assigner and seeding.
  test::TempDir dir;
  const Blobs b = separated_blobs(13288 / 8, 8, 4, 4.0, 23);
  const Eigen::Matrix<float, -1, -1, Eigen::RowMajor> F = b.X.cast<float>();
  Tensor<float> t({151, 88, 4}, std::vector<float>(F.data(), F.data() + F.size()), {});
  h5::File::create(dir.file("x.h5")).write("/X", t);
  H5MatrixOptions ho;
  ho.row_axes = 2;
  ho.block_bytes = 88 * 4 * sizeof(double);  // one index of axis 0: chunks of one block of points
  const H5MatrixOperator one_block(dir.file("x.h5"), "/X", ho);
  ho.block_bytes = 94 * 88 * 4 * sizeof(float);  // 8272 rows: chunks of two blocks, the last of one and a part
  const H5MatrixOperator two_blocks(dir.file("x.h5"), "/X", ho);
  KmeansOptions o;
  o.clusters = 8;
  o.stop.tolerance = 0;
  for (int iterations : {30, 3})  // to convergence, and stopped (the final pass after the loop)
    for (KmeansInit init : {KmeansInit::KmeansPlusPlus, KmeansInit::Random})
      for (KmeansAssign a : {KmeansAssign::Gemm, KmeansAssign::KdTree, KmeansAssign::Hamerly}) {
        o.stop.max_iterations = iterations;
        o.init = init;
        o.assign = a;
        const Factorization in_memory = kmeans(RowMajorOperator<float>(F), o);
        EXPECT_NEAR(in_memory.inertia, (F.cast<double>() - in_memory.W * in_memory.H).squaredNorm(),
                    1e-10 * in_memory.inertia);
        for (const H5MatrixOperator* streamed : {&one_block, &two_blocks}) {
          const Factorization s = kmeans(*streamed, o);
          const std::string what = detail::concat(to_string(a), ", ", iterations, " iterations, ", streamed->describe());
          EXPECT_EQ(s.labels, in_memory.labels) << what;
          EXPECT_EQ(s.summary.iterations, in_memory.summary.iterations) << what;
          EXPECT_EQ(s.summary.message, in_memory.summary.message) << what;
          EXPECT_EQ(s.inertia, in_memory.inertia) << what;
          EXPECT_EQ((s.H - in_memory.H).norm(), 0.0) << what;
        }
      }
  // A non-finite entry is named where it lies in the file.
  t[(100 * 88 + 5) * 4 + 3] = std::numeric_limits<float>::quiet_NaN();
  h5::File::create(dir.file("nan.h5")).write("/X", t);
  try {
    kmeans(H5MatrixOperator(dir.file("nan.h5"), "/X", ho), o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nan"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("entry (100, 5, 3) is nan"), std::string::npos) << e.what();
  }
}

TEST(Kmeans, EveryAssignerGivesTheSameIteratesAndEndsAtTheMeans) {
  // Overlapping clusters (many bounded passes, whose clusters' sums are updated by the changed
  // labels alone), more than one block of points, counts of centers that are and are not a
  // whole number of vector chunks, and dimensions on both sides of the direct kernel's limit:
  // every assigner gives the same labels, iterations and inertia, its centers are the means of
  // their points, and the history's last inertia (Hamerly: from the clusters' sums) is the
  // direct one.
  struct Case {
    int per, clusters, dim;
    double spread;  // alike overlaps: grows with sqrt(dim)
  };
  for (const Case& c : {Case{300, 8, 3, 6.0}, Case{9000 / 13, 13, 5, 9.0}, Case{9000 / 13, 13, 20, 18.0},
                        Case{9000 / 13, 13, 40, 25.5}}) {
    const Blobs b = separated_blobs(c.per, c.clusters, c.dim, c.spread, 31);
    KmeansOptions o;
    o.clusters = c.clusters;
    o.stop.tolerance = 0;
    std::vector<Factorization> runs;
    for (KmeansAssign a : {KmeansAssign::Gemm, KmeansAssign::KdTree, KmeansAssign::Hamerly}) {
      o.assign = a;
      const Factorization f = kmeans(b.X, o);
      const std::string what = detail::concat(to_string(a), ", ", c.clusters, " centers in ", c.dim, "-D");
      EXPECT_GE(f.summary.iterations, 5) << what;
      MatrixXd means = MatrixXd::Zero(c.clusters, c.dim);
      Eigen::VectorXd counts = Eigen::VectorXd::Zero(c.clusters);
      for (Eigen::Index i = 0; i < b.X.rows(); ++i) {
        means.row(f.labels[std::size_t(i)]) += b.X.row(i);
        counts(f.labels[std::size_t(i)]) += 1;
      }
      for (int j = 0; j < c.clusters; ++j) means.row(j) /= counts(j);
      EXPECT_LE((means - f.H).norm(), 1e-12 * means.norm()) << what;
      ASSERT_FALSE(f.history.empty());
      EXPECT_NEAR(f.history.back().objective, f.inertia, 1e-9 * f.inertia) << what;
      runs.push_back(f);
    }
    for (std::size_t r = 1; r < runs.size(); ++r) {
      const std::string what = detail::concat(r, ", ", c.clusters, " centers in ", c.dim, "-D");
      EXPECT_EQ(runs[r].labels, runs[0].labels) << what;
      EXPECT_EQ(runs[r].summary.iterations, runs[0].summary.iterations) << what;
      EXPECT_NEAR(runs[r].inertia, runs[0].inertia, 1e-9 * runs[0].inertia) << what;
    }
  }
}

TEST(Kmeans, HamerlysIterationInertiaKeepsItsDigitsFarFromTheOrigin) {
  // Unit-scale clusters 1e7 from the origin: ||x||^2 is 1e14 times a point's squared distance
  // to its center, so an expansion from the origin would keep no digit of the inertia. From
  // each cluster's scatter about its reference center it is the direct one, iteration by
  // iteration (the last equals the final, direct inertia) and never increasing.
  Blobs b = separated_blobs(1200, 5, 3, 4.0, 41);
  b.X.array() += 1e7;
  KmeansOptions o;
  o.clusters = 5;
  o.assign = KmeansAssign::Hamerly;
  o.stop.tolerance = 0;
  const Factorization f = kmeans(b.X, o);
  ASSERT_GE(f.history.size(), 3u);
  EXPECT_NEAR(f.history.back().objective, f.inertia, 1e-9 * f.inertia);
  for (std::size_t i = 1; i < f.history.size(); ++i)
    EXPECT_LE(f.history[i].objective, f.history[i - 1].objective * (1 + 1e-9)) << i;
}

TEST(Kmeans, InertiaNeverIncreases) {
  const Blobs b = separated_blobs(250, 5, 4, 8.0, 9);
  KmeansOptions o;
  o.clusters = 7;
  o.stop.tolerance = 0;
  const Factorization f = kmeans(b.X, o);
  for (std::size_t i = 1; i < f.history.size(); ++i)
    EXPECT_LE(f.history[i].objective, f.history[i - 1].objective * (1 + 1e-12));
}

TEST(Kmeans, EmptyClustersAreRepaired) {
  // Two far groups; all initial centers sit in one of them, far from the other.
  MatrixXd X(40, 2);
  for (int i = 0; i < 40; ++i) X.row(i) << (i < 20 ? 0.0 : 100.0) + 0.01 * i, 0.0;
  KmeansOptions o;
  o.clusters = 3;
  o.init = KmeansInit::Custom;
  o.initial_centers = MatrixXd(3, 2);
  *o.initial_centers << 0.0, 0.0, 0.05, 0.0, -1000.0, 0.0;  // the third attracts nothing
  const Factorization f = kmeans(X, o);
  std::set<int> used(f.labels.begin(), f.labels.end());
  EXPECT_EQ(used.size(), 3u);
}

TEST(Kmeans, ThreadCountDoesNotChangeResults) {
  const Blobs b = separated_blobs(3000, 4, 6, 3.0, 2);
  KmeansOptions o;
  o.clusters = 4;
  o.threads = 1;
  const Factorization one = kmeans(b.X, o);
  o.threads = 2;
  const Factorization two = kmeans(b.X, o);
  EXPECT_EQ(one.labels, two.labels);
  EXPECT_EQ((one.H - two.H).norm(), 0.0);
}

TEST(Kmeans, BadInputs) {
  const MatrixXd X = test::gaussian(10, 3, 1);
  KmeansOptions o;
  o.clusters = 0;
  EXPECT_THROW(kmeans(X, o), InputError);
  o.clusters = 11;
  EXPECT_THROW(kmeans(X, o), InputError);
  o.clusters = 2;
  o.restarts = 0;
  EXPECT_THROW(kmeans(X, o), InputError);
  o.restarts = 1;
  o.init = KmeansInit::Custom;
  EXPECT_THROW(kmeans(X, o), InputError);
}

TEST(Kmeans, PlusPlusPicksDistinctRows) {
  const Blobs b = separated_blobs(50, 4, 2, 0.1, 3);
  const MatrixXd c = kmeans_plusplus(b.X, 4, 1);
  ASSERT_EQ(c.rows(), 4);
  // Well-separated blobs: k-means++ picks one seed per blob.
  std::set<int> blobs;
  for (int j = 0; j < 4; ++j)
    for (Eigen::Index i = 0; i < b.X.rows(); ++i)
      if ((b.X.row(i) - c.row(j)).norm() == 0) blobs.insert(b.labels[std::size_t(i)]);
  EXPECT_EQ(blobs.size(), 4u);
}

}  // namespace
}  // namespace aptk
