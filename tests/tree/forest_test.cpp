#include "treekit/tree/forest.h"

#include <unistd.h>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <glm/geometric.hpp>

#include "test_trees.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

using ::testing::HasSubstr;

class ForestFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("treekit-forest-test-" + std::to_string(::getpid()) + "-" +
                                                     ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    write_tree(testing::make_test_tree(), dir_ / "a.tree");
    write_tree(testing::make_test_tree(3, 2), dir_ / "b.tree");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  std::filesystem::path dir_;
};

TEST_F(ForestFiles, ReadsInstancesSharingTrees) {
  const auto path = write("f.forest.json", R"({"format": "treekit-forest", "version": 1, "instances": [
      {"tree": "a.tree"},
      {"tree": "b.tree", "translation": [10, 0, 0], "heading_degrees": 90, "scale": 1.5},
      {"tree": "a.tree", "translation": [0, 10, 0], "rotation": [1, 0, 0, 0], "seed": 99}]})");
  EXPECT_TRUE(is_forest_path(path));
  const LoadedForest lf = load_forest(path);
  ASSERT_EQ(lf.forest.instances.size(), 3u);
  EXPECT_EQ(lf.trees.size(), 2u);
  EXPECT_EQ(lf.instance_tree, (std::vector<std::uint32_t>{0, 1, 0}));
  EXPECT_EQ(lf.forest.instances[1].placement.scale, 1.5f);
  EXPECT_LT(glm::length(lf.forest.instances[1].placement.rotation * glm::vec3(1, 0, 0) - glm::vec3(0, 1, 0)), 1e-6f);
  EXPECT_EQ(lf.forest.instances[1].seed, 1u);
  EXPECT_EQ(lf.forest.instances[2].seed, 99u);

  const Forest back = forest_from_json(forest_to_json(lf.forest));
  ASSERT_EQ(back.instances.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(back.instances[i].tree, lf.forest.instances[i].tree);
    EXPECT_EQ(back.instances[i].placement.translation, lf.forest.instances[i].placement.translation);
    EXPECT_EQ(back.instances[i].seed, lf.forest.instances[i].seed);
  }
}

TEST(ForestJson, NumberTooLargeForADoubleIsAFileError) {
  EXPECT_THROW(
      forest_from_json(R"({"format":"treekit-forest","version":1,"instances":[{"tree":"a.tree","scale":1e999}]})",
                       "big.forest.json"),
      FileError);
}

TEST_F(ForestFiles, RefusesBadInstances) {
  auto error_of = [&](const std::string& text) {
    try {
      read_forest(write("bad.forest.json", text));
    } catch (const FileError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_THAT(error_of(R"({"format": "treekit-forest", "instances": [{"tree": "a.tree", "scale": -1}]})"),
              HasSubstr("bad.forest.json: instances[0].scale: must be positive"));
  EXPECT_THAT(error_of(R"({"format": "treekit-forest", "instances": [{"tree": "a.tree", "colour": 1}]})"),
              HasSubstr("instances[0].colour: unknown field"));
  EXPECT_THAT(error_of(R"({"instances": []})"), HasSubstr("format: expected \"treekit-forest\""));
  EXPECT_THROW(load_forest(write("missing.forest.json",
                                 R"({"format": "treekit-forest", "instances": [{"tree": "nope.tree"}]})")),
               FileError);
}

TEST_F(ForestFiles, EachInstanceIsPosedLikeItsTreeAlone) {
  const auto path = write("f.forest.json", R"({"format": "treekit-forest", "instances": [
      {"tree": "a.tree"}, {"tree": "a.tree", "translation": [0, 15, 0], "heading_degrees": 40},
      {"tree": "b.tree", "translation": [4, -8, 0], "scale": 2}]})");
  const LoadedForest lf = load_forest(path);
  const ForceField field = forces_from_json(R"({"wind": {"direction": [1, 0.2, 0], "speed": 7},
      "colliders": [{"type": "sphere", "radius": 0.5, "path": [{"time": 0, "position": [0, 15, 3]}]}]})");
  std::vector<PosedFrame> frames;
  pose_forest(lf, field, 1.25, frames);
  ASSERT_EQ(frames.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const Tree& tree = lf.trees[lf.instance_tree[i]];
    const ForestInstance& inst = lf.forest.instances[i];
    const PoseResult alone = pose(tree, field, 1.25, {}, SampleOptions{inst.placement, inst.seed, true});
    EXPECT_EQ(posed_tree(tree, lf.rigs[lf.instance_tree[i]], frames[i]), alone.posed) << i;
  }
  // Identical trees in different places move differently.
  EXPECT_NE(std::memcmp(frames[0].cvs.data(), frames[1].cvs.data(), frames[0].cvs.size() * sizeof(ControlVertex)), 0);

  auto run = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    std::vector<PosedFrame> f;
    pose_forest(lf, field, 2.0, f);
    return f;
  };
  const auto one = run(1), two = run(2);
  for (std::size_t i = 0; i < one.size(); ++i)
    EXPECT_EQ(std::memcmp(one[i].cvs.data(), two[i].cvs.data(), one[i].cvs.size() * sizeof(ControlVertex)), 0);
}

}  // namespace
}  // namespace treekit
