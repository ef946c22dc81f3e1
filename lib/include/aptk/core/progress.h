// Progress reporting with cancellation, shared by every long computation.
//
// An algorithm calls the callback at safe points (after an iteration, a row
// block, a pattern). The callback returns false to ask the algorithm to stop;
// the algorithm then returns what it has with Status::Cancelled (or throws
// aptk::Cancelled where no partial result makes sense). Callbacks are called
// from the thread that called the algorithm, never from worker threads.
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <string>
#include <string_view>

namespace aptk {

struct ProgressEvent {
  std::string_view stage;      ///< What is running, e.g. "nmf-hals" or "streaming row blocks".
  std::size_t done = 0;        ///< Units finished so far.
  std::size_t total = 0;       ///< Units expected in all; 0 when unknown.
  double elapsed_seconds = 0;  ///< Since the stage started.
  std::string_view detail;     ///< Free text, e.g. "rel. error 1.2e-3".
};

/// Returns false to cancel.
using ProgressCallback = std::function<bool(const ProgressEvent&)>;

/// Helper an algorithm holds for one stage: measures elapsed time and forwards
/// to the (possibly empty) callback.
class ProgressReporter {
 public:
  ProgressReporter(const ProgressCallback& callback, std::string stage, std::size_t total = 0);

  /// Reports `done` units; returns false when the callback asked to cancel.
  bool update(std::size_t done, std::string_view detail = {});
  double elapsed_seconds() const;
  void set_total(std::size_t total) { total_ = total; }

 private:
  const ProgressCallback& callback_;
  std::string stage_;
  std::size_t total_;
  std::chrono::steady_clock::time_point start_;
};

/// Wall-clock stopwatch.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void restart() { start_ = std::chrono::steady_clock::now(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace aptk
