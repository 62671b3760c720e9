#pragma once
// Each subcommand lives in its own cmd_*.cpp and registers itself on the root app.

#include <functional>
#include <optional>
#include <string>
#include <utility>

#include <CLI/CLI.hpp>

#include "treekit/mesh/tubes.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit::cli {

// The exact self-intersection search of the mesh command (meshops, CGAL), over every piece
// or only those that may touch themselves: the failing piece and problem, or nothing.
// treekit-full gives it. `treekit` registers the command without one: it hands mesh command
// lines with --verify to treekit-full (app.h), and throws HandOver for a tree whose tubes
// need the search.
using TubeSearch = std::function<std::optional<std::pair<std::string, std::string>>(const Tree&, const TubeMesh&,
                                                                                    bool every_piece, const Progress*)>;
struct HandOver {};  // run the command line again in treekit-full
TubeSearch exact_tube_search();

void add_grow_command(CLI::App& app);
void add_info_command(CLI::App& app);
void add_convert_command(CLI::App& app);
void add_fillet_command(CLI::App& app);
void add_species_command(CLI::App& app);
void add_mesh_command(CLI::App& app, TubeSearch verify = {});
void add_check_command(CLI::App& app);
void add_pose_command(CLI::App& app);
void add_animate_command(CLI::App& app);
void add_render_command(CLI::App& app);
void add_bind_command(CLI::App& app);
void add_deform_command(CLI::App& app);
void add_forest_command(CLI::App& app);
void add_farm_command(CLI::App& app);
void add_lod_command(CLI::App& app);
void add_view_command(CLI::App& app);

}  // namespace treekit::cli
