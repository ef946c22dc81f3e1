#include "common.h"

#include <algorithm>
#include <cmath>
#include <vector>
#include <filesystem>
#include <iostream>
#include <map>
#include <sstream>

#include "aptk/algorithms/factorization.h"
#include "aptk/core/error.h"
#include "aptk/core/plot.h"
#include "progress_bar.h"

namespace aptk::cli {

using detail::concat;

namespace {
std::string g_command_line;
const Communicator* g_world = nullptr;
std::vector<std::pair<std::string, std::string>> g_flag_names;  // field -> flag, for the running verb
}  // namespace

void set_command_line(int argc, char** argv) {
  g_command_line.clear();
  for (int i = 0; i < argc; ++i) {
    if (i) g_command_line += ' ';
    g_command_line += argv[i];
  }
}

std::string command_line() { return g_command_line; }

Provenance provenance(const std::vector<std::string>& inputs) { return make_provenance(command_line(), inputs); }

const Communicator& world() { return g_world ? *g_world : serial_communicator(); }
void set_world(const Communicator& comm) { g_world = &comm; }

void require_one_process(std::string_view what) {
  if (world().size() > 1)
    throw InputError(concat(what, " runs on one process, not under mpirun with ", world().size(),
                            " processes (distributed: factor --method svd, pca, nmf, kmeans or acls; tensor --method "
                            "sthosvd or hooi)"));
}

namespace {
/// A finite number above `lo` (or at it, unless `strict`).
CLI::Validator finite_from(double lo, bool strict, const std::string& expected, const std::string& name) {
  return CLI::Validator(
      [=](std::string& text) {
        try {
          std::size_t used = 0;
          const double v = std::stod(text, &used);
          if (used == text.size() && std::isfinite(v) && (strict ? v > lo : v >= lo)) return std::string();
        } catch (const std::exception&) {
        }
        return "expected " + expected + ", got '" + text + "'";
      },
      name);
}
}  // namespace

CLI::Validator positive_finite() { return finite_from(0, true, "a positive finite number", "POSITIVE"); }
CLI::Validator non_negative_finite() { return finite_from(0, false, "a finite number >= 0", "NON-NEGATIVE"); }

CLI::Validator integer_range(long long lo, long long hi, const std::string& what) {
  return CLI::Validator(
      [=](std::string& text) {
        try {
          std::size_t used = 0;
          const long long v = std::stoll(text, &used);
          if (used == text.size() && v >= lo && v <= hi) return std::string();
        } catch (const std::exception&) {
        }
        return concat("expected an integer from ", lo, " to ", hi, " (", what, "), got '", text, "'");
      },
      concat("INT in [", lo, ", ", hi, "]"));
}

void add_common_flags(CLI::App* app, CommonFlags& flags, bool with_threads) {
  app->add_flag("--json", flags.json, "Print a machine-readable summary (JSON) on stdout");
  app->add_flag("-q,--quiet", flags.quiet, "No progress and no summary (errors and warnings still print)");
  if (with_threads)
    app->add_option("--threads", flags.threads, "Threads for OpenMP and BLAS (0 = all cores)")
        ->check(integer_range(0, ThreadScope::kMaxThreads, "0 = all cores"));
}

void report(const CommonFlags& flags, const nlohmann::json& j, const std::string& text) {
  if (flags.json) {
    print_json(j);
  } else if (!flags.quiet && !text.empty()) {
    std::cout << text;
    if (text.back() != '\n') std::cout << '\n';
    std::cout.flush();
  }
}

void warn(const CommonFlags& flags, const std::string& text) {
  if (!flags.quiet) std::cerr << "aptk: warning: " << text << "\n";
}

void require_usable(const Summary& s) {
  if (s.status == Status::Cancelled) throw Cancelled("interrupted; no output was written");
  if (!s.usable())
    throw NumericalError(concat(s.method, " ended with ", to_string(s.status), ": ", s.message, "; no output was written"));
}

void name_flags(std::initializer_list<std::pair<std::string_view, std::string_view>> fields_and_flags) {
  for (const auto& [field, flag] : fields_and_flags) g_flag_names.emplace_back(field, flag);
  // Longer fields first, so "SvdOptions::rank" never rewrites a part of a longer name.
  std::stable_sort(g_flag_names.begin(), g_flag_names.end(),
                   [](const auto& a, const auto& b) { return a.first.size() > b.first.size(); });
}

std::string in_flag_terms(std::string message) {
  for (const auto& [field, flag] : g_flag_names) {
    for (const std::string& from : {field + " = ", field}) {
      const std::string to = from.size() > field.size() ? flag + " " : flag;
      for (std::size_t pos = message.find(from); pos != std::string::npos; pos = message.find(from, pos + to.size()))
        message.replace(pos, from.size(), to);
    }
  }
  return message;
}

std::string sibling_path(const std::string& output, const std::string& suffix) {
  std::filesystem::path p(output);
  const std::string stem = p.stem().string();
  return (p.parent_path() / (stem + "-" + suffix)).string();
}

Outputs::Outputs(const std::string& result, std::vector<std::string> inputs)
    : result_(result), set_(std::move(inputs)), result_temporary_(set_.add(result)) {}

void Outputs::commit() {
  if (interrupted()) throw Cancelled("interrupted; no output was written");
  set_.commit();
}

std::string Outputs::sibling(const std::string& suffix) {
  const std::string path = sibling_path(result_, suffix);
  std::string temporary = set_.add(path);
  siblings_.push_back(path);
  return temporary;
}

void Outputs::picture(const std::string& suffix, const Image& img) { write_picture(sibling(suffix), img); }

void Outputs::map(const std::string& suffix, const Image& img) { write_map(sibling(suffix), img); }

void write_picture(const std::string& path, const Image& img, std::vector<std::string>* written) {
  const bool png = path.size() > 4 && path.substr(path.size() - 4) == ".png";
  if (png) {
    PngOptions po;
    po.srgb = true;
    write_png(path, img, po);
  } else {
    write_image(path, img);
  }
  if (written) written->push_back(path);
}

void require_png_name(const std::string& path, const std::string& what) {
  std::string e = std::filesystem::path(path).extension().string();
  for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (e != ".png") throw InputError(concat(what, " '", path, "': expected a .png file name (the picture is a PNG)"));
}

void write_map(const std::string& path, const Image& img, std::vector<std::string>* written) {
  write_png(path, img);
  if (written) written->push_back(path);
}

Eigen::Vector3d parse_direction(const std::string& text, const std::string& flag) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size() || !std::isfinite(v.back())) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError(concat(flag, " '", text, "': '", item, "' is not a finite number"));
    }
  }
  if (v.size() == 2) {
    const double t = v[0] * M_PI / 180, p = v[1] * M_PI / 180;
    return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
  }
  if (v.size() != 3) throw InputError(concat(flag, " '", text, "': expected x,y,z or theta,phi (degrees)"));
  Eigen::Vector3d d(v[0], v[1], v[2]);
  if (!(d.norm() > 0)) throw InputError(concat(flag, " '", text, "': the direction is zero"));
  return d.normalized();
}

std::pair<int, int> parse_size(const std::string& text, const std::string& flag) {
  const auto x = text.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument(text);
    std::size_t u1 = 0, u2 = 0;
    const int w = std::stoi(text.substr(0, x), &u1), h = std::stoi(text.substr(x + 1), &u2);
    if (u1 != x || u2 != text.size() - x - 1) throw std::invalid_argument(text);
    return {w, h};
  } catch (const std::exception&) {
    throw InputError(flag + " '" + text + "': expected WIDTHxHEIGHT, e.g. 64x48");
  }
}

std::vector<int> parse_ints(const std::string& s, const std::string& flag) {
  std::vector<int> v;
  std::stringstream ss(s);
  std::string item;
  // getline drops a trailing empty item: "0,3," must fail as "0,,3" does.
  if (!s.empty() && s.back() == ',') throw InputError(flag + " '" + s + "': ends with a comma; expected integers such as 0,3,6");
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stoi(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::out_of_range&) {
      throw InputError(flag + " '" + s + "': '" + item + "' is out of range");
    } catch (const std::exception&) {
      throw InputError(flag + " '" + s + "': '" + item + "' is not an integer");
    }
  }
  return v;
}

void print_json(const nlohmann::json& j) { std::cout << j.dump(2) << std::endl; }

}  // namespace aptk::cli
