#include "treekit/render/tree_scene.h"

#include <algorithm>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "render_shapes.h"
#include "test_trees.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/render/render.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/pose_rig.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

namespace treekit {
namespace {

using testing::differing_pixels;
using testing::mask_options;

struct PixelBox {
  int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
  void add(glm::vec2 p) {
    x0 = std::min(x0, int(std::floor(p.x)));
    y0 = std::min(y0, int(std::floor(p.y)));
    x1 = std::max(x1, int(std::ceil(p.x)));
    y1 = std::max(y1, int(std::ceil(p.y)));
  }
  bool contains(int x, int y, int pad) const {
    return x >= x0 - pad && x <= x1 + pad && y >= y0 - pad && y <= y1 + pad;
  }
};

// Pixel position of p for an orthographic camera.
glm::vec2 to_pixel(const Camera& cam, int w, int h, glm::vec3 p) {
  const glm::vec3 f = glm::normalize(cam.target - cam.position);
  const glm::vec3 r = glm::normalize(glm::cross(f, cam.up));
  const glm::vec3 u = glm::cross(r, f);
  const float half_h = 0.5f * cam.ortho_height, half_w = half_h * float(w) / float(h);
  const glm::vec3 d = p - cam.target;
  return {(glm::dot(d, r) / half_w + 1.0f) * 0.5f * float(w), (1.0f - glm::dot(d, u) / half_h) * 0.5f * float(h)};
}

TEST(TreeScene, BarkAndLeavesTakeTheStyleColours) {
  Tree tree = testing::make_test_tree();
  tree.style.bark_color = {1.0f, 0.5f, 0.0f};
  tree.style.leaf_color = {0.0f, 1.0f, 0.5f};
  const RenderScene scene = tree_scene(tree);
  ASSERT_EQ(scene.meshes.size(), 1u);
  ASSERT_EQ(scene.instanced.size(), 1u);
  EXPECT_EQ(scene.meshes[0].material.color, srgb_to_linear(tree.style.bark_color));
  EXPECT_NEAR(srgb_to_linear(glm::vec3(0.5f)).x, 0.214f, 0.001f);
  EXPECT_EQ(scene.instanced[0].material.color, srgb_to_linear(tree.style.leaf_color));
  EXPECT_EQ(scene.instanced[0].transforms.size(), tree.leaves.size());
  EXPECT_GT(scene.instanced[0].material.translucency, 0.0f);

  TreeSceneOptions bare;
  bare.leaves = false;
  EXPECT_TRUE(tree_scene(tree, bare).instanced.empty());
}

// Arbaro's Smooth: the levels the style does not smooth are shaded flat in pictures too.
TEST(TreeScene, FacetedLevelsAreShadedFlat) {
  Tree tree = testing::make_test_tree(3, 2);
  const TubeMesh tubes = make_tubes(tree, {});
  const RenderScene smooth = tree_scene(tree, {});
  ASSERT_EQ(smooth.meshes[0].mesh.positions.size(), tubes.mesh.positions.size());
  tree.style.smooth_levels = 1;
  const RenderScene faceted_scene = tree_scene(tree, {});
  const RenderMesh corner_rule = split_for_render(tubes.mesh, tubes.poles);
  const Mesh& bark = faceted_scene.meshes[0].mesh;
  ASSERT_EQ(bark.triangles.size(), tubes.mesh.triangles.size());
  EXPECT_GT(bark.positions.size(), tubes.mesh.positions.size());
  std::size_t flat = 0, kept = 0;
  for (std::size_t t = 0; t < bark.triangles.size(); ++t) {
    const glm::uvec3 f = bark.triangles[t];
    const glm::vec3 face = glm::normalize(
        glm::cross(bark.positions[f[1]] - bark.positions[f[0]], bark.positions[f[2]] - bark.positions[f[0]]));
    const bool faceted = tree.branches[tubes.triangle_branch[t]].level >= 1;
    for (int k = 0; k < 3; ++k) {
      if (faceted) {
        EXPECT_LT(glm::distance(bark.normals[f[k]], face), 1e-5f) << "triangle " << t;
        ++flat;
      } else {
        // As the mesh files shade it: the corner rule of split_for_render, nothing flattened.
        kept += bark.normals[f[k]] == corner_rule.mesh.normals[corner_rule.mesh.triangles[t][k]];
      }
    }
  }
  EXPECT_GT(flat, 0u);
  EXPECT_EQ(kept, 3 * bark.triangles.size() - flat);
}

TEST(TreeScene, LeafInstancesCostATransformEach) {
  Tree tree = testing::make_test_tree(6, 3);
  const Leaf leaf = tree.leaves.front();
  while (tree.leaves.size() < 20000) tree.leaves.push_back(leaf);
  const RenderScene scene = tree_scene(tree);
  ASSERT_EQ(scene.instanced.size(), 1u);
  EXPECT_EQ(instance_count(scene), tree.leaves.size());
  // One prototype, however many leaves.
  EXPECT_LT(scene.instanced[0].prototype.positions.size(), 200u);
  EXPECT_EQ(triangle_count(scene),
            scene.meshes[0].mesh.triangles.size() + tree.leaves.size() * scene.instanced[0].prototype.triangles.size());
}

// One branch bent: the rest and posed renders differ, and only where that branch (with
// what hangs from it) was or now is.
TEST(TreeScene, PosedRenderDiffersFromRestOnlyWhereTheTreeMoved) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  std::vector<glm::vec3> bends(tree.branches.size(), glm::vec3(0.0f));
  const std::size_t bent = 1;
  bends[bent] = {0.0f, 0.0f, -1.5f};
  PosedFrame frame;
  pose_with_bends(rig, bends, frame);
  const Tree posed = posed_tree(tree, rig, frame);
  ASSERT_NE(posed, tree);

  TreeSceneOptions options;
  options.tubes.tolerance = 0.005f;
  const RayScene rest_scene(tree_scene(tree, options));
  RenderScene posed_render_scene;
  add_tree(posed_render_scene, posed, posed_leaf_transforms(tree, posed, orientations(frame)), glm::mat4(1.0f),
           options);
  const RayScene posed_scene(std::move(posed_render_scene));

  Box3 both = rest_scene.bounds();
  both.extend(posed_scene.bounds());
  const int w = 200, h = 200;
  const Camera cam = frame_box(both, 1.0f, {.view = View::Front, .projection = Projection::Orthographic});
  const RenderOptions mask = mask_options(w, h, 4);
  const Image rest_image = render(rest_scene, cam, mask);
  const Image posed_image = render(posed_scene, cam, mask);

  // Where the moved branches are, in either pose (CVs inflated by their radius, leaves by
  // their length).
  PixelBox moved;
  for (const Tree* t : {&tree, &posed})
    for (std::size_t b = 0; b < t->branches.size(); ++b) {
      if (!frame.moved[b]) continue;
      for (const ControlVertex& cv : t->branches[b].cvs)
        for (int k = 0; k < 8; ++k) {
          const float s = cv.radius + 0.12f;
          moved.add(
              to_pixel(cam, w, h, cv.position + s * glm::vec3((k & 1) ? 1 : -1, (k & 2) ? 1 : -1, (k & 4) ? 1 : -1)));
        }
    }
  std::size_t inside = 0, outside = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool differs = !std::equal(rest_image.at(x, y), rest_image.at(x, y) + 4, posed_image.at(x, y));
      if (!differs) continue;
      (moved.contains(x, y, 1) ? inside : outside) += 1;
    }
  EXPECT_GT(inside, 50u);
  EXPECT_EQ(outside, 0u);
  EXPECT_EQ(differing_pixels(rest_image, posed_image), inside + outside);
}

TEST(TreeScene, PlacementMovesTheTree) {
  const Tree tree = testing::make_test_tree();
  RenderScene a, b;
  TreeSceneOptions options;
  options.tubes.tolerance = 0.01f;
  add_tree(a, tree, rest_leaf_transforms(tree), glm::mat4(1.0f), options);
  glm::mat4 shift(1.0f);
  shift[3] = glm::vec4(10.0f, -2.0f, 0.5f, 1.0f);
  add_tree(b, tree, rest_leaf_transforms(tree), shift, options);
  const Box3 ba = scene_bounds(a), bb = scene_bounds(b);
  EXPECT_NEAR(glm::distance(bb.min - ba.min, glm::vec3(10.0f, -2.0f, 0.5f)), 0.0f, 1e-4f);
  EXPECT_NEAR(glm::distance(bb.max - ba.max, glm::vec3(10.0f, -2.0f, 0.5f)), 0.0f, 1e-4f);
}

// The up-front estimate that lets `render` refuse a forest before meshing it: never below
// what meshing gives, and close to it, for every bundled species at coarse and fine tolerances.
TEST(TreeScene, EstimatedTrianglesBoundTheSceneClosely) {
  for (const std::string& species : bundled_species()) {
    const Tree tree = grow_tree(bundled_species_params(species));
    for (const float tolerance : {0.002f, 0.05f})
      for (const bool leaves : {false, true}) {
        TreeSceneOptions options;
        options.tubes.tolerance = tolerance;
        options.leaves = leaves;
        const std::size_t actual = triangle_count(tree_scene(tree, options));
        const std::size_t estimate = estimated_triangles(tree, options);
        const std::string what = species + " at " + std::to_string(tolerance) + " m" + (leaves ? " with leaves" : "");
        EXPECT_GE(estimate, actual) << what;
        EXPECT_LE(double(estimate), 1.05 * double(actual)) << what;  // 1.000-1.024 measured
      }
  }
}

// For RenderOptions::bark_checker the bark's vertices split at the tubes' u = 0 seam, so
// no triangle's UVs span the texture the wrong way round; by default they stay shared.
TEST(TreeScene, ContinuousBarkUvsSplitTheTubesAtTheirSeam) {
  const Tree tree = testing::make_test_tree();
  TreeSceneOptions options;
  options.tubes.tolerance = 0.01f;
  options.leaves = false;
  const auto widest_u_span = [](const Mesh& m) {
    float widest = 0.0f;
    for (const glm::uvec3& t : m.triangles)
      widest = std::max(widest, std::max({m.uvs[t[0]].x, m.uvs[t[1]].x, m.uvs[t[2]].x}) -
                                    std::min({m.uvs[t[0]].x, m.uvs[t[1]].x, m.uvs[t[2]].x}));
    return widest;
  };
  const RenderScene shared = tree_scene(tree, options);
  ASSERT_EQ(shared.meshes.size(), 1u);
  EXPECT_TRUE(shared.meshes[0].material.bark);
  EXPECT_EQ(shared.meshes[0].mesh.positions.size(), make_tubes(tree, options.tubes).mesh.positions.size());
  EXPECT_GT(widest_u_span(shared.meshes[0].mesh), 0.5f);
  options.continuous_bark_uvs = true;
  const RenderScene split = tree_scene(tree, options);
  EXPECT_GT(split.meshes[0].mesh.positions.size(), shared.meshes[0].mesh.positions.size());
  EXPECT_LE(widest_u_span(split.meshes[0].mesh), 0.5f);
}

}  // namespace
}  // namespace treekit
