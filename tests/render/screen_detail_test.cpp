// Forests drawn at the detail each tree's size on screen needs: far trees lose their thin
// branches and get fewer, larger leaves covering the same area, and the picture keeps the
// full-detail silhouette for a fraction of the triangles.

#include "treekit/render/screen_detail.h"

#include <cmath>
#include <filesystem>
#include <string>
#include <unordered_map>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include "../support/test_trees.h"
#include "treekit/mesh/leaves.h"
#include "treekit/render/camera.h"
#include "treekit/render/render.h"
#include "treekit/render/render_input.h"
#include "treekit/render/tree_scene.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

ScreenDetailOptions screen(glm::vec3 eye, int height) {
  ScreenDetailOptions o;
  o.camera.position = eye;
  o.camera.target = glm::vec3(0, 0, 3);
  o.camera.vertical_fov_degrees = 30.0f;
  o.image_height = height;
  return o;
}

TEST(ScreenDetail, FarTreesGetCoarserTubesFewerBranchesAndFewerLargerLeaves) {
  Tree tree = testing::make_test_tree(6, 3);
  // Many leaves, so that the share kept is a fair sample.
  tree.leaves.clear();
  for (const Branch& b : tree.branches)
    for (int k = 0; b.level == 2 && k < 60; ++k)
      tree.leaves.push_back({b.id, 0.05f + 0.9f * float(k) / 60.0f, glm::quat(1, 0, 0, 0), 0.05f});
  const glm::mat4 at_origin(1.0f);
  const TreeDetail near = tree_detail(tree, at_origin, 0.002f, screen({0, -15, 3}, 1000));
  const TreeDetail far = tree_detail(tree, at_origin, 0.002f, screen({0, -600, 3}, 1000));
  const TreeDetail off = tree_detail(tree, at_origin, 0.002f, screen({0, -600, 3}, 0));
  EXPECT_EQ(off.tolerance, 0.002f);
  EXPECT_EQ(off.leaf_stride, 1u);
  EXPECT_GT(far.pixel, 30.0f * near.pixel);
  EXPECT_GE(near.tolerance, 0.002f);
  EXPECT_NEAR(far.tolerance, far.pixel / 3.0f, 1e-6f);
  EXPECT_GT(far.leaf_stride, near.leaf_stride);
  EXPECT_NEAR(far.leaf_scale * far.leaf_scale, float(far.leaf_stride), 1e-4f);

  // The bark keeps the trunk and whole subtrees: every kept branch's parent is kept, and
  // nothing kept but the trunk is thinner than the limit.
  const Tree bark = detail_bark(tree, far);
  ASSERT_GE(bark.branches.size(), 1u);
  EXPECT_LT(bark.branches.size(), tree.branches.size());
  EXPECT_EQ(detail_bark(tree, near).branches.size(), tree.branches.size());
  for (const Branch& b : bark.branches) {
    if (b.parent < 0) continue;
    EXPECT_GE(find_branch(bark, static_cast<std::uint32_t>(b.parent)), 0) << "branch " << b.id;
    EXPECT_GE(b.cvs.front().radius, far.min_branch_radius) << "branch " << b.id;
  }

  // The leaves kept cover the area all of them covered (within the sampling's spread).
  const std::vector<LeafTransform> all = rest_leaf_transforms(tree);
  const std::vector<LeafTransform> kept = detail_leaves(all, far);
  ASSERT_LT(kept.size(), all.size());
  double area_all = 0.0, area_kept = 0.0;
  for (const LeafTransform& l : all) area_all += double(l.scale) * l.scale;
  for (const LeafTransform& l : kept) area_kept += double(l.scale) * l.scale;
  EXPECT_NEAR(area_kept / area_all, 1.0, 0.35) << kept.size() << " of " << all.size() << " leaves";
}

// Thirty posed trees in a row going away from the camera: drawn at screen detail, the
// silhouette is the full-detail one (IoU ≥ 0.9) for far fewer triangles, and the estimate
// made before meshing bounds what is built.
TEST(ScreenDetail, AForestAtScreenDetailKeepsItsSilhouetteForFewerTriangles) {
  const auto dir = std::filesystem::temp_directory_path() / ("treekit_screen_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  Tree tree = testing::make_test_tree(6, 3);
  for (Leaf& leaf : tree.leaves) leaf.scale = 0.3f;
  write_tree(tree, dir / "t.tree");
  std::string forest = R"({"format": "treekit-forest", "version": 1, "instances": [)";
  for (int i = 0; i < 30; ++i)
    forest += std::string(i ? "," : "") + R"({"tree": "t.tree", "translation": [)" + std::to_string(7 * (i % 3)) +
              ", " + std::to_string(9 * (i / 3)) + ", 0], \"heading_degrees\": " + std::to_string(37 * i) + "}";
  write_file_atomically(dir / "row.forest.json", forest + "]}");
  const RenderInput input = read_render_input(dir / "row.forest.json");
  ForceField breeze;
  breeze.wind.speed = 6.0f;

  RenderOptions r;
  r.width = 320;
  r.height = 240;
  r.samples = 4;
  r.transparent_background = true;
  r.ground = false;
  FramingOptions framing;
  framing.view = View::Front;
  const Camera camera = frame_box(input_bounds(input, &breeze, 1.0), float(r.width) / float(r.height), framing);

  InputSceneOptions full;
  full.tree.tubes.tolerance = preview_tube_tolerance(camera, r.height);
  InputSceneOptions detail = full;
  detail.screen.camera = camera;
  detail.screen.image_height = r.height;
  const RenderScene full_scene = input_scene(input, &breeze, 1.0, full);
  const RenderScene detail_scene = input_scene(input, &breeze, 1.0, detail);
  EXPECT_LT(ray_tracer_bytes(detail_scene), 0.5 * ray_tracer_bytes(full_scene));
  EXPECT_GE(estimated_ray_tracer_bytes(input, true, detail), ray_tracer_bytes(detail_scene));
  EXPECT_LT(estimated_ray_tracer_bytes(input, true, detail), 2.0 * ray_tracer_bytes(detail_scene));

  // The trees are meshed on every core: the scene is the one a single thread builds.
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    const RenderScene serial = input_scene(input, &breeze, 1.0, detail);
    ASSERT_EQ(serial.meshes.size(), detail_scene.meshes.size());
    ASSERT_EQ(serial.instanced.size(), detail_scene.instanced.size());
    for (std::size_t i = 0; i < serial.meshes.size(); ++i)
      EXPECT_EQ(serial.meshes[i].mesh, detail_scene.meshes[i].mesh) << "mesh " << i;
    for (std::size_t i = 0; i < serial.instanced.size(); ++i) {
      EXPECT_EQ(serial.instanced[i].prototype, detail_scene.instanced[i].prototype) << "group " << i;
      EXPECT_EQ(serial.instanced[i].transforms, detail_scene.instanced[i].transforms) << "group " << i;
    }
  }
  const Image a = render(RayScene(full_scene), camera, r), b = render(RayScene(detail_scene), camera, r);
  std::size_t both = 0, either = 0;
  for (int y = 0; y < r.height; ++y)
    for (int x = 0; x < r.width; ++x) {
      const bool in_a = a.at(x, y)[3] > 127, in_b = b.at(x, y)[3] > 127;
      both += in_a && in_b;
      either += in_a || in_b;
    }
  ASSERT_GT(either, 2000u);
  EXPECT_GE(double(both) / double(either), 0.9) << both << " of " << either << " pixels";
  std::filesystem::remove_all(dir);
}

// Regression: merging a tree's leaves took the scene's last leaf group, so a leafless tree
// after a leafy one merged the leafy one's leaves a second time (one part of all of them).
TEST(ScreenDetail, ALeaflessTreeLeavesTheLeavesOfTheTreeBeforeItAlone) {
  const auto dir = std::filesystem::temp_directory_path() / ("treekit_leafless_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  Tree leafy = testing::make_test_tree(4, 2);
  Tree bare = leafy;
  bare.leaves.clear();
  write_tree(leafy, dir / "leafy.tree");
  write_tree(bare, dir / "bare.tree");
  write_file_atomically(dir / "two.forest.json",
                        std::string(R"({"format": "treekit-forest", "version": 1, "instances": [)"
                                    R"({"tree": "leafy.tree"}, {"tree": "bare.tree", "translation": [9, 0, 0]}]})"));
  const RenderInput input = read_render_input(dir / "two.forest.json");
  InputSceneOptions options;
  options.tree.tubes.tolerance = 0.01f;
  options.screen = screen({0, -400, 3}, 200);  // far: the leaves become merged quads
  const ForceField calm;
  const RenderScene scene = input_scene(input, &calm, 0.0, options);
  ASSERT_EQ(scene.instanced.size(), 1u);
  EXPECT_EQ(scene.instanced[0].triangles_per_part, make_quad_leaf().triangles.size());
  EXPECT_EQ(scene.instanced[0].transforms.size(), 1u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace treekit
