// Helpers shared by the test suites.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include <Eigen/Core>

namespace aptk::test {

/// A fresh folder under the system temp dir, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("aptk-test-" + std::to_string(rd()) + "-" + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// Seed printed on failure so a failing case can be replayed.
inline unsigned test_seed(unsigned fallback = 12345) {
  if (const char* s = std::getenv("APTK_TEST_SEED")) return unsigned(std::strtoul(s, nullptr, 10));
  return fallback;
}

/// Gaussian matrix from a seeded engine.
inline Eigen::MatrixXd gaussian(Eigen::Index rows, Eigen::Index cols, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd M(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j)
    for (Eigen::Index i = 0; i < rows; ++i) M(i, j) = n(rng);
  return M;
}

inline Eigen::MatrixXd uniform(Eigen::Index rows, Eigen::Index cols, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::MatrixXd M(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j)
    for (Eigen::Index i = 0; i < rows; ++i) M(i, j) = u(rng);
  return M;
}

/// Runs a shell command; returns its exit status, stdout+stderr in `output`.
int run_command(const std::string& command, std::string* output = nullptr);

/// The folder of real measurements (tests/CMakeLists.txt APTK_REAL_DATA) joined with `sub`, or ""
/// when it is absent (the caller skips, saying so).
std::string real_data(const std::string& sub);

}  // namespace aptk::test
