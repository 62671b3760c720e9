#pragma once
// The root of the command line, shared by `treekit` and `treekit-full`.
//
// Start-up is paid per library: OpenVDB, Embree, CGAL's GMP, OpenMesh and their kin take
// tens of milliseconds to load and initialise. So `treekit` itself holds only the commands
// that need nothing but the tree and mesh libraries (grow, info, convert, species, pose,
// animate, forest, farm, view, and mesh without --verify), and hands every other command
// line, help and version included, to `treekit-full` beside it (execv: same process, same
// arguments, same exit status and signals).

#include <string_view>

#include <CLI/CLI.hpp>

#include "commands.h"

namespace treekit::cli {

// Description, version flag and examples of the root command.
void configure_root(CLI::App& app);

// The commands that need only the tree and mesh libraries (treekit-full adds the others, and
// gives mesh its --verify search).
void add_light_commands(CLI::App& app, TubeSearch mesh_verify = {});
// Whether `treekit` runs this command line itself.
bool runs_in_light_executable(int argc, char** argv);
// Whether a command `treekit` runs builds large arrays (trees, meshes, poses).
bool allocates_large_arrays(std::string_view command);

// Installs the signal handlers, refuses an unknown command, parses and runs; every error is
// printed as one line and turned into the exit status. kHandOver: the command threw
// HandOver (commands.h) before writing anything, and the command line is treekit-full's.
constexpr int kHandOver = -1;
int run(CLI::App& app, int argc, char** argv);

}  // namespace treekit::cli
