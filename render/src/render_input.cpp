#include "treekit/render/render_input.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <string>
#include <system_error>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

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
    scene.meshes.push_back({input.mesh, options.mesh_material});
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
    for (InstancedMesh& group : one.instanced) {
      InstancedMesh merged{
          {}, placements[k], group.material, static_cast<std::uint32_t>(group.prototype.triangles.size())};
      for (const glm::mat4& t : group.transforms) {
        const auto first = static_cast<std::uint32_t>(merged.prototype.positions.size());
        const glm::mat3 normal_matrix = glm::transpose(glm::inverse(glm::mat3(t)));
        for (const glm::vec3& p : group.prototype.positions)
          merged.prototype.positions.emplace_back(t * glm::vec4(p, 1));
        for (const glm::vec3& nrm : group.prototype.normals)
          merged.prototype.normals.push_back(glm::normalize(normal_matrix * nrm));
        for (const glm::uvec3& tri : group.prototype.triangles) merged.prototype.triangles.push_back(tri + first);
      }
      scene.instanced.push_back(std::move(merged));
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    throw_if_cancelled(options.progress);
    report_progress(options.progress, "meshing", double(i) / double(n));
    if (shared(forest.instance_tree[i])) continue;
    const Tree& rest = forest.trees[forest.instance_tree[i]];
    const glm::mat4 placement = placement_matrix(forest.forest.instances[i].placement);
    if (forces) {
      const Tree posed = posed_tree(rest, forest.rigs[forest.instance_tree[i]], frames[i]);
      const std::vector<LeafTransform> leaves = options.tree.leaves
                                                    ? posed_leaf_transforms(rest, posed, orientations(frames[i]))
                                                    : std::vector<LeafTransform>{};
      add_tree(scene, posed, leaves, placement, tree_options);
    } else {
      const std::vector<LeafTransform> leaves =
          options.tree.leaves ? rest_leaf_transforms(rest) : std::vector<LeafTransform>{};
      add_tree(scene, rest, leaves, placement, tree_options);
    }
  }
  report_progress(options.progress, "meshing", 1.0);
  return scene;
}

std::size_t estimated_triangles(const RenderInput& input, const InputSceneOptions& options) {
  if (input.kind == RenderInputKind::Mesh) return input.mesh.triangles.size();
  const LoadedForest& forest = input.trees;
  std::vector<std::size_t> per_tree(forest.trees.size(), 0);
  std::vector<char> estimated(forest.trees.size(), 0);
  std::size_t triangles = 0;
  for (const std::uint32_t k : forest.instance_tree) {
    if (!estimated[k]) {
      per_tree[k] = estimated_triangles(forest.trees[k], options.tree);
      estimated[k] = 1;
    }
    triangles += per_tree[k];
  }
  return triangles;
}

double estimated_ray_tracer_bytes(const RenderInput& input, bool posed, const InputSceneOptions& options) {
  if (input.kind == RenderInputKind::Mesh) return double(input.mesh.triangles.size()) * kRayTracerBytesPerTriangle;
  const LoadedForest& forest = input.trees;
  std::vector<std::size_t> instances(forest.trees.size(), 0);
  for (const std::uint32_t k : forest.instance_tree) ++instances[k];
  double bytes = 0.0;
  for (std::size_t k = 0; k < forest.trees.size(); ++k) {
    if (instances[k] == 0) continue;
    const double triangles = double(estimated_triangles(forest.trees[k], options.tree));
    // Shared at rest (input_scene): one copy and an instance each of its bark and leaves.
    bytes += !posed && instances[k] > 1
                 ? triangles * kRayTracerBytesPerTriangle + 2.0 * double(instances[k]) * kRayTracerBytesPerInstance
                 : double(instances[k]) * triangles * kRayTracerBytesPerTriangle;
  }
  return bytes;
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
