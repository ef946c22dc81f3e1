// Ceres logs through glog (a rejected step, a termination reason); those lines belong to the
// fit they came from, not to the terminal. quiet_ceres() routes them (once per process) to
// a sink that appends them, per thread, to the message of the fit being solved.
#pragma once

#include <string>

namespace aptk::detail {

void quiet_ceres();

/// While alive, Ceres' warnings on this thread are appended to `*message` ("; "-separated).
class CeresLogCapture {
 public:
  explicit CeresLogCapture(std::string* message);
  ~CeresLogCapture();
  CeresLogCapture(const CeresLogCapture&) = delete;
  CeresLogCapture& operator=(const CeresLogCapture&) = delete;

 private:
  std::string* previous_;
};

}  // namespace aptk::detail
