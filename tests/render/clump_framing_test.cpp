// Framing a clump: the automatic camera holds every stem, at rest and in a breeze, whether
// the stems touch at the root or stand metres apart; a junction close-up works on any stem.

#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>
#include <glm/geometric.hpp>

#include "render_shapes.h"
#include "test_trees.h"
#include "treekit/render/camera.h"
#include "treekit/render/render_input.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/stems.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

constexpr const char* kBreeze = R"({"format": "treekit-forces", "version": 1, "seed": 1,
  "wind": {"direction": [1.0, 0.35, 0.0], "speed": 5.0}})";

using testing::project;

class ClumpFraming : public ::testing::TestWithParam<float> {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("treekit_clump_framing_" + std::to_string(::getpid()) + "_" + std::to_string(int(GetParam() * 100)));
    std::filesystem::create_directories(dir_);
    tree_ = testing::make_clump_tree({.base_spread = GetParam()});
    write_tree(tree_, dir_ / "clump.tree");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path dir_;
  Tree tree_;
};

TEST_P(ClumpFraming, TheCameraHoldsEveryStemsBounds) {
  const RenderInput input = read_render_input(dir_ / "clump.tree");
  const ForceField breeze = forces_from_json(kBreeze);
  for (const ForceField* forces : {static_cast<const ForceField*>(nullptr), &breeze}) {
    const double time = 1.3;
    const Tree shown = input_tree(input, forces, time);
    const Box3 box = input_bounds(input, forces, time);
    for (View view : {View::Front, View::Side, View::Top, View::ThreeQuarter})
      for (float aspect : {0.75f, 1.5f}) {
        SCOPED_TRACE(::testing::Message() << view_name(view) << " aspect " << aspect << (forces ? " posed" : ""));
        FramingOptions options;
        options.view = view;
        const Camera cam = frame_box(box, aspect, options);
        float extent = 0.0f;
        const std::vector<StemTree> stems = split_stems(shown);
        ASSERT_EQ(stems.size(), 5u);
        for (std::size_t k = 0; k < stems.size(); ++k) {
          const TreeBounds b = bounds(stems[k].tree);
          for (int i = 0; i < 8; ++i) {
            const glm::vec3 p((i & 1) ? b.max.x : b.min.x, (i & 2) ? b.max.y : b.min.y, (i & 4) ? b.max.z : b.min.z);
            const glm::vec2 s = project(cam, aspect, p);
            EXPECT_LE(std::abs(s.x), 0.9f + 1e-3f) << "stem " << k;
            EXPECT_LE(std::abs(s.y), 0.9f + 1e-3f) << "stem " << k;
            extent = std::max({extent, std::abs(s.x), std::abs(s.y)});
          }
        }
        // And not from afar: the stems together come near the margin (the box also holds the
        // leaves' reach).
        EXPECT_GT(extent, 0.65f);
      }
  }
}

INSTANTIATE_TEST_SUITE_P(TouchingAndApart, ClumpFraming, ::testing::Values(0.03f, 3.0f));

TEST(ClumpJunction, AnyStemsJunctionCanBeFramedAndARootHasNone) {
  const Tree tree = testing::make_clump_tree();
  for (std::uint32_t r : stem_roots(tree)) {
    EXPECT_THROW(frame_junction(tree, tree.branches[r].id, 1.0f), InvalidParameter) << "stem " << r;
    const Branch& child = tree.branches[r + 1];  // its first child
    ASSERT_EQ(child.parent, std::int32_t(tree.branches[r].id));
    const Camera cam = frame_junction(tree, child.id, 1.0f);
    // Aimed at this stem's junction, not at another stem's.
    EXPECT_LT(glm::length(cam.target - child.cvs.front().position), 0.2f) << "stem " << r;
  }
}

}  // namespace
}  // namespace treekit
