#include "aptk/core/progress.h"

#include <cmath>

#include "aptk/core/rng.h"

namespace aptk {

ProgressReporter::ProgressReporter(const ProgressCallback& callback, std::string stage, std::size_t total)
    : callback_(callback), stage_(std::move(stage)), total_(total), start_(std::chrono::steady_clock::now()) {}

double ProgressReporter::elapsed_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

bool ProgressReporter::update(std::size_t done, std::string_view detail) {
  if (!callback_) return true;
  ProgressEvent e;
  e.stage = stage_;
  e.done = done;
  e.total = total_;
  e.elapsed_seconds = elapsed_seconds();
  e.detail = detail;
  return callback_(e);
}

std::uint64_t Rng::poisson(double mean) {
  if (!(mean > 0)) return 0;
  if (mean < 1e9) return std::poisson_distribution<std::uint64_t>(mean)(engine_);
  // Far beyond any sensor's well depth: the normal limit is exact to display precision.
  const double v = mean + std::sqrt(mean) * normal();
  return v <= 0 ? 0 : static_cast<std::uint64_t>(std::llround(v));
}

}  // namespace aptk
