// Bad inputs and faults through the aptk executable: inputs are never modified, outputs
// appear whole or not at all, and every error is one line naming what was wrong.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../test_util.h"
#include "aptk/core/h5file.h"

namespace aptk {
namespace {

namespace fs = std::filesystem;

const std::string kAptk = APTK_BINARY;

class Faults : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(aptk("dataset svbrdf --width 12 --height 10 --lights 6 --views 2 -q -o " + file("s.h5")), 0) << out_;
  }
  std::string file(const std::string& n) const { return dir_.file(n); }
  /// Runs aptk; keeps its output in out_.
  int aptk(const std::string& args) { return test::run_command(kAptk + " " + args, &out_); }
  /// A failing command: the exit code, one line "aptk: error: ..." containing `expect`.
  void expect_error(const std::string& args, const std::string& expect, int code = 2) {
    EXPECT_EQ(aptk(args + " -q"), code) << args << "\n" << out_;
    EXPECT_EQ(std::count(out_.begin(), out_.end(), '\n'), 1) << args << "\n" << out_;
    EXPECT_EQ(out_.rfind("aptk: error: ", 0), 0u) << out_;
    EXPECT_NE(out_.find(expect), std::string::npos) << "expected '" << expect << "' in: " << out_;
  }
  std::string bytes(const std::string& path) const {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  test::TempDir dir_;
  std::string out_;
};

TEST_F(Faults, AnInputIsNeverOverwrittenWhateverItsSpelling) {
  const std::string before = bytes(file("s.h5"));
  fs::create_symlink(file("s.h5"), file("link.h5"));
  for (const std::string& output : {file("s.h5"), dir_.path().string() + "/./s.h5", file("link.h5")})
    expect_error("factor --method svd --rank 2 " + file("s.h5") + ":/svbrdf -o " + output, "is the input");
  expect_error("tree build " + file("s.h5") + " -o " + file("s.h5"), "is the input");
  expect_error("tensor " + file("s.h5") + " --ranks 2,2,2,2,2 -o " + file("link.h5"), "is the input");
  EXPECT_EQ(bytes(file("s.h5")), before);
}

TEST_F(Faults, AResultAppearsWithAllItsPicturesOrNotAtAll) {
  fs::create_directory(file("o-weights.png"));  // a picture's path is a folder
  expect_error("factor --method nmf --rank 2 " + file("s.h5") + " -o " + file("o.h5"), "o-weights.png");
  EXPECT_FALSE(fs::exists(file("o.h5")));
  EXPECT_FALSE(fs::exists(file("o-convergence.png")));
  for (const auto& e : fs::directory_iterator(dir_.path()))  // no temporaries left behind
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  ASSERT_EQ(aptk("factor --method nmf --rank 2 -q --no-pictures " + file("s.h5") + " -o " + file("o.h5")), 0) << out_;
  EXPECT_TRUE(fs::exists(file("o.h5")));
}

}  // namespace
}  // namespace aptk
