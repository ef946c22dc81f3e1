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

/// A capture program for `cmd:` from a shell body ($1 patterns, $2 frames, $3 first, $4 count).
std::string script(const test::TempDir& dir, const std::string& name, const std::string& body) {
  const std::string path = dir.file(name);
  std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
  fs::permissions(path, fs::perms::owner_all);
  return path;
}

/// Whether the process whose pid a script wrote to `pid_file` still runs (a zombie does not:
/// in a container nobody may reap it).
bool still_runs(const std::string& pid_file) {
  std::string pid;
  std::ifstream(pid_file) >> pid;
  EXPECT_FALSE(pid.empty()) << pid_file;
  std::ifstream stat("/proc/" + pid + "/stat");
  std::string line;
  if (pid.empty() || !std::getline(stat, line)) return false;
  const auto close = line.rfind(')');
  return close != std::string::npos && close + 2 < line.size() && line[close + 2] != 'Z' && line[close + 2] != 'X';
}

TEST_F(Faults, ACaptureProgramThatFailsHangsOrLiesIsNamedInPlainWords) {
  const std::string rig = " --projector 8x8 --camera 8x8 --timeout 0.5 -o " + file("T.h5");
  expect_error("acquire dual --device cmd:" + script(dir_, "three.sh", "exit 3") + rig, "failed with exit status 3", 5);
  expect_error("acquire dual --device cmd:" + script(dir_, "segv.sh", "kill -SEGV $$") + rig,
               "killed by signal 11 (Segmentation fault)", 5);
  expect_error("acquire dual --device cmd:" + file("missing.sh") + rig, "is not an executable file or a program on PATH");
  expect_error("acquire dual --device cmd:" + script(dir_, "none.sh", "exit 0") + rig,
               "exited successfully but wrote no frame-000000", 5);
  expect_error("acquire dual --device cmd:" + script(dir_, "garbage.sh", "echo junk > \"$2/frame-$(printf %06d $3).png\"") +
                   rig,
               "frame-000000.png cannot be read", 5);
  // A program that hangs is ended with its children once the batch's time is up.
  const std::string hang = script(dir_, "hang.sh", "sleep 300 >/dev/null 2>&1 & echo $! > " + file("child.pid") + "\nwait");
  expect_error("acquire dual --device cmd:" + hang + rig, "did not finish within", 5);
  EXPECT_FALSE(still_runs(file("child.pid"))) << "the capture program's child";
  EXPECT_FALSE(fs::exists(file("T.h5")));
}

TEST_F(Faults, CtrlCEndsAWaitForTheRigAndTheCaptureProgram) {
  const std::string hang = script(dir_, "hang.sh", "sleep 300 >/dev/null 2>&1 & echo $! > " + file("child.pid") + "\nwait");
  // aptk in the background, SIGINT a second later; the shell prints aptk's exit status.
  const std::string run = "acquire dual --device cmd:" + hang + " --projector 8x8 --camera 8x8 --timeout 60 -q -o " +
                          file("T.h5");
  EXPECT_EQ(test::run_command("sh -c '" + kAptk + " " + run + " 2>" + file("err.txt") +
                              " & p=$!; sleep 1; kill -INT $p; wait $p; exit $?'"),
            130);
  EXPECT_NE(bytes(file("err.txt")).find("interrupted"), std::string::npos) << bytes(file("err.txt"));
  EXPECT_FALSE(still_runs(file("child.pid"))) << "the capture program's child";
  EXPECT_FALSE(fs::exists(file("T.h5")));
  // A dir: rig that never answers: the wait ends too.
  fs::create_directories(file("rig"));
  EXPECT_EQ(test::run_command("sh -c '" + kAptk + " acquire dual --device dir:" + file("rig") +
                              " --projector 8x8 --camera 8x8 --timeout 60 -q -o " + file("T.h5") + " 2>" +
                              file("err.txt") + " & p=$!; sleep 1; kill -TERM $p; wait $p; exit $?'"),
            130);
  EXPECT_NE(bytes(file("err.txt")).find("no output was written"), std::string::npos) << bytes(file("err.txt"));
}

TEST_F(Faults, AMistypedRigOrJournalFolderIsRefusedNotCreated) {
  expect_error("acquire dual --device dir:" + file("no/rig") + " --projector 8x8 --camera 8x8 -o " + file("T.h5"),
               "does not exist");
  EXPECT_FALSE(fs::exists(file("no")));
  ASSERT_EQ(aptk("dataset scene --projector 8x8 --camera 8x8 -q -o " + file("scene.h5")), 0) << out_;
  expect_error("acquire dual --device sim:" + file("scene.h5") + " --journal " + file("typo") + " --resume -o " +
                   file("T.h5"),
               "holds no run to resume");
  EXPECT_FALSE(fs::exists(file("typo")));
}

}  // namespace
}  // namespace aptk
