// Tubes of the four reference species (grown by the Weber–Penn generator): every piece a
// closed, outward-oriented 2-manifold with no self-intersections.

#include <algorithm>

#include <gtest/gtest.h>
#include <glm/gtc/quaternion.hpp>

#include "treekit/mesh/leaves.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/validate.h"
#include "treekit/tree/weber_penn.h"

namespace treekit {
namespace {

class SpeciesTubes : public ::testing::TestWithParam<const char*> {};

TEST_P(SpeciesTubes, EveryPieceIsAClosedOutwardManifoldWithoutSelfIntersections) {
  GrowOptions grow;
  grow.seed = 7;
  grow.leaves = false;
  const Tree tree = grow_tree(bundled_species_params(GetParam()), grow);
  validate(tree);
  TubeOptions options;
  options.tolerance = 0.005f;
  const TubeMesh tubes = make_tubes(tree, options);
  ASSERT_FALSE(tubes.mesh.empty());
  const MeshCheckReport report = check_mesh(tubes.mesh);
  EXPECT_EQ(report.components.size(), tubes.pieces.size());
  std::size_t stitched = 0;
  for (const TubePiece& p : tubes.pieces) stitched += p.branches.size() > 1 ? 1 : 0;
  for (const ComponentReport& c : report.components) {
    if (c.passed()) continue;
    ADD_FAILURE() << GetParam() << " component " << c.index << ": " << c.problems.front();
    break;
  }
  EXPECT_EQ(report.failed_components(), 0u);
  for (const ComponentReport& c : report.components) EXPECT_EQ(c.genus, 0);
  RecordProperty("triangles", static_cast<int>(tubes.mesh.triangles.size()));
  RecordProperty("stitched_chains", static_cast<int>(stitched));
}

// A grown lobed tree (the oak: Lobes 5, LobeDepth 0.1), turned and moved: its tubes, lobes
// included, and its leaves are the turned and moved ones.
TEST(SpeciesTubes, LobedOakMovedAnyWayGivesTheMovedTubesAndLeaves) {
  GrowOptions grow;
  grow.seed = 3;
  grow.levels = 3;
  const Tree tree = grow_tree(bundled_species_params("ca_black_oak"), grow);
  ASSERT_GT(tree.branches.front().lobes, 0);
  ASSERT_FALSE(tree.leaves.empty());
  const glm::quat q = glm::angleAxis(0.9f, glm::normalize(glm::vec3(0.6f, -1.0f, 0.3f)));
  const glm::vec3 move(12.0f, -7.5f, 1.0f);
  Tree moved = tree;
  for (Branch& b : moved.branches)
    for (ControlVertex& cv : b.cvs) cv.position = q * cv.position + move;
  TubeOptions options;
  options.tolerance = 0.01f;
  options.max_level = 1;
  const TubeMesh a = make_tubes(tree, options);
  const TubeMesh b = make_tubes(moved, options);
  ASSERT_EQ(a.mesh.triangles.size(), b.mesh.triangles.size());
  ASSERT_EQ(a.mesh.positions.size(), b.mesh.positions.size());
  float worst = 0.0f;
  for (std::size_t v = 0; v < a.mesh.positions.size(); ++v)
    worst = std::max(worst, glm::distance(q * a.mesh.positions[v] + move, b.mesh.positions[v]));
  EXPECT_LT(worst, 5e-4f);

  const std::vector<LeafInstance> la = leaf_instances(tree), lb = leaf_instances(moved);
  ASSERT_EQ(la.size(), lb.size());
  float worst_position = 0.0f, worst_axis = 0.0f;
  for (std::size_t i = 0; i < la.size(); ++i) {
    worst_position = std::max(worst_position, glm::distance(q * la[i].position + move, lb[i].position));
    for (const glm::vec3 axis : {glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), glm::vec3(0, 0, 1)})
      worst_axis = std::max(worst_axis, glm::distance(q * (la[i].rotation * axis), lb[i].rotation * axis));
  }
  EXPECT_LT(worst_position, 5e-4f);
  EXPECT_LT(worst_axis, 1e-3f);
}

INSTANTIATE_TEST_SUITE_P(Reference, SpeciesTubes,
                         ::testing::Values("black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"));

}  // namespace
}  // namespace treekit
