#include "aptk/algorithms/acls_constraints.h"

#include <charconv>
#include <cmath>

#include "aptk/core/error.h"

namespace aptk {

using detail::concat;

namespace {

double number(const std::string& text, const std::string& item) {
  double v = 0;
  const char* end = text.data() + text.size();
  const auto r = std::from_chars(text.data(), end, v);
  if (text.empty() || r.ec != std::errc() || r.ptr != end || !std::isfinite(v))
    throw InputError(concat("AclsOptions constraint '", item, "': '", text, "' is not a finite number"));
  return v;
}

bool starts_with(const std::string& s, const char* prefix, std::string& rest) {
  const std::string p(prefix);
  if (s.compare(0, p.size(), p) != 0) return false;
  rest = s.substr(p.size());
  return true;
}

}  // namespace

void apply_acls_constraints(const std::string& spec, AclsOptions& o, const std::optional<SampleGrid>& grid,
                            Eigen::Index columns) {
  std::size_t start = 0;
  while (start <= spec.size()) {
    const std::size_t comma = std::min(spec.find(',', start), spec.size());
    const std::string item = spec.substr(start, comma - start);
    start = comma + 1;
    if (item.empty()) {
      if (comma >= spec.size()) break;
      continue;
    }
    std::string rest;
    if (starts_with(item, "sum<=", rest)) {
      o.w.sum = SumConstraint::AtMost;
      o.w.sum_value = number(rest, item);
    } else if (starts_with(item, "sum=", rest)) {
      o.w.sum = SumConstraint::Equal;
      o.w.sum_value = number(rest, item);
    } else if (starts_with(item, "w<=", rest)) {
      o.w.upper = number(rest, item);
    } else if (starts_with(item, "h<=", rest)) {
      o.h.upper = number(rest, item);
    } else if (item == "w-free") {
      o.w.nonnegative = false;
    } else if (item == "h-free") {
      o.h.nonnegative = false;
    } else if (starts_with(item, "fix:", rest)) {
      const std::size_t eq = rest.find('=');
      if (eq == std::string::npos) throw InputError(concat("AclsOptions constraint '", item, "': expected fix:K=V"));
      const double k = number(rest.substr(0, eq), item);
      if (k != std::floor(k) || k < 0 || k >= o.rank)
        throw InputError(concat("AclsOptions constraint '", item, "': component ", k, " outside 0..", o.rank - 1));
      o.w.fixed.emplace_back(int(k), number(rest.substr(eq + 1), item));
    } else if (item == "energy" || starts_with(item, "energy<=", rest)) {
      if (!grid)
        throw InputError(concat("AclsOptions constraint '", item,
                                "': energy conservation needs an SVBRDF input (with /lights and /views)"));
      if (grid->lights.cols() * grid->views.cols() * 3 != columns)
        throw InputError(concat("AclsOptions constraint '", item, "': the data have ", columns, " columns, not lights x views x 3 = ",
                                grid->lights.cols() * grid->views.cols() * 3));
      o.energy = svbrdf_energy_groups(grid->lights, grid->views);
      if (item != "energy") o.energy->bound = number(rest, item);
    } else {
      throw InputError(concat("AclsOptions constraint '", item,
                              "' is unknown; expected sum=S, sum<=S, w<=U, h<=U, w-free, h-free, fix:K=V or energy[<=B]"));
    }
  }
}

}  // namespace aptk
