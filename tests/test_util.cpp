#include "test_util.h"

#include <array>
#include <cstdlib>
#include <filesystem>
#include <cstdio>
#include <sys/wait.h>

namespace aptk::test {

int run_command(const std::string& command, std::string* output) {
  FILE* p = popen((command + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::array<char, 4096> buf;
  std::string out;
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), n);
  const int status = pclose(p);
  if (output) *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace aptk::test

#ifndef APTK_REAL_DATA  // suites built outside aptk_test() (MPI) have no real-data folder
#define APTK_REAL_DATA ""
#endif

namespace aptk::test {

std::string real_data(const std::string& sub) {
  const char* env = std::getenv("APTK_REAL_DATA");
  const std::string root = env && *env ? env : APTK_REAL_DATA;
  if (root.empty()) return "";
  const std::filesystem::path p = std::filesystem::path(root) / sub;
  std::error_code ec;
  return std::filesystem::exists(p, ec) ? p.string() : "";
}

}  // namespace aptk::test
