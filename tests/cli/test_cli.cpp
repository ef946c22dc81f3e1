// End-to-end tests of the aptk executable: the demo dataset through every
// factorization method, and every bad input giving one clear line, a non-zero
// exit and no output file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../test_util.h"
#include "aptk/core/h5file.h"

namespace aptk {
namespace {

namespace fs = std::filesystem;
using test::run_command;

const std::string kAptk = APTK_BINARY;

class Cli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    std::string out;
    const int rc = run_command(kAptk + " dataset svbrdf --width 24 --height 20 --lights 12 --views 3 -q -o " +
                                   dir_->file("demo.h5"),
                               &out);
    ASSERT_EQ(rc, 0) << out;
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string demo() { return dir_->file("demo.h5"); }
  static std::string file(const std::string& n) { return dir_->file(n); }

  /// Runs a command expected to fail; checks exit code, a single "aptk: error:" line
  /// containing `expect`, and that `output` was not created.
  static void expect_clear_error(const std::string& args, const std::string& expect, const std::string& output,
                                 int code = 2) {
    std::string out;
    const int rc = run_command(kAptk + " " + args + " -q", &out);
    EXPECT_EQ(rc, code) << args << "\n" << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << "expected one line, got:\n" << out;
    EXPECT_EQ(out.rfind("aptk: error: ", 0), 0u) << out;
    EXPECT_NE(out.find(expect), std::string::npos) << "expected '" << expect << "' in: " << out;
    if (!output.empty()) {
      EXPECT_FALSE(fs::exists(output)) << output;
    }
  }

  static test::TempDir* dir_;
};
test::TempDir* Cli::dir_ = nullptr;

TEST_F(Cli, FactorWritesFactorsAndPicturesForEveryMethod) {
  for (std::string method : {"svd", "pca", "nmf", "kmeans"}) {
    const std::string out = file("f-" + method + ".h5");
    std::string text;
    const int rc = run_command(kAptk + " factor --method " + method + " --rank 4 --json -q " + demo() + " -o " + out,
                               &text);
    ASSERT_EQ(rc, 0) << text;
    EXPECT_NE(text.find("\"relative_error\""), std::string::npos) << text;
    const h5::File f = h5::File::open(out);
    const Eigen::MatrixXd W = f.read_matrix("/W"), H = f.read_matrix("/H");
    EXPECT_EQ(W.rows(), 24 * 20);
    EXPECT_EQ(W.cols(), 4);
    EXPECT_EQ(H.cols(), 12 * 3 * 3);
    EXPECT_TRUE(f.string_attribute("/", "command").has_value());
    EXPECT_TRUE(f.string_attribute("/", "input_xxh64").has_value());
    EXPECT_EQ(f.numbers_attribute("/", "grid").value(), (std::vector<double>{20, 24}));
    EXPECT_TRUE(fs::exists(file("f-" + method + "-weights.png"))) << method;
    // The planted data has 4 materials (3 + the overlay): SVD/PCA are exact at rank 4.
    const double rel = f.number_attribute("/", "relative_error").value();
    if (method == "svd" || method == "pca") {
      EXPECT_LT(rel, 1e-6) << method;
    }
    if (method == "nmf") {
      EXPECT_LT(rel, 5e-3);
    }
  }
  EXPECT_TRUE(fs::exists(file("f-kmeans-labels.png")));
  EXPECT_TRUE(fs::exists(file("f-nmf-convergence.png")));
}

TEST_F(Cli, InfoListsDatasets) {
  std::string out;
  ASSERT_EQ(run_command(kAptk + " info " + demo(), &out), 0) << out;
  EXPECT_NE(out.find("/svbrdf  20x24x12x3x3 float32"), std::string::npos) << out;
  ASSERT_EQ(run_command(kAptk + " info --json " + demo(), &out), 0) << out;
  EXPECT_NE(out.find("\"path\": \"/truth/weights\""), std::string::npos) << out;
}

TEST_F(Cli, HelpOnEveryVerb) {
  for (std::string verb : {"", "factor", "info", "dataset", "dataset svbrdf"}) {
    std::string out;
    EXPECT_EQ(run_command(kAptk + " " + verb + " --help", &out), 0) << verb;
    EXPECT_NE(out.find("Usage"), std::string::npos) << verb << out;
  }
}

TEST_F(Cli, MissingFile) {
  expect_clear_error("factor --rank 2 " + file("nope.h5") + " -o " + file("o1.h5"), "does not exist", file("o1.h5"));
}

TEST_F(Cli, WrongDataset) {
  expect_clear_error("factor --rank 2 " + demo() + ":/nothing -o " + file("o2.h5"), "has no dataset '/nothing'",
                     file("o2.h5"));
}

TEST_F(Cli, RankOutOfRange) {
  expect_clear_error("factor --rank 0 " + demo() + " -o " + file("o3.h5"), "--rank 0: must be in 1..108",
                     file("o3.h5"));
  expect_clear_error("factor --rank 109 " + demo() + " -o " + file("o3.h5"), "--rank 109", file("o3.h5"));
}

TEST_F(Cli, NonFiniteEntries) {
  const std::string bad = file("nan.h5");
  {
    h5::File f = h5::File::create(bad);
    Tensor<double> t({6, 5});
    t.at({3, 2}) = std::numeric_limits<double>::quiet_NaN();
    f.write("/X", t);
  }
  expect_clear_error("factor --method svd --rank 2 " + bad + " -o " + file("o4.h5"), "entry (3, 2) is nan",
                     file("o4.h5"));
}

TEST_F(Cli, NegativeEntriesForNmf) {
  const std::string neg = file("neg.h5");
  {
    h5::File f = h5::File::create(neg);
    Tensor<double> t({6, 5});
    for (std::size_t i = 0; i < t.size(); ++i) t[i] = 1.0;
    t.at({1, 4}) = -2.0;
    f.write("/X", t);
  }
  expect_clear_error("factor --method nmf --rank 2 " + neg + " -o " + file("o5.h5"), "non-negative", file("o5.h5"));
  // The same data are fine for the SVD.
  std::string out;
  EXPECT_EQ(run_command(kAptk + " factor --method svd --rank 2 -q " + neg + " -o " + file("o5.h5"), &out), 0) << out;
}

TEST_F(Cli, EmptyAndTruncatedFiles) {
  const std::string empty = file("empty.h5");
  std::ofstream(empty).close();
  expect_clear_error("factor --rank 2 " + empty + " -o " + file("o6.h5"), "is empty", file("o6.h5"));
  const std::string cut = file("cut.h5");
  fs::copy_file(demo(), cut);
  fs::resize_file(cut, fs::file_size(demo()) / 3);
  std::string out;
  const int rc = run_command(kAptk + " factor --rank 2 -q " + cut + " -o " + file("o7.h5"), &out);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_TRUE(out.find("truncated") != std::string::npos || out.find("corrupt") != std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("o7.h5")));
}

TEST_F(Cli, UnwritableOutput) {
  expect_clear_error("factor --rank 2 " + demo() + " -o " + file("no/such/dir/out.h5"), "does not exist", "");
  expect_clear_error("factor --rank 2 " + demo() + " -o " + dir_->path().string(), "is a directory", "");
}

TEST_F(Cli, UnknownMethodIsAParseError) {
  std::string out;
  EXPECT_NE(run_command(kAptk + " factor --method lda --rank 2 " + demo() + " -o " + file("o8.h5"), &out), 0);
  EXPECT_NE(out.find("--method"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("o8.h5")));
}

}  // namespace
}  // namespace aptk
