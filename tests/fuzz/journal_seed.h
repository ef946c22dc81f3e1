// The patterns the journal harness resumes with, shared with the tool that writes its seed
// (a batch journaled for exactly these patterns, so that mutations reach past the hash).
#pragma once

#include <vector>

#include "aptk/acquisition/device.h"

namespace aptk::fuzz {

inline std::vector<acquisition::Pattern> journal_patterns() {
  return {Eigen::VectorXd::Zero(16), Eigen::VectorXd::Ones(16), Eigen::VectorXd::LinSpaced(16, 0, 1)};
}
inline const char* journal_run() { return "sim:fuzz dual 4x4"; }

}  // namespace aptk::fuzz
