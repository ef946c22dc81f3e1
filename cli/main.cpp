// aptk: the appearance and transport toolkit's command line.
#include <cstdio>
#include <exception>
#include <iostream>

#include "aptk/core/error.h"
#include "aptk/core/version.h"
#include "common.h"
#include "progress_bar.h"
#include "verbs.h"

int main(int argc, char** argv) {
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
  aptk::cli::add_share_command(app);
  aptk::cli::add_acquire_commands(app);
  aptk::cli::add_symmetric_commands(app);

  aptk::cli::set_command_line(argc, argv);
  aptk::cli::install_interrupt_handler();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const aptk::Error& e) {
    std::fprintf(stderr, "aptk: error: %s\n", e.what());
    return aptk::exit_code_for(e);
  } catch (const std::bad_alloc& e) {
    std::fprintf(stderr, "aptk: error: out of memory\n");
    return aptk::exit_code_for(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "aptk: internal error: %s\n", e.what());
    return 1;
  }
  return 0;
}
