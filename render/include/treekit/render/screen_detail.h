#pragma once
// Trees meshed at the detail their size on screen needs, for forests too large to draw in
// full: a tree that covers a hundred pixels needs neither its twigs nor forty thousand leaf
// blades smaller than a pixel.
//
// The detail of a tree follows the world size of a pixel at its nearest point (its bounds
// about its placement, seen from the camera):
//  - bark: tube tolerance `tolerance_pixels` of a pixel, and branches thinner than
//    `min_branch_pixels` (base diameter) left out with everything they carry; the trunk
//    always stays;
//  - leaves: where a leaf is shorter than `min_leaf_pixels`, one leaf in k is kept and grown
//    by √k to that length, so the canopy covers the same area with k times fewer leaves (k
//    up to `max_leaf_merge`): forty thousand leaves of a pixel each would be drawn over one
//    another many times in a crown of a few thousand pixels. Leaves under
//    `quad_leaf_pixels` are quads instead of blades. Leaves stay where the full tree has
//    them, on branches left out too.
// Leaves are merged into one mesh per tree (the ray tracer holds 128 bytes a triangle,
// 640 an instance).

#include <cstdint>
#include <span>
#include <vector>

#include <glm/mat4x4.hpp>

#include "treekit/render/camera.h"
#include "treekit/render/render_scene.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct ScreenDetailOptions {
  Camera camera;
  int image_height = 0;  // pixels; 0: full detail everywhere
  float tolerance_pixels = 1.0f / 3.0f;
  float min_branch_pixels = 0.5f;
  float min_leaf_pixels = 2.5f;
  float quad_leaf_pixels = 4.0f;
  std::uint32_t max_leaf_merge = 64;
};

// What one tree gets.
struct TreeDetail {
  float pixel = 0.0f;              // world size of a pixel at the tree's nearest point, metres
  float tolerance = 0.0f;          // tube tolerance, metres
  float min_branch_radius = 0.0f;  // branches with a thinner base are left out
  std::uint32_t leaf_stride = 1;   // one leaf kept in this many
  float leaf_scale = 1.0f;         // and grown by this
  bool quad_leaves = false;
};

// The world size of a pixel at `distance` along the view (perspective), or everywhere
// (orthographic).
float pixel_size_at(const Camera& camera, int image_height, float distance);

// The detail of `tree` placed by `placement`; never coarser bark than `base_tolerance` allows
// to be finer: tolerance = max(base_tolerance, tolerance_pixels × pixel). Off
// (image_height 0): full detail at base_tolerance.
TreeDetail tree_detail(const Tree& tree, const glm::mat4& placement, float base_tolerance,
                       const ScreenDetailOptions& options);

// The branches of `tree` a detail keeps (ids kept; leaves dropped: see detail_leaves).
Tree detail_bark(const Tree& tree, const TreeDetail& detail);

// The leaves a detail keeps, grown by its scale; `leaves` one per Tree::leaves entry.
std::vector<LeafTransform> detail_leaves(std::span<const LeafTransform> leaves, const TreeDetail& detail);

// The instances of `group` merged into one prototype, each instance one part
// (InstancedMesh::triangles_per_part, so the material still varies per leaf), drawn at
// `placements`.
InstancedMesh merge_instances(const InstancedMesh& group, std::vector<glm::mat4> placements);

}  // namespace treekit
