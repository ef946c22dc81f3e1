// Exceptions must not leave an OpenMP parallel region (the program would
// terminate): FirstError runs each iteration's body, keeps the first exception
// and skips the remaining bodies, and rethrows it after the loop.
//
//   FirstError errors;
//   #pragma omp parallel for
//   for (Index i = 0; i < n; ++i) errors.run([&] { work(i); });
//   errors.rethrow();
#pragma once

#include <atomic>
#include <exception>
#include <mutex>

namespace aptk {

class FirstError {
 public:
  template <class Body>
  void run(Body&& body) noexcept {
    if (failed_.load(std::memory_order_relaxed)) return;
    try {
      body();
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
      failed_.store(true, std::memory_order_relaxed);
    }
  }
  bool failed() const noexcept { return failed_.load(std::memory_order_relaxed); }
  void rethrow() const {
    if (error_) std::rethrow_exception(error_);
  }

 private:
  std::atomic<bool> failed_{false};
  std::mutex mutex_;
  std::exception_ptr error_;
};

}  // namespace aptk
