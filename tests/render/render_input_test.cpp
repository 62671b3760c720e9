#include "treekit/render/render_input.h"

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "test_trees.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/render/render.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

std::filesystem::path temp_folder(const std::string& name) {
  auto p = std::filesystem::temp_directory_path() / ("treekit_render_input_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(p);
  return p;
}

TEST(RenderInput, MissingInputIsAClearError) {
  const auto missing = temp_folder("missing") / "no_such_tree.tree";
  try {
    read_render_input(missing);
    FAIL() << "expected FileError";
  } catch (const FileError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("no_such_tree.tree"), std::string::npos) << message;
    EXPECT_NE(message.find("no such file"), std::string::npos) << message;
  }
  EXPECT_THROW(read_render_input(missing.parent_path()), FileError);
  std::filesystem::remove_all(missing.parent_path());
}

TEST(RenderInput, ReadsTreesMeshesAndForests) {
  const auto dir = temp_folder("kinds");
  const Tree tree = testing::make_test_tree();
  write_tree(tree, dir / "t.tree");
  Mesh tri;
  tri.positions = {{0, 0, 0}, {1, 0, 0}, {0, 0, 1}};
  tri.triangles = {{0, 1, 2}};
  write_mesh(dir / "m.obj", tri);
  write_file_atomically(dir / "f.forest.json",
                        std::string(R"({"format": "treekit-forest", "version": 1, "instances": [)"
                                    R"({"tree": "t.tree", "translation": [0, 0, 0]},)"
                                    R"({"tree": "t.tree", "translation": [8, 0, 0], "heading_degrees": 90}]})"));

  const RenderInput t = read_render_input(dir / "t.tree");
  EXPECT_EQ(t.kind, RenderInputKind::Tree);
  const RenderInput m = read_render_input(dir / "m.obj");
  EXPECT_EQ(m.kind, RenderInputKind::Mesh);
  const RenderInput f = read_render_input(dir / "f.forest.json");
  EXPECT_EQ(f.kind, RenderInputKind::Forest);

  InputSceneOptions options;
  options.tree.tubes.tolerance = 0.01f;
  const RenderScene ts = input_scene(t, nullptr, 0.0, options);
  const RenderScene ms = input_scene(m, nullptr, 0.0, options);
  const RenderScene fs = input_scene(f, nullptr, 0.0, options);
  EXPECT_EQ(ts.meshes.size(), 1u);
  EXPECT_EQ(ms.meshes.size(), 1u);
  // Two rest instances of one file share one copy (IdenticalRestTreesShareOneCopy...).
  EXPECT_EQ(fs.meshes.size(), 0u);
  EXPECT_EQ(triangle_count(fs), 2 * triangle_count(ts));
  // Mesh-free bounds hold what is drawn.
  for (const auto* pair : {&t, &f}) {
    const Box3 drawn = scene_bounds(input_scene(*pair, nullptr, 0.0, options));
    const Box3 estimate = input_bounds(*pair, nullptr, 0.0);
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(estimate.min[a], drawn.min[a] + 1e-4f);
      EXPECT_GE(estimate.max[a], drawn.max[a] - 1e-4f);
    }
  }
  EXPECT_THROW(input_tree(m, nullptr, 0.0), InvalidParameter);
  EXPECT_EQ(input_tree(t, nullptr, 0.0), tree);
  std::filesystem::remove_all(dir);
}

// Regression: a forest of 200 black tupelos at rest ran out of memory at 3.7 GiB after 66 s:
// every instance was meshed in place and every leaf was an instance of its own. At rest the
// instances of one file now share one copy of its bark and merged leaves, and draw the same.
TEST(RenderInput, IdenticalRestTreesShareOneCopyAndDrawTheSame) {
  const auto dir = temp_folder("shared");
  write_tree(testing::make_test_tree(), dir / "t.tree");
  write_file_atomically(dir / "f.forest.json",
                        std::string(R"({"format": "treekit-forest", "version": 1, "instances": [)"
                                    R"({"tree": "t.tree", "translation": [0, 0, 0]},)"
                                    R"({"tree": "t.tree", "translation": [9, 0, 0], "heading_degrees": 90},)"
                                    R"({"tree": "t.tree", "translation": [0, 9, 0], "scale": 0.8}]})"));
  const RenderInput one = read_render_input(dir / "t.tree");
  const RenderInput forest = read_render_input(dir / "f.forest.json");
  InputSceneOptions options;
  options.tree.tubes.tolerance = 0.01f;
  options.tree.leaf_variation = 0.0f;  // the merged leaves vary per leaf, the instanced per instance
  const RenderScene single = input_scene(one, nullptr, 0.0, options);
  const RenderScene shared = input_scene(forest, nullptr, 0.0, options);
  ASSERT_EQ(shared.instanced.size(), 2u);  // the bark, the merged leaves
  for (const InstancedMesh& group : shared.instanced) EXPECT_EQ(group.transforms.size(), 3u);
  EXPECT_EQ(shared.instanced[1].triangles_per_part, single.instanced.at(0).prototype.triangles.size());
  EXPECT_EQ(stored_triangle_count(shared), triangle_count(single)) << "one copy of the tree";
  EXPECT_EQ(triangle_count(shared), 3 * triangle_count(single));
  // Thirty instances hold what three do, plus their instances.
  std::string thirty = R"({"format": "treekit-forest", "version": 1, "instances": [)";
  for (int i = 0; i < 30; ++i)
    thirty += std::string(i ? "," : "") + R"({"tree": "t.tree", "translation": [)" + std::to_string(9 * (i % 6)) +
              ", " + std::to_string(9 * (i / 6)) + ", 0]}";
  write_file_atomically(dir / "thirty.forest.json", thirty + "]}");
  const RenderScene many = input_scene(read_render_input(dir / "thirty.forest.json"), nullptr, 0.0, options);
  EXPECT_DOUBLE_EQ(ray_tracer_bytes(many) - ray_tracer_bytes(shared), 27.0 * 2.0 * kRayTracerBytesPerInstance);
  EXPECT_LT(estimated_ray_tracer_bytes(forest, false, options), estimated_ray_tracer_bytes(forest, true, options));
  // A calm field poses every instance in place: the same picture, up to rounding.
  const ForceField calm;
  const RenderScene in_place = input_scene(forest, &calm, 0.0, options);
  EXPECT_EQ(in_place.meshes.size(), 3u);
  RenderOptions r;
  r.width = r.height = 96;
  r.samples = 2;
  const Camera camera = frame_box(input_bounds(forest, nullptr, 0.0), 1.0f);
  const Image a = render(RayScene(shared), camera, r), b = render(RayScene(in_place), camera, r);
  ASSERT_EQ(a.pixels.size(), b.pixels.size());
  double difference = 0.0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) difference += std::abs(int(a.pixels[i]) - int(b.pixels[i]));
  EXPECT_LT(difference / double(a.pixels.size()), 0.5) << "mean difference in 8-bit levels";
  // The wireframe too: the shared bark's edges are drawn, at the same width (coarse tubes
  // and no leaves, so the edges are wider apart than the pixels).
  options.tree.tubes.tolerance = 0.2f;
  options.tree.leaves = false;
  const RenderScene coarse_shared = input_scene(forest, nullptr, 0.0, options);
  const RenderScene coarse_in_place = input_scene(forest, &calm, 0.0, options);
  r.width = r.height = 256;
  const Image plain = render(RayScene(coarse_shared), camera, r);
  r.wireframe = true;
  const Image wa = render(RayScene(coarse_shared), camera, r), wb = render(RayScene(coarse_in_place), camera, r);
  double wire_difference = 0.0, wire_change = 0.0;
  for (std::size_t i = 0; i < wa.pixels.size(); ++i) {
    wire_difference += std::abs(int(wa.pixels[i]) - int(wb.pixels[i]));
    wire_change += std::abs(int(wa.pixels[i]) - int(plain.pixels[i]));
  }
  EXPECT_LT(wire_difference / double(wa.pixels.size()), 0.5);
  EXPECT_GT(wire_change / double(wa.pixels.size()), 0.02) << "the wireframe shows on the shared bark";
  std::filesystem::remove_all(dir);
}

// Regression: the tube mesher was not told about Ctrl-C, so a large tree (0.3 s) or a
// one-tree input meshed to the end before the render could stop.
TEST(RenderInput, MeshingATreeStopsWhenCancelled) {
  RenderInput input;
  input.trees = single_tree_forest(testing::make_test_tree(), "t.tree");
  std::atomic<bool> stop{false};
  Progress progress;
  progress.cancel = &stop;
  progress.report = [&](std::string_view, double) { stop = true; };  // Ctrl-C once meshing began
  InputSceneOptions options;
  options.tree.tubes.tolerance = 0.01f;
  options.progress = &progress;
  EXPECT_THROW(input_scene(input, nullptr, 0.0, options), Cancelled);
  stop = false;
  progress.report = nullptr;
  EXPECT_FALSE(input_scene(input, nullptr, 0.0, options).meshes.empty());
}

TEST(RenderInput, WindMovesTheTreeAndOnlyWithAField) {
  const auto dir = temp_folder("wind");
  write_tree(testing::make_test_tree(), dir / "t.tree");
  const RenderInput t = read_render_input(dir / "t.tree");
  const ForceField wind = forces_from_json(R"({"wind": {"direction": [1, 0, 0], "speed": 12}})");
  InputSceneOptions options;
  options.tree.tubes.tolerance = 0.01f;
  const RenderScene rest = input_scene(t, nullptr, 0.0, options);
  const RenderScene calm = input_scene(t, &wind, 0.0, options);
  const RenderScene later = input_scene(t, &wind, 1.5, options);
  EXPECT_NE(rest.meshes[0].mesh.positions, later.meshes[0].mesh.positions);
  EXPECT_NE(calm.meshes[0].mesh.positions, later.meshes[0].mesh.positions);
  // Pure in time: asking again gives the same scene.
  EXPECT_EQ(input_scene(t, &wind, 1.5, options).meshes[0].mesh, later.meshes[0].mesh);
  // The wind blows towards +x: the crown leans that way.
  EXPECT_GT(scene_bounds(later).max.x, scene_bounds(rest).max.x);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace treekit
