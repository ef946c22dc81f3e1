// One exception hierarchy for all of aptk.
//
// Bad input (a file, a dataset, an option, a frame) is an exception whose
// what() is one line for a user: what was wrong, where, and what was expected.
// Numerical outcomes that still leave usable results are not exceptions but a
// Status (status.h). Programmer errors are APTK_CHECK failures.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace aptk {

/// Base of every exception aptk throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Invalid input from the user: options, file contents, shapes, values.
class InputError : public Error {
 public:
  using Error::Error;
};

/// A file or folder could not be read or written at the operating-system level.
class IoError : public Error {
 public:
  using Error::Error;
};

/// A computation failed in a way that leaves no usable result.
class NumericalError : public Error {
 public:
  using Error::Error;
};

/// A device (simulated or real rig) failed: timeout, wrong frame size, dropped frame.
class DeviceError : public Error {
 public:
  using Error::Error;
};

/// The user or a progress callback asked to stop.
class Cancelled : public Error {
 public:
  using Error::Error;
};

/// Process exit code the CLI uses for each kind of error (0 is success).
int exit_code_for(const std::exception& e) noexcept;

namespace detail {
[[noreturn]] void check_failed(const char* file, int line, const std::string& message);

template <typename... Args>
std::string concat(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}
}  // namespace detail

}  // namespace aptk

/// Programmer-error assertion that stays on in release builds; throws
/// std::logic_error naming the file, line and condition.
#define APTK_CHECK(cond, ...)                                                              \
  do {                                                                                     \
    if (!(cond))                                                                           \
      ::aptk::detail::check_failed(__FILE__, __LINE__,                                     \
                                   ::aptk::detail::concat("CHECK(" #cond ") failed. ", ##__VA_ARGS__)); \
  } while (0)

/// Like APTK_CHECK, printing both values on failure.
#define APTK_CHECK_EQ(a, b)                                                                \
  do {                                                                                     \
    if (!((a) == (b)))                                                                     \
      ::aptk::detail::check_failed(__FILE__, __LINE__,                                     \
                                   ::aptk::detail::concat("CHECK_EQ(" #a ", " #b ") failed: ", \
                                                          (a), " vs ", (b)));              \
  } while (0)
