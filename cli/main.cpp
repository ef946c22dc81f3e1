// aptk: the appearance and transport toolkit's command line.
#include <cstdio>
#include <cstring>
#include <exception>
#include <optional>
#include <string>

#include "aptk/core/allocator.h"
#include "aptk/core/error.h"
#include "aptk/core/mpi.h"
#include "aptk/core/version.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

namespace {

/// "aptk frobnicate": say which verb is unknown and what the verbs are, instead of CLI11's
/// "A subcommand is required".
std::optional<std::string> unknown_verb(const CLI::App& app, int argc, char** argv) {
  if (argc < 2 || argv[1][0] == '-') return std::nullopt;
  std::string verbs;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    if (sub->get_name() == argv[1]) return std::nullopt;
    verbs += (verbs.empty() ? "" : ", ") + sub->get_name();
  }
  return std::string("unknown verb '") + argv[1] + "'; the verbs are " + verbs + " ('aptk --help' describes them)";
}

}  // namespace

int main(int argc, char** argv) {
  aptk::reuse_large_allocations();  // passes over large data reuse their buffers (aptk/core/allocator.h)
  CLI::App app{"aptk " APTK_VERSION_STRING
               ": factorize captured reflectance, represent light transport, plan acquisition"};
  app.require_subcommand(1);
  app.set_version_flag("--version", APTK_VERSION_STRING);
  app.footer("Run 'aptk VERB --help' for the options of a verb.");
  aptk::cli::add_factor_command(app);
  aptk::cli::add_info_command(app);
  aptk::cli::add_dataset_command(app);
  aptk::cli::add_fit_command(app);
  aptk::cli::add_materials_command(app);
  aptk::cli::add_render_command(app);
  aptk::cli::add_brdf_command(app);
  aptk::cli::add_tensor_commands(app);
  aptk::cli::add_hmatrix_command(app);
  aptk::cli::add_tree_command(app);
  aptk::cli::add_compare_command(app);
  aptk::cli::add_rbf_command(app);
  aptk::cli::add_ps_command(app);
  aptk::cli::add_ptm_command(app);
  aptk::cli::add_separate_command(app);
  aptk::cli::add_share_command(app);
  aptk::cli::add_acquire_commands(app);
  aptk::cli::add_symmetric_commands(app);
  aptk::cli::add_translucency_command(app);
  aptk::cli::add_view_command(app);
  aptk::cli::add_compensate_command(app);
  aptk::cli::add_interreflections_command(app);

  aptk::cli::set_command_line(argc, argv);
  // Under mpirun (MPI builds) every process runs this; factor and tensor share the work.
  std::optional<aptk::mpi::Session> mpi;
  try {
    mpi.emplace(argc, argv);
  } catch (const aptk::Error& e) {
    std::fprintf(stderr, "aptk: error: %s\n", e.what());
    return aptk::exit_code_for(e);
  }
  aptk::cli::set_world(mpi->world());
  aptk::cli::install_interrupt_handler();
  // An error ends this process; settle_error() aborts the job if others would wait for it.
  // Every error is one line "aptk: error: ..." naming flags, not library fields.
  auto fail = [&](const char* kind, const std::string& what, int code) {
    std::fprintf(stderr, "aptk: %s: %s\n", kind, aptk::cli::in_flag_terms(what).c_str());
    mpi->settle_error(code);
    return code;
  };
  try {
    if (const auto verb = unknown_verb(app, argc, argv)) return fail("error", *verb, 2);
    if (mpi->world().size() > 1 && argc > 1 && std::strcmp(argv[1], "factor") != 0 &&
        std::strcmp(argv[1], "tensor") != 0 && argv[1][0] != '-')
      aptk::cli::require_one_process(std::string("aptk ") + argv[1]);
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --version: printed, exit 0
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return fail("error", e.what(), 2);
  } catch (const aptk::Cancelled& e) {  // Ctrl-C or SIGTERM: every verb writes its outputs last
    std::string what = e.what();
    if (what.find("no output was written") == std::string::npos) what += "; no output was written";
    return fail("error", what, aptk::exit_code_for(e));
  } catch (const aptk::Error& e) {
    return fail("error", e.what(), aptk::exit_code_for(e));
  } catch (const std::bad_alloc& e) {
    return fail("error", "out of memory", aptk::exit_code_for(e));
  } catch (const std::exception& e) {
    return fail("internal error", e.what(), 1);
  }
  return 0;
}
