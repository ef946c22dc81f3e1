#include "aptk/core/summary.h"

#include <sstream>

#include "aptk/core/h5file.h"

namespace aptk {

std::string Summary::option(std::string_view name) const {
  for (const auto& [k, v] : options_used)
    if (k == name) return v;
  for (const auto& [k, v] : options)
    if (k == name) return v;
  return {};
}

void Summary::set_used(std::string name, std::string value) {
  for (auto& [k, v] : options_used)
    if (k == name) {
      v = std::move(value);
      return;
    }
  options_used.emplace_back(std::move(name), std::move(value));
}

std::string Summary::brief() const {
  std::ostringstream os;
  os.precision(3);
  os << method << ": " << to_string(status) << " after " << iterations << " iteration" << (iterations == 1 ? "" : "s")
     << ", " << std::fixed << total_seconds << " s";
  if (!message.empty()) os << " (" << message << ")";
  return os.str();
}

std::string Summary::report() const {
  std::ostringstream os;
  os << brief() << "\n";
  os << "  initialization: " << init_seconds << " s, total: " << total_seconds << " s\n";
  os << "  threads: requested " << threads_requested << ", used " << threads_used << "\n";
  for (const auto& [k, v] : options) os << "  " << k << " = " << v << "\n";
  for (const auto& [k, v] : options_used) os << "  used " << k << " = " << v << "\n";
  return os.str();
}

void write_summary(h5::File& file, std::string_view object, const Summary& s) {
  file.set_attribute(object, "method", s.method);
  file.set_attribute(object, "status", std::string(to_string(s.status)));
  file.set_attribute(object, "message", s.message);
  file.set_attribute(object, "iterations", std::int64_t(s.iterations));
  file.set_attribute(object, "init_seconds", s.init_seconds);
  file.set_attribute(object, "total_seconds", s.total_seconds);
  file.set_attribute(object, "threads_used", std::int64_t(s.threads_used));
  for (const auto& [k, v] : s.options) file.set_attribute(object, "option." + k, v);
  for (const auto& [k, v] : s.options_used) file.set_attribute(object, "used." + k, v);
}

Summary read_summary(const h5::File& file, std::string_view object) {
  Summary s;
  if (auto v = file.string_attribute(object, "method")) s.method = *v;
  if (auto v = file.string_attribute(object, "status")) s.status = parse_status(*v);
  if (auto v = file.string_attribute(object, "message")) s.message = *v;
  if (auto v = file.integer_attribute(object, "iterations", 0, INT32_MAX)) s.iterations = int(*v);
  if (auto v = file.number_attribute(object, "init_seconds")) s.init_seconds = *v;
  if (auto v = file.number_attribute(object, "total_seconds")) s.total_seconds = *v;
  if (auto v = file.integer_attribute(object, "threads_used", 0, INT32_MAX)) s.threads_used = int(*v);
  for (const auto& a : file.info(object).attributes) {
    if (a.name.rfind("option.", 0) == 0) s.options.emplace_back(a.name.substr(7), file.string_attribute(object, a.name).value_or(a.value));
    if (a.name.rfind("used.", 0) == 0) s.options_used.emplace_back(a.name.substr(5), file.string_attribute(object, a.name).value_or(a.value));
  }
  return s;
}

}  // namespace aptk
