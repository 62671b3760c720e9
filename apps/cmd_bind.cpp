// treekit bind: tie a mesh (hero, tubes, a sculpted trunk) to the branch curves of its rest
// tree, for deformation by `treekit deform`.

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "obj_axes.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/skin/skin_io.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/tree_io.h"

namespace treekit::cli {

void add_bind_command(CLI::App& app) {
  struct Args {
    std::string mesh, tree, output;
    BindOptions bind;
    bool hero = false;
    BranchUnionOptions shape;  // the fillet's voxel options, with its defaults
    ObjUp up = ObjUp::Auto;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("bind", "Bind a mesh to the branch curves of its rest tree (.skin)");
  cmd->add_option("mesh", args->mesh, "Mesh to bind (.obj, .ply); an OBJ's leaves (object \"leaves\") are left out")
      ->required();
  cmd->add_option("tree", args->tree, "Rest tree the mesh was made for (.tree, .tree.json)")->required();
  cmd->add_option("-o,--output", args->output, "Skin file to write (.skin)")->required();
  add_obj_up_read_option(*cmd, args->up);
  cmd->add_option("--reach", args->bind.reach, "A branch holds vertices within this many of its radii")
      ->capture_default_str();
  cmd->add_option("--blend", args->bind.blend, "Width of the parent-child blend at junctions, in child radii")
      ->capture_default_str();
  cmd->add_option("--max-influences", args->bind.max_influences, "Branches per vertex, 1 to 4")->capture_default_str();
  cmd->add_flag("--hero", args->hero,
                "For a fillet mesh that does not say who carries its vertices (OBJ; treekit's PLY does, and "
                "needs no flag): only the branches it voxelized carry its hero surface (the largest component; "
                "twigs bind as usual). Give the same voxel options as to fillet");
  auto* voxel = cmd->add_option("--voxel", args->shape.voxel, "With --hero: the fillet's voxel size in metres")
                    ->check(CLI::PositiveNumber);
  cmd->add_option("--voxels-per-trunk-radius", args->shape.voxels_per_trunk_radius,
                  "With --hero: the fillet's voxels per trunk base radius")
      ->check(CLI::PositiveNumber)
      ->excludes(voxel)
      ->capture_default_str();
  cmd->add_option("--min-radius-voxels", args->shape.min_radius_voxels,
                  "With --hero: the fillet's thinnest voxelized radius in voxels")
      ->check(CLI::Range(1.0f, 1000.0f))
      ->capture_default_str();
  cmd->footer(
      "Examples:\n"
      "  treekit bind tupelo_hero.ply tupelo.tree -o tupelo.skin\n"
      "  treekit bind tupelo_hero.obj tupelo.tree -o tupelo.skin --hero\n"
      "  treekit deform tupelo.skin tupelo.tree --forces breeze.json --frames 0-47 -o tupelo.glb");
  cmd->callback([args] {
    refuse_output_over_input("bind", {{"mesh", args->mesh}, {"tree", args->tree}}, {{"-o", args->output}});
    const Tree tree = read_tree(args->tree);
    // Leaf cards are not bark: `deform` places the tree's leaves on the bound branches.
    MeshParts parts = read_mesh_parts(args->mesh, {.obj_up = args->up});
    const std::size_t leaf_triangles = parts.leaves.triangles.size();
    Mesh mesh = std::move(parts.bark);
    if (mesh.positions.empty() || mesh.triangles.empty())
      throw FileError(args->mesh + (leaf_triangles ? ": holds only leaves (object \"leaves\"), no bark to bind"
                                                   : ": holds no triangles, nothing to bind"));
    if (mesh.normals.empty()) mesh.normals = vertex_normals(mesh);
    if (!parts.bark_holders.empty()) {
      // The file says who carries each vertex (treekit's own PLY): nothing to guess.
      try {
        args->bind.may_hold = holders_may_hold(tree, parts.bark_holders, mesh.positions.size());
      } catch (const InvalidParameter& e) {
        throw FileError(args->mesh + ": " + e.what() + " (" + args->tree + ")");
      }
    } else if (args->hero) {
      args->bind.may_hold = hero_surface_may_hold(tree, mesh, args->shape);
    }
    ProgressBar bar;
    args->bind.progress = bar.progress();
    const BindResult result = bind_skin(std::move(mesh), tree, args->bind);
    bar.finish();
    throw_if_cancelled(bar.progress());
    write_skin(result.skin, args->output);
    const BindReport& r = result.report;
    std::vector<char> holding(result.skin.branch_count, 0);
    for (const SkinInfluence& in : result.skin.influences) holding[in.branch] = 1;
    std::printf("%s: %zu vertices bound to %zu of %u branches; %zu blend two or more branches", args->output.c_str(),
                r.vertices, static_cast<std::size_t>(std::count(holding.begin(), holding.end(), 1)),
                result.skin.branch_count, r.blended_vertices);
    if (r.far_vertices > 0)
      std::printf("; %zu lie beyond every branch's reach and follow the nearest tube", r.far_vertices);
    if (leaf_triangles > 0)
      std::printf("; %zu leaf triangles left out (deform places the tree's leaves)", leaf_triangles);
    std::printf("\n");
  });
}

}  // namespace treekit::cli
