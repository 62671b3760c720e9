#pragma once
// What `treekit render` can draw: a tree (.tree, .tree.json), a mesh (.obj, .ply) or a
// forest (.forest.json), at rest or posed in a force field at a time t.

#include <filesystem>
#include <optional>

#include "treekit/mesh/mesh.h"
#include "treekit/render/render_scene.h"
#include "treekit/render/screen_detail.h"
#include "treekit/render/tree_scene.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/forest.h"
#include "treekit/tree/progress.h"

namespace treekit {

enum class RenderInputKind { Tree, Mesh, Forest };

struct RenderInput {
  RenderInputKind kind = RenderInputKind::Tree;
  std::filesystem::path path;
  LoadedForest trees;  // a tree input is a forest of one tree at the origin
  Mesh mesh;           // a mesh input
};

// Largest distance from the origin, in metres, of anything the renderer is given: far enough
// for any forest, and far inside the range where Embree's ray arithmetic stays finite.
inline constexpr float kMaxRenderCoordinate = 1.0e6f;

// By extension: ".forest.json" a forest, ".obj"/".ply" a mesh, anything else a tree file.
// Throws FileError naming the path when it does not exist or cannot be read, or when the
// scene reaches beyond kMaxRenderCoordinate.
RenderInput read_render_input(const std::filesystem::path& path, const Progress* progress = nullptr);

struct InputSceneOptions {
  TreeSceneOptions tree;
  // With an image height: every tree meshed on its own (posed, or a file's only instance)
  // gets the detail its size on screen needs (screen_detail.h); tree.tubes.tolerance is the
  // finest it gets. Shared rest geometry keeps full detail (it is stored once).
  ScreenDetailOptions screen;
  Material mesh_material{glm::vec3(0.40f, 0.37f, 0.33f)};  // mesh inputs: a clay grey
  const Progress* progress = nullptr;
};

// The scene of `input`: trees at rest, or posed by `forces` at `time` when given (mesh
// inputs do not move). Pure: the same input, field and time give the same scene. At rest,
// a tree file with several instances is meshed once, in its own frame, its leaves merged
// (InstancedMesh::triangles_per_part keeps their colour variation per leaf), and drawn as
// instances at every placement; posed instances, and a file's only instance, are meshed in
// place.
RenderScene input_scene(const RenderInput& input, const ForceField* forces, double time,
                        const InputSceneOptions& options = {});

// An upper bound, close to it, of triangle_count(input_scene(input, ...)) found without
// meshing: each tree of a forest estimated once (estimated_triangles in tree_scene.h, at
// rest) and counted for every instance of it; a mesh input as it is.
std::size_t estimated_triangles(const RenderInput& input, const InputSceneOptions& options = {});

// What the ray tracer would hold for input_scene (ray_tracer_bytes in render_scene.h),
// found without meshing from the estimated triangles; `posed` when a force field is given
// (posed instances are meshed one by one, rest instances of a tree file share one copy).
double estimated_ray_tracer_bytes(const RenderInput& input, bool posed, const InputSceneOptions& options = {});

// Bounds of what input_scene would draw, found without meshing: CVs inflated by their
// radius and by the longest leaf (for trees), placed instances (forests), vertices (meshes).
Box3 input_bounds(const RenderInput& input, const ForceField* forces, double time);

// The tree of a tree input, posed like input_scene poses it (for framing a junction of the
// tree the picture shows). Throws InvalidParameter for mesh and forest inputs.
Tree input_tree(const RenderInput& input, const ForceField* forces, double time);

}  // namespace treekit
