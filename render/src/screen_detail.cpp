#include "treekit/render/screen_detail.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

namespace treekit {
namespace {

// Bounds of the CVs inflated by their radius and the longest leaf, in the tree's frame.
void tree_bounds(const Tree& tree, glm::vec3& lo, glm::vec3& hi) {
  float leaf_reach = 0.0f;
  for (const Leaf& leaf : tree.leaves) leaf_reach = std::max(leaf_reach, leaf.scale);
  lo = glm::vec3(std::numeric_limits<float>::max());
  hi = glm::vec3(std::numeric_limits<float>::lowest());
  for (const Branch& b : tree.branches)
    for (const ControlVertex& cv : b.cvs) {
      lo = glm::min(lo, cv.position - glm::vec3(cv.radius + leaf_reach));
      hi = glm::max(hi, cv.position + glm::vec3(cv.radius + leaf_reach));
    }
}

std::uint32_t mix32(std::uint32_t x) {
  x ^= x >> 16;
  x *= 0x7FEB352Du;
  x ^= x >> 15;
  x *= 0x846CA68Bu;
  return x ^ (x >> 16);
}

}  // namespace

float pixel_size_at(const Camera& camera, int image_height, float distance) {
  const float h = float(std::max(1, image_height));
  if (camera.projection == Projection::Orthographic) return camera.ortho_height / h;
  return 2.0f * distance * std::tan(glm::radians(0.5f * camera.vertical_fov_degrees)) / h;
}

TreeDetail tree_detail(const Tree& tree, const glm::mat4& placement, float base_tolerance,
                       const ScreenDetailOptions& options) {
  TreeDetail detail;
  detail.tolerance = base_tolerance;
  if (options.image_height <= 0 || tree.branches.empty()) return detail;
  glm::vec3 lo, hi;
  tree_bounds(tree, lo, hi);
  // The nearest point of the placed bounding sphere, but never nearer than the camera's
  // near plane or a millimetre (the view may start inside a tree).
  const glm::vec3 centre(placement * glm::vec4(0.5f * (lo + hi), 1.0f));
  const float radius = glm::length(glm::vec3(placement * glm::vec4(0.5f * (hi - lo), 0.0f)));
  const float distance =
      std::max({glm::distance(options.camera.position, centre) - radius, options.camera.near_clip, 1e-3f});
  // A pixel in the tree's own units (the placement may scale it).
  const float scale = std::max(glm::length(glm::vec3(placement[0])), 1e-12f);
  const float pixel = pixel_size_at(options.camera, options.image_height, distance) / scale;
  detail.pixel = pixel;
  detail.tolerance = std::max(base_tolerance, options.tolerance_pixels * pixel);
  detail.min_branch_radius = 0.5f * options.min_branch_pixels * pixel;
  float leaf_length = 0.0f;  // the median would do as well; the mean of a species' leaves is close
  for (const Leaf& leaf : tree.leaves) leaf_length += leaf.scale;
  if (!tree.leaves.empty()) leaf_length /= float(tree.leaves.size());
  const float wanted = options.min_leaf_pixels * pixel;
  if (leaf_length > 0.0f && leaf_length < wanted) {
    const float ratio = wanted / leaf_length;
    detail.leaf_stride =
        std::clamp<std::uint32_t>(static_cast<std::uint32_t>(ratio * ratio), 1u, std::max(1u, options.max_leaf_merge));
    detail.leaf_scale = std::sqrt(float(detail.leaf_stride));
  }
  detail.quad_leaves = leaf_length * detail.leaf_scale < options.quad_leaf_pixels * pixel;
  return detail;
}

Tree detail_bark(const Tree& tree, const TreeDetail& detail) {
  Tree out;
  out.style = tree.style;
  std::unordered_map<std::uint32_t, std::size_t> index_of;
  index_of.reserve(tree.branches.size());
  for (std::size_t i = 0; i < tree.branches.size(); ++i) index_of.emplace(tree.branches[i].id, i);
  // 0 undecided, 1 kept, 2 left out; a branch goes with its parent.
  std::vector<std::uint8_t> state(tree.branches.size(), 0);
  const auto decide = [&](const auto& self, std::size_t i) -> std::uint8_t {
    if (state[i]) return state[i];
    const Branch& b = tree.branches[i];
    state[i] = 2;  // also ends a cycle, which validate() refuses anyway
    const bool thick = b.parent < 0 || (!b.cvs.empty() && b.cvs.front().radius >= detail.min_branch_radius);
    if (!thick || b.cvs.empty()) return state[i];
    if (b.parent >= 0) {
      const auto it = index_of.find(static_cast<std::uint32_t>(b.parent));
      if (it == index_of.end() || self(self, it->second) != 1) return state[i];
    }
    return state[i] = 1;
  };
  for (std::size_t i = 0; i < tree.branches.size(); ++i)
    if (decide(decide, i) == 1) out.branches.push_back(tree.branches[i]);
  return out;
}

std::vector<LeafTransform> detail_leaves(std::span<const LeafTransform> leaves, const TreeDetail& detail) {
  std::vector<LeafTransform> out;
  if (detail.leaf_stride <= 1) {
    out.assign(leaves.begin(), leaves.end());
    return out;
  }
  out.reserve(leaves.size() / detail.leaf_stride + 1);
  // Hashed, not every k-th: leaves are stored branch by branch, and a stride would keep one
  // side of every twig.
  for (std::size_t i = 0; i < leaves.size(); ++i) {
    if (mix32(static_cast<std::uint32_t>(i)) % detail.leaf_stride != 0) continue;
    LeafTransform leaf = leaves[i];
    leaf.scale *= detail.leaf_scale;
    out.push_back(leaf);
  }
  return out;
}

InstancedMesh merge_instances(const InstancedMesh& group, std::vector<glm::mat4> placements) {
  InstancedMesh merged{
      {}, std::move(placements), group.material, static_cast<std::uint32_t>(group.prototype.triangles.size())};
  const std::size_t n = group.transforms.size();
  merged.prototype.positions.reserve(n * group.prototype.positions.size());
  merged.prototype.normals.reserve(n * group.prototype.normals.size());
  merged.prototype.triangles.reserve(n * group.prototype.triangles.size());
  for (const glm::mat4& t : group.transforms) {
    const auto first = static_cast<std::uint32_t>(merged.prototype.positions.size());
    const glm::mat3 normal_matrix = glm::transpose(glm::inverse(glm::mat3(t)));
    for (const glm::vec3& p : group.prototype.positions) merged.prototype.positions.emplace_back(t * glm::vec4(p, 1));
    for (const glm::vec3& nrm : group.prototype.normals)
      merged.prototype.normals.push_back(glm::normalize(normal_matrix * nrm));
    for (const glm::uvec3& tri : group.prototype.triangles) merged.prototype.triangles.push_back(tri + first);
  }
  return merged;
}

}  // namespace treekit
