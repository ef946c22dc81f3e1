#include "aptk/core/error.h"

#include <new>

#include "aptk/core/status.h"

namespace aptk {

int exit_code_for(const std::exception& e) noexcept {
  if (dynamic_cast<const InputError*>(&e)) return 2;
  if (dynamic_cast<const IoError*>(&e)) return 3;
  if (dynamic_cast<const NumericalError*>(&e)) return 4;
  if (dynamic_cast<const DeviceError*>(&e)) return 5;
  if (dynamic_cast<const Cancelled*>(&e)) return 130;
  if (dynamic_cast<const std::bad_alloc*>(&e)) return 6;
  return 1;
}

namespace detail {
void check_failed(const char* file, int line, const std::string& message) {
  throw std::logic_error(concat("internal error at ", file, ":", line, ": ", message));
}
}  // namespace detail

std::string_view to_string(Status s) noexcept {
  switch (s) {
    case Status::Success: return "success";
    case Status::NoConvergence: return "no-convergence";
    case Status::NumericalIssue: return "numerical-issue";
    case Status::Cancelled: return "cancelled";
    case Status::Infeasible: return "infeasible";
  }
  return "unknown";
}

Status parse_status(std::string_view s) {
  for (Status v : {Status::Success, Status::NoConvergence, Status::NumericalIssue, Status::Cancelled, Status::Infeasible})
    if (to_string(v) == s) return v;
  throw InputError(detail::concat("status '", s,
                                  "' is unknown; expected success, no-convergence, numerical-issue, cancelled or infeasible"));
}

}  // namespace aptk
