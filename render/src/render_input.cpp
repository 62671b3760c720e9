#include "treekit/render/render_input.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <string>
#include <system_error>

#include <tbb/parallel_for.h>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

glm::mat4 placement_matrix(const Placement& p) {
  return glm::translate(glm::mat4(1.0f), p.translation) * glm::mat4_cast(p.rotation) *
         glm::scale(glm::mat4(1.0f), glm::vec3(p.scale));
}

// The scene options of one tree at `detail`: its tolerance, and quads for leaves too small
// on screen for their outline.
TreeSceneOptions detail_scene_options(const Tree& tree, const TreeDetail& detail, const TreeSceneOptions& base) {
  TreeSceneOptions o = base;
  o.tubes.tolerance = detail.tolerance;
  if (detail.quad_leaves) o.leaf_prototype = make_quad_leaf({.aspect = tree.style.leaf_aspect});
  return o;
}

// Leaves of few triangles cost less merged (128 bytes a triangle) than instanced (640 an
// instance).
bool merges_leaves(const TreeSceneOptions& o, const Tree& tree) {
  const std::size_t per_leaf =
      o.leaf_prototype.empty()
          ? make_leaf_prototype(tree.style.leaf_shape, {.aspect = tree.style.leaf_aspect}).triangles.size()
          : o.leaf_prototype.triangles.size();
  return double(per_leaf) * kRayTracerBytesPerTriangle < kRayTracerBytesPerInstance;
}

// Triangles and ray-tracer bytes of one tree meshed on its own at its screen detail.
struct InstanceCost {
  double triangles = 0.0;
  double bytes = 0.0;
};
InstanceCost detail_cost(const Tree& rest, const glm::mat4& placement, const InputSceneOptions& options) {
  const TreeDetail detail = tree_detail(rest, placement, options.tree.tubes.tolerance, options.screen);
  TreeSceneOptions o = detail_scene_options(rest, detail, options.tree);
  const bool leaves = o.leaves;
  o.leaves = false;
  InstanceCost cost;
  cost.triangles = double(estimated_triangles(detail_bark(rest, detail), o));
  cost.bytes = cost.triangles * kRayTracerBytesPerTriangle;
  if (leaves && !rest.leaves.empty()) {
    const double kept = std::ceil(double(rest.leaves.size()) / double(detail.leaf_stride)) + 16.0;
    const double per_leaf =
        double(o.leaf_prototype.empty()
                   ? make_leaf_prototype(rest.style.leaf_shape, {.aspect = rest.style.leaf_aspect}).triangles.size()
                   : o.leaf_prototype.triangles.size());
    cost.triangles += kept * per_leaf;
    cost.bytes += merges_leaves(o, rest) ? kept * per_leaf * kRayTracerBytesPerTriangle + kRayTracerBytesPerInstance
                                         : kept * kRayTracerBytesPerInstance + per_leaf * kRayTracerBytesPerTriangle;
  }
  return cost;
}

// What input_scene builds, estimated without meshing: each tree at full detail once (at
// rest, where its instances share it), or each instance meshed alone at its screen detail.
InstanceCost estimated_scene_cost(const RenderInput& input, bool posed, const InputSceneOptions& options) {
  InstanceCost total;
  if (input.kind == RenderInputKind::Mesh) {
    total.triangles = double(input.mesh.triangles.size());
    total.bytes = total.triangles * kRayTracerBytesPerTriangle;
    return total;
  }
  const LoadedForest& forest = input.trees;
  std::vector<std::size_t> instances(forest.trees.size(), 0);
  for (const std::uint32_t k : forest.instance_tree) ++instances[k];
  std::vector<double> full(forest.trees.size(), -1.0);
  const auto full_triangles = [&](std::uint32_t k) {
    if (full[k] < 0.0) full[k] = double(estimated_triangles(forest.trees[k], options.tree));
    return full[k];
  };
  // The trees at screen detail are costed on every core (each needs its own pruned copy),
  // and summed in instance order below.
  const std::size_t n = forest.instance_tree.size();
  std::vector<InstanceCost> at_detail(options.screen.image_height > 0 ? n : 0);
  tbb::parallel_for(std::size_t{0}, at_detail.size(), [&](std::size_t i) {
    const std::uint32_t k = forest.instance_tree[i];
    if (posed || instances[k] <= 1)
      at_detail[i] = detail_cost(forest.trees[k], placement_matrix(forest.forest.instances[i].placement), options);
  });
  std::vector<char> shared_counted(forest.trees.size(), 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t k = forest.instance_tree[i];
    const bool shared = !posed && instances[k] > 1;
    if (shared) {
      // One copy, and an instance each of its bark and leaves.
      if (!shared_counted[k]) total.bytes += full_triangles(k) * kRayTracerBytesPerTriangle;
      shared_counted[k] = 1;
      total.triangles += full_triangles(k);
      total.bytes += 2.0 * kRayTracerBytesPerInstance;
    } else if (options.screen.image_height > 0) {
      total.triangles += at_detail[i].triangles;
      total.bytes += at_detail[i].bytes;
    } else {
      total.triangles += full_triangles(k);
      total.bytes += full_triangles(k) * kRayTracerBytesPerTriangle;
    }
  }
  return total;
}

}  // namespace

RenderInput read_render_input(const std::filesystem::path& path, const Progress* progress) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw FileError(path.string() + ": no such file");
  if (std::filesystem::is_directory(path, ec))
    throw FileError(path.string() + ": is a folder, not a tree, mesh or forest file");
  RenderInput input;
  input.path = path;
  const std::string ext = lower_extension(path);
  if (is_forest_path(path)) {
    input.kind = RenderInputKind::Forest;
    input.trees = load_forest(path, progress);
  } else if (ext == ".obj" || ext == ".ply") {
    input.kind = RenderInputKind::Mesh;
    input.mesh = read_mesh(path);
    if (input.mesh.triangles.empty()) throw FileError(path.string() + ": the mesh has no triangles");
  } else {
    input.kind = RenderInputKind::Tree;
    input.trees = single_tree_forest(read_tree(path), path);
  }
  // The ray tracer loses its footing far from the origin (Embree asserts on rays whose
  // origin or reach overflow): every point of the scene, placement and leaves included,
  // must lie within kMaxRenderCoordinate.
  const Box3 box = input_bounds(input, nullptr, 0.0);
  if (!box.empty()) {
    float reach = 0.0f;
    for (int k = 0; k < 3; ++k) reach = std::max({reach, std::abs(box.min[k]), std::abs(box.max[k])});
    if (!(reach <= kMaxRenderCoordinate)) {
      char figure[64];
      std::snprintf(figure, sizeof figure, "%g m from the origin, beyond the renderer's %g m", double(reach),
                    double(kMaxRenderCoordinate));
      throw FileError(path.string() + ": extent: the scene reaches " + figure);
    }
  }
  return input;
}

RenderScene input_scene(const RenderInput& input, const ForceField* forces, double time,
                        const InputSceneOptions& options) {
  RenderScene scene;
  if (input.kind == RenderInputKind::Mesh) {
    // A mesh file is bark (a hero, tubes; its leaf cards too, read with it). Its vertex
    // UVs, without corner UVs, are a tube's: split at the seam when asked, as for trees.
    SceneMesh mesh{input.mesh, options.mesh_material};
    mesh.material.bark = true;
    if (options.tree.continuous_bark_uvs && mesh.mesh.corner_uvs.empty() && !mesh.mesh.uvs.empty())
      mesh.mesh = split_for_render(mesh.mesh).mesh;
    scene.meshes.push_back(std::move(mesh));
    return scene;
  }
  const LoadedForest& forest = input.trees;
  const std::size_t n = forest.forest.instances.size();
  std::vector<PosedFrame> frames;
  if (forces) {
    ForestPoseOptions pose_options;
    pose_options.progress = options.progress;
    pose_forest(forest, *forces, time, frames, pose_options);
  }
  // The tube mesher stops at Ctrl-C too (a 10,000-branch tree takes 0.3 s), silently: its
  // "tubes" stage would break up the "meshing" bar once per instance.
  Progress cancel_only;
  cancel_only.cancel = options.progress ? options.progress->cancel : nullptr;
  TreeSceneOptions tree_options = options.tree;
  tree_options.tubes.progress = &cancel_only;
  // At rest, the instances of one tree file are the same geometry: it is meshed once, in
  // the tree's frame, with its leaves merged, and drawn at every placement.
  std::vector<std::vector<glm::mat4>> placements(forest.trees.size());
  for (std::size_t i = 0; i < n; ++i)
    placements[forest.instance_tree[i]].push_back(placement_matrix(forest.forest.instances[i].placement));
  const auto shared = [&](std::size_t tree) { return !forces && placements[tree].size() > 1; };
  for (std::size_t k = 0; k < forest.trees.size(); ++k) {
    if (!shared(k)) continue;
    throw_if_cancelled(options.progress);
    const Tree& rest = forest.trees[k];
    const std::vector<LeafTransform> leaves =
        options.tree.leaves ? rest_leaf_transforms(rest) : std::vector<LeafTransform>{};
    RenderScene one;
    add_tree(one, rest, leaves, glm::mat4(1.0f), tree_options);
    for (SceneMesh& m : one.meshes) scene.instanced.push_back({std::move(m.mesh), placements[k], m.material, 0});
    for (const InstancedMesh& group : one.instanced) scene.instanced.push_back(merge_instances(group, placements[k]));
  }
  // One tree meshed on its own into `part`: posed or not, at its screen detail or in full.
  const auto mesh_instance = [&](std::size_t i, RenderScene& part) {
    const Tree& rest = forest.trees[forest.instance_tree[i]];
    const glm::mat4 placement = placement_matrix(forest.forest.instances[i].placement);
    Tree posed;
    if (forces) posed = posed_tree(rest, forest.rigs[forest.instance_tree[i]], frames[i]);
    const Tree& shape = forces ? posed : rest;
    std::vector<LeafTransform> leaves;
    if (options.tree.leaves)
      leaves = forces ? posed_leaf_transforms(rest, posed, orientations(frames[i])) : rest_leaf_transforms(rest);
    if (options.screen.image_height <= 0) {
      add_tree(part, shape, leaves, placement, tree_options);
      return;
    }
    const TreeDetail detail = tree_detail(rest, placement, tree_options.tubes.tolerance, options.screen);
    const TreeSceneOptions detail_options = detail_scene_options(rest, detail, tree_options);
    add_tree(part, detail_bark(shape, detail), detail_leaves(leaves, detail), placement, detail_options);
    // add_tree placed the leaves already: merged, they are drawn once where they are.
    if (merges_leaves(detail_options, rest))
      for (InstancedMesh& group : part.instanced) group = merge_instances(group, {glm::mat4(1.0f)});
  };
  // The trees are meshed a batch at a time on every core, each into its own part, and the
  // parts joined in instance order: the scene is the same for any number of threads.
  // Between batches the work reports its progress and stops on Ctrl-C.
  constexpr std::size_t kBatch = 64;
  std::vector<RenderScene> parts;
  for (std::size_t first = 0; first < n; first += kBatch) {
    throw_if_cancelled(options.progress);
    report_progress(options.progress, "meshing", double(first) / double(n));
    const std::size_t count = std::min(kBatch, n - first);
    parts.assign(count, RenderScene{});
    tbb::parallel_for(std::size_t{0}, count, [&](std::size_t k) {
      if (!shared(forest.instance_tree[first + k])) mesh_instance(first + k, parts[k]);
    });
    for (RenderScene& part : parts) {
      for (SceneMesh& m : part.meshes) scene.meshes.push_back(std::move(m));
      for (InstancedMesh& g : part.instanced) scene.instanced.push_back(std::move(g));
    }
  }
  report_progress(options.progress, "meshing", 1.0);
  return scene;
}

std::size_t estimated_triangles(const RenderInput& input, const InputSceneOptions& options) {
  return static_cast<std::size_t>(estimated_scene_cost(input, false, options).triangles);
}

double estimated_ray_tracer_bytes(const RenderInput& input, bool posed, const InputSceneOptions& options) {
  return estimated_scene_cost(input, posed, options).bytes;
}

Box3 input_bounds(const RenderInput& input, const ForceField* forces, double time) {
  Box3 box;
  if (input.kind == RenderInputKind::Mesh) {
    for (const glm::vec3& p : input.mesh.positions) box.extend(p);
    return box;
  }
  const LoadedForest& forest = input.trees;
  std::vector<PosedFrame> frames;
  if (forces) pose_forest(forest, *forces, time, frames);
  for (std::size_t i = 0; i < forest.forest.instances.size(); ++i) {
    const Tree& rest = forest.trees[forest.instance_tree[i]];
    float leaf_reach = 0.0f;
    for (const Leaf& leaf : rest.leaves) leaf_reach = std::max(leaf_reach, leaf.scale);
    Box3 local;
    const auto add_cvs = [&](std::span<const ControlVertex> cvs) {
      for (const ControlVertex& cv : cvs) {
        local.extend(cv.position - glm::vec3(cv.radius + leaf_reach));
        local.extend(cv.position + glm::vec3(cv.radius + leaf_reach));
      }
    };
    if (forces) {
      add_cvs(frames[i].cvs);
    } else {
      for (const Branch& b : rest.branches) add_cvs(b.cvs);
    }
    if (local.empty()) continue;
    const glm::mat4 m = placement_matrix(forest.forest.instances[i].placement);
    for (int k = 0; k < 8; ++k)
      box.extend(glm::vec3(m * glm::vec4((k & 1) ? local.max.x : local.min.x, (k & 2) ? local.max.y : local.min.y,
                                         (k & 4) ? local.max.z : local.min.z, 1.0f)));
  }
  return box;
}

Tree input_tree(const RenderInput& input, const ForceField* forces, double time) {
  if (input.kind != RenderInputKind::Tree)
    throw InvalidParameter(input.path.string() + ": only a tree file has branches to focus on");
  const LoadedForest& forest = input.trees;
  const Tree& rest = forest.trees[forest.instance_tree[0]];
  if (!forces) return rest;
  std::vector<PosedFrame> frames;
  pose_forest(forest, *forces, time, frames);
  return posed_tree(rest, forest.rigs[forest.instance_tree[0]], frames[0]);
}

}  // namespace treekit
