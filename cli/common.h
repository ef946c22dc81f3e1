// What the CLI verbs share: the processes, the common flags and how a verb reports,
// the names of library option fields as flags, and pictures of results. Everything a
// verb computes or writes to HDF5 is a library call; this layer parses, calls, draws
// pictures and reports.
#pragma once

#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "aptk/core/atomic_file.h"
#include "aptk/core/pictures.h"
#include "aptk/core/communicator.h"
#include "aptk/core/image.h"
#include "aptk/core/provenance.h"
#include "aptk/core/summary.h"

namespace aptk::cli {

/// The processes running this command: MPI_COMM_WORLD under mpirun in an MPI
/// build, one process otherwise (main sets it).
const Communicator& world();
void set_world(const Communicator& comm);
/// InputError unless the command runs on one process (verbs and methods that are not distributed).
void require_one_process(std::string_view what);

/// CLI11 checks with one-line messages: a finite number above 0 (exposures, scales), and an
/// integer within [lo, hi] (CLI::Range prints its bounds with six decimals).
CLI::Validator positive_finite();
CLI::Validator non_negative_finite();
CLI::Validator integer_range(long long lo, long long hi, const std::string& what);

/// Flags every verb has.
struct CommonFlags {
  bool json = false;   ///< The summary as JSON on stdout.
  bool quiet = false;  ///< No progress and no summary lines (errors and warnings still go to stderr).
  int threads = 0;
};
void add_common_flags(CLI::App* app, CommonFlags& flags, bool with_threads = true);

/// A verb's outcome: `j` as JSON with --json; else `text` (lines) unless -q.
void report(const CommonFlags& flags, const nlohmann::json& j, const std::string& text);
/// A warning on stderr ("aptk: warning: ..."), unless -q.
void warn(const CommonFlags& flags, const std::string& text);
/// Results the CLI does not write: Cancelled (exit 130, "interrupted; no output was written")
/// and failures (NumericalIssue, Infeasible: NumericalError with the summary's message).
void require_usable(const Summary& s);

/// Library option fields and the flags that set them, for the running verb: messages that
/// name "SvdOptions::rank = 0: ..." then read "--rank 0: ...". A verb calls this first.
void name_flags(std::initializer_list<std::pair<std::string_view, std::string_view>> fields_and_flags);
/// `message` with every registered field replaced by its flag.
std::string in_flag_terms(std::string message);

/// The command line as one string, for provenance.
std::string command_line();
void set_command_line(int argc, char** argv);
/// Provenance of a result made by this command from `inputs`.
Provenance provenance(const std::vector<std::string>& inputs);

/// "out/run.h5" + "weights.png" -> "out/run-weights.png".
std::string sibling_path(const std::string& output, const std::string& suffix);

/// A command's outputs: its result and the pictures beside it appear together or not at all
/// (aptk/core/atomic_file.h OutputSet). The result is checked at construction (before any
/// work): writable, and none of the inputs; each output is written to a temporary.
class Outputs {
 public:
  Outputs(const std::string& result, std::vector<std::string> inputs);
  /// Where to write the result.
  const std::string& result() const { return result_temporary_; }
  /// Where to write sibling_path(result, suffix) (a picture, a table); it is reported.
  std::string sibling(const std::string& suffix);
  /// A rendered picture (sRGB PNG, linear PFM/EXR) or a display-ready map (PNG as is), beside the result.
  void picture(const std::string& suffix, const Image& img);
  void map(const std::string& suffix, const Image& img);
  /// Everything appears.
  /// Renames every output into place, unless Ctrl-C or SIGTERM came (at any time, even
  /// during a step that reports no progress): then Cancelled, and nothing appears.
  void commit();
  /// The siblings' final paths, in the order written.
  const std::vector<std::string>& siblings() const { return siblings_; }

 private:
  std::string result_;
  OutputSet set_;
  std::string result_temporary_;
  std::vector<std::string> siblings_;
};
/// Writes a rendered picture (linear radiance): PNG sRGB-encoded, .pfm/.exr linear; adds the path to `written`.
void write_picture(const std::string& path, const Image& img, std::vector<std::string>* written = nullptr);
/// Writes a picture that is already display-ready (weight maps, colour maps, plots, block
/// structures) as PNG without encoding; adds the path to `written`.
void write_map(const std::string& path, const Image& img, std::vector<std::string>* written = nullptr);

/// InputError unless `path` ends with .png: where aptk writes a PNG whatever the name, a name
/// that says otherwise is a mistake (`what`: the flag or the output's role).
void require_png_name(const std::string& path, const std::string& what);

/// "x,y,z" (normalized) or "theta,phi" in degrees; throws InputError naming the flag.
Eigen::Vector3d parse_direction(const std::string& text, const std::string& flag);
/// WIDTHxHEIGHT; throws InputError naming `flag`.
std::pair<int, int> parse_size(const std::string& text, const std::string& flag);
/// "1,2,3"; throws InputError naming `flag`.
std::vector<int> parse_ints(const std::string& text, const std::string& flag);

/// Prints a JSON document on stdout (for --json).
void print_json(const nlohmann::json& j);

}  // namespace aptk::cli
