// Tubes of the four reference species (grown by the Weber–Penn generator): every piece a
// closed, outward-oriented 2-manifold with no self-intersections.

#include <gtest/gtest.h>

#include "treekit/mesh_check.h"
#include "treekit/species_params.h"
#include "treekit/tubes.h"
#include "treekit/validate.h"
#include "treekit/weber_penn.h"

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

INSTANTIATE_TEST_SUITE_P(Reference, SpeciesTubes,
                         ::testing::Values("black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"));

}  // namespace
}  // namespace treekit
