// Bad inputs and faults through the aptk executable: inputs are never modified, outputs
// appear whole or not at all, and every error is one line naming what was wrong.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "../test_util.h"
#include "aptk/core/h5file.h"
#include "aptk/core/image.h"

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

TEST_F(Faults, AnHMatrixFileIsValidatedBeforeUse) {
  {
    Tensor<double> points({300, 2});
    for (std::size_t i = 0; i < 300; ++i) {
      points.at({i, 0}) = double(i % 20) / 20;
      points.at({i, 1}) = double(i / 20) / 15;
    }
    h5::File::create(file("p.h5")).write("/points", points);
  }
  ASSERT_EQ(aptk("hmatrix build --kernel cauchy --points " + file("p.h5") + " --leaf 16 -q --no-pictures -o " +
                 file("H.h5")),
            0)
      << out_;
  ASSERT_EQ(aptk("hmatrix info -q " + file("H.h5")), 0) << out_;
  // Each corruption in a copy of the file: the dataset rewritten with one value changed.
  const auto corrupt = [&](const std::string& name, const std::string& dataset, std::size_t index, double value) {
    fs::copy_file(file("H.h5"), file(name));
    h5::File f = h5::File::open(file(name), h5::File::Mode::ReadWrite);
    if (dataset == "/data") {
      Tensor<double> t = f.read<double>(dataset);
      t[index] = value;
      f.write(dataset, t);
    } else {
      Tensor<std::int64_t> t = f.read<std::int64_t>(dataset);
      t[index] = std::int64_t(value);
      f.write(dataset, t);
    }
    return file(name);
  };
  expect_error("hmatrix info " + corrupt("nan.h5", "/data", 7, NAN), "is nan, expected finite values");
  const Tensor<std::int64_t> blocks = h5::File::open(file("H.h5")).read<std::int64_t>("/blocks");
  std::size_t low = 0;
  while (low < blocks.dim(0) && blocks.at({low, 2}) != 1) ++low;
  ASSERT_LT(low, blocks.dim(0)) << "no low-rank block";
  expect_error("hmatrix info " + corrupt("rank.h5", "/blocks", 4 * low + 3, 1e15), "has rank 1000000000000000, expected 0..");
  expect_error("hmatrix info " + corrupt("kind.h5", "/blocks", 2, 7), "has kind 7, expected 0 (dense) or 1 (low rank)");
  expect_error("hmatrix info " + corrupt("node.h5", "/blocks", 0, 4294967296.0), "names the nodes (4294967296");
  expect_error("hmatrix info " + corrupt("offset.h5", "/offsets", 1, 1e12), "needs");
  // Block 5 starting at 0 shares block 0's values: refused, not read.
  expect_error("hmatrix info " + corrupt("shared.h5", "/offsets", 5, 0), "block 5 starts at 0, expected");
  expect_error("hmatrix info " + corrupt("child.h5", "/row_tree/nodes", 2, 1e9), "has left child 1000000000");
}

TEST_F(Faults, NonFiniteValuesAreNamedByFileDatasetAndIndex) {
  fs::copy_file(file("s.h5"), file("nan.h5"));
  {
    h5::File f = h5::File::open(file("nan.h5"), h5::File::Mode::ReadWrite);
    Tensor<double> t = f.read<double>("/svbrdf");
    t.at({3, 4, 2, 1, 0}) = NAN;
    f.write("/svbrdf", t);
  }
  const std::string where = "file '" + file("nan.h5") + "', dataset '/svbrdf': entry (3, 4, 2, 1, 0) is nan";
  expect_error("factor --method nmf --rank 2 " + file("nan.h5") + " -o " + file("o.h5"), where);
  expect_error("tensor " + file("nan.h5") + " --ranks 2,2,2,2,2 -o " + file("o.h5"), where);
  expect_error("tensor " + file("nan.h5") + " --ranks 2,2,2,2,2 --memory 16K -o " + file("o.h5"), where);
  // A pattern with a non-finite pixel.
  ASSERT_EQ(aptk("dataset scene --projector 8x8 --camera 8x8 -q -o " + file("scene.h5")), 0) << out_;
  Image pattern(8, 8, 1);
  pattern.pixels.assign(64, 0.5f);
  pattern.pixels[8 * 2 + 5] = INFINITY;
  write_image(file("p.pfm"), pattern);
  expect_error("relight " + file("scene.h5") + " --pattern " + file("p.pfm") + " -o " + file("r.pfm"),
               "pixel (5, 2) is inf, expected finite values");
}

TEST_F(Faults, ABadTreeShapeSaysWhereInPlainWords) {
  const auto shape = [&](const std::string& name, const std::string& text) {
    std::ofstream(file(name)) << text;
    return "tree build " + file("s.h5") + " --shape " + file(name) + " -o " + file("t.h5");
  };
  expect_error(shape("a.json", "{\"materials\": 2,, }"), "the JSON is not valid at character 17 of 19 (near 'terials\": 2,,')");
  expect_error(shape("b.json", "{\"materials\": \"two\"}"), "key 'materials' is \"two\" (string), expected an integer");
  expect_error(shape("c.json", "{\"materials\": 1e20}"), "expected an integer");
  expect_error(shape("d.json", "{\"colour\": 1}"), "unknown key 'colour'; the keys are materials");
  EXPECT_EQ(out_.find("json.exception"), std::string::npos) << out_;
}

/// Runs aptk with SIGINT already pending (blocked before exec, so it arrives the moment aptk
/// installs its handler): a deterministic Ctrl-C during the run. Returns the exit code;
/// stderr goes to `err`.
int run_interrupted(const std::string& args, const std::string& err) {
  const pid_t child = ::fork();
  if (child < 0) return -1;
  if (child == 0) {
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    ::sigprocmask(SIG_BLOCK, &set, nullptr);
    ::kill(::getpid(), SIGINT);
    const std::string line = "exec " + kAptk + " " + args + " > /dev/null 2> " + err;
    ::execl("/bin/sh", "sh", "-c", line.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST_F(Faults, EveryLongVerbStopsOnCtrlCAndWritesNothing) {
  ASSERT_EQ(aptk("dataset scene --projector 16x16 --camera 16x16 -q -o " + file("scene.h5")), 0) << out_;
  ASSERT_EQ(aptk("dataset sphere --size 24 -q -o " + file("sphere.h5")), 0) << out_;
  ASSERT_EQ(aptk("dataset symmetric --kind corner --size 16x16 -q -o " + file("corner.h5")), 0) << out_;
  {
    Tensor<double> points({300, 2});
    for (std::size_t i = 0; i < 300; ++i) {
      points.at({i, 0}) = double(i % 20) / 20;
      points.at({i, 1}) = double(i / 20) / 15;
    }
    h5::File::create(file("p.h5")).write("/points", points);
  }
  const std::string s = file("s.h5");
  for (const std::string& verb :
       {"factor --method svd --rank 2 " + s, "factor --method pca --rank 2 " + s, "factor --method nmf --rank 2 " + s,
        "factor --method kmeans --rank 2 --restarts 500 " + s, "factor --method cpca --rank 1 --clusters 2 " + s,
        "factor --method acls --rank 2 " + s, "tensor " + s + " --ranks 2,2,2,2,2",
        "tensor " + s + " --ranks 2,2,2,2,2 --method hooi", "tensor " + s + " --ranks 2,2,2,2,2 --memory 16K",
        "materials " + s, "tree build " + s, "fit --model lambertian+blinn-phong " + s, "compare " + s,
        "share " + file("sphere.h5"), "hmatrix build --kernel cauchy --points " + file("p.h5"),
        "acquire dual --device sim:" + file("scene.h5"), "acquire dual --device sim:" + file("scene.h5") + " --planner brute",
        "acquire symmetric --device sim:" + file("corner.h5"), "factor --method svd --svd-method lanczos --rank 2 " + s}) {
    const std::string output = file(verb.rfind("compare", 0) == 0 ? "out.png" : "out.h5");  // compare writes a picture
    EXPECT_EQ(run_interrupted(verb + " -o " + output, file("err.txt")), 130) << verb << "\n" << bytes(file("err.txt"));
    const std::string err = bytes(file("err.txt"));
    EXPECT_NE(err.find("no output was written"), std::string::npos) << verb << "\n" << err;
    EXPECT_FALSE(fs::exists(output)) << verb;
    for (const auto& e : fs::directory_iterator(dir_.path()))
      EXPECT_TRUE(e.path().filename().string().rfind("out", 0) != 0 && e.path().filename().string().find(".tmp-") == std::string::npos)
          << verb << " left " << e.path();
    for (const auto& e : fs::directory_iterator(dir_.path()))  // the next verb starts clean
      if (e.path().filename().string().rfind("out", 0) == 0) fs::remove_all(e.path());
  }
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
  // A journal under folders that do not exist is a mistyped path too, as an output's would be.
  expect_error("acquire dual --device sim:" + file("scene.h5") + " --journal " + file("nowhere/sub/j") + " -o " +
                   file("T.h5"),
               "folder '" + file("nowhere/sub") + "' does not exist");
  EXPECT_FALSE(fs::exists(file("nowhere")));
}

TEST_F(Faults, ACsrTransportsPositionsAreIntegers) {
  ASSERT_EQ(aptk("dataset scene --projector 8x8 --camera 8x8 -q -o " + file("scene.h5")), 0) << out_;
  ASSERT_EQ(aptk("acquire dual --device sim:" + file("scene.h5") + " -q --no-pictures -o " + file("T.h5")), 0) << out_;
  fs::copy_file(file("T.h5"), file("float.h5"));
  {  // the indices rewritten as floats half a pixel off: truncated, they would name other pixels
    h5::File f = h5::File::open(file("float.h5"), h5::File::Mode::ReadWrite);
    Tensor<double> t = f.read<double>("/transport/indices");
    for (std::size_t i = 0; i < t.size(); ++i) t[i] += 0.5;
    f.remove("/transport/indices");
    f.write("/transport/indices", t);
  }
  expect_error("dual " + file("float.h5") + " -o " + file("d.pfm"), "'/transport/indices': holds float64 values, expected integers");
  EXPECT_FALSE(fs::exists(file("d.pfm")));
}

}  // namespace
}  // namespace aptk
