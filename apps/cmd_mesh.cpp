// treekit mesh: tube meshes of a tree's branches, with leaves, to OBJ, PLY or GLB.

#include <algorithm>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include "commands.h"
#include "obj_axes.h"
#include "option_checks.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tube_structure.h"
#include "treekit/mesh/tubes.h"
#include "treekit/mesh/wind_data.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/tree_io.h"

namespace treekit::cli {
namespace {

// OBJ numbers are rounded to a tenth of the tube tolerance: the rounding adds at most that
// to the tubes' own error, and keeps 4 decimals at the default 2 mm.
constexpr float kObjPrecisionOfTolerance = 0.1f;

struct MeshArgs {
  std::string input;
  std::string output;
  std::string leaves = "both";
  std::string leaf_shape;
  int max_level = -1;
  float tolerance = TubeOptions{}.tolerance;
  std::string junctions = "stitch";
  std::string tip = "rounded";
  bool verify = false;
  ObjUp up = ObjUp::Y;
  std::optional<float> obj_precision;  // default: a tenth of the tolerance
  bool obj_relative = true;
  int blade_rows = LeafPrototypeOptions{}.blade_segments;
  bool no_normals = false;
  bool no_uvs = false;
  bool wind_data = false;
  std::string wind_textures;  // prefix of the Pivot Painter textures
  std::string wind_space = "gltf";
  std::string forces;  // the breeze whose response the wind data follows
};

// The Pivot Painter textures `--wind-textures PREFIX` writes.
std::string pivot_texture_path(const std::string& prefix) { return prefix + "-pivot-parent.exr"; }
std::string axis_texture_path(const std::string& prefix) { return prefix + "-axis-extent.exr"; }

void run_mesh(const MeshArgs& args, const TubeSearch& verify) {
  const bool leaf_file = !args.leaf_shape.empty() && args.leaf_shape != "quad" && args.leaf_shape != "blade";
  refuse_output_over_input("mesh", {{"input", args.input}, {"--leaf-shape", leaf_file ? args.leaf_shape : ""}},
                           mesh_outputs("-o", args.output));
  refuse_foreign_materials("mesh", args.output);
  const MeshFormat format = mesh_format(args.output);
  const bool wind = args.wind_data || !args.wind_textures.empty();
  if (wind && format != MeshFormat::Glb)
    throw InvalidParameter(
        "mesh: " + args.output +
        ": shader-wind data (--wind-data, --wind-textures) is written to GLB only (vertex attributes "
        "OBJ and PLY cannot hold)");
  if (!args.wind_textures.empty())
    refuse_output_over_input("mesh", {{"input", args.input}, {"--forces", args.forces}},
                             {{"-o", args.output},
                              {"--wind-textures", pivot_texture_path(args.wind_textures)},
                              {"--wind-textures", axis_texture_path(args.wind_textures)}});
  WindDataOptions wind_options;
  if (!args.forces.empty()) wind_options.field = read_forces(args.forces);
  const Tree tree = read_tree(args.input);
  ProgressBar bar;

  TubeOptions tube;
  tube.tolerance = args.tolerance;
  tube.max_level = args.max_level;
  tube.junctions = args.junctions == "overlap" ? TubeOptions::Junctions::Overlap : TubeOptions::Junctions::Stitch;
  tube.tip_cap = args.tip == "flat" ? TipCap::Flat : TipCap::Rounded;
  tube.progress = bar.progress();
  // One frame convention for tubes and leaves, computed once for both.
  const std::vector<glm::vec3> initial_normals = branch_initial_normals(tree);
  tube.initial_normals = initial_normals;
  TubeMesh tubes = make_tubes(tree, tube);

  // Nothing is written unless every tube piece is proven a closed, outward-oriented
  // 2-manifold sphere (linear time) that keeps clear of itself: by its rings, or, where a
  // piece may touch itself (and everywhere with --verify), by the exact search.
  const TubeStructureResult structure = check_tube_structure(tubes, {.progress = bar.progress()});
  if (!structure.passed)
    throw InvalidTree(args.input + ": the tube of " + describe_piece(tree, tubes.pieces[structure.piece]) +
                      " is not a valid closed mesh (" + structure.problem + "); nothing written");
  const bool search = args.verify || std::any_of(tubes.pieces.begin(), tubes.pieces.end(),
                                                 [](const TubePiece& p) { return p.may_touch_itself; });
  if (search) {
    if (!verify) throw HandOver{};
    if (const auto failure = verify(tree, tubes, args.verify, bar.progress()))
      throw InvalidTree(args.input + ": the tube of " + failure->first + " is not a valid closed mesh (" +
                        failure->second + "); nothing written");
  }

  MeshScene scene;
  const std::size_t bark_triangles = tubes.mesh.triangles.size();
  scene.bark_faceted = faceted_triangles(tree, tubes);
  scene.bark = std::move(tubes.mesh);  // proven: no copy from here on
  scene.bark_uv_poles = std::move(tubes.poles);
  // Each tube vertex is carried by its own branch when the mesh is bound (PLY keeps this).
  if (wind) {
    scene.wind.elements = wind_elements(tree, wind_options);
    scene.wind.bark = tubes.vertex_branch;
  }
  if (format == MeshFormat::Ply) {
    scene.bark_holders.branch.reserve(tubes.vertex_branch.size());
    for (std::uint32_t b : tubes.vertex_branch)
      scene.bark_holders.branch.push_back(static_cast<std::int32_t>(tree.branches[b].id));
  }
  scene.bark_color = tree.style.bark_color;
  scene.leaf_color = tree.style.leaf_color;
  std::size_t leaf_count = 0;
  if (args.leaves != "none" && !tree.leaves.empty()) {
    Mesh prototype;
    const LeafPrototypeOptions leaf{.aspect = tree.style.leaf_aspect, .blade_segments = args.blade_rows};
    if (args.leaf_shape.empty()) {
      const LeafShape shape = tree.style.leaf_shape == LeafShape::Custom ? LeafShape::Blade : tree.style.leaf_shape;
      prototype = make_leaf_prototype(shape, leaf);
    } else if (args.leaf_shape == "quad") {
      prototype = make_quad_leaf(leaf);
    } else if (args.leaf_shape == "blade") {
      prototype = make_blade_leaf(leaf);
    } else {
      prototype = read_leaf_prototype(args.leaf_shape);
    }
    std::vector<LeafInstance> instances =
        leaf_instances(tree, {.max_level = args.max_level, .initial_normals = initial_normals});
    leaf_count = instances.size();
    const std::size_t prototype_vertices = prototype.positions.size();
    if (wind) scene.wind.instances = leaf_instance_elements(tree, instances);
    set_scene_leaves(scene, std::move(prototype), std::move(instances), leaf_layout_from_name(args.leaves), format);
    if (wind) {
      if (!scene.merged_leaves.empty())
        scene.wind.leaves = merged_leaf_elements(scene.wind.instances, prototype_vertices);
      if (scene.leaf_instances.empty()) scene.wind.instances.clear();
    }
  }
  throw_if_cancelled(bar.progress());
  MeshWriteOptions write;
  write.description = "tube mesh";
  write.obj_up = args.up;
  write.obj_precision = args.obj_precision.value_or(kObjPrecisionOfTolerance * args.tolerance);
  write.obj_relative_indices = args.obj_relative;
  write.normals = !args.no_normals;
  write.uvs = !args.no_uvs;
  OutputGroup files;  // an OBJ and its .mtl together
  write_scene(args.output, scene, write);
  if (!args.wind_textures.empty()) {
    const PivotPainterTextures textures = pivot_painter_textures(
        scene.wind.elements,
        {.space = args.wind_space == "unreal" ? WindTextureSpace::Unreal : WindTextureSpace::Gltf});
    write_exr(textures.pivot_parent, pivot_texture_path(args.wind_textures));
    write_exr(textures.axis_extent, axis_texture_path(args.wind_textures));
  }
  files.commit();
  bar.finish();
  const char* leaf_form = leaf_count == 0                ? ""
                          : scene.leaf_instances.empty() ? " (merged)"
                          : scene.merged_leaves.empty()  ? " (instanced)"
                                                         : " (merged in the default scene, instanced in a second)";
  std::printf("%s: %zu bark triangles in %zu closed pieces, %zu leaves%s%s\n", args.output.c_str(), bark_triangles,
              tubes.pieces.size(), leaf_count, leaf_form, wind ? ", shader-wind data" : "");
  if (!args.wind_textures.empty()) {
    const glm::ivec2 size = pivot_painter_size(scene.wind.elements.size());
    std::printf("%s, %s: Pivot Painter textures, %dx%d texels for %zu branches (%s space)\n",
                pivot_texture_path(args.wind_textures).c_str(), axis_texture_path(args.wind_textures).c_str(), size.x,
                size.y, scene.wind.elements.size(), args.wind_space.c_str());
  }
}

}  // namespace

void add_mesh_command(CLI::App& app, TubeSearch verify) {
  auto args = std::make_shared<MeshArgs>();
  CLI::App* cmd = app.add_subcommand("mesh", "Tube meshes of a tree's branches, with leaves, to OBJ, PLY or GLB");
  cmd->add_option("input", args->input, "Tree file (.tree or .tree.json)")->required();
  cmd->add_option("-o,--output", args->output, "Mesh file: .obj (materials in NAME.mtl beside it), .ply or .glb")
      ->required();
  cmd->add_option("--leaves", args->leaves,
                  "GLB leaves: both (merged geometry in the default scene, which every importer shows, and "
                  "EXT_mesh_gpu_instancing instances in a second scene), instanced (small; importers without the "
                  "extension show one leaf), merged, or none. OBJ merges them into its object \"leaves\", PLY into "
                  "faces marked leaf 1 after the bark's")
      ->check(CLI::IsMember({"both", "instanced", "merged", "none"}))
      ->default_str("both");
  cmd->add_option("--leaf-shape", args->leaf_shape,
                  "Leaf prototype: quad, blade, or an OBJ/PLY file (default: the tree's style)");
  cmd->add_option("--blade-rows", args->blade_rows,
                  "Rows of the blade leaf's outline between stalk and tip: 6 gives 17 vertices, 3 gives 8 (as "
                  "Arbaro's default disc leaf)")
      ->check(CLI::Range(2, 64))
      ->default_str(std::to_string(args->blade_rows));
  cmd->add_option("--max-level", args->max_level, "Leave out branches above this level (-1: all)")->default_str("-1");
  cmd->add_option("--tolerance", args->tolerance, "Largest distance from the mesh to the ideal tube, metres")
      ->check(finite_in(1e-4, 1e3))
      ->default_str(std::to_string(args->tolerance));
  cmd->add_option("--junctions", args->junctions,
                  "Stitch branches that continue one another, or overlap separate tubes")
      ->check(CLI::IsMember({"overlap", "stitch"}))
      ->default_str("stitch");
  cmd->add_option("--tip", args->tip, "Tip caps: rounded or flat")
      ->check(CLI::IsMember({"rounded", "flat"}))
      ->default_str("rounded");
  add_obj_up_write_option(*cmd, args->up);
  cmd->add_option("--obj-precision", args->obj_precision,
                  "OBJ only: largest distance, metres, from a written vertex to the mesh's own (0: exact numbers; "
                  "default: a tenth of --tolerance)")
      ->check(finite_in(0.0, 1.0));
  add_obj_indices_option(*cmd, args->obj_relative);
  cmd->add_flag("--no-normals", args->no_normals, "Write no normals (readers compute them from the faces)");
  cmd->add_flag("--no-uvs", args->no_uvs, "Write no texture coordinates");
  cmd->add_flag("--wind-data", args->wind_data,
                "GLB only: per vertex, the data shader wind reads (_PIVOT, _AXIS, _WIND and the Pivot Painter texel in "
                "TEXCOORD_1; see the README)");
  cmd->add_option("--wind-textures", args->wind_textures,
                  "GLB only: also write Pivot Painter 2 textures PREFIX-pivot-parent.exr and PREFIX-axis-extent.exr "
                  "(half float, one texel per branch); implies --wind-data");
  cmd->add_option("--wind-space", args->wind_space,
                  "Coordinates of the wind textures: gltf (the GLB's: Y up, metres) or unreal (Z up, left-handed, "
                  "centimetres)")
      ->check(CLI::IsMember({"gltf", "unreal"}))
      ->default_str("gltf");
  cmd->add_option("--forces", args->forces,
                  "The breeze (JSON) whose branch response and seed the wind data's flexibility, frequency and phase "
                  "follow (default: treekit's default field)");
  cmd->add_flag("--verify", args->verify,
                "Search every tube for self-intersections (exact, CGAL) before writing; without it only tubes that "
                "may touch themselves are searched, the others being proven clear by their rings");
  cmd->footer(
      "Examples:\n"
      "  treekit mesh tupelo.tree -o tupelo.glb\n"
      "  treekit mesh tupelo.tree -o tupelo.obj --leaves none --max-level 2 --tolerance 0.005\n"
      "  treekit mesh tupelo.tree -o tupelo.glb --wind-textures tupelo-wind --wind-space unreal");
  cmd->callback([args, verify = std::move(verify)] { run_mesh(*args, verify); });
}

}  // namespace treekit::cli
