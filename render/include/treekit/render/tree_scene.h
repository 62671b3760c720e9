#pragma once
// Trees as render scenes: bark meshed with the tube mesher, leaves as instances of one
// prototype (leaves.h), coloured by the tree's style (sRGB there, linear here).

#include <span>

#include <glm/mat4x4.hpp>

#include "treekit/mesh/leaves.h"
#include "treekit/mesh/tubes.h"
#include "treekit/render/camera.h"
#include "treekit/render/render_scene.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct TreeSceneOptions {
  TubeOptions tubes;  // tolerance: pick it from the pixel size (preview_tube_tolerance)
  bool leaves = true;
  Mesh leaf_prototype;  // empty: the style's leaf shape (make_leaf_prototype)
  float leaf_translucency = 0.4f;
  float leaf_variation = 0.15f;
  // Bark vertices split where the tubes' UV seam (u = 0) and poles need their own UVs
  // (split_for_render), so the UVs interpolate as the mesh files write them: for
  // RenderOptions::bark_checker. Off, a triangle across the seam spans the whole texture.
  bool continuous_bark_uvs = false;
};

// A tube tolerance for pictures: a third of the world size of a pixel at the target of
// `camera` for an image `image_height` pixels high, so facets never show, clamped to
// [0.2 mm, 5 cm].
float preview_tube_tolerance(const Camera& camera, int image_height);

// The sRGB colour in [0, 1] as linear albedo.
glm::vec3 srgb_to_linear(glm::vec3 srgb);

// Appends `tree` (bark, and leaves at `leaves`, one per Tree::leaves entry) placed by
// `placement` (tree frame to world). Leaf transforms come from leaf_instances() at rest or
// posed_leaf_transforms() for a posed tree; pass an empty span to leave leaves out.
void add_tree(RenderScene& scene, const Tree& tree, std::span<const LeafTransform> leaves, const glm::mat4& placement,
              const TreeSceneOptions& options = {});

// An upper bound, close to what add_tree adds, of the triangles of `tree` in a scene (bark
// tubes at options.tubes.tolerance, and each leaf with all of its prototype's triangles),
// found without meshing: for refusing a scene before it is built. Each CV segment gets the
// rings the tube mesher's own deviation test asks for, at the sides of its widest ring. For
// the rest pose; a pose that bends branches further can add rings.
std::size_t estimated_triangles(const Tree& tree, const TreeSceneOptions& options = {});

// The rest-pose tree at the origin.
RenderScene tree_scene(const Tree& tree, const TreeSceneOptions& options = {});

// Leaf transforms of the rest pose, exactly as posing places the leaves of a branch it
// leaves alone.
std::vector<LeafTransform> rest_leaf_transforms(const Tree& tree);

}  // namespace treekit
