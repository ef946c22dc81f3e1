// End-to-end tests of the aptk executable: the demo dataset through every
// factorization method, and every bad input giving one clear line, a non-zero
// exit and no output file.
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <fstream>

#include <Eigen/Cholesky>
#include <nlohmann/json.hpp>

#include "../test_util.h"
#include "aptk/core/brdf_model.h"
#include "aptk/core/dipole.h"
#include "aptk/core/h5file.h"
#include "aptk/core/image.h"
#include "aptk/datasets/symmetric_scene.h"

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
    const int rc = run_command(kAptk + " dataset svbrdf --width 24 --height 20 --lights 12 --views 3 --noise 0 -q -o " +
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
  expect_clear_error("factor " + demo() + " -o " + file("o3.h5"), "-k/--rank not given: must be in 1..108", file("o3.h5"));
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

TEST_F(Cli, Float32DataStreamedOrInMemoryGiveOneResult) {
  // float32 non-negative data (rank 3 + noise): NMF in memory at float32 and streamed in
  // 2 KiB blocks under --memory agree; the streamed run names a negative entry and a NaN.
  const std::string data = file("f32.h5");
  Tensor<float> t({300, 12});
  const Eigen::MatrixXd X = test::uniform(300, 3, 31) * test::uniform(3, 12, 32) + 0.01 * test::uniform(300, 12, 33);
  for (Eigen::Index i = 0; i < 300; ++i)
    for (Eigen::Index j = 0; j < 12; ++j) t[std::size_t(i * 12 + j)] = float(X(i, j));
  h5::File::create(data).write("/X", t);
  std::string out;
  for (const char* memory : {"", " --memory 8KiB"}) {
    const std::string o = file(std::string("f32-nmf") + (memory[0] ? "-streamed" : "") + ".h5");
    ASSERT_EQ(run_command(kAptk + " factor --method nmf --rank 3 --iters 50 --tol 0 -q --no-pictures" + memory + " " +
                              data + " -o " + o, &out), 0) << out;
  }
  const Eigen::MatrixXd W1 = h5::File::open(file("f32-nmf.h5")).read_matrix("/W");
  const Eigen::MatrixXd W2 = h5::File::open(file("f32-nmf-streamed.h5")).read_matrix("/W");
  EXPECT_LE((W1 - W2).norm(), 1e-9 * W1.norm());
  t[5 * 12 + 7] = -1.0f;
  h5::File::create(file("f32-neg.h5")).write("/X", t);
  expect_clear_error("factor --method nmf --rank 3 --memory 8KiB " + file("f32-neg.h5") + " -o " + file("o6.h5"),
                     "entry (5, 7) is -1, expected non-negative values", file("o6.h5"));
  t[5 * 12 + 7] = std::numeric_limits<float>::quiet_NaN();
  h5::File::create(file("f32-nan.h5")).write("/X", t);
  expect_clear_error("factor --method nmf --rank 3 --memory 8KiB " + file("f32-nan.h5") + " -o " + file("o6.h5"),
                     "entry (5, 7) is nan", file("o6.h5"));
  // k-means streamed (one block of 4096 points a chunk, the file read row by row for seeds) gives
  // the in-memory result exactly; methods that do not stream refuse --memory.
  for (const char* memory : {"", " --memory 8KiB"}) {
    const std::string o = file(std::string("f32-km") + (memory[0] ? "-streamed" : "") + ".h5");
    ASSERT_EQ(run_command(kAptk + " factor --method kmeans --rank 3 -q --no-pictures" + memory + " " + data +
                              " -o " + o, &out), 0) << out;
  }
  const h5::File k1 = h5::File::open(file("f32-km.h5")), k2 = h5::File::open(file("f32-km-streamed.h5"));
  EXPECT_EQ((k1.read_matrix("/H") - k2.read_matrix("/H")).norm(), 0.0);
  EXPECT_EQ((k1.read_matrix("/W") - k2.read_matrix("/W")).norm(), 0.0);
  // The relative error comes from k-means' own first pass (||X||^2 summed in block order), so it
  // is the same number too.
  EXPECT_EQ(k1.number_attribute("/", "relative_error"), k2.number_attribute("/", "relative_error"));
  EXPECT_GT(k1.number_attribute("/", "relative_error").value_or(0), 0.0);
  // ACLS keeps float32 data as float32 and gives the result of their float64 copy.
  {
    Tensor<double> t64({300, 12});
    const Tensor<float> clean = h5::File::open(data).read<float>("/X");
    for (std::size_t i = 0; i < t64.size(); ++i) t64[i] = double(clean[i]);
    h5::File::create(file("f64.h5")).write("/X", t64);
    for (const char* in : {"f32.h5", "f64.h5"})
      ASSERT_EQ(run_command(kAptk + " factor --method acls --rank 3 --iters 20 --tol 0 -q --no-pictures " + file(in) +
                                " -o " + file(std::string("acls-") + in), &out), 0) << out;
    const h5::File a32 = h5::File::open(file("acls-f32.h5")), a64 = h5::File::open(file("acls-f64.h5"));
    const Eigen::MatrixXd P32 = a32.read_matrix("/W") * a32.read_matrix("/H");
    const Eigen::MatrixXd P64 = a64.read_matrix("/W") * a64.read_matrix("/H");
    EXPECT_LE((P32 - P64).norm(), 1e-9 * P64.norm());
    EXPECT_NEAR(a32.number_attribute("/", "relative_error").value_or(-1),
                a64.number_attribute("/", "relative_error").value_or(1), 1e-9);
  }
  expect_clear_error("factor --method acls --rank 3 --memory 8KiB " + data + " -o " + file("o6.h5"),
                     "--memory streams the data for --method svd, pca, nmf or kmeans only", file("o6.h5"));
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
  EXPECT_NE(out.find("is cut off: it has"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("o7.h5")));
}

TEST_F(Cli, UnwritableOutput) {
  expect_clear_error("factor --rank 2 " + demo() + " -o " + file("no/such/dir/out.h5"), "does not exist", "");
  expect_clear_error("factor --rank 2 " + demo() + " -o " + dir_->path().string(), "is a directory", "");
}

TEST_F(Cli, ABuildWithoutMpiRefusesSeveralMpiProcesses) {
  // What mpirun -np 2 sets in each process; this build has no MPI, so each would run the whole job.
  std::string out;
  const int rc = run_command("env OMPI_COMM_WORLD_SIZE=2 " + kAptk + " factor --rank 2 -q " + demo() + " -o " +
                                 file("mpi.h5"),
                             &out);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_EQ(out.rfind("aptk: error: started by an MPI launcher with 2 processes", 0), 0u) << out;
  EXPECT_FALSE(fs::exists(file("mpi.h5")));
}

TEST_F(Cli, ParseErrorsAndUnknownVerbsAreOneLineWithExitTwo) {
  expect_clear_error("frobnicate", "unknown verb 'frobnicate'; the verbs are factor,", "");
  expect_clear_error("factor " + demo() + " --rank 2 --no-such-flag -o " + file("p1.h5"), "--no-such-flag", file("p1.h5"));
  expect_clear_error("factor --method lda --rank 2 " + demo() + " -o " + file("p2.h5"), "--method", file("p2.h5"));
  std::string out;
  EXPECT_EQ(run_command(kAptk + " --version", &out), 0) << out;
  EXPECT_EQ(run_command(kAptk + " factor --help", &out), 0) << out;
}

TEST_F(Cli, LibraryFieldsAreNamedByTheirFlags) {
  // The library says NmfOptions::stop.max_iterations; the user reads the flag they typed.
  expect_clear_error("factor --method nmf --rank 2 --iters 0 " + demo() + " -o " + file("i0.h5"), "--iters 0: must be >= 1",
                     file("i0.h5"));
  expect_clear_error("factor --method nmf --rank 2 --tol nan " + demo() + " -o " + file("t0.h5"),
                     "--tol nan: must be a finite number >= 0", file("t0.h5"));
  expect_clear_error("factor --method svd --rank 2 --oversampling -1 " + demo() + " -o " + file("o0.h5"),
                     "--oversampling -1: must be >= 0", file("o0.h5"));
}

TEST_F(Cli, QuietSilencesTheSummaryButNotTheJson) {
  std::string out;
  ASSERT_EQ(run_command(kAptk + " factor --method pca --rank 2 -q " + demo() + " -o " + file("q.h5"), &out), 0) << out;
  EXPECT_EQ(out, "");
  ASSERT_EQ(run_command(kAptk + " factor --method pca --rank 2 -q --json " + demo() + " -o " + file("q.h5"), &out), 0);
  EXPECT_EQ(nlohmann::json::parse(out)["method"], "pca-exact");
}

TEST_F(Cli, ATensorWithoutAxesNeedsRowAxesAndTheAxesUsedAreRecorded) {
  std::string out;
  ASSERT_EQ(run_command(kAptk + " dataset tensor --shape 6,5,4 --ranks 2,2,2 -q -o " + file("t.h5"), &out), 0) << out;
  expect_clear_error("factor --method svd --rank 2 " + file("t.h5") + " -o " + file("ts.h5"),
                     "no 'axes' attribute, so which axes index the rows is unknown; set --row-axes", file("ts.h5"));
  ASSERT_EQ(run_command(kAptk + " factor --method svd --rank 2 --row-axes 2 -q " + file("t.h5") + " -o " + file("ts.h5"), &out),
            0)
      << out;
  const h5::File f = h5::File::open(file("ts.h5"));
  EXPECT_EQ(f.read_matrix("/W").rows(), 30);
  EXPECT_EQ(f.number_attribute("/", "row_axes").value(), 2);
  EXPECT_EQ(f.numbers_attribute("/", "input_shape").value(), (std::vector<double>{6, 5, 4}));
  // The SVBRDF's own axes are recorded as they were used.
  ASSERT_EQ(run_command(kAptk + " factor --method svd --rank 2 -q " + demo() + ":svbrdf -o " + file("sv.h5"), &out), 0) << out;
  EXPECT_EQ(h5::File::open(file("sv.h5")).string_attribute("/", "input_axes").value(), "y,x,light,view,channel");
}

TEST_F(Cli, UnknownMethodIsAParseError) {
  std::string out;
  EXPECT_NE(run_command(kAptk + " factor --method lda --rank 2 " + demo() + " -o " + file("o8.h5"), &out), 0);
  EXPECT_NE(out.find("--method"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("o8.h5")));
}


class CliReflectance : public ::testing::Test {
 protected:
  test::TempDir dir;
  std::string file(const std::string& n) const { return dir.file(n); }
  std::string aptk(const std::string& args, int* rc = nullptr) const {
    std::string out;
    const int code = test::run_command(kAptk + " " + args, &out);
    if (rc) *rc = code;
    return out;
  }
  /// Each case (arguments, expected text) fails with exit code `code` (0: any non-zero exit),
  /// printing one line that contains the text, and leaves no output file.
  void expect_one_line_errors(const std::vector<std::pair<std::string, std::string>>& cases, int code = 2) const {
    for (const auto& [args, expect] : cases) {
      int rc = 0;
      const std::string out = aptk(args + " -q -o " + file("bad.h5"), &rc);
      if (code != 0) EXPECT_EQ(rc, code) << args << "\n" << out;
      else EXPECT_NE(rc, 0) << args << "\n" << out;
      EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << args << "\n" << out;
      EXPECT_NE(out.find(expect), std::string::npos) << args << "\n" << out;
      EXPECT_FALSE(fs::exists(file("bad.h5"))) << args;
    }
  }
};

TEST_F(CliReflectance, FitPerTexelAndFromSamples) {
  int rc = 0;
  aptk("dataset svbrdf --width 8 --height 6 --lights 16 --views 3 --no-overlay -q -o " + file("s.h5"), &rc);
  ASSERT_EQ(rc, 0);
  std::string out = aptk("fit --model ward --starts 1 --json -q " + file("s.h5") + " -o " + file("fit.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const h5::File f = h5::File::open(file("fit.h5"));
  EXPECT_EQ(f.shape("/params"), (Shape{6, 8, 7}));
  EXPECT_EQ(f.string_attribute("/params", "model").value(), "lambertian+ward");
  EXPECT_TRUE(fs::exists(file("fit-params.png")));

  // One BRDF's samples from a known model: the fit finds its parameters.
  {
    h5::File s = h5::File::create(file("samples.h5"));
    const BrdfModel model = BrdfModel::parse("lambertian+ward");
    const std::vector<double> p{0.3, 0.2, 0.1, 0.2, 0.2, 0.2, 0.25};
    Tensor<double> wi({60, 3}), wo({60, 3}), v({60, 3});
    for (std::size_t i = 0; i < 60; ++i) {
      const double t = 0.1 + 1.2 * double(i % 10) / 10, u = 0.2 + 1.1 * double(i / 10) / 6;
      const double a[3] = {std::sin(t), 0, std::cos(t)}, b[3] = {-std::sin(u) * 0.8, std::sin(u) * 0.6, std::cos(u)};
      double rgb[3];
      model.eval(p.data(), a, b, rgb);
      for (std::size_t c = 0; c < 3; ++c) {
        wi.at({i, c}) = a[c];
        wo.at({i, c}) = b[c];
        v.at({i, c}) = rgb[c];
      }
    }
    s.write("/wi", wi);
    s.write("/wo", wo);
    s.write("/values", v);
  }
  out = aptk("fit --model ward --json -q " + file("samples.h5") + " -o " + file("one.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_NEAR(j["params"]["ward.alpha"].get<double>(), 0.25, 1e-6) << out;
  EXPECT_NEAR(j["params"]["lambertian.rho_r"].get<double>(), 0.3, 1e-6) << out;
  EXPECT_TRUE(fs::exists(file("one-sphere.png")));
}

TEST_F(CliReflectance, MaterialsClusterAndCompareWithKmeans) {
  int rc = 0;
  aptk("dataset svbrdf --width 20 --height 16 --lights 16 --views 3 --no-overlay -q -o " + file("s.h5"), &rc);
  ASSERT_EQ(rc, 0);
  const std::string out = aptk("materials --clusters 3 --json -q " + file("s.h5") + " -o " + file("m.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("\"lensch_accuracy\": 1.0"), std::string::npos) << out;
  EXPECT_NE(out.find("\"kmeans_accuracy\""), std::string::npos) << out;
  for (const char* p : {"m-clusters.png", "m-weights.png", "m-spheres.png"}) EXPECT_TRUE(fs::exists(file(p))) << p;
}

TEST_F(CliReflectance, MaterialsClusterACollectionOfMeasuredBrdfs) {
  // Three matte materials and three mirror-like ones (peaks near 1000 1/sr), as a list of specs.
  {
    std::ofstream list(file("brdfs.txt"));
    for (const char* c : {"0.1,0.5,0.2", "0.6,0.2,0.2", "0.3,0.3,0.7"}) list << "lambertian=" << c << "\n";
    for (const char* c : {"0.01,0.01,0.01,800,700,600,-1,2000", "0.02,0.01,0.01,1200,900,900,-1,2500",
                          "0.01,0.02,0.01,600,800,1000,-1,1800"})
      list << "lambertian+lafortune=" << c << "\n";
  }
  int rc = 0;
  const std::string out = aptk("materials -k 2 --json -q " + file("brdfs.txt") + " -o " + file("c.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["space"], "log");
  ASSERT_EQ(j["members"].size(), 2u);
  for (const auto& m : j["members"]) {
    ASSERT_EQ(m["materials"].size(), 3u) << out;
    const std::string first = m["materials"][0], kind = first.substr(0, first.find('='));
    for (const auto& name : m["materials"]) EXPECT_EQ(name.get<std::string>().substr(0, kind.size() + 1), kind + "=");
  }
  EXPECT_TRUE(fs::exists(file("c-members.png")));
  EXPECT_FALSE(fs::exists(file("c-clusters.png")));  // no texel grid to map
  // --no-pictures as for ps, share and factor: the model alone.
  ASSERT_EQ((aptk("materials -k 2 -q --no-pictures " + file("brdfs.txt") + " -o " + file("np.h5"), &rc), rc), 0);
  EXPECT_TRUE(fs::exists(file("np.h5")));
  EXPECT_FALSE(fs::exists(file("np-members.png")));
  EXPECT_FALSE(fs::exists(file("np-spheres.png")));
  const std::string bad = aptk("materials " + file("nothing.json") + " -o " + file("d.h5"), &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(bad.find("no such file or folder (expected FILE.json of neural BRDFs"), std::string::npos) << bad;
  EXPECT_FALSE(fs::exists(file("d.h5")));
}

TEST_F(CliReflectance, FitAMeasuredTableInLogSpace) {
  int rc = 0;
  std::string out =
      aptk("brdf resample --brdf lambertian+ward=0.3,0.2,0.1,0.4,0.4,0.4,0.08 -o " + file("m.binary"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("fit --model ward --json -q " + file("m.binary") + " -o " + file("mf.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["space"], "log");
  // A table holds cell values (nearest cell): the fit recovers the lobe to the grid's resolution.
  EXPECT_NEAR(j["params"]["ward.alpha"].get<double>(), 0.08, 0.01) << out;
  EXPECT_NEAR(j["params"]["lambertian.rho_r"].get<double>(), 0.3, 0.03) << out;
}

TEST_F(CliReflectance, RenderAndConvertTables) {
  int rc = 0;
  std::string out =
      aptk("brdf resample --brdf lambertian+ward=0.3,0.3,0.3,0.2,0.2,0.2,0.1 -o " + file("w.binary"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("brdf convert " + file("w.binary") + " -o " + file("w.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("render sphere --brdf " + file("w.h5") + " --light 30,0 --size 64 -o " + file("w.png"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const Image img = read_png(file("w.png"));
  EXPECT_EQ(img.width, 64);
  out = aptk("brdf albedo --brdf lambertian=0.5,0.5,0.5 --json", &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("\"energy_conserving_at_these_angles\": true"), std::string::npos) << out;
}

TEST_F(CliReflectance, BadInputsGiveOneLine) {
  int rc = 0;
  {
    std::ofstream f(file("bad.binary"), std::ios::binary);
    f << "not a merl file at all";
  }
  std::string out = aptk("brdf convert " + file("bad.binary") + " -o " + file("x.h5"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("header"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("x.h5")));
  out = aptk("render sphere --brdf lambertian=0.5,0.5 --light 0,0,1 -o " + file("s.png"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("takes 3 parameters, got 2"), std::string::npos) << out;
  out = aptk("render sphere --brdf lambertian+ward=0.5,0.5,0.5,0.1,0.1,0.1,7 -o " + file("s.png"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("ward.alpha = 7 is outside its valid range"), std::string::npos) << out;
  out = aptk("render sphere --brdf lambertian=0.5,0.5,0.5 --light up -o " + file("s.png"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("--light 'up'"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("s.png")));
}


class CliTensor : public ::testing::Test {
 protected:
  test::TempDir dir;
  std::string file(const std::string& n) const { return dir.file(n); }
  std::string aptk(const std::string& args, int* rc) const {
    std::string out;
    *rc = test::run_command(kAptk + " " + args, &out);
    return out;
  }
};

TEST_F(CliTensor, InCoreOutOfCoreAndReconstruct) {
  int rc = 0;
  std::string out = aptk("dataset tensor --shape 48,20,16 --ranks 4,3,3 --noise 0.01 --axes a,b,c -q -o " +
                             file("t.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("tensor --ranks 4,3,3 --json -q " + file("t.h5") + " -o " + file("m.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const double in_core = nlohmann::json::parse(out)["relative_error"].get<double>();
  EXPECT_LT(in_core, 0.02);
  // A budget of 64 KiB streams the 48 x 20 x 16 tensor (120 KiB as float64) in row blocks.
  out = aptk("tensor --ranks 4,3,3 --memory 64KiB --json -q " + file("t.h5") + " -o " + file("m2.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_TRUE(j["out_of_core"].get<bool>());
  EXPECT_NEAR(j["relative_error"].get<double>(), in_core, 1e-9);
  EXPECT_TRUE(fs::exists(file("m-spectra.png")));
  out = aptk("reconstruct " + file("m.h5") + " --slice c=2 -o " + file("r.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(h5::File::open(file("r.h5")).shape("/T"), (Shape{48, 20}));
  out = aptk("tensor --tol 0.05 -q " + file("t.h5") + " -o " + file("m3.h5"), &rc);
  EXPECT_EQ(rc, 0) << out;
  // The randomized HOSVD (block Krylov on each unfolding) finds the exact one's error: on mode
  // 0 of a 200 x 12 x 10 tensor (the others take their cheaper Gram matrices). It needs the
  // ranks, and runs in memory.
  out = aptk("dataset tensor --shape 200,12,10 --ranks 2,3,2 --noise 0.01 -q -o " + file("t2.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("tensor --ranks 2,3,2 --json -q " + file("t2.h5") + " -o " + file("m4e.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const double exact = nlohmann::json::parse(out)["relative_error"].get<double>();
  out = aptk("tensor --ranks 2,3,2 --mode-svd krylov --krylov-oversampling 2 --json -q " + file("t2.h5") + " -o " +
                 file("m4.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NEAR(nlohmann::json::parse(out)["relative_error"].get<double>(), exact, 1e-9 * exact);
  const h5::File m4 = h5::File::open(file("m4.h5"));
  EXPECT_EQ(m4.string_attribute("/", "option.mode_svd"), std::optional<std::string>("krylov"));
  EXPECT_EQ(m4.string_attribute("/", "option.mode_svd_krylov_oversampling"), std::optional<std::string>("2"));
  EXPECT_NE(m4.string_attribute("/", "message").value_or("").find("exact Gram matrices for modes 1, 2"),
            std::string::npos);
  EXPECT_EQ(m4.shape("/singular_values/0"), (Shape{2}));  // the truncated SVD's leading values only
  out = aptk("tensor --tol 0.05 --mode-svd krylov -q " + file("t.h5") + " -o " + file("m5.h5"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("--mode-svd krylov finds only the leading singular vectors: give the ranks (or --mode-svd exact)"),
            std::string::npos)
      << out;
  out = aptk("tensor --ranks 4,3,3 --mode-svd randomized --memory 64KiB -q " + file("t.h5") + " -o " + file("m5.h5"),
             &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("runs in memory only"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("m5.h5")));
}

TEST_F(CliTensor, BadInputs) {
  int rc = 0;
  aptk("dataset tensor --shape 12,10,8 --ranks 2,2,2 -q -o " + file("t.h5"), &rc);
  ASSERT_EQ(rc, 0);
  std::string out = aptk("tensor --ranks 2,2 -q " + file("t.h5") + " -o " + file("m.h5"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("has 3 modes"), std::string::npos) << out;
  out = aptk("tensor --ranks 2,11,2 -q " + file("t.h5") + " -o " + file("m.h5"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("rank 11 for mode 1 is outside 1..10"), std::string::npos) << out;
  out = aptk("tensor --ranks 2,2,2 --memory 1KiB -q " + file("t.h5") + " -o " + file("m.h5"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("too small for one row block"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("m.h5")));
  aptk("tensor --ranks 2,2,2 -q " + file("t.h5") + " -o " + file("ok.h5"), &rc);
  out = aptk("reconstruct " + file("ok.h5") + " --slice light=1 -o " + file("r.h5"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("axis 'light' does not exist"), std::string::npos) << out;
  // An index out of range, or an axis fixed twice, is refused (they were ignored, or the last won).
  for (const auto& [slice, expect] : std::vector<std::pair<std::string, std::string>>{
           {"0=-1", "index '-1' of axis '0' is not in 0.."}, {"0=1e308", "index '1e308'"}, {"0=1,0=0", "fixed twice"}}) {
    out = aptk("reconstruct " + file("ok.h5") + " --slice " + slice + " -o " + file("r.h5"), &rc);
    EXPECT_EQ(rc, 2) << slice << "\n" << out;
    EXPECT_NE(out.find(expect), std::string::npos) << out;
  }
  // --scratch must be a folder (a file's name aborted the program when cleaning up), and a
  // budget of inf is no size.
  out = aptk("tensor --ranks 2,2,2 --memory 700 --scratch " + file("t.h5") + " -q " + file("t.h5") + " -o " + file("m5.h5"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("--scratch '" + file("t.h5") + "': is not a folder"), std::string::npos) << out;
  out = aptk("tensor --ranks 2,2,2 --memory inf -q " + file("t.h5") + " -o " + file("m5.h5"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("memory size 'inf' is too large"), std::string::npos) << out;
}

TEST_F(CliTensor, ClusteredPca) {
  int rc = 0;
  aptk("dataset svbrdf --width 16 --height 12 --lights 8 --views 2 -q -o " + file("s.h5"), &rc);
  ASSERT_EQ(rc, 0);
  const std::string out =
      aptk("factor --method cpca --clusters 3 --rank 2 --json -q " + file("s.h5") + " -o " + file("c.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_GT(j["compression_ratio"].get<double>(), 1.0);
  EXPECT_TRUE(fs::exists(file("c-labels.png")));
}


class CliHMatrix : public ::testing::Test {
 protected:
  test::TempDir dir;
  std::string file(const std::string& n) const { return dir.file(n); }
  std::string aptk(const std::string& args, int* rc) const {
    std::string out;
    *rc = test::run_command(kAptk + " " + args, &out);
    return out;
  }
  /// d.h5: A.h5's kernel matrix as an H-matrix at eps 1e-10 (leaf 16); returns A and x.
  void build_accurate(Eigen::MatrixXd& A, Eigen::VectorXd& x) const {
    int rc = 0;
    const std::string out = aptk("hmatrix build --dense " + file("A.h5") + ":/A --points " + file("pts.h5") +
                                     " --eps 1e-10 --leaf 16 -q -o " + file("d.h5"), &rc);
    ASSERT_EQ(rc, 0) << out;
    const h5::File a = h5::File::open(file("A.h5"));
    A = a.read_matrix("/A");
    x = a.read_vector("/x");
  }
  void SetUp() override {
    h5::File f = h5::File::create(file("pts.h5"));
    Tensor<double> p({400, 2});
    for (std::size_t i = 0; i < 400; ++i) {
      p.at({i, 0}) = (double(i % 20) + 0.5) / 20;
      p.at({i, 1}) = (double(i / 20) + 0.5) / 20;
    }
    f.write("/P", p);
    Tensor<double> A({400, 400}), x({400});
    for (std::size_t i = 0; i < 400; ++i) {
      x[i] = std::sin(double(i));
      for (std::size_t j = 0; j < 400; ++j) {
        const double dx = p.at({i, 0}) - p.at({j, 0}), dy = p.at({i, 1}) - p.at({j, 1});
        A.at({i, j}) = 1.0 / (1.0 + (dx * dx + dy * dy) / 0.0025);
      }
    }
    h5::File m = h5::File::create(file("A.h5"));
    m.write("/A", A);
    m.write("/x", x);
    m.write("/few", Tensor<double>({10, 2}));
  }
};

TEST_F(CliHMatrix, BuildInfoApply) {
  int rc = 0;
  std::string out = aptk("hmatrix build --kernel cauchy --h 0.05 --points " + file("pts.h5") +
                             " --eps 1e-6 --leaf 16 --json -q -o " + file("k.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_LT(nlohmann::json::parse(out)["relative_error"].get<double>(), 1e-6);
  EXPECT_TRUE(fs::exists(file("k-blocks.png")));
  out = aptk("hmatrix build --dense " + file("A.h5") + ":/A --points " + file("pts.h5") + " --eps 1e-6 --leaf 16 --json -q -o " +
                 file("d.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_LT(nlohmann::json::parse(out)["relative_error"].get<double>(), 1e-6);
  out = aptk("hmatrix info --json " + file("d.h5") + " --picture " + file("pic.png"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(fs::exists(file("pic.png")));
  // The picture is a PNG whatever its name: another extension is refused, not written as one.
  out = aptk("hmatrix info -q " + file("d.h5") + " --picture " + file("pic.txt"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("expected a .png file name"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("pic.txt")));
  // The H² conversion of the kernel matrix: within its tolerance of the H-matrix, and smaller.
  aptk("hmatrix build --kernel cauchy --h 0.05 --points " + file("pts.h5") + " --eps 1e-7 --leaf 16 --no-coarsen -q -o " +
           file("kn.h5"), &rc);
  ASSERT_EQ(rc, 0);
  out = aptk("hmatrix info --json --h2 1e-5 " + file("kn.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const nlohmann::json h2 = nlohmann::json::parse(out)["h2"];
  EXPECT_LT(h2["relative_difference"].get<double>(), 1e-5) << out;
  EXPECT_GT(h2["relative_difference"].get<double>(), 1e-8) << out;
  EXPECT_LT(h2["storage_over_hmatrix"].get<double>(), 1.0) << out;
  EXPECT_NE(aptk("hmatrix info --h2 2 " + file("kn.h5"), &rc).find("H2Options::eps = 2"), std::string::npos);
  EXPECT_NE(rc, 0);
  for (const char* bad : {"0", "-1", "nan"}) {
    aptk(std::string("hmatrix info --h2 ") + bad + " " + file("kn.h5"), &rc);
    EXPECT_NE(rc, 0) << bad;
  }
  // The H²-matrix written to its file (aptk hmatrix h2): info and apply read it, and its product
  // is near the H-matrix's (eps bounds the Frobenius norm; one vector's error may be a few times it).
  out = aptk("hmatrix h2 --json --eps 1e-5 " + file("kn.h5") + " -o " + file("kn2.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(nlohmann::json::parse(out)["storage"], h2["storage"]) << out;
  EXPECT_TRUE(fs::exists(file("kn2-blocks.png")));
  out = aptk("hmatrix info --json " + file("kn2.h5") + " --picture " + file("kn2-info.png"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(fs::exists(file("kn2-info.png")));
  out = aptk("hmatrix info --json " + file("kn2.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(nlohmann::json::parse(out)["kind"], "h2matrix") << out;
  EXPECT_EQ(nlohmann::json::parse(out)["storage"], h2["storage"]) << out;
  for (const char* m : {"kn", "kn2"}) {
    out = aptk("hmatrix apply " + file(std::string(m) + ".h5") + " " + file("A.h5") + ":/x -q -o " + file(std::string(m) + "-y.h5"), &rc);
    ASSERT_EQ(rc, 0) << out;
  }
  const Eigen::VectorXd yh = h5::File::open(file("kn-y.h5")).read_vector("/Y");
  const Eigen::VectorXd y2 = h5::File::open(file("kn2-y.h5")).read_vector("/Y");
  EXPECT_LT((y2 - yh).norm() / yh.norm(), 1e-4);
  EXPECT_GT((y2 - yh).norm(), 0.0);  // (it is the H² form that was applied)
  out = aptk("hmatrix h2 --eps 1e-5 " + file("kn.h5") + " -o " + file("kn.h5"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("never overwritten"), std::string::npos) << out;
  out = aptk("hmatrix apply " + file("d.h5") + " " + file("A.h5") + ":/x -q -o " + file("y.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const h5::File a = h5::File::open(file("A.h5"));
  const Eigen::VectorXd y = h5::File::open(file("y.h5")).read_vector("/Y");
  const Eigen::VectorXd ref = a.read_matrix("/A") * a.read_vector("/x");
  EXPECT_LT((y - ref).norm() / ref.norm(), 1e-6);
  out = aptk("hmatrix apply --transpose " + file("d.h5") + " " + file("A.h5") + ":/x -q -o " + file("yt.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
}

TEST_F(CliHMatrix, BadInputs) {
  int rc = 0;
  const std::string pts = " --points " + file("pts.h5");
  for (auto [args, expect] : std::vector<std::pair<std::string, std::string>>{
           {"--kernel cauchy" + pts + " --eps 0", "--eps 0: must be in (0, 1)"},
           {"--kernel cauchy" + pts + " --eps 1", "--eps 1: must be in (0, 1)"},
           {"--kernel cauchy" + pts + " --eta 0", "--eta 0: must be a finite number > 0"},
           {"--kernel cauchy" + pts + " --leaf 0", "--leaf 0"},
           {"--kernel sinc" + pts, "kernel 'sinc' is unknown"},
           {"--dense " + file("A.h5") + ":/A --points " + file("A.h5") + ":/few", "--points has 10 points"},
           {"--kernel cauchy --points " + file("A.h5") + ":/A", "expected n points x d"},
       }) {
    const std::string out = aptk("hmatrix build " + args + " -q -o " + file("bad.h5"), &rc);
    EXPECT_EQ(rc, 2) << args << "\n" << out;
    EXPECT_NE(out.find(expect), std::string::npos) << args << "\n" << out;
    EXPECT_FALSE(fs::exists(file("bad.h5")));
  }
  std::string out = aptk("hmatrix info " + file("A.h5"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("not an aptk H-matrix"), std::string::npos) << out;
  aptk("hmatrix build --kernel cauchy" + pts + " -q -o " + file("k.h5"), &rc);
  ASSERT_EQ(rc, 0);
  {
    h5::File f = h5::File::open(file("A.h5"), h5::File::Mode::ReadWrite);
    f.write("/short", Tensor<double>({7}));
  }
  out = aptk("hmatrix apply " + file("k.h5") + " " + file("A.h5") + ":/short -q -o " + file("y.h5"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("7 rows, the matrix needs 400"), std::string::npos) << out;
  {  // NaN in X: named, as solve names it, not passed on into Y
    h5::File f = h5::File::open(file("A.h5"), h5::File::Mode::ReadWrite);
    Tensor<double> v({400});
    v[17] = std::nan("");
    f.write("/nan", v);
  }
  out = aptk("hmatrix apply " + file("k.h5") + " " + file("A.h5") + ":/nan -q -o " + file("y.h5"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("non-finite values"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("y.h5")));
}

TEST_F(CliHMatrix, SolveByGmresLuAndCholesky) {
  int rc = 0;
  std::string out;
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
  ASSERT_NO_FATAL_FAILURE(build_accurate(A, b));
  A += 0.1 * Eigen::MatrixXd::Identity(400, 400);
  const Eigen::VectorXd ref = A.ldlt().solve(b);
  for (const std::string method : {"gmres", "lu", "cholesky"}) {
    out = aptk("hmatrix solve " + file("d.h5") + " " + file("A.h5") + ":/x --shift 0.1 --method " + method + " --json -q -o " +
                   file("x-" + method + ".h5"), &rc);
    ASSERT_EQ(rc, 0) << method << ": " << out;
    const auto j = nlohmann::json::parse(out);
    EXPECT_LT(j["relative_residual"].get<double>(), 1e-7) << method;
    const Eigen::VectorXd x = h5::File::open(file("x-" + method + ".h5")).read_vector("/X");
    EXPECT_LT((x - ref).norm() / ref.norm(), 1e-6) << method;
    if (method == "gmres") EXPECT_LE(j["iterations"].get<int>(), 10) << "preconditioned by a loose H-LU";
    else EXPECT_NEAR(j["log_abs_determinant"].get<double>(), A.ldlt().vectorD().array().abs().log().sum(), 1e-6) << method;
  }
  {
    h5::File f = h5::File::open(file("A.h5"), h5::File::Mode::ReadWrite);
    f.write("/short", Tensor<double>({7}));
  }
  for (auto [args, expect] : std::vector<std::pair<std::string, std::string>>{
           {file("A.h5") + ":/x", "expected qr"},
           {file("A.h5") + ":/short", "7 rows, the matrix needs 400"},
       }) {
    const std::string method = args.find("short") != std::string::npos ? "lu" : "qr";
    out = aptk("hmatrix solve " + file("d.h5") + " " + args + " --method " + method + " -q -o " + file("bad.h5"), &rc);
    EXPECT_EQ(rc, 2) << out;
    EXPECT_NE(out.find(method == "qr" ? "--method 'qr' is unknown" : expect), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(file("bad.h5")));
  }
  // Cholesky of an indefinite matrix: a clear failure, no output.
  out = aptk("hmatrix solve " + file("d.h5") + " " + file("A.h5") + ":/x --shift -10 --method cholesky -q -o " + file("bad.h5"), &rc);
  EXPECT_NE(rc, 0) << out;
  EXPECT_NE(out.find("not positive definite"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("bad.h5")));
}


TEST_F(CliHMatrix, AddAndMultiplyInHArithmetic) {
  int rc = 0;
  Eigen::MatrixXd A;
  Eigen::VectorXd x;
  ASSERT_NO_FATAL_FAILURE(build_accurate(A, x));
  std::string out = aptk("hmatrix multiply " + file("d.h5") + " " + file("d.h5") + " --eps 1e-8 --json -q -o " + file("p.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(nlohmann::json::parse(out)["operation"], "multiply");
  out = aptk("hmatrix add " + file("d.h5") + " " + file("p.h5") + " --alpha 2 --beta -0.5 --eps 1e-8 -q -o " + file("s.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  for (const auto& [m, ref] : std::vector<std::pair<std::string, Eigen::VectorXd>>{
           {"p", A * (A * x)}, {"s", 2 * (A * x) - 0.5 * (A * (A * x))}}) {
    out = aptk("hmatrix apply " + file(m + ".h5") + " " + file("A.h5") + ":/x -q -o " + file(m + "-y.h5"), &rc);
    ASSERT_EQ(rc, 0) << out;
    const Eigen::VectorXd y = h5::File::open(file(m + "-y.h5")).read_vector("/Y");
    EXPECT_LT((y - ref).norm() / ref.norm(), 1e-6) << m;
  }
  // Trees that do not agree: one line, exit 2, no output.
  out = aptk("hmatrix build --dense " + file("A.h5") + ":/A --points " + file("pts.h5") + " --leaf 8 -q -o " + file("d8.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("hmatrix multiply " + file("d.h5") + " " + file("d8.h5") + " -q -o " + file("bad.h5"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("must be the"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("bad.h5")));
}

class CliShadeTree : public CliReflectance {
 protected:
  void SetUp() override {
    int rc = 0;
    const std::string out = aptk("dataset svbrdf --width 24 --height 20 --lights 40 --views 3 -q -o " + file("s.h5"), &rc);
    ASSERT_EQ(rc, 0) << out;
  }
};

TEST_F(CliShadeTree, CompareIsolatesTheOverlayWithAcls) {
  int rc = 0;
  const std::string out = aptk("compare " + file("s.h5") + " --json -q -o " + file("cmp.png"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  std::map<std::string, nlohmann::json> by;
  for (const auto& m : j["methods"]) by[m["method"].get<std::string>()] = m;
  ASSERT_EQ(by.size(), 4u);
  const double acls = by["ACLS"]["weight_error"].get<double>();
  EXPECT_LT(acls, 0.1);
  EXPECT_LT(acls, 0.5 * by["NMF"]["weight_error"].get<double>());
  EXPECT_LT(acls, 0.5 * by["k-means"]["weight_error"].get<double>());
  // ACLS pays for physical validity with a little accuracy: at or slightly above PCA's error.
  EXPECT_GE(by["ACLS"]["rms"].get<double>(), by["PCA"]["rms"].get<double>() * (1 - 1e-9));
  EXPECT_LT(by["ACLS"]["rms"].get<double>(), 1.5 * by["PCA"]["rms"].get<double>());
  EXPECT_TRUE(fs::exists(file("cmp.png")));
  EXPECT_TRUE(fs::exists(file("cmp-table.md")));
}

TEST_F(CliShadeTree, BuildRenderEdit) {
  int rc = 0;
  std::string out = aptk("tree build " + file("s.h5") + " --materials 4 --json -q -o " + file("t.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_LT(j["level1_relative_error"].get<double>(), 0.03);
  EXPECT_LT(j["tree_relative_error"].get<double>(), 0.15);
  for (const char* p : {"t-weights.png", "t-spheres.png", "t-curves.png"}) EXPECT_TRUE(fs::exists(file(p))) << p;
  out = aptk("tree render " + file("t.h5") + " --sphere 1 -q -o " + file("sphere.png"), &rc);
  EXPECT_EQ(rc, 0) << out;
  out = aptk("tree render " + file("t.h5") + " --light 30,45 --view 0,0,1 -q -o " + file("sample.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const Image sample = read_image(file("sample.pfm"));
  EXPECT_EQ(sample.width, 24);
  EXPECT_EQ(sample.height, 20);
  out = aptk("tree edit " + file("t.h5") + " --shinier 0=2 --swap 1,2 -q -o " + file("t2.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  {
    std::ofstream curve(file("curve.txt"));
    for (int i = 0; i < 64; ++i) curve << 0.5 * (64 - i) / 64.0 << (i % 8 == 7 ? "\n" : " ");
  }
  out = aptk("tree edit " + file("t.h5") + " --curve 2/0/h=" + file("curve.txt") + " -q -o " + file("t3.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const Eigen::VectorXd c = h5::File::open(file("t3.h5")).read_vector("/basis/2/0/theta_h");
  EXPECT_DOUBLE_EQ(c(0), 0.5);
  EXPECT_DOUBLE_EQ(c(63), 0.5 / 64.0);
}

TEST_F(CliShadeTree, BadInputsGiveOneLine) {
  int rc = 0;
  // An unknown flag is a parse error: one line, exit 2, like every bad input.
  const std::string parse_error = aptk("tree build " + file("s.h5") + " --iters 5 -q -o " + file("t.h5"), &rc);
  ASSERT_EQ(rc, 2);
  EXPECT_EQ(parse_error.rfind("aptk: error: ", 0), 0u) << parse_error;
  aptk("tree build " + file("s.h5") + " --materials 3 -q --no-pictures -o " + file("t.h5"), &rc);
  ASSERT_EQ(rc, 0);
  {
    std::ofstream bad(file("short.txt"));
    bad << "1 2 3\n";
    std::ofstream shape(file("shape.json"));
    shape << R"({"materials": 3, "colour": 2})";
    std::ofstream neg(file("neg.txt"));
    neg << "1 -2 x\n";
  }
  expect_one_line_errors({
           {"tree build " + file("s.h5") + " --shape " + file("shape.json"), "unknown key 'colour'"},
           {"tree build " + file("s.h5") + " --materials 100000", "exceeds what the data support"},
           {"tree edit " + file("t.h5") + " --curve 0/0/h=" + file("short.txt"), "3 values, the tree has 64 bins"},
           {"tree edit " + file("t.h5") + " --curve 0/0/h=" + file("neg.txt"), "line 1: 'x' is not a finite number"},
           {"tree edit " + file("t.h5") + " --curve 7/0/h=" + file("short.txt"), "out of range"},
           {"tree edit " + file("t.h5") + " --shinier 0=-1", "must be > 0"},
           {"tree edit " + file("t.h5"), "nothing to do"},
           {"tree edit " + file("t.h5") + " --swap 0,7", "the tree has materials 0..2"},
           {"tree render " + file("t.h5") + " --sphere 9", "--sphere 9"},
           {"tree render " + file("s.h5"), "is not a shade tree"},
           {"factor --method acls --rank 3 --constraints 'sum=1,w<=0.2' " + file("s.h5"), "infeasible"},
           {"factor --method acls --rank 3 --constraints sum=1,bogus " + file("s.h5"), "item 'bogus' is unknown"},
           {"factor --method acls --rank 3 --constraints sum=1 --sparsity 1 --sparsity-form l1 " + file("s.h5"),
            "constant when the weights sum"},
      });
  // aptk view: a file it cannot show, a port it cannot use (one line, exit 2).
  for (const auto& [args, expect] : std::vector<std::pair<std::string, std::string>>{
           {"view " + file("s.h5"), "holds no transport (/transport), shade tree"},
           {"view " + file("t.h5") + " --port 99999", "expected 0 (a free one) or 1..65535"}}) {
    const std::string out = aptk(args, &rc);
    EXPECT_EQ(rc, 2) << args << "\n" << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << args << "\n" << out;
    EXPECT_NE(out.find(expect), std::string::npos) << args << "\n" << out;
  }
}

TEST_F(CliShadeTree, FactorAclsWithEnergyConservation) {
  int rc = 0;
  const std::string out = aptk("factor --method acls --rank 4 --constraints sum=1,energy --sparsity 0.05 --json -q " +
                                   file("s.h5") + " -o " + file("a.h5"),
                               &rc);
  ASSERT_EQ(rc, 0) << out;
  const h5::File f = h5::File::open(file("a.h5"));
  const Eigen::MatrixXd W = f.read_matrix("/W");
  EXPECT_LT((W.rowwise().sum().array() - 1).abs().maxCoeff(), 1e-9);
  EXPECT_GE(W.minCoeff(), -1e-12);
}


class CliSharing : public CliReflectance {};

TEST_F(CliSharing, RbfFitEvalRoundTrip) {
  {
    // f(x, y) = x^2 - y on a jittered grid; queries inside.
    h5::File f = h5::File::create(file("p.h5"));
    Eigen::MatrixXd Y(100, 2), X(30, 2);
    Eigen::VectorXd v(100), t(30);
    for (int i = 0; i < 100; ++i) {
      Y.row(i) << (i % 10) / 9.0 + 0.01 * std::sin(i), (i / 10) / 9.0;
      v(i) = Y(i, 0) * Y(i, 0) - Y(i, 1);
    }
    for (int i = 0; i < 30; ++i) {
      X.row(i) << 0.1 + 0.8 * (i % 6) / 5.0, 0.1 + 0.8 * (i / 6) / 4.0;
      t(i) = X(i, 0) * X(i, 0) - X(i, 1);
    }
    f.write_matrix("/sites", Y);
    f.write_vector("/values", v);
    f.write_matrix("/queries", X);
    f.write_vector("/truth", t);
  }
  int rc = 0;
  for (std::string solve : {"--neighbors 0", "--neighbors 30"}) {
    std::string out = aptk("rbf fit " + file("p.h5") + " --kernel cubic " + solve + " -q -o " + file("r.h5"), &rc);
    ASSERT_EQ(rc, 0) << out;
    out = aptk("rbf eval " + file("r.h5") + " " + file("p.h5") + " --truth " + file("p.h5") + ":/truth --json -o " +
                   file("v.h5"),
               &rc);
    ASSERT_EQ(rc, 0) << out;
    EXPECT_LT(nlohmann::json::parse(out)["rms_error"].get<double>(), 2e-3) << solve;
    EXPECT_EQ(h5::File::open(file("v.h5")).read_matrix("/values").rows(), 30);
  }
  expect_one_line_errors({
           {"rbf fit " + file("p.h5") + " --kernel sinc", "kernel 'sinc' is unknown"},
           {"rbf fit " + file("p.h5") + " --kernel cubic --degree 0", "needs degree >= 1"},
           {"rbf fit " + file("p.h5") + " --scale 1,x", "'x' is not a number"},
           {"rbf fit " + file("p.h5") + " --scale 1,2,3", "--scale has 3 entries"},
           {"rbf fit " + file("p.h5") + ":/queries --values " + file("p.h5") + ":/values", "30 centres but 100"},
           {"rbf eval " + file("p.h5") + " " + file("p.h5"), "is not an aptk RBF"},
           {"fit " + file("p.h5") + ":/values", "does, but this reads a whole file, not FILE.h5:/dataset"},
      });
}

TEST_F(CliSharing, ShareAndRenderASphere) {
  int rc = 0;
  std::string out = aptk("dataset sphere --size 24 -q -o " + file("s.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("share " + file("s.h5") + " --json -q -o " + file("m.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_LT(j["heldout_rms"]["shared"].get<double>(), 0.6 * j["heldout_rms"]["lambertian_per_pixel"].get<double>());
  for (const char* p : {"m-heldout.png", "m-albedo.png", "m-alpha.png"}) EXPECT_TRUE(fs::exists(file(p))) << p;
  out = aptk("share render " + file("m.h5") + " --light 20,90 -q -o " + file("r.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const Image r = read_image(file("r.pfm"));
  EXPECT_EQ(r.width, 24);
  expect_one_line_errors({
           {"share " + file("m.h5"), "dataset '/images': missing"},
           {"share render " + file("s.h5") + " --light 0,0,1", "is not a reflectance-sharing model"},
           {"share " + file("s.h5") + " --angles 4", "--angles '4'"},
           {"share " + file("s.h5") + " --neighbors 100000", "for --neighbors 100000"},
      });
}


/// A Lambertian sphere under `lights` as 8-bit sRGB PNGs in the fixture's folder, with a mask,
/// a lights file and a list: LIST.txt, LIST-lights.txt, LIST-<j>.png, LIST-mask.png.
void write_sphere_images(const std::string& list_name, const std::vector<Eigen::Vector3d>& lights,
                         const std::function<std::string(const std::string&)>& file) {
  const int n = 40;
  std::ofstream list(file(list_name + ".txt")), lf(file(list_name == "images" ? "lights.txt" : list_name + "-lights.txt"));
  list << lights.size() << "\n";
  lf << lights.size() << "\n";
  Image mask(n, n, 1);
  for (std::size_t j = 0; j < lights.size(); ++j) {
    const Eigen::Vector3d l = lights[j].normalized();
    lf << l.x() << " " << l.y() << " " << l.z() << "\n";
    Image img(n, n, 3);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const double nx = (x - 19.5) / 18, ny = -(y - 19.5) / 18, rr = nx * nx + ny * ny;
        if (rr >= 0.8) continue;
        mask.at(x, y) = 1;
        const double c = std::max(0.0, Eigen::Vector3d(nx, ny, std::sqrt(1 - rr)).dot(l));
        for (int k = 0; k < 3; ++k) img.at(x, y, k) = float(c * (0.4 + 0.1 * k));
      }
    const std::string name = (list_name == "images" ? "img" : list_name + "-") + std::to_string(j) + ".png";
    write_png(file(name), img, PngOptions{8, true});
    list << name << "\n";
  }
  write_png(file(list_name == "images" ? "mask.png" : list_name + "-mask.png"), mask);
  list << (list_name == "images" ? "mask.png" : list_name + "-mask.png") << "\n";
}

TEST_F(CliSharing, PhotometricStereoFromPngsThenShareItsImages) {
  // A Lambertian sphere under 6 lights as 8-bit sRGB PNGs, a mask, a lights file and a list.
  write_sphere_images("images",
                      {{0.3, 0.2, 0.93}, {-0.3, 0.25, 0.92}, {0.0, -0.35, 0.94}, {0.45, -0.1, 0.89}, {-0.4, -0.3, 0.87},
                       {0.1, 0.5, 0.86}},
                      [this](const std::string& n) { return file(n); });
  int rc = 0;
  std::string out = aptk("ps " + file("images.txt") + " --json -q -o " + file("ps.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["encoding"], "srgb");
  EXPECT_EQ(j["unsolved_pixels"], 0);
  EXPECT_GT(j["pixels"].get<int>(), 800);  // of the 0.8 pi 18^2 = 814 inside the mask
  ASSERT_EQ(j["light_gradients"].size(), j["images"].get<std::size_t>());
  EXPECT_EQ(j["light_gradients"][0].size(), 2u);
  EXPECT_EQ(j["light_intensities"].size(), j["images"].get<std::size_t>());
  for (const char* p : {"ps-normals.png", "ps-albedo.png", "ps-depth.png"}) EXPECT_TRUE(fs::exists(file(p))) << p;
  {
    const h5::File f = h5::File::open(file("ps.h5"));
    for (const char* d : {"/geometry/normals", "/geometry/positions", "/albedo", "/depth", "/images", "/light_intensities",
                          "/light_gradients"})
      EXPECT_TRUE(f.exists(d)) << d;
  }
  // Lights assumed uniform across the object: no gradients, no picture of them.
  aptk("ps " + file("images.txt") + " --uniform-lights -q -o " + file("ps-uniform.h5"), &rc);
  ASSERT_EQ(rc, 0);
  EXPECT_TRUE(h5::File::open(file("ps-uniform.h5")).read_matrix("/light_gradients").isZero(0));
  EXPECT_FALSE(fs::exists(file("ps-uniform-lights.png")));
  // Its result is a known shape with its images: share three, score the other three.
  out = aptk("share " + file("ps.h5") + " --use 0,2,4 --json -q --no-pictures -o " + file("m.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  j = nlohmann::json::parse(out);
  // A Lambertian object: the shared model predicts the held-out lights to a few 8-bit codes.
  EXPECT_LT(j["heldout_rms"]["shared"].get<double>(), 0.02) << out;
  // The non-Lambertian option on the same images: a Lambertian object stays explained (no worse
  // than the Lambertian fit), and /basis is written with its pictures.
  out = aptk("ps " + file("images.txt") + " --basis 1 --basis-iterations 2 --json -q -o " + file("pb.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  j = nlohmann::json::parse(out);
  EXPECT_LE(j["basis"]["residual_rms"].get<double>(), j["basis"]["lambertian_residual_rms"].get<double>() * (1 + 1e-9))
      << out;
  for (const char* p : {"pb-basis-weights.png", "pb-basis-spheres.png", "pb-basis-convergence.png"})
    EXPECT_TRUE(fs::exists(file(p))) << p;
  // A lobe stopped by its range says so in the status (usable either way).
  const std::string basis_status = j["basis"]["status"].get<std::string>();
  EXPECT_TRUE(basis_status == "success" || basis_status == "no-convergence") << basis_status;
  out = aptk("ps " + file("images.txt") + " --basis 2 --basis-per-pixel -1 -q -o " + file("pbad.h5"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("--basis-per-pixel -1: must be >= 0"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("pbad.h5")));
  {
    const h5::File f = h5::File::open(file("pb.h5"));
    for (const char* d : {"/basis/weights", "/basis/materials/0", "/basis/residual", "/geometry/normals"})
      EXPECT_TRUE(f.exists(d)) << d;
  }
  std::ofstream(file("short.txt")) << "5\nimg0.png\nimg1.png\n";
  std::ofstream(file("three.txt")) << "img0.png\nimg1.png\nimg2.png\n";
  // The count announces 6 images, and 5 images and the mask follow: the mask is no light's image.
  std::ofstream(file("masked.txt")) << "6\nimg0.png\nimg1.png\nimg2.png\nimg3.png\nimg4.png\nmask.png\n";
  {  // /lights and /views with 5 rows for 6 images (the columns were read past their end)
    h5::File f = h5::File::create(file("five-lights.h5"));
    const h5::File in = h5::File::open(file("ps.h5"));
    f.write("/images", in.read<double>("/images"));
    f.write_matrix("/lights", in.read_matrix("/lights").topRows(5));
    f.write_matrix("/views", in.read_matrix("/views"));
    for (const char* d : {"/geometry/normals", "/geometry/positions"}) f.write(d, in.read<double>(d));
    f.write("/geometry/mask", in.read<std::int64_t>("/geometry/mask"));
  }
  // One image of the set as 16-bit PNG among 8-bit ones would be decoded and weighed differently.
  write_png(file("deep0.png"), read_png(file("img0.png")), PngOptions{16, false});
  std::ofstream(file("mixed.txt")) << "6\ndeep0.png\nimg1.png\nimg2.png\nimg3.png\nimg4.png\nimg5.png\nmask.png\n";
  expect_one_line_errors({
      {"ps " + file("mixed.txt") + " --lights " + file("lights.txt"), "is 8-bit PNG, expected 16-bit PNG"},
      {"ps " + file("images.txt") + " --min-lights 7", "--min-lights 7: more than the 6 images"},
      {"ps calibrate " + file("images.txt") + " --highlight-fraction 1.5", "--highlight-fraction 1.5: must be in (0, 1)"},
      {"ps " + file("ps.h5"), "holds binary data; expected a text file of image names"},
      {"share " + file("ps.h5") + " --exposure nan", "--exposure: expected a positive finite number, got 'nan'"},
      {"share " + file("ps.h5") + " --threads -1", "--threads: expected an integer from 0 to 1024"},
      {"ps " + file("short.txt") + " --lights " + file("lights.txt"), "announces 5 images and names 2"},
      {"ps " + file("three.txt") + " --lights " + file("lights.txt"), "has 3 images but"},
      {"ps " + file("masked.txt") + " --lights " + file("lights.txt"), "'mask.png' is named as a mask but stands among the images"},
      {"ps " + file("images.txt") + " --encoding gamma", "expected auto, srgb or linear"},
      {"ps " + file("nowhere"), "cannot be opened"},
      {"ps " + file("images.txt") + " --basis -1", "--basis -1: must be >= 0"},
      {"share " + file("ps.h5") + " --use 0,9", "--use 0,9: images: index 9 is outside 0..5"},
      {"share " + file("ps.h5") + " --use 0,2,0", "--use 0,2,0: images: index 0 is listed twice"},
      {"share " + file("ps.h5") + " --use ''", "--use '': no images listed"},
      {"share " + file("ps.h5") + " --use 0,2,", "ends with a comma"},
      {"share " + file("ps.h5") + " --use 0,99999999999", "'99999999999' is out of range"},
      {"share " + file("five-lights.h5") + " --use 0,1,2", "has shape 5 x 3, expected 6 x 3"},
  });
  // An output named like an input image (or the mask) is refused before anything is written,
  // and the image is left as it was; so is an input that a picture's name would replace.
  const auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string image = bytes(file("img0.png")), mask = bytes(file("mask.png"));
  for (const char* target : {"img0.png", "mask.png"}) {
    out = aptk("ps " + file("images.txt") + " -q -o " + file(target), &rc);
    EXPECT_EQ(rc, 2) << out;
    EXPECT_NE(out.find("is the input"), std::string::npos) << out;
  }
  fs::copy_file(file("img0.png"), file("pic-albedo.png"));
  std::ofstream(file("pic.txt")) << "6\npic-albedo.png\nimg1.png\nimg2.png\nimg3.png\nimg4.png\nimg5.png\nmask.png\n";
  out = aptk("ps " + file("pic.txt") + " -q --lights " + file("lights.txt") + " -o " + file("pic.h5"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_FALSE(fs::exists(file("pic.h5")));
  EXPECT_EQ(bytes(file("img0.png")), image);
  EXPECT_EQ(bytes(file("mask.png")), mask);
  EXPECT_EQ(bytes(file("pic-albedo.png")), image);
  // A calibration whose reference does not match fails before it writes: the old file stays.
  std::ofstream(file("cal.txt")) << "keep\n";
  std::ofstream(file("three-lights.txt")) << "3\n0 0 1\n0.1 0 1\n0 0.1 1\n";
  out = aptk("ps calibrate " + file("images.txt") + " --reference " + file("three-lights.txt") + " -q -o " + file("cal.txt"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("--reference"), std::string::npos) << out;
  EXPECT_EQ(bytes(file("cal.txt")), "keep\n");
  // Sharing every image leaves none to score: no held-out figures, not NaN ones.
  out = aptk("share " + file("ps.h5") + " --use 0,1,2,3,4,5 --json -q --no-pictures -o " + file("all.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_FALSE(nlohmann::json::parse(out).contains("heldout_rms")) << out;
}

TEST_F(CliSharing, PtmSeparationAndDipoleFitsThroughTheCli) {
  write_sphere_images("rti",
                      {{0.3, 0.2, 0.93}, {-0.3, 0.25, 0.92}, {0.0, -0.35, 0.94}, {0.45, -0.1, 0.89}, {-0.4, -0.3, 0.87},
                       {0.1, 0.5, 0.86}, {0.6, 0.3, 0.74}, {-0.5, 0.5, 0.71}},
                      [this](const std::string& n) { return file(n); });
  const std::string list = file("rti.txt"), lights = " --lights " + file("rti-lights.txt");
  int rc = 0;
  // A Lambertian sphere in linear values: cos(theta) is nearly biquadratic in (u, v) over these lights.
  std::string out = aptk("ptm fit " + list + lights + " --space linear --json -q -o " + file("lin.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["method"], "ptm-lrgb");
  EXPECT_LT(j["rms_error"].get<double>(), 0.01) << out;
  // Display values (what viewers show), exported for RTI viewers, then rendered from the file.
  out = aptk("ptm fit " + list + lights + " --export " + file("s.ptm") + " --json -q -o " + file("s.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  for (const char* p : {"s.ptm", "s-normals.png", "s-error.png", "s-relit.png"}) EXPECT_TRUE(fs::exists(file(p))) << p;
  out = aptk("ptm render " + file("s.ptm") + " --light 0.2,0.1,0.97 -q -o " + file("r.png"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(read_png(file("r.png")).width, 40);
  out = aptk("ptm fit " + list + lights + " --basis hsh --order 2 -q --no-pictures -o " + file("h.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("ptm export " + file("h.h5") + " -q -o " + file("h.rti"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("ptm render " + file("h.rti") + " --light 30,45 -q -o " + file("h.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  // Colour separation of a chromatic Lambertian object: nothing is specular.
  out = aptk("separate colour " + list + " --source-colour 1,1,1 --json -q -o " + file("sep.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  j = nlohmann::json::parse(out);
  EXPECT_LT(j["rank3_residual"]["diffuse"].get<double>(), j["rank3_residual"]["input"].get<double>() + 1e-3) << out;
  {
    const h5::File f = h5::File::open(file("sep.h5"));
    const Tensor<double> sp = f.read<double>("/specular"), d = f.read<double>("/diffuse");
    double spec = 0, total = 0;
    for (std::size_t i = 0; i < sp.size(); ++i) spec += sp[i], total += sp[i] + d[i];
    EXPECT_LT(spec, 0.01 * total);
  }
  out = aptk("separate polarization " + file("rti-0.png") + " " + file("rti-1.png") + " --json -q -o " + file("pol.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(fs::exists(file("pol-separation.png")));
  // A dipole fall-off table with a header.
  {
    std::ofstream t(file("falloff.txt"));
    t << "# marble, green\nr value\n";
    const DipoleMaterial m{0.0041, 2.62, 1.3};
    for (int k = 0; k < 40; ++k) {
      const double r = 0.1 * std::pow(1.12, k);
      t << r << " " << 3 * m.diffuse_reflectance(r) << "\n";
    }
  }
  out = aptk("fit --model dipole " + file("falloff.txt") + " --json -q -o " + file("d.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  j = nlohmann::json::parse(out);
  EXPECT_NEAR(j["channels"][0]["sigma_a"].get<double>(), 0.0041, 1e-7);
  EXPECT_NEAR(j["channels"][0]["sigma_s_prime"].get<double>(), 2.62, 1e-4);
  EXPECT_TRUE(fs::exists(file("d-falloff.png")));
  std::ofstream(file("bad.txt")) << "0.1 1.0\n0.2 x\n";
  expect_one_line_errors({
      {"ptm fit " + list + lights + " --basis hsh --order 4", "need at least 16 lights"},
      {"ptm fit " + list + lights + " --basis hsh --colour lrgb", "HSH fits are RGB"},
      {"ptm export " + file("lin.h5"), "holds linear values"},
      {"ptm render " + file("rti.txt") + " --light 0,0,1", "rti.txt"},
      {"separate polarization " + file("rti-0.png") + " " + file("nowhere.png"), "nowhere.png"},
      {"separate colour " + list + " --source-colour 1,0,1", "must be positive in every channel"},
      {"fit --model dipole " + file("bad.txt"), "bad.txt' line 2"},
  });
  out = aptk("ptm export " + file("s.h5") + " -q -o " + file("x.rti"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("holds HSH here, not ptm"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("x.rti")));
}

class CliAcquire : public CliReflectance {
 protected:
  /// A dense transport file of `channels` planes over a side x side rig, as the Blender
  /// script writes one (rows: channels x camera pixels).
  void write_dense_transport(const std::string& name, const Eigen::MatrixXd& T, int side, int channels, bool coaxial) const {
    h5::File f = h5::File::create(file(name));
    f.write_matrix("/transport/T", T);
    f.set_attribute("/transport", "format", "dense");
    f.set_attribute("/transport", "shape", std::vector<std::int64_t>{T.rows(), T.cols()});
    f.set_attribute("/transport", "projector_size", std::vector<std::int64_t>{side, side});
    f.set_attribute("/transport", "camera_size", std::vector<std::int64_t>{side, side});
    f.set_attribute("/transport", "channels", std::int64_t(channels));
    if (coaxial) f.set_attribute("/transport", "coaxial", std::int64_t(1));
  }
  /// The 16 x 16 corner in colour: channel k's rows are D_k S D_k (still symmetric), D_k a
  /// per-pixel tint (none; a ramp across; a ramp down).
  static Eigen::MatrixXd tinted_corner() {
    datasets::SymmetricSceneOptions so;
    so.width = so.height = 16;
    const Eigen::MatrixXd S = datasets::SymmetricScene(so).dense();
    const Eigen::Index n = S.rows();
    Eigen::MatrixXd T(3 * n, n);
    for (int k = 0; k < 3; ++k) {
      Eigen::VectorXd d(n);
      for (Eigen::Index i = 0; i < n; ++i) d(i) = k == 0 ? 1.0 : k == 1 ? 0.5 + 0.5 * double(i % 16) / 15 : 1.0 - 0.5 * double(i / 16) / 15;
      T.middleRows(k * n, n) = d.asDiagonal() * S * d.asDiagonal();
    }
    return T;
  }
  /// ||a - b|| / ||b|| over two images of the same size.
  static double relative_difference(const std::string& path_a, const std::string& path_b) {
    const Image a = read_image(path_a), b = read_image(path_b);
    double e = 0, n = 0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i) {
      e += (a.pixels[i] - b.pixels[i]) * (a.pixels[i] - b.pixels[i]);
      n += b.pixels[i] * b.pixels[i];
    }
    return std::sqrt(e / n);
  }
  /// A stand-in for a rig's capture program (the cmd: device): shows each pattern to the
  /// scene with aptk relight. `preamble` runs first, with the same arguments.
  std::string capture_script(const std::string& name, const std::string& scene, const std::string& preamble = "") const {
    {
      std::ofstream s(file(name));
      s << "#!/bin/sh\n"
        << preamble << "i=0\n"
        << "while [ $i -lt $4 ]; do\n"
        << "  n=$(printf %06d $(($3 + i)))\n"
        << "  " << kAptk << " relight " << scene << " --pattern \"$1/pattern-$n.png\" -o \"$2/frame-$n.pfm\" -q"
        << " > /dev/null || exit 1\n"
        << "  i=$((i + 1))\n"
        << "done\n";
    }
    fs::permissions(file(name), fs::perms::owner_all);
    return file(name);
  }
  /// A 16 x 16 scene (`aptk dataset scene SCENE_FLAGS`, in scene.h5) measured through the cmd:
  /// device, capture.sh relighting it, into T.h5 (`aptk acquire dual ACQUIRE_FLAGS`): the report.
  nlohmann::json acquire_through_command(const std::string& scene_flags, const std::string& acquire_flags) {
    int rc = 0;
    std::string out = aptk("dataset scene " + scene_flags + " --projector 16x16 --camera 16x16 -q -o " + file("scene.h5"), &rc);
    EXPECT_EQ(rc, 0) << out;
    capture_script("capture.sh", file("scene.h5"));
    out = aptk("acquire dual " + acquire_flags + " --device cmd:" + file("capture.sh") +
                   " --projector 16x16 --camera 16x16 --black-dn 0 --gain 1 --sensitivity 1 --json -q -o " + file("T.h5"),
               &rc);
    EXPECT_EQ(rc, 0) << out;
    return rc == 0 ? nlohmann::json::parse(out) : nlohmann::json();
  }
};

TEST_F(CliAcquire, DualPhotographyWithAJournalThatResumes) {
  int rc = 0;
  std::string out = aptk("dataset scene --projector 32x32 --camera 32x32 -q -o " + file("scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("acquire dual --device sim:" + file("scene.h5") + " --journal " + file("j") + " --json -q -o " +
                 file("T.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto full = nlohmann::json::parse(out);
  EXPECT_LT(full["patterns"].get<int>(), 32 * 32 / 4);
  EXPECT_LT(full["primal_error_vs_truth"].get<double>(), 0.03);
  EXPECT_LT(full["dual_error_vs_truth"].get<double>(), 0.03);
  // Both pictures are normalized alike: the 99.5th percentile of the lit pixels is white and
  // few pixels clip (the primal picture was scaled by a fixed exposure, 0.87 here); the
  // scene's uniform bright strip ties near that percentile, so up to 3% of them are white.
  for (const char* p : {"T-primal.png", "T-dual.png"}) {
    ASSERT_TRUE(fs::exists(file(p))) << p;
    const Image img = read_png(file(p));
    EXPECT_GE(img.width, 256) << p;
    std::vector<float> lit;
    std::size_t white = 0;
    for (float v : img.pixels) {
      if (v > 0) lit.push_back(v);
      white += v >= 0.999f;
    }
    ASSERT_FALSE(lit.empty()) << p;
    std::nth_element(lit.begin(), lit.begin() + std::ptrdiff_t(lit.size() * 995 / 1000), lit.end());
    EXPECT_GT(lit[lit.size() * 995 / 1000], 0.97f) << p;
    EXPECT_LT(double(white) / double(img.pixels.size()), 0.03) << p;
  }
  // As if killed after its first batches: drop the last two batch files and the output.
  std::vector<fs::path> batches;
  for (const auto& e : fs::directory_iterator(file("j")))
    if (e.path().filename().string().rfind("batch-", 0) == 0) batches.push_back(e.path());
  std::sort(batches.begin(), batches.end());
  ASSERT_GT(batches.size(), 3u);
  fs::remove(batches.back());
  fs::remove(batches[batches.size() - 2]);
  fs::remove(file("T.h5"));
  // Without --resume the journal is refused; with it, the run completes reusing the frames.
  aptk("acquire dual --device sim:" + file("scene.h5") + " --journal " + file("j") + " -q -o " + file("T.h5"), &rc);
  EXPECT_EQ(rc, 2);
  out = aptk("acquire dual --device sim:" + file("scene.h5") + " --journal " + file("j") + " --resume --json -q -o " +
                 file("T.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto resumed = nlohmann::json::parse(out);
  EXPECT_EQ(resumed["patterns"], full["patterns"]);
  EXPECT_GT(resumed["replayed"].get<int>(), 0);
  EXPECT_EQ(resumed["replayed"].get<int>() + resumed["captured"].get<int>(), full["patterns"].get<int>());
  EXPECT_EQ(resumed["frames_captured_by_device"], resumed["captured"]);
  // The refit reads replayed frames as captured ones: the same transport.
  EXPECT_GT(full["refitted_values"].get<int>(), 0);
  EXPECT_EQ(resumed["refitted_values"], full["refitted_values"]);
  EXPECT_NEAR(resumed["dual_error_vs_truth"].get<double>(), full["dual_error_vs_truth"].get<double>(), 1e-9);
  // Without the refit: the same patterns, the paper's even split.
  out = aptk("acquire dual --device sim:" + file("scene.h5") + " --no-refit --no-pictures --json -q -o " + file("E.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto even = nlohmann::json::parse(out);
  EXPECT_EQ(even["patterns"], full["patterns"]);
  EXPECT_EQ(even["refitted_values"].get<int>(), 0);
  // Relight and dual from the file.
  out = aptk("dual " + file("T.h5") + " -q -o " + file("dual.pfm"), &rc);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_EQ(read_image(file("dual.pfm")).width, 32);
  fs::create_directories(file("rig"));
  expect_one_line_errors({
           {"acquire dual --device dir:" + file("rig"), "needs --projector WxH and --camera WxH"},
           {"acquire dual --device usb:0", "must be sim:FILE.h5, dir:FOLDER or cmd:PROGRAM"},
           {"acquire dual --device dir:" + file("rig") + " --projector 8x8 --camera 8x8 --timeout 0.2",
            "after 0.2 s (the capture timed out"},
           {"acquire dual --device sim:" + file("scene.h5") + " --planner greedy", "--planner: greedy not in {adaptive,brute,fixed}"},
           {"acquire dual --device sim:" + file("scene.h5") + " --resume", "--resume needs --journal"},
           {"relight " + file("T.h5") + " --pattern " + file("dual.pfm") + " --exposure inf", "expected a positive finite number"},
           {"acquire dual --device sim:" + file("scene.h5") + " --refit-spread 0", "--refit-spread 0: must be > 0"},
           {"relight " + file("T.h5") + " --pattern " + file("dual.pfm") + "x", "unknown extension '.pfmx'"},
           {"relight " + file("T.h5") + " --pattern " + file("T-primal.png"), "expected 32 x 32"},
           {"dual " + file("scene.h5") + "x", "does not exist"},
           {"dataset scene --projector 32by32", "expected WIDTHxHEIGHT"},
      }, 0);
}


TEST_F(CliAcquire, CompensateShowsATargetThroughTheScene) {
  int rc = 0;
  std::string out = aptk("dataset scene --projector 16x16 --camera 16x16 --blur 1.0 -q -o " + file("scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  // A target the projector can show: the scene under a smooth pattern inside its range.
  Image pattern(16, 16, 1);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) pattern.at(x, y) = float(0.5 + 0.3 * std::sin(0.4 * x) * std::cos(0.3 * y));
  write_pfm(file("p.pfm"), pattern);
  out = aptk("relight " + file("scene.h5") + " --pattern " + file("p.pfm") + " -q -o " + file("target.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("compensate " + file("scene.h5") + " --target " + file("target.pfm") + " --json -q -o " + file("pat.png"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_LT(j["relative_error"].get<double>(), 5e-3) << out;
  EXPECT_GT(j["uniform_relative_error"].get<double>(), 10 * j["relative_error"].get<double>()) << out;
  EXPECT_EQ(j["unreachable_pixels"].get<int>(), 0);
  EXPECT_TRUE(fs::exists(file("pat-compensation.png")));
  // The saved 16-bit pattern, relit, shows the target (its quantization adds < 1e-4).
  out = aptk("relight " + file("scene.h5") + " --pattern " + file("pat.png") + " -q -o " + file("seen.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_LT(relative_difference(file("seen.pfm"), file("target.pfm")), 6e-3);
  // Twice as bright as the projector can make it: said, and still a best effort.
  out = aptk("compensate " + file("scene.h5") + " --target " + file("target.pfm") + " --target-scale 3 -o " + file("pat3.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("no pattern can show them"), std::string::npos) << out;
  expect_one_line_errors({
      {"compensate " + file("scene.h5") + " --target " + file("missing.pfm"), "does not exist"},
      {"compensate " + file("scene.h5") + " --target " + file("pat-compensation.png"), "expected 16 x 16"},
      {"compensate " + file("scene.h5") + " --target " + file("target.pfm") + " --black 1 --white 0.5", "expected finite black < white"},
      {"compensate " + file("scene.h5") + " --target " + file("target.pfm") + " --camera-view 1", "--camera-view 1"},
  });
  out = aptk("compensate " + file("scene.h5") + " --target " + file("target.pfm") + " -q -o " + file("target.pfm"), &rc);
  EXPECT_EQ(rc, 2) << out;
}

TEST_F(CliAcquire, SeparateInterreflectionsOfAnAcquiredCorner) {
  int rc = 0;
  std::string out = aptk("dataset symmetric --kind corner --size 16x16 -q -o " + file("c.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("acquire symmetric --device sim:" + file("c.h5") + " -q --no-pictures -o " + file("T.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("separate interreflections " + file("T.h5") + " --json -q -o " + file("sep.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  // Two walls at a right angle with albedo 0.6 exchange a noticeable but minor share of light.
  EXPECT_GT(j["indirect_fraction"].get<double>(), 0.03) << out;
  EXPECT_LT(j["indirect_fraction"].get<double>(), 0.4) << out;
  EXPECT_TRUE(fs::exists(file("sep-interreflections.png")));
  const h5::File f = h5::File::open(file("sep.h5"));
  const Tensor<double> image = f.read<double>("/image"), direct = f.read<double>("/direct"),
                       indirect = f.read<double>("/indirect");
  EXPECT_EQ(image.shape(), (Shape{1, 16, 16}));
  double diff = 0, norm = 0;
  for (std::size_t i = 0; i < image.size(); ++i) {
    diff += std::pow(direct[i] + indirect[i] - image[i], 2);
    norm += image[i] * image[i];
  }
  EXPECT_LT(std::sqrt(diff), 1e-9 * std::sqrt(norm));
  out = aptk("dataset scene --projector 16x16 --camera 8x8 -q -o " + file("scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  Image small(8, 8, 1, 0.5f);
  write_pfm(file("small.pfm"), small);
  expect_one_line_errors({
      {"separate interreflections " + file("scene.h5"), "needs a square transport"},
      {"separate interreflections " + file("T.h5") + " --image " + file("small.pfm"), "expected 16 x 16"},
      {"separate interreflections " + file("T.h5") + " --batch 0", "--batch 0"},
  });
}

TEST_F(CliAcquire, SeparateInterreflectionsOfAColourTransport) {
  // The tinted corner stored densely, then acquired by symmetric photography: both split
  // channel by channel, and the acquired one agrees with the dense one.
  write_dense_transport("rgb.h5", tinted_corner(), 16, 3, true);
  int rc = 0;
  std::string out = aptk("acquire symmetric --device sim:" + file("rgb.h5") + " -q --no-pictures -o " + file("T.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  std::vector<Tensor<double>> direct;
  for (const std::string t : {"rgb", "T"}) {
    out = aptk("separate interreflections " + file(t + ".h5") + " --json -q -o " + file(t + "-sep.h5"), &rc);
    ASSERT_EQ(rc, 0) << out;
    const double fraction = nlohmann::json::parse(out)["indirect_fraction"].get<double>();
    EXPECT_GT(fraction, 0.03) << out;
    EXPECT_LT(fraction, 0.4) << out;
    const h5::File f = h5::File::open(file(t + "-sep.h5"));
    const Tensor<double> image = f.read<double>("/image"), d = f.read<double>("/direct"), i = f.read<double>("/indirect");
    EXPECT_EQ(image.shape(), (Shape{3, 1, 16, 16})) << t;
    double diff = 0, norm = 0;
    for (std::size_t p = 0; p < image.size(); ++p) diff += std::pow(d[p] + i[p] - image[p], 2), norm += image[p] * image[p];
    EXPECT_LT(std::sqrt(diff), 1e-9 * std::sqrt(norm)) << t;
    const Image picture = read_png(file(t + "-sep-interreflections.png"));
    EXPECT_EQ(picture.channels, 3) << t;
    direct.push_back(d);
  }
  // The acquired transport is within its eps (1%) of the stored one; its direct part follows.
  double diff = 0, norm = 0;
  for (std::size_t p = 0; p < direct[0].size(); ++p) diff += std::pow(direct[1][p] - direct[0][p], 2), norm += std::pow(direct[0][p], 2);
  EXPECT_LT(std::sqrt(diff / norm), 0.05);
}

TEST_F(CliAcquire, BruteForceAndFixedBlockBaselinesRunToTheEnd) {
  int rc = 0;
  std::string out = aptk("dataset scene --projector 12x12 --camera 12x12 -q -o " + file("scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  for (const std::string planner : {"brute", "fixed"}) {
    const std::string t = file("T-" + planner + ".h5");
    out = aptk("acquire dual --device sim:" + file("scene.h5") + " --planner " + planner + " --json -q -o " + t, &rc);
    ASSERT_EQ(rc, 0) << planner << ": " << out;
    const auto j = nlohmann::json::parse(out);
    if (planner == "brute") {
      EXPECT_EQ(j["patterns"].get<int>(), 12 * 12 + 2);  // every pixel, black and flood
      EXPECT_LT(j["relight_error_vs_truth"].get<double>(), 0.05) << out;
    } else {
      // 3 x 3 blocks of 4 x 4 pixels and the black frame: the transport at block resolution,
      // exact for the flood, coarse for patterns finer than a block.
      EXPECT_EQ(j["patterns"].get<int>(), 3 * 3 + 1) << out;
      EXPECT_LT(j["primal_error_vs_truth"].get<double>(), 0.05) << out;
    }
    const h5::File f = h5::File::open(t);
    EXPECT_TRUE(f.has_attribute("/", "patterns_per_level")) << planner;
    for (const char* p : {"-primal.png", "-dual.png"}) EXPECT_TRUE(fs::exists(file("T-" + planner + p))) << planner << p;
  }
}

TEST_F(CliAcquire, ADimRunSaysHowMuchOfTheSensorItUsed) {
  int rc = 0;
  std::string out = aptk("dataset scene --projector 16x16 --camera 16x16 -q -o " + file("scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("acquire dual --device sim:" + file("scene.h5") + " --json -q --no-pictures -o " + file("A.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto bright = nlohmann::json::parse(out);
  EXPECT_GT(bright["signal_fill"].get<double>(), 0.1) << out;
  EXPECT_LE(bright["signal_fill"].get<double>(), 1.0) << out;
  EXPECT_TRUE(bright["warnings"].empty()) << out;
  // A hundredth of the exposure: about a hundredth of the range, said on stderr and in the JSON.
  out = aptk("acquire dual --device sim:" + file("scene.h5") + " --exposure-time 0.01 --json --no-pictures -o " +
                 file("B.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("aptk: warning: the floodlit scene's brightest pixel fills only"), std::string::npos) << out;
  const auto dim = nlohmann::json::parse(out.substr(out.find('{')));
  EXPECT_LT(dim["signal_fill"].get<double>(), 0.1 * bright["signal_fill"].get<double>() * 1.5);
  ASSERT_EQ(dim["warnings"].size(), 1u) << out;
  EXPECT_NE(dim["warnings"][0].get<std::string>().find("would fill 80%"), std::string::npos);
  EXPECT_NEAR(h5::File::open(file("B.h5")).number_attribute("/", "signal_fill").value(), dim["signal_fill"].get<double>(),
              1e-12);
  // Symmetric photography at that level cannot check the rig's symmetry, and says so.
  out = aptk("dataset symmetric --kind corner --size 16x16 -q -o " + file("corner.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("acquire symmetric --device sim:" + file("corner.h5") + " --exposure-time 0.001 --json --no-pictures -o " +
                 file("C.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto sym = nlohmann::json::parse(out.substr(out.find('{')));
  ASSERT_EQ(sym["warnings"].size(), 2u) << out;
  EXPECT_NE(sym["warnings"][1].get<std::string>().find("the symmetry check was skipped"), std::string::npos) << out;
}

TEST_F(CliAcquire, ACommandRigResumesIntoAnotherOutput) {
  // The exchange folder follows the output (OUTPUT.exchange), so it must not be part of the run.
  int rc = 0;
  std::string out = aptk("dataset scene --projector 16x16 --camera 16x16 -q -o " + file("scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  capture_script("capture.sh", file("scene.h5"));
  const std::string rig = "acquire dual --device cmd:" + file("capture.sh") +
                          " --projector 16x16 --camera 16x16 --black-dn 0 --gain 1 --sensitivity 1 --journal " +
                          file("j") + " --json -q --no-pictures";
  out = aptk(rig + " -o " + file("A.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto first = nlohmann::json::parse(out);
  out = aptk(rig + " --resume -o " + file("B.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto second = nlohmann::json::parse(out);
  EXPECT_EQ(second["replayed"], first["patterns"]);
  EXPECT_EQ(second["captured"], 0);
  // Another planner option is another run: one line names it.
  out = aptk(rig + " --resume --refine 20 -o " + file("C.h5"), &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("belongs to another run: tau is '4/12' in the journal, '4/20' here"), std::string::npos) << out;
}

TEST_F(CliAcquire, AColourRigGivesAnRgbTransportEndToEnd) {
  // An RGB camera behind the command protocol: the capture program relights a colour scene
  // (aptk relight writes colour PFM frames), and --colour keeps the three channels.
  const auto j = acquire_through_command("--colour", "--colour");
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j["channels"], 3);
  EXPECT_LT(j["patterns"].get<int>(), 16 * 16);
  // Relit and dual images are colour and match the scene's own in every channel.
  const std::string pattern = " --pattern " + file("T.h5.exchange/patterns/pattern-000003.png");
  ASSERT_EQ(std::system((kAptk + " relight " + file("T.h5") + pattern + " -q -o " + file("a.pfm")).c_str()), 0);
  ASSERT_EQ(std::system((kAptk + " relight " + file("scene.h5") + pattern + " -q -o " + file("b.pfm")).c_str()), 0);
  EXPECT_LT(relative_difference(file("a.pfm"), file("b.pfm")), 2e-3);
  ASSERT_EQ(std::system((kAptk + " dual " + file("T.h5") + " -q -o " + file("da.pfm")).c_str()), 0);
  ASSERT_EQ(std::system((kAptk + " dual " + file("scene.h5") + " -q -o " + file("db.pfm")).c_str()), 0);
  EXPECT_LT(relative_difference(file("da.pfm"), file("db.pfm")), 2e-2);
  // The colours are the scene's: red and blue differ across the relit image and the picture.
  for (const char* name : {"a.pfm", "T-primal.png"}) {
    const Image img = read_image(file(name));
    ASSERT_EQ(img.channels, 3) << name;
    double rb = 0, sum = 0;
    for (std::size_t i = 0; i < img.pixels.size(); i += 3) {
      rb += std::abs(img.pixels[i] - img.pixels[i + 2]);
      sum += img.pixels[i] + img.pixels[i + 2];
    }
    EXPECT_GT(rb, 0.1 * sum) << name;
  }
  // --colour belongs to real rigs: the simulated one takes the file's channels.
  int rc = 0;
  const std::string out = aptk("acquire dual --colour --device sim:" + file("scene.h5") + " -q -o " + file("S.h5"), &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("--colour: the simulated rig takes its channels from the transport"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("S.h5")));
}

TEST_F(CliAcquire, TranslucencyScansInGrayAndInColour) {
  int rc = 0;
  std::string out = aptk("dataset symmetric --kind subsurface --size 32x32 -q -o " + file("slab.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("acquire translucency --device sim:" + file("slab.h5") + " --grid 2x2 --pixel-size 1.25 --json -q -o " +
                 file("scan.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["points"], 4);
  EXPECT_EQ(j["channels"], 1);
  EXPECT_TRUE(fs::exists(file("scan-maps.png")));
  // Metered by default: the slab's marble (sigma_tr 0.1175 / mm; its pigment texture and
  // highlight move a point's fit by up to 17%) at every point. At 1 s they were 92-130% off.
  EXPECT_GT(j["meterings"].get<int>(), 0) << out;
  EXPECT_TRUE(j["warnings"].empty()) << out;
  for (const auto& fit : j["fits"]) EXPECT_NEAR(fit["sigma_tr"].get<double>() / 0.11752, 1.0, 0.25) << out;
  // A fixed exposure of 1 s leaves the tail in the noise, and says so.
  out = aptk("acquire translucency --device sim:" + file("slab.h5") +
                 " --grid 2x2 --pixel-size 1.25 --exposure-time 1 --json -q -o " + file("fixed.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(nlohmann::json::parse(out)["meterings"], 0);
  EXPECT_NE(out.find("dim scan"), std::string::npos) << out;
  // An RGB camera over a marble slab whose channels differ (Jensen et al. 2001, 1/mm), stored as
  // a dense transport with channels = 3: each channel is fitted on its own.
  const double sigma_a[3] = {0.0021, 0.0041, 0.0071}, sigma_s[3] = {2.19, 2.62, 3.00};
  datasets::SymmetricSceneOptions so;
  so.kind = datasets::SymmetricSceneKind::Subsurface;
  so.width = so.height = 32;
  so.texture = 0;
  so.specular = 0;
  Eigen::MatrixXd T(3 * 1024, 1024);
  for (int c = 0; c < 3; ++c) {
    so.material = {sigma_a[c], sigma_s[c], 1.3};
    T.middleRows(c * 1024, 1024) = datasets::SymmetricScene(so).dense();
  }
  write_dense_transport("rgb-slab.h5", T, 32, 3, false);
  out = aptk("acquire translucency --device sim:" + file("rgb-slab.h5") +
                 " --grid 1x1 --pixel-size 1.25 --min-radius 2 --json -q -o " + file("rgb.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  j = nlohmann::json::parse(out);
  EXPECT_EQ(j["channels"], 3);
  ASSERT_EQ(j["fits"][0]["channels"].size(), 3u) << out;
  for (int c = 0; c < 3; ++c) {
    const double sigma_tr = std::sqrt(3 * sigma_a[c] * (sigma_a[c] + sigma_s[c]));
    EXPECT_NEAR(j["fits"][0]["channels"][c]["sigma_tr"].get<double>() / sigma_tr, 1.0, 0.15) << out;
  }
  EXPECT_EQ(h5::File::open(file("rgb.h5")).shape("/translucency/sigma_a"), (Shape{1, 3}));
  // --colour is for dir: and cmd: rigs.
  out = aptk("acquire translucency --colour --device sim:" + file("rgb-slab.h5") + " -q -o " + file("x.h5"), &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("--colour: the simulated rig takes its channels"), std::string::npos) << out;
}

TEST_F(CliAcquire, AnExternalCaptureCommandDrivesTheSamePlanner) {
  const auto j = acquire_through_command("", "");
  ASSERT_FALSE(j.is_null());
  int rc = 0;
  std::string out;
  EXPECT_LT(j["patterns"].get<int>(), 16 * 16);
  EXPECT_TRUE(fs::exists(file("T.h5.exchange/patterns/index.txt")));
  // The measured transport relights like the scene's own.
  out = aptk("relight " + file("T.h5") + " --pattern " + file("T.h5.exchange/patterns/pattern-000003.png") + " -q -o " +
                 file("a.pfm"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("relight " + file("scene.h5") + " --pattern " + file("T.h5.exchange/patterns/pattern-000003.png") +
                 " -q -o " + file("b.pfm"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_LT(relative_difference(file("a.pfm"), file("b.pfm")), 1e-3);
  // This program never reads the exposure requests: the metering notices and keeps 1 s.
  ASSERT_FALSE(j["warnings"].empty()) << out;
  EXPECT_NE(j["warnings"][0].get<std::string>().find("does not seem to change its exposure"), std::string::npos) << out;
  EXPECT_EQ(j["exposure"].get<double>(), 1.0);
  EXPECT_TRUE(fs::exists(file("T.h5.exchange/patterns/pattern-000000.exposure")));
  // One that does: it captures at the requested exposure, rounded to two digits (a camera's
  // steps), and says so in frame-NNNNNN.exposure, which aptk then uses.
  {
    std::ofstream sh(file("exposing.sh"));
    sh << "#!/bin/sh\ni=0\n"
       << "while [ $i -lt $4 ]; do\n"
       << "  n=$(printf %06d $(($3 + i)))\n"
       << "  e=$(printf %.2g $(cat \"$1/pattern-$n.exposure\"))\n"
       << "  " << kAptk << " relight " << file("scene.h5") << " --pattern \"$1/pattern-$n.png\" --exposure $e"
       << " -o \"$2/frame-$n.pfm\" -q > /dev/null || exit 1\n"
       << "  echo $e > \"$2/frame-$n.exposure\"\n"
       << "  i=$((i + 1))\n"
       << "done\n";
  }
  fs::permissions(file("exposing.sh"), fs::perms::owner_all);
  out = aptk("acquire dual --device cmd:" + file("exposing.sh") +
                 " --projector 16x16 --camera 16x16 --black-dn 0 --gain 1 --sensitivity 1 --bit-depth 8 --json -q -o " +
                 file("E.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto je = nlohmann::json::parse(out);
  EXPECT_TRUE(je["auto_exposure"]["settled"].get<bool>()) << out;
  EXPECT_TRUE(je["warnings"].empty()) << out;
  EXPECT_GT(je["signal_fill"].get<double>(), 0.5) << out;
  out = aptk("relight " + file("E.h5") + " --pattern " + file("E.h5.exchange/patterns/pattern-000009.png") + " -q -o " +
                 file("e.pfm"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("relight " + file("scene.h5") + " --pattern " + file("E.h5.exchange/patterns/pattern-000009.png") +
                 " -q -o " + file("f.pfm"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_LT(relative_difference(file("e.pfm"), file("f.pfm")), 1e-3);  // the rig's own exposures, not the requests
  // A failing capture program is a device error (exit code 5), with one line.
  {
    std::ofstream s(file("broken.sh"));
    s << "#!/bin/sh\nexit 3\n";
  }
  fs::permissions(file("broken.sh"), fs::perms::owner_all);
  out = aptk("acquire dual --device cmd:" + file("broken.sh") + " --projector 16x16 --camera 16x16 -q -o " + file("c.h5"),
             &rc);
  EXPECT_EQ(rc, 5) << out;
  EXPECT_NE(out.find("capture command failed"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(file("c.h5")));
}


TEST_F(CliAcquire, TheSvdOfAnAcquiredTransport) {
  int rc = 0;
  std::string out = aptk("dataset scene --projector 16x16 --camera 16x12 -q -o " + file("svd-scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("factor --method svd --rank 3 --json -q " + file("svd-scene.h5") + " -o " + file("svd-T.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const h5::File f = h5::File::open(file("svd-T.h5"));
  EXPECT_EQ(f.read_matrix("/W").rows(), 16 * 12);  // camera pixels
  EXPECT_EQ(f.read_matrix("/H").cols(), 16 * 16);  // projector pixels
  EXPECT_EQ(f.numbers_attribute("/", "grid").value(), (std::vector<double>{12, 16}));  // the camera's image
  EXPECT_TRUE(fs::exists(file("svd-T-weights.png")));
  // NMF takes a CSR transport too (its entries are checked to be non-negative)...
  out = aptk("factor --method nmf --rank 3 --iters 20 --json -q " + file("svd-scene.h5") + " -o " + file("nmf-T.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(h5::File::open(file("nmf-T.h5")).read_matrix("/W").rows(), 16 * 12);
  EXPECT_GE(h5::File::open(file("nmf-T.h5")).read_matrix("/W").minCoeff(), 0.0);
  // ...and the methods that need a dense matrix refuse one with what to use instead.
  expect_one_line_errors({{"factor --method kmeans --rank 3 " + file("svd-scene.h5"), "is not a dense matrix; k-means takes"},
                          {"factor --method acls --rank 3 " + file("svd-scene.h5"), "--method svd, pca and nmf take a transport"}});
}

TEST_F(CliAcquire, SymmetricPhotographyFromAStoredTransport) {
  int rc = 0;
  std::string out = aptk("dataset symmetric --kind corner --size 16x16 -q -o " + file("st-corner.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("acquire symmetric --device sim:" + file("st-corner.h5") + " -q --no-pictures -o " + file("st-H.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  // The acquired H-matrix is coaxial: sim: serves it to symmetric photography again.
  out = aptk("acquire symmetric --device sim:" + file("st-H.h5") + " --json -q --no-pictures -o " + file("st-H2.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_LT(nlohmann::json::parse(out)["relight_error_vs_truth"].get<double>(), 0.05);
  // A CSR scene is not coaxial: refused in one line.
  out = aptk("dataset scene --projector 16x16 --camera 16x16 -q -o " + file("st-scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  expect_one_line_errors({{"acquire symmetric --device sim:" + file("st-scene.h5"), "not coaxial"}});
  // ...and dual photography takes the H-matrix too.
  out = aptk("acquire dual --device sim:" + file("st-H.h5") + " --json -q --no-pictures -o " + file("st-D.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_LT(nlohmann::json::parse(out)["primal_error_vs_truth"].get<double>(), 0.05);
}

TEST_F(CliAcquire, SymmetricPhotographyInColourFromAStoredCoaxialTransport) {
  // A coaxial RGB transport (one symmetric corner per channel, tinted two ways), stored dense
  // as the Blender script stores one: sim: gives a colour coaxial rig, and the result is an
  // RGB H-matrix whose every channel relights close to its truth.
  const Eigen::MatrixXd T = tinted_corner();
  const Eigen::Index n = T.cols();
  write_dense_transport("rgb-coaxial.h5", T, 16, 3, true);
  int rc = 0;
  std::string out = aptk("acquire symmetric --device sim:" + file("rgb-coaxial.h5") + " --json -q -o " + file("rgb-H.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_LT(j["relight_error_vs_truth"].get<double>(), 0.03);
  EXPECT_LT(j["dual_error_vs_truth"].get<double>(), 0.03);
  EXPECT_LT(j["patterns"].get<int>(), int(n) * 3 / 5);  // 124 measured; brute force 258
  EXPECT_TRUE(std::filesystem::exists(file("rgb-H-primal.png")));
  const h5::File back = h5::File::open(file("rgb-H.h5"));
  EXPECT_EQ(back.string_attribute("/transport", "format").value_or(""), "hmatrix");
  EXPECT_EQ(back.number_attribute("/transport", "channels").value_or(0), 3);
  EXPECT_EQ(back.number_attribute("/transport", "coaxial").value_or(0), 1);
  // --colour names a real rig's camera; the simulated rig takes its channels from the file.
  expect_one_line_errors({{"acquire symmetric --colour --device sim:" + file("rgb-coaxial.h5"),
                           "takes its channels from the transport"}});
}

TEST_F(CliAcquire, SymmetricPhotographyFromSceneToRelighting) {
  int rc = 0;
  std::string out = aptk("dataset symmetric --kind corner --size 16x16 --views 2 -q -o " + file("corner.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("acquire symmetric --device sim:" + file("corner.h5") + " --json -q -o " + file("T.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_LT(j["fraction_of_brute_force"].get<double>(), 0.6);
  EXPECT_LT(j["relight_error_vs_truth"].get<double>(), 0.05);
  EXPECT_EQ(j["views"].get<int>(), 2);
  for (const char* p : {"T-blocks.png", "T-primal.png", "T-dual.png"}) EXPECT_TRUE(fs::exists(file(p))) << p;
  EXPECT_EQ(j["frames_lengthened"].get<std::size_t>(), 0u);  // per-level HDR is opt-in
  // --hdr: two views split a node's light, so fine frames are lengthened, none saturating.
  out = aptk("acquire symmetric --device sim:" + file("corner.h5") + " --hdr --json -q --no-pictures -o " +
                 file("T-hdr.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  {
    const auto jh = nlohmann::json::parse(out);
    EXPECT_GT(jh["frames_lengthened"].get<std::size_t>(), 0u) << out;
    EXPECT_EQ(jh["frames_recaptured"].get<std::size_t>(), 0u) << out;
    EXPECT_LT(jh["relight_error_vs_truth"].get<double>(), 0.05);
    const auto longest = jh["longest_exposure_per_level"].get<std::vector<double>>();
    EXPECT_GE(*std::max_element(longest.begin(), longest.end()), 2.0) << out;
  }
  // The H-matrix transport relights from either projector, seen by either camera, and gives dual images.
  out = aptk("relight " + file("T.h5") + " --pattern " + file("T-primal.png") + " -q -o " + file("bad.pfm"), &rc);
  EXPECT_EQ(rc, 2);  // the picture is enlarged: not the projector's size
  Image pattern(16, 16, 1);
  for (std::size_t i = 0; i < pattern.pixels.size(); ++i) pattern.pixels[i] = float(i % 3 == 0);
  write_png(file("p.png"), pattern, PngOptions{16, false});
  out = aptk("relight " + file("T.h5") + " --pattern " + file("p.png") + " --projector-view 1 --camera-view 0 -q -o " +
                 file("r.pfm"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(read_image(file("r.pfm")).width, 16);
  // Negative entries (the H-matrix's approximation error) are counted and kept in linear output.
  out = aptk("relight " + file("T.h5") + " --pattern " + file("p.png") + " --json -q -o " + file("r2.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  {
    const auto jr = nlohmann::json::parse(out);
    const Image r2 = read_image(file("r2.pfm"));
    std::size_t negative = 0;
    float lowest = 0;
    for (std::size_t i = 0; i < r2.pixels.size(); i += std::size_t(r2.channels)) {
      negative += r2.pixels[i] < 0;
      lowest = std::min(lowest, r2.pixels[i]);
    }
    EXPECT_EQ(negative, jr["negative_pixels"].get<std::size_t>()) << out;
    EXPECT_NEAR(lowest, jr["most_negative"].get<double>(), 1e-6 * (1 + std::abs(lowest))) << out;
  }
  out = aptk("dual " + file("T.h5") + " --camera-view 1 -q -o " + file("d.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("hmatrix info " + file("T.h5") + " --picture " + file("info.png") + " -q", &rc);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_TRUE(fs::exists(file("info.png")));
  expect_one_line_errors({
           {"acquire symmetric --device dir:" + file("rig"), "needs --size WxH"},
           {"acquire symmetric --device sim:" + file("corner.h5") + " --eps 2", "--eps 2: must be in (0, 1)"},
           {"acquire symmetric --device sim:" + file("corner.h5") + " --hdr --hdr-max 0.5", "--hdr-max 0.5: must be"},
           {"acquire symmetric --device sim:" + file("corner.h5") + " --hdr --hdr-fill 1", "--hdr-fill 1: must be in (0, 1)"},
           {"acquire symmetric --device sim:" + file("corner.h5") + " --view-gain-mismatch 0.3", "not symmetric"},
           {"relight " + file("T.h5") + " --pattern " + file("p.png") + " --projector-view 2", "views 0..1"},
           {"relight " + file("corner.h5") + " --pattern " + file("p.png"), "is a symmetric scene"},
           {"dataset symmetric --views 12", "views = 12"},
           {"dataset symmetric --kind box", "expected corner or subsurface"},
      }, 0);
}

TEST_F(CliAcquire, SymmetricPhotographyDrivesAnExternalCoaxialRig) {
  // The rig's capture program shows each pattern to a known transport (one measured on the
  // simulated rig) with aptk relight: the planner must recover that transport.
  int rc = 0;
  std::string out = aptk("dataset symmetric --size 16x16 -q -o " + file("corner.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("acquire symmetric --device sim:" + file("corner.h5") + " --no-pictures -q -o " + file("truth.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  capture_script("capture.sh", file("truth.h5"));
  out = aptk("acquire symmetric --device cmd:" + file("capture.sh") +
                 " --size 16x16 --black-dn 0 --gain 1 --sensitivity 1 --journal " + file("j") + " --json -q -o " +
                 file("T.h5"),
             &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_LT(j["patterns"].get<int>(), 16 * 16);
  EXPECT_TRUE(fs::exists(file("T.h5.exchange/patterns/index.txt")));
  // The planner's flood: after 4 metering frames, the default 8 black frames and a first flood.
  const std::string pattern = file("T.h5.exchange/patterns/pattern-000013.png");
  out = aptk("relight " + file("T.h5") + " --pattern " + pattern + " -q -o " + file("a.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  out = aptk("relight " + file("truth.h5") + " --pattern " + pattern + " -q -o " + file("b.pfm"), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_LT(relative_difference(file("a.pfm"), file("b.pfm")), 0.01);
  // A rig that is not coaxial cannot serve: the single-view folder device of the wrong shape.
  out = aptk("acquire symmetric --device cmd:" + file("capture.sh") + " --size 16x16 --views 0 -q -o " + file("c.h5"),
             &rc);
  EXPECT_EQ(rc, 2) << out;
}

TEST_F(CliAcquire, PatternsExportForOtherSoftware) {
  int rc = 0;
  std::string out = aptk("patterns gray --projector 40x30 -q -o " + file("gray"), &rc);
  ASSERT_EQ(rc, 0) << out;
  // 6 bits for x, 5 for y, each with its complement.
  EXPECT_TRUE(fs::exists(file("gray/pattern-000021.png")));
  EXPECT_FALSE(fs::exists(file("gray/pattern-000022.png")));
  int depth = 0;
  const Image p = read_png(file("gray/pattern-000000.png"), &depth);
  EXPECT_EQ(depth, 16);
  EXPECT_EQ(p.width, 40);
  out = aptk("patterns checker --square 8 --step 3 -q -o " + file("c"), &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("the step must divide the square"), std::string::npos) << out;
}


TEST_F(CliAcquire, KilledMidRunResumesWithoutLosingAFrame) {
  int rc = 0;
  std::string out = aptk("dataset scene --projector 16x16 --camera 16x16 -q -o " + file("scene.h5"), &rc);
  ASSERT_EQ(rc, 0) << out;
  // The capture program kills aptk (SIGKILL: no cleanup at all) when asked for frame 30 the first time.
  capture_script("capture.sh", file("scene.h5"),
                 "if [ \"$3\" -ge 30 ] && [ ! -f " + file("killed") + " ]; then\n"
                 "  touch " + file("killed") + "\n"
                 "  p=$PPID\n"
                 "  [ \"$(cat /proc/$p/comm)\" = aptk ] || p=$(cut -d' ' -f4 /proc/$p/stat)\n"
                 "  kill -KILL $p\n"
                 "  exit 1\n"
                 "fi\n");
  const std::string cmd = "acquire dual --device cmd:" + file("capture.sh") +
                          " --projector 16x16 --camera 16x16 --black-dn 0 --gain 1 --sensitivity 1 --journal " +
                          file("j") + " --json -q -o " + file("K.h5");
  out = aptk(cmd, &rc);
  ASSERT_NE(rc, 0) << out;
  ASSERT_TRUE(fs::exists(file("killed")));
  EXPECT_FALSE(fs::exists(file("K.h5")));
  out = aptk(cmd + " --resume", &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_GE(j["replayed"].get<int>(), 30);
  EXPECT_EQ(j["replayed"].get<int>() + j["captured"].get<int>(), j["patterns"].get<int>());
}

}  // namespace
}  // namespace aptk
