#pragma once
// Each subcommand lives in its own cmd_*.cpp and registers itself on the root app.

#include <CLI/CLI.hpp>

namespace treekit::cli {

void add_grow_command(CLI::App& app);
void add_info_command(CLI::App& app);
void add_convert_command(CLI::App& app);
void add_fillet_command(CLI::App& app);
void add_species_command(CLI::App& app);
void add_mesh_command(CLI::App& app);
void add_check_command(CLI::App& app);
void add_pose_command(CLI::App& app);
void add_animate_command(CLI::App& app);
void add_render_command(CLI::App& app);
void add_bind_command(CLI::App& app);
void add_deform_command(CLI::App& app);

}  // namespace treekit::cli
