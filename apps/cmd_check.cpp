// treekit check: proves a mesh file is made of closed, outward-oriented 2-manifolds.

#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "terminal.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/meshops/mesh_check.h"

namespace treekit::cli {

void add_check_command(CLI::App& app) {
  struct Args {
    std::string input;
    bool json = false;
    bool no_intersections = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "check",
      "Check a mesh (OBJ or PLY): closed, 2-manifold, outward, no self-intersections, per component; "
      "leaf cards (OBJ object, group or material \"leaves\") are counted apart");
  cmd->add_option("mesh", args->input, "Mesh file (.obj or .ply)")->required();
  cmd->add_flag("--json", args->json, "Print the report as JSON (keys documented in treekit/mesh_check.h)");
  cmd->add_flag("--no-intersections", args->no_intersections, "Skip the self-intersection test");
  cmd->footer(
      "Exit status: 0 when the mesh has triangles and every component of its bark passes, 1 otherwise.\n"
      "Example:\n  treekit check tupelo.obj --json");
  cmd->callback([args] {
    const MeshParts parts = read_mesh_parts(args->input);
    ProgressBar bar;
    MeshCheckOptions options;
    options.check_self_intersections = !args->no_intersections;
    options.progress = bar.progress();
    const MeshCheckReport report = check_mesh_parts(parts, options);
    bar.finish();
    const std::string text = args->json ? to_json(report) : args->input + ": " + to_text(report);
    std::fputs(text.c_str(), stdout);
    if (!report.passed()) throw CLI::RuntimeError(1);
  });
}

}  // namespace treekit::cli
