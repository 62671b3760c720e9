#include "treekit/render/render.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <glm/geometric.hpp>

#include "render_shapes.h"
#include "test_trees.h"
#include "treekit/mesh/leaves.h"
#include "treekit/render/tree_scene.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using testing::alpha_sum;
using testing::differing_pixels;
using testing::mask_options;

RenderScene small_tree_scene() {
  TreeSceneOptions options;
  options.tubes.tolerance = 0.01f;
  return tree_scene(testing::make_test_tree(), options);
}

Image render_with_threads(int threads, const RenderOptions& options) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  const RayScene scene(small_tree_scene());
  const Camera camera = frame_box(scene.bounds(), float(options.width) / float(options.height));
  return render(scene, camera, options);
}

TEST(Render, SameInputGivesSameBytesForAnyThreadCount) {
  RenderOptions options;
  options.width = 96;
  options.height = 80;
  options.samples = 4;
  const Image one = render_with_threads(1, options);
  const Image two = render_with_threads(2, options);
  const Image again = render_with_threads(2, options);
  EXPECT_EQ(encode_png(one), encode_png(two));
  EXPECT_EQ(encode_png(two), encode_png(again));
  // And the picture is not trivially blank: the tree, sky and ground are all there.
  std::size_t distinct = 0;
  for (int y = 1; y < one.height; ++y) distinct += std::equal(one.at(0, y), one.at(0, y) + 3, one.at(0, y - 1)) ? 0 : 1;
  EXPECT_GT(distinct, 5u);
}

TEST(Render, SeedChangesOnlyTheNoise) {
  RenderOptions options;
  options.width = 64;
  options.height = 64;
  options.samples = 2;
  const Image a = render_with_threads(2, options);
  options.seed = 7;
  const Image b = render_with_threads(2, options);
  EXPECT_NE(a, b);
  double mean_difference = 0.0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) mean_difference += std::abs(int(a.pixels[i]) - int(b.pixels[i]));
  mean_difference /= double(a.pixels.size());
  EXPECT_LT(mean_difference, 8.0);
}

// Silhouette of a straight tube of radius r and length L (flat caps) seen orthographically
// from elevation e: a 2r × L cos e band plus the two cap ellipses (semi-axes r, r sin e),
// area 2 r L cos e + π r² sin e. Its projected bounding box is the projection of the box
// [−r, r]² × [0, L] in the same view.
TEST(Render, TubeSilhouetteCoversTheExpectedFractionOfItsProjectedBox) {
  const float r = 0.2f, length = 1.5f;
  Tree tree = testing::straight_tube_tree(r, length);
  TreeSceneOptions scene_options;
  scene_options.tubes.tolerance = 2e-4f;
  scene_options.tubes.tip_cap = TipCap::Flat;
  const RayScene scene(tree_scene(tree, scene_options));

  for (const auto& [azimuth, elevation] :
       std::array<std::pair<float, float>, 3>{{{-90.0f, 0.0f}, {-60.0f, 35.0f}, {20.0f, 60.0f}}}) {
    SCOPED_TRACE(::testing::Message() << "azimuth " << azimuth << " elevation " << elevation);
    const glm::vec3 back = testing::view_back(azimuth, elevation);
    const glm::vec3 right = glm::normalize(glm::cross(-back, glm::vec3(0, 0, 1)));
    const glm::vec3 up = glm::cross(right, -back);
    float x0 = 1e9f, x1 = -1e9f, y0 = 1e9f, y1 = -1e9f;
    for (int i = 0; i < 8; ++i) {
      const glm::vec3 p((i & 1) ? r : -r, (i & 2) ? r : -r, (i & 4) ? length : 0.0f);
      x0 = std::min(x0, glm::dot(p, right));
      x1 = std::max(x1, glm::dot(p, right));
      y0 = std::min(y0, glm::dot(p, up));
      y1 = std::max(y1, glm::dot(p, up));
    }
    const double box_area = double(x1 - x0) * double(y1 - y0);
    const double e = glm::radians(double(elevation));
    const double silhouette = 2.0 * r * length * std::cos(e) + std::numbers::pi * r * r * std::sin(e);

    Camera camera;
    camera.projection = Projection::Orthographic;
    camera.target = glm::vec3(0, 0, 0.5f * length);
    camera.position = camera.target + back * 10.0f;
    camera.up = glm::vec3(0, 0, 1);
    camera.ortho_height = 1.25f * std::max(y1 - y0, x1 - x0);
    const RenderOptions options = mask_options(200, 200, 16);
    const Image image = render(scene, camera, options);
    const double pixel_area = std::pow(double(camera.ortho_height) / options.height, 2.0);
    const double covered = alpha_sum(image) * pixel_area;
    EXPECT_NEAR(covered / box_area, silhouette / box_area, 0.02 * silhouette / box_area);
  }
}

TEST(Render, PerspectiveTubeFillsTheAngleItSubtends) {
  // A tube seen side-on from distance D under a known field of view: its width in pixels
  // is the angle 2 asin(r / D) over the pixel angle.
  const float r = 0.25f;
  Tree tree;
  Branch b;
  for (int i = 0; i < 3; ++i) b.cvs.push_back({glm::vec3(0.0f, 0.0f, -20.0f + 20.0f * float(i)), r});
  tree.branches.push_back(b);
  TreeSceneOptions scene_options;
  scene_options.tubes.tolerance = 1e-4f;
  const RayScene scene(tree_scene(tree, scene_options));
  Camera camera;
  camera.position = {0, -6, 0};
  camera.target = {0, 0, 0};
  camera.vertical_fov_degrees = 20.0f;
  const RenderOptions options = mask_options(240, 240, 16);
  const Image image = render(scene, camera, options);
  // The middle row only: there the tube is perpendicular to the view ray.
  double width_pixels = 0.0;
  for (int x = 0; x < image.width; ++x) width_pixels += image.at(x, image.height / 2)[3] / 255.0;
  const double tan_half = std::tan(glm::radians(10.0));
  const double half_angle = std::asin(double(r) / 6.0);
  const double expected = std::tan(half_angle) / tan_half * image.width;
  EXPECT_NEAR(width_pixels, expected, 0.03 * expected);
}

TEST(Render, InstancedLeavesLookLikeMergedLeaves) {
  Tree tree = testing::make_test_tree();
  for (Leaf& leaf : tree.leaves) leaf.scale = 0.4f;
  TreeSceneOptions options;
  options.tubes.tolerance = 0.01f;
  RenderScene instanced = tree_scene(tree, options);
  ASSERT_EQ(instanced.instanced.size(), 1u);
  ASSERT_EQ(instanced.instanced[0].transforms.size(), tree.leaves.size());
  RenderScene merged;
  merged.meshes.push_back(instanced.meshes[0]);
  SceneMesh leaves;
  leaves.mesh = merge_leaves(instanced.instanced[0].prototype, leaf_instances(tree));
  leaves.material = instanced.instanced[0].material;
  leaves.material.instance_variation = 0.0f;
  instanced.instanced[0].material.instance_variation = 0.0f;
  merged.meshes.push_back(leaves);

  const RayScene a(std::move(instanced));
  const RayScene b(std::move(merged));
  const Camera camera = frame_box(a.bounds(), 1.0f);
  const RenderOptions mask = mask_options(160, 160, 1);
  const Image ia = render(a, camera, mask);
  const Image ib = render(b, camera, mask);
  // The same surfaces: only pixels where a ray grazes an edge may disagree.
  EXPECT_LT(double(differing_pixels(ia, ib)), 0.003 * 160 * 160);
  EXPECT_GT(alpha_sum(ia), 100.0);
}

TEST(Render, WireframeDrawsEdgesOnlyWhereAsked) {
  const RayScene scene(tree_scene(testing::straight_tube_tree(0.3f, 1.0f), TreeSceneOptions{}));
  const Camera camera = frame_box(scene.bounds(), 1.0f, {.view = View::Front});
  RenderOptions options = mask_options(128, 128, 4);
  options.wire_color = {1.0f, 0.0f, 1.0f};
  const auto magenta_pixels = [](const Image& im) {
    std::size_t n = 0;
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x) n += (im.at(x, y)[0] > 200 && im.at(x, y)[1] < 60 && im.at(x, y)[2] > 200);
    return n;
  };
  const Image plain = render(scene, camera, options);
  options.wireframe = true;
  const Image wired = render(scene, camera, options);
  EXPECT_EQ(magenta_pixels(plain), 0u);
  EXPECT_GT(magenta_pixels(wired), 100u);
  // Only over the surface: the transparent background stays empty.
  EXPECT_DOUBLE_EQ(alpha_sum(plain), alpha_sum(wired));
}

TEST(Render, LitSceneIsExposedSensibly) {
  RenderOptions options;
  options.width = 80;
  options.height = 80;
  options.samples = 4;
  const Image image = render_with_threads(2, options);
  double mean = 0.0;
  std::size_t clipped = 0;
  for (std::uint8_t v : image.pixels) {
    mean += v;
    clipped += v == 255;
  }
  mean /= double(image.pixels.size());
  EXPECT_GT(mean, 60.0);
  EXPECT_LT(mean, 220.0);
  EXPECT_LT(double(clipped), 0.02 * double(image.pixels.size()));
}

TEST(Render, StopsWhenCancelled) {
  const RayScene scene(small_tree_scene());
  std::atomic<bool> stop{true};
  Progress progress;
  progress.cancel = &stop;
  RenderOptions options;
  options.width = 64;
  options.height = 64;
  options.progress = &progress;
  EXPECT_THROW(render(scene, frame_box(scene.bounds(), 1.0f), options), Cancelled);
}

TEST(Render, ReportsProgressUpToOne) {
  const RayScene scene(small_tree_scene());
  double last = -1.0;
  bool increasing = true;
  Progress progress;
  progress.report = [&](std::string_view, double f) {
    increasing = increasing && f >= last;
    last = f;
  };
  RenderOptions options;
  options.width = 100;
  options.height = 70;
  options.samples = 1;
  options.progress = &progress;
  render(scene, frame_box(scene.bounds(), 100.0f / 70.0f), options);
  EXPECT_TRUE(increasing);
  EXPECT_DOUBLE_EQ(last, 1.0);
}

TEST(Render, RefusesBadSettings) {
  const RayScene scene(small_tree_scene());
  RenderOptions options;
  options.width = 0;
  EXPECT_THROW(render(scene, Camera{}, options), InvalidParameter);
  options.width = 16;
  options.samples = 0;
  EXPECT_THROW(render(scene, Camera{}, options), InvalidParameter);
}

TEST(Render, RefusesMeshesWithBadIndices) {
  RenderScene scene;
  SceneMesh m;
  m.mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.mesh.triangles = {{0, 1, 3}};
  scene.meshes.push_back(m);
  EXPECT_THROW(RayScene{std::move(scene)}, InvalidParameter);
}

// A unit square in the plane z = 0 mapped onto [0, 1]² by its corner UVs; its vertex UVs
// are all zero, so only the corner UVs can draw a checker on it.
RenderScene uv_square(bool bark, bool corner_uvs = true) {
  SceneMesh m;
  m.mesh.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  if (corner_uvs) {
    m.mesh.uvs.assign(4, glm::vec2(0.0f));
    m.mesh.corner_uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 0}, {1, 1}, {0, 1}};
  } else {
    m.mesh.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  }
  m.material.color = glm::vec3(0.5f);
  m.material.bark = bark;
  RenderScene scene;
  scene.meshes.push_back(std::move(m));
  return scene;
}

// The square seen from straight above, filling the middle of an unlit 100 × 100 picture
// (pixels 10 .. 89 each way).
Image render_uv_square(const RenderScene& square, float checker) {
  Camera camera;
  camera.projection = Projection::Orthographic;
  camera.position = {0.5f, 0.5f, 5.0f};
  camera.target = {0.5f, 0.5f, 0.0f};
  camera.up = {0.0f, 1.0f, 0.0f};
  camera.ortho_height = 1.25f;
  RenderOptions options;
  options.width = options.height = 100;
  options.samples = 1;
  options.unlit = true;
  options.ground = false;
  options.bark_checker = checker;
  return render(RayScene(square), camera, options);
}

// Brightness changes along row or column `line` of the square's pixels (inside its border).
int changes_along(const Image& image, int line, bool row) {
  int changes = 0;
  for (int i = 13; i < 87; ++i) {
    const std::uint8_t a = row ? image.at(i, line)[0] : image.at(line, i)[0];
    const std::uint8_t b = row ? image.at(i + 1, line)[0] : image.at(line, i + 1)[0];
    changes += a != b;
  }
  return changes;
}

TEST(Render, BarkCheckerShowsTheTextureCoordinates) {
  // Four squares a UV unit: four squares along each row and column of the square, three
  // changes each way, the dark ones at 0.45 of the light albedo.
  const Image checker = render_uv_square(uv_square(true), 4.0f);
  EXPECT_EQ(changes_along(checker, 30, true) + changes_along(checker, 70, false), 6);
  const int a = checker.at(20, 20)[0], b = checker.at(40, 20)[0];  // neighbouring squares
  EXPECT_LT(std::min(a, b), 0.8 * std::max(a, b)) << a << " next to " << b;
  // Corner UVs win over vertex UVs (zero here); vertex UVs serve a mesh without corner ones.
  const Image from_vertices = render_uv_square(uv_square(true, false), 4.0f);
  EXPECT_EQ(changes_along(from_vertices, 30, true) + changes_along(from_vertices, 70, false), 6);
  // Off, or on a surface that is not bark (leaves), the square is uniform.
  for (const Image& plain : {render_uv_square(uv_square(true), 0.0f), render_uv_square(uv_square(false), 4.0f)}) {
    EXPECT_EQ(changes_along(plain, 30, true) + changes_along(plain, 70, false), 0);
    EXPECT_EQ(plain.at(20, 20)[0], plain.at(40, 20)[0]);
  }
}

TEST(Render, CornerUvsThatDoNotFitTheMeshAreRefused) {
  RenderScene scene = uv_square(true);
  scene.meshes[0].mesh.corner_uvs.pop_back();
  EXPECT_THROW(RayScene{std::move(scene)}, InvalidParameter);
}

}  // namespace
}  // namespace treekit
