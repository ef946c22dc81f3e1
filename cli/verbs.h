// Each verb of the CLI registers itself on the top-level app.
#pragma once

#include <CLI/CLI.hpp>

namespace aptk::cli {

void add_factor_command(CLI::App& app);
void add_info_command(CLI::App& app);
void add_dataset_command(CLI::App& app);
void add_fit_command(CLI::App& app);
void add_materials_command(CLI::App& app);
void add_render_command(CLI::App& app);
void add_brdf_command(CLI::App& app);
void add_tensor_commands(CLI::App& app);
void add_hmatrix_command(CLI::App& app);
void add_tree_command(CLI::App& app);
void add_compare_command(CLI::App& app);
void add_rbf_command(CLI::App& app);
void add_ps_command(CLI::App& app);
void add_ptm_command(CLI::App& app);
void add_separate_command(CLI::App& app);
void add_share_command(CLI::App& app);
/// After add_dataset_command (it adds aptk dataset scene).
void add_acquire_commands(CLI::App& app);
/// After add_acquire_commands (aptk dataset symmetric, aptk acquire symmetric).
void add_symmetric_commands(CLI::App& app);
/// After add_acquire_commands (aptk acquire translucency).
void add_translucency_command(CLI::App& app);
void add_view_command(CLI::App& app);
void add_compensate_command(CLI::App& app);
/// After add_separate_command (aptk separate interreflections).
void add_interreflections_command(CLI::App& app);

}  // namespace aptk::cli
