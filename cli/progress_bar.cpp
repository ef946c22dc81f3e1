#include "progress_bar.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>

namespace aptk::cli {

namespace {
std::atomic<bool> g_interrupted{false};
extern "C" void on_signal(int) { g_interrupted.store(true); }

std::string clock_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const long s = long(seconds + 0.5);
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
  return buf;
}
}  // namespace

void install_interrupt_handler() {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  // A parent may have blocked them (a signal already pending is then delivered here).
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);
}

bool interrupted() noexcept { return g_interrupted.load(); }

ProgressBar::ProgressBar(bool quiet) : quiet_(quiet), tty_(::isatty(STDERR_FILENO) == 1) {}

ProgressBar::~ProgressBar() { finish(); }

ProgressCallback ProgressBar::callback() {
  return [this](const ProgressEvent& e) { return on_event(e); };
}

void ProgressBar::finish() {
  if (drawn_ && tty_) std::fputc('\n', stderr);
  drawn_ = false;
}

bool ProgressBar::on_event(const ProgressEvent& e) {
  if (interrupted()) return false;
  if (quiet_) return true;
  const auto now = std::chrono::steady_clock::now();
  const double fraction = e.total > 0 ? std::min(1.0, double(e.done) / double(e.total)) : -1.0;
  const bool new_stage = e.stage != last_stage_;
  if (new_stage) {
    finish();
    last_stage_ = std::string(e.stage);
    last_fraction_ = -1;
  }
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  const double eta = fraction > 0 ? e.elapsed_seconds * (1 - fraction) / fraction : NAN;
  if (tty_) {
    if (!new_stage && since < 0.1 && fraction < 1) return true;
    char line[256];
    if (fraction >= 0) {
      constexpr int kWidth = 28;
      const int fill = int(fraction * kWidth);
      std::string bar(std::size_t(fill), '=');
      if (fill < kWidth) bar += '>';
      bar.resize(kWidth, ' ');
      std::snprintf(line, sizeof line, "\r%s [%s] %zu/%zu %3d%% ETA %s  %.60s\x1b[K", last_stage_.c_str(),
                    bar.c_str(), e.done, e.total, int(fraction * 100), clock_text(eta).c_str(),
                    std::string(e.detail).c_str());
    } else {
      std::snprintf(line, sizeof line, "\r%s %zu  %s elapsed  %.60s\x1b[K", last_stage_.c_str(), e.done,
                    clock_text(e.elapsed_seconds).c_str(), std::string(e.detail).c_str());
    }
    std::fputs(line, stderr);
    std::fflush(stderr);
    drawn_ = true;
  } else {
    // Plain lines: at most every 5 s or every 10 %, always the first and the last.
    const bool step = fraction >= 0 && (last_fraction_ < 0 || fraction - last_fraction_ >= 0.1 || fraction >= 1);
    if (!new_stage && !step && since < 5.0) return true;
    if (fraction >= 0)
      std::fprintf(stderr, "%s: %zu/%zu (%d%%), elapsed %s, ETA %s %s\n", last_stage_.c_str(), e.done, e.total,
                   int(fraction * 100), clock_text(e.elapsed_seconds).c_str(), clock_text(eta).c_str(),
                   std::string(e.detail).c_str());
    else
      std::fprintf(stderr, "%s: %zu, elapsed %s %s\n", last_stage_.c_str(), e.done,
                   clock_text(e.elapsed_seconds).c_str(), std::string(e.detail).c_str());
    last_fraction_ = fraction;
  }
  last_draw_ = now;
  return true;
}

}  // namespace aptk::cli
