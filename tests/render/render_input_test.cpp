#include "treekit/render/render_input.h"

#include <atomic>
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
  EXPECT_EQ(fs.meshes.size(), 2u);
  EXPECT_EQ(instance_count(fs), 2 * instance_count(ts));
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
