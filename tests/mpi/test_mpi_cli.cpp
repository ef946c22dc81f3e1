// `mpirun -np N aptk factor|tensor` against the serial commands, and the failures
// a cluster run meets: a process that cannot open the input, a method that is not
// distributed. Runs outside mpirun; each case starts its own job.
#include <gtest/gtest.h>

#include <filesystem>

#include "../test_util.h"
#include "aptk/core/h5file.h"

namespace aptk {
namespace {

namespace fs = std::filesystem;
using Eigen::MatrixXd;

const std::string kAptk = APTK_BINARY;
// One thread per process: ctest runs two tests at once on two cores.
const std::string kMpirun = std::string("env OMP_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE timeout 120 ") + APTK_MPIEXEC +
                            " --oversubscribe --allow-run-as-root";

class MpiCli : public testing::Test {
 protected:
  test::TempDir dir;
  std::string file(const std::string& name) const { return dir.file(name); }
  int run(const std::string& command, std::string* out = nullptr) const {
    std::string text;
    const int rc = test::run_command(command, &text);
    if (out) *out = text;
    EXPECT_NE(rc, 124) << "timed out: " << command << "\n" << text;
    return rc;
  }
  void SetUp() override {
    // 29 rows of texels: blocks of 10, 10, 9 at -np 3, 15 and 14 at -np 2.
    ASSERT_EQ(run(kAptk + " dataset svbrdf --width 23 --height 29 --lights 10 --views 3 -q -o " + file("sv.h5")), 0);
  }
  static double difference(const std::string& a, const std::string& b, const std::string& dataset) {
    const MatrixXd A = h5::File::open(a).read_matrix(dataset), B = h5::File::open(b).read_matrix(dataset);
    EXPECT_EQ(A.rows(), B.rows());
    EXPECT_EQ(A.cols(), B.cols());
    if (A.rows() != B.rows() || A.cols() != B.cols()) return 1;
    return (A - B).norm() / std::max(1e-300, B.norm());
  }
};

TEST_F(MpiCli, FactorUnderMpirunWritesTheSerialResult) {
  // The dataset is float32. The randomized SVD's float sketches sum in chunks of each process's
  // rows, so they agree with the serial run to the data's float rounding (4e-8 measured);
  // with --double-sketches, and for every other method, to the order of double sums.
  for (const std::string method : {"nmf --nmf-solver hals", "nmf --nmf-solver mu --init random", "pca",
                                   "svd --svd-method randomized --double-sketches", "svd --svd-method randomized",
                                   "acls --constraints sum=1", "acls --init nndsvd", "kmeans --restarts 2"}) {
    const double tol = method == "svd --svd-method randomized" ? 1e-6 : 1e-9;
    const std::string args = " factor --method " + method + " --rank 3 --iters 25 -q " + file("sv.h5");
    ASSERT_EQ(run(kAptk + args + " -o " + file("serial.h5")), 0) << method;
    for (int np : {2, 3}) {
      std::string out;
      ASSERT_EQ(run(kMpirun + " -np " + std::to_string(np) + " " + kAptk + args + " -o " + file("dist.h5"), &out), 0)
          << method << "\n" << out;
      EXPECT_LT(difference(file("dist.h5"), file("serial.h5"), "/W"), tol) << method << " at -np " << np;
      EXPECT_LT(difference(file("dist.h5"), file("serial.h5"), "/H"), tol) << method << " at -np " << np;
      EXPECT_TRUE(fs::exists(file("dist-weights.png"))) << method;
      if (method.starts_with("kmeans")) {
        const Tensor<std::int64_t> a = h5::File::open(file("dist.h5")).read<std::int64_t>("/labels");
        const Tensor<std::int64_t> b = h5::File::open(file("serial.h5")).read<std::int64_t>("/labels");
        EXPECT_TRUE(std::equal(a.values().begin(), a.values().end(), b.values().begin(), b.values().end()))
            << "k-means labels at -np " << np;
        EXPECT_TRUE(fs::exists(file("dist-labels.png")));
      }
    }
  }
}

TEST_F(MpiCli, TensorUnderMpirunWritesTheSerialModel) {
  ASSERT_EQ(run(kAptk + " dataset tensor --shape 14,11,10 --ranks 3,4,2 --noise 0.01 -q -o " + file("t.h5")), 0);
  for (const std::string opts : {"--ranks 3,4,2", "--tol 0.05 --order 2,0,1", "--ranks 3,4,2 --method hooi --sweeps 3"}) {
    const std::string args = " tensor " + file("t.h5") + " " + opts + " -q";
    ASSERT_EQ(run(kAptk + args + " -o " + file("serial.h5")), 0);
    ASSERT_EQ(run(kMpirun + " -np 3 " + kAptk + args + " -o " + file("dist.h5")), 0) << opts;
    for (const char* ds : {"/factors/0", "/factors/1", "/factors/2"})
      EXPECT_LT(difference(file("dist.h5"), file("serial.h5"), ds), 1e-9) << opts << " " << ds;
    const Tensor<double> a = h5::File::open(file("dist.h5")).read<double>("/core");
    const Tensor<double> b = h5::File::open(file("serial.h5")).read<double>("/core");
    ASSERT_EQ(a.shape(), b.shape()) << opts;
    double d = 0, n = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      d += (a[i] - b[i]) * (a[i] - b[i]);
      n += b[i] * b[i];
    }
    EXPECT_LT(std::sqrt(d / n), 1e-9) << opts;
  }
}

TEST_F(MpiCli, AProcessThatCannotOpenTheInputStopsEveryProcess) {
  // Node-local storage: the relative path exists in rank 0 and 1's folder, not in rank 2's.
  fs::create_directories(dir.path() / "with");
  fs::create_directories(dir.path() / "without");
  fs::copy_file(file("sv.h5"), dir.path() / "with" / "sv.h5");
  const std::string verb = " " + kAptk + " factor --method nmf --rank 3 -q sv.h5 -o " + file("out.h5");
  std::string out;
  const int rc = run(kMpirun + " -np 2 --wdir " + (dir.path() / "with").string() + verb + " : -np 1 --wdir " +
                         (dir.path() / "without").string() + verb,
                     &out);
  EXPECT_EQ(rc, 2) << out;
  // Every process reports the same line.
  std::size_t lines = 0;
  for (std::size_t at = 0; (at = out.find("aptk: error: rank 2 of 3: file 'sv.h5' does not exist", at)) != std::string::npos; ++at)
    ++lines;
  EXPECT_EQ(lines, 3u) << out;
  EXPECT_FALSE(fs::exists(file("out.h5")));
}

TEST_F(MpiCli, AnOutputOnlyRankZeroSeesIsWrittenFromGatheredRows) {
  // Rank 0 writes in its own folder; the others cannot see the file, so W's rows are gathered.
  fs::create_directories(dir.path() / "zero");
  fs::create_directories(dir.path() / "others");
  const std::string args = " factor --method nmf --rank 3 --iters 25 -q " + file("sv.h5");
  ASSERT_EQ(run(kAptk + args + " -o " + file("serial.h5")), 0);
  std::string out;
  ASSERT_EQ(run(kMpirun + " -np 1 --wdir " + (dir.path() / "zero").string() + " " + kAptk + args + " -o local.h5 : -np 2 --wdir " +
                    (dir.path() / "others").string() + " " + kAptk + args + " -o local.h5",
                &out),
            0)
      << out;
  const std::string written = (dir.path() / "zero" / "local.h5").string();
  EXPECT_LT(difference(written, file("serial.h5"), "/W"), 1e-9);
  EXPECT_LT(difference(written, file("serial.h5"), "/H"), 1e-9);
  EXPECT_FALSE(fs::exists(dir.path() / "others" / "local.h5"));
}

TEST_F(MpiCli, WhatIsNotDistributedSaysSo) {
  std::string out;
  EXPECT_EQ(run(kMpirun + " -np 2 " + kAptk + " factor --method cpca --clusters 2 --rank 2 -q " + file("sv.h5") +
                    " -o " + file("k.h5"),
                &out),
            2);
  EXPECT_NE(out.find("aptk factor --method cpca runs on one process"), std::string::npos) << out;
  EXPECT_EQ(run(kMpirun + " -np 2 " + kAptk + " info " + file("sv.h5"), &out), 2);
  EXPECT_NE(out.find("aptk info runs on one process"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("k.h5")));
}

}  // namespace
}  // namespace aptk
