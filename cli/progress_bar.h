// Progress for long work: a bar with ETA on a terminal, plain lines otherwise.
#pragma once

#include <chrono>
#include <string>

#include "aptk/core/progress.h"

namespace aptk::cli {

class ProgressBar {
 public:
  /// quiet: print nothing. The bar goes to stderr.
  explicit ProgressBar(bool quiet = false);
  ~ProgressBar();

  /// The callback for algorithms: draws and returns false once Ctrl-C was pressed.
  ProgressCallback callback();
  /// Ends the current bar line (call before printing other output).
  void finish();

 private:
  bool on_event(const ProgressEvent& e);
  bool quiet_;
  bool tty_;
  bool drawn_ = false;
  std::string last_stage_;
  std::chrono::steady_clock::time_point last_draw_{};
  double last_fraction_ = -1;
};

/// Installs a SIGINT/SIGTERM handler that sets a flag instead of killing the process,
/// so work stops at the next safe point and nothing is left half-written.
void install_interrupt_handler();
bool interrupted() noexcept;

}  // namespace aptk::cli
