#pragma once
// The root of the command line, shared by `treekit` and `treekit-full`.
//
// Start-up is paid per library: OpenVDB, Embree, CGAL's GMP, OpenMesh and their kin take
// tens of milliseconds to load and initialise. So `treekit` itself holds only the commands
// that need nothing but the tree library (grow, info, convert, species, pose, animate), and
// hands every other command line, help and version included, to `treekit-full` beside it
// (execv: same process, same arguments, same exit status and signals).

#include <string_view>

#include <CLI/CLI.hpp>

namespace treekit::cli {

// Description, version flag and examples of the root command.
void configure_root(CLI::App& app);

// The commands that need only the tree library (the others are added by treekit-full).
void add_light_commands(CLI::App& app);
bool is_light_command(std::string_view name);

// Installs the signal handlers, refuses an unknown command, parses and runs; every error is
// printed as one line and turned into the exit status.
int run(CLI::App& app, int argc, char** argv);

}  // namespace treekit::cli
