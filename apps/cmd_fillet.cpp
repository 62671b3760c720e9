// treekit fillet: the hero mesh of a tree (voxelized branch union with junction fillets,
// cleaned and decimated), with the thin branches as tubes and the leaves.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "obj_axes.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/fillet/whole_tree_hero.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/skin/bark_uvs.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree_io.h"

namespace treekit::cli {

void add_fillet_command(CLI::App& app) {
  struct Args {
    std::string input, output, vdb, leaves = "both";
    BranchUnionOptions shape;  // voxel, voxels_per_trunk_radius, min_radius_voxels
    float fillet = 1.0f;
    std::size_t target_faces = 0;
    double max_error = 0.0;
    std::uint64_t max_voxels = 0;
    bool no_twigs = false;
    std::string hero_min_radius;
    float window_rings = WholeTreeHeroOptions{}.window_ring_spacing;
    float patch_tolerance = WholeTreeHeroOptions{}.patch_tolerance_voxels;
    std::size_t max_faces = 0;
    ObjUp up = ObjUp::Y;
    bool obj_relative = true;
    float texture_size = BarkUvOptions{}.texture_size;
    bool no_uvs = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "fillet",
      "Hero mesh: the branch union voxelized with large fillets at junctions, cleaned and decimated (one grid from "
      "the trunk, or with --hero-min-radius a grid per junction of the whole tree)");
  cmd->add_option("input", args->input, "Tree file (.tree or .tree.json)")->required();
  cmd->add_option("-o,--output", args->output, "Mesh file (.ply, .obj with NAME.mtl beside it, or .glb)")->required();
  auto* voxel = cmd->add_option("--voxel", args->shape.voxel, "Voxel size in metres")->check(CLI::PositiveNumber);
  auto* per_trunk = cmd->add_option("--voxels-per-trunk-radius", args->shape.voxels_per_trunk_radius,
                                    "Voxel size as a fraction of the trunk base radius")
                        ->check(CLI::PositiveNumber)
                        ->excludes(voxel)
                        ->capture_default_str();
  cmd->add_option("--fillet", args->fillet, "Collar size as a multiple of the child radius (default 1; 0: none)")
      ->check(CLI::NonNegativeNumber);
  auto* min_voxels = cmd->add_option("--min-radius-voxels", args->shape.min_radius_voxels,
                                     "Branch parts thinner than this many voxels stay tubes")
                         ->check(CLI::Range(1.0f, 1000.0f))
                         ->capture_default_str();
  auto* faces = cmd->add_option("--target-faces", args->target_faces, "Decimate the hero surface to this many faces");
  cmd->add_option("--max-error", args->max_error, "Decimate as far as this surface error allows (metres)")
      ->check(CLI::PositiveNumber)
      ->excludes(faces);
  cmd->add_option("--hero-min-radius", args->hero_min_radius,
                  "Whole-tree hero: fillet every junction of the branches with at least this base "
                  "radius, in metres or as a percentage of the trunk's base radius (6%), refused "
                  "over --max-faces; or auto: from 1.5%, raised until the hero fits --max-faces "
                  "(the summary says to what)");
  cmd->add_option("--window-rings", args->window_rings,
                  "Whole-tree hero: rings of the tubes at most this many child radii apart round each junction, "
                  "so a window of a parent is about as tall as its child needs and the windows of limbs one above "
                  "the other stay apart (0: the tolerance alone places the rings)")
      ->check(CLI::NonNegativeNumber)
      ->needs("--hero-min-radius")
      ->capture_default_str();
  cmd->add_option("--patch-tolerance", args->patch_tolerance,
                  "Whole-tree hero: decimate each junction patch inside its cuts as far as this many of its voxels "
                  "from the surface and a normal cone of 6 degrees allow (0: the patches as extracted and fitted)")
      ->check(CLI::Range(0.0f, 0.5f))
      ->needs("--hero-min-radius")
      ->capture_default_str();
  cmd->add_option("--max-faces", args->max_faces,
                  "Faces the hero surface may have before decimation, estimated up front (default 6M for the "
                  "whole-tree hero, 8M for the one grid): a voxel from the trunk or --hero-min-radius auto is "
                  "coarsened to fit, a --voxel or a --hero-min-radius limit over it is refused");
  auto* vdb = cmd->add_option("--vdb", args->vdb, "Also write the narrow-band level set (.vdb)");
  cmd->add_option("--leaves", args->leaves,
                  "GLB leaves: both (merged in the default scene, which every importer shows, instanced in a "
                  "second), instanced, merged, or none (OBJ merges them into its object \"leaves\", PLY into faces "
                  "marked leaf 1 after the bark's)")
      ->check(CLI::IsMember({"both", "instanced", "merged", "none"}))
      ->default_str("both");
  add_obj_up_write_option(*cmd, args->up);
  add_obj_indices_option(*cmd, args->obj_relative);
  cmd->add_flag("--no-twigs", args->no_twigs, "Leave out the branches too thin for the voxels");
  auto* texture_size = cmd->add_option("--bark-texture-size", args->texture_size,
                                       "Metres of bark one repeat of the bark texture covers, around and along (the "
                                       "UVs of every branch's chart, bark_uvs.h)")
                           ->check(CLI::PositiveNumber)
                           ->capture_default_str();
  cmd->add_flag("--no-uvs", args->no_uvs, "Write the bark without texture coordinates")->excludes(texture_size);
  auto* max_voxels =
      cmd->add_option("--max-voxels", args->max_voxels,
                      "Refuse voxel sizes needing more narrow-band voxels than this (default: from the memory budget, "
                      "see TREEKIT_MEMORY_BUDGET)");
  // The whole-tree hero has a grid per junction: the uniform grid's options do not apply.
  cmd->get_option("--hero-min-radius")
      ->excludes(voxel)
      ->excludes(per_trunk)
      ->excludes(min_voxels)
      ->excludes(vdb)
      ->excludes(max_voxels);
  cmd->footer(
      "Examples:\n"
      "  treekit fillet tupelo.tree -o tupelo_hero.glb\n"
      "  treekit fillet tupelo.tree -o hero.ply --target-faces 200000 --no-twigs --leaves none\n"
      "  treekit fillet tupelo.tree -o hero.obj --voxel 0.01 --fillet 1.5 --vdb hero.vdb\n"
      "  treekit fillet tupelo.tree -o whole.ply --hero-min-radius 6% --leaves none   # every junction from 6%");
  cmd->callback([args] {
    std::vector<NamedPath> outputs = mesh_outputs("-o", args->output);
    outputs.push_back({"--vdb", args->vdb});
    refuse_output_over_input("fillet", {{"input", args->input}}, outputs);
    refuse_foreign_materials("fillet", args->output);
    // An output extension treekit cannot write is refused (FileError) before any work.
    (void)mesh_format(args->output);
    const Tree tree = read_tree(args->input);
    ProgressBar bar;
    HeroMeshOptions options;
    options.shape = args->shape;
    options.fillet.fillet = args->fillet;
    options.target_faces = args->target_faces;
    options.max_error = args->max_error;
    options.max_voxels = args->max_voxels;
    options.max_faces = args->max_faces;
    options.twigs = !args->no_twigs;
    options.keep_field = !args->vdb.empty();
    options.progress = bar.progress();
    HeroMesh hero;
    if (!args->hero_min_radius.empty()) {
      WholeTreeHeroOptions whole;
      // The default limit gives way to the budget; one the user chose is refused over it.
      whole.coarsen_to_budget = args->hero_min_radius == "auto";
      if (!whole.coarsen_to_budget) {
        const std::string& text = args->hero_min_radius;
        const bool percent = text.back() == '%';
        std::size_t used = 0;
        float value = 0.0f;
        try {
          value = std::stof(text.substr(0, text.size() - (percent ? 1 : 0)), &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != text.size() - (percent ? 1 : 0) || !(value > 0.0f) || !std::isfinite(value) ||
            (percent && value > 100.0f))
          throw InvalidParameter("fillet: --hero-min-radius " + printable(text) +
                                 ": expected a positive number of metres, a percentage up to 100% of the trunk's "
                                 "base radius, or auto");
        if (percent)
          whole.min_radius_fraction = value / 100.0f;
        else
          whole.min_radius = value;
      }
      whole.fillet.fillet = args->fillet;
      whole.window_ring_spacing = args->window_rings;
      whole.patch_tolerance_voxels = args->patch_tolerance;
      whole.max_faces = args->max_faces;
      whole.target_faces = args->target_faces;
      whole.max_error = args->max_error;
      whole.twigs = !args->no_twigs;
      whole.progress = bar.progress();
      hero = make_whole_tree_hero(tree, whole);
    } else {
      hero = make_hero_mesh(tree, options);
    }

    MeshScene scene;
    scene.bark_holders = hero_vertex_holders(tree, hero);
    scene.bark = std::move(hero.hero);
    if (!hero.twigs.empty()) {
      // The twig tubes' own UVs are in their own units; the bark charts below map them with
      // the hero surface, at one scale.
      hero.twigs.uvs.clear();
      append(scene.bark, hero.twigs);
    }
    std::string uv_summary;
    if (!args->no_uvs) {
      BarkUvOptions uv_options;
      uv_options.texture_size = args->texture_size;
      uv_options.bind.may_hold = holders_may_hold(tree, scene.bark_holders, scene.bark.positions.size());
      uv_options.bind.progress = bar.progress();
      const auto start = std::chrono::steady_clock::now();
      BarkUvResult uvs = bark_uvs(scene.bark, tree, uv_options);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      scene.bark.corner_uvs = std::move(uvs.corner_uvs);
      char line[160];
      std::snprintf(line, sizeof line,
                    " · bark UVs: %zu charts, density %.2f of the texture's, %.1f%% of the area within 2x, %.2f s",
                    uvs.report.charts, double(uvs.report.density_median), 100.0 * double(uvs.report.area_within_2x),
                    seconds);
      uv_summary = line;
    }
    scene.bark_color = tree.style.bark_color;
    scene.leaf_color = tree.style.leaf_color;
    std::size_t leaf_count = 0;
    if (args->leaves != "none" && !tree.leaves.empty()) {
      LeafPrototypeOptions prototype;
      prototype.aspect = tree.style.leaf_aspect;
      const LeafShape shape = tree.style.leaf_shape == LeafShape::Custom ? LeafShape::Blade : tree.style.leaf_shape;
      std::vector<LeafInstance> instances = leaf_instances(tree);
      leaf_count = instances.size();
      set_scene_leaves(scene, make_leaf_prototype(shape, prototype), std::move(instances),
                       leaf_layout_from_name(args->leaves), mesh_format(args->output));
    }
    throw_if_cancelled(bar.progress());
    MeshWriteOptions write;
    write.description = hero.twigs.empty() ? "hero mesh" : "hero mesh with twig tubes";
    write.obj_up = args->up;
    write.obj_relative_indices = args->obj_relative;
    // Every file (mesh, .mtl, .vdb) is staged first and all are renamed together: a failure
    // of one leaves the earlier files of every name as they were.
    OutputGroup files;
    write_scene(args->output, scene, write);
    if (!args->vdb.empty()) write_level_set(hero.field, args->vdb);
    files.commit();
    bar.finish();
    const std::size_t leaves_written = leaf_count;
    std::string leaves = " · " + std::to_string(leaves_written) + " leaves";
    if (leaves_written)
      leaves += scene.leaf_instances.empty()  ? " (merged)"
                : scene.merged_leaves.empty() ? " (instanced)"
                                              : " (merged in the default scene, instanced in a second)";
    std::printf("%s: %s%s%s\n", args->output.c_str(), summary_line(hero.summary).c_str(), leaves.c_str(),
                uv_summary.c_str());
  });
}

}  // namespace treekit::cli
