// Tubes and leaves of a clump (several stems rooted side by side, touching at the root):
// every stem's pieces closed and proven, each stem meshed as it would be alone.

#include <set>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "../support/test_trees.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/meshops/tube_check.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/stems.h"

namespace treekit {
namespace {

TubeOptions coarse() {
  TubeOptions o;
  o.tolerance = 0.003f;
  return o;
}

TEST(ClumpTubes, EveryPieceIsClosedManifoldAndPassesCheck) {
  for (float spread : {0.03f, 1.0f}) {  // touching at the root, and standing apart
    const Tree tree = testing::make_clump_tree({.base_spread = spread});
    const TubeMesh tubes = make_tubes(tree, coarse());
    // No branch continues another: one piece per branch, every stem's included.
    ASSERT_EQ(tubes.pieces.size(), tree.branches.size());
    const MeshCheckReport report = check_mesh(tubes.mesh);
    EXPECT_TRUE(report.passed()) << to_json(report);
    ASSERT_EQ(report.components.size(), tree.branches.size());
    for (const ComponentReport& c : report.components) {
      EXPECT_TRUE(c.passed()) << "component " << c.index << ": " << (c.problems.empty() ? "" : c.problems.front());
      EXPECT_EQ(c.genus, 0);
    }
    TubeCheckOptions every;
    every.search_every_piece = true;
    const TubeCheckResult proof = check_tubes(tree, tubes, every);
    EXPECT_TRUE(proof.passed) << proof.piece << ": " << proof.problem;

    // Every stem's root has a piece of its own, on the ground where the stem stands.
    const std::vector<std::uint32_t> roots = stem_roots(tree);
    std::set<std::uint32_t> rooted;
    for (const TubePiece& p : tubes.pieces) rooted.insert(p.branches.front());
    for (std::uint32_t r : roots) EXPECT_TRUE(rooted.count(r)) << "stem " << r;
  }
}

// A stem's tubes do not depend on the other stems: what stem k gets in the clump is exactly
// what it gets meshed alone (side counts, rings and frames come from its own branches).
TEST(ClumpTubes, EachStemIsMeshedAsItWouldBeAlone) {
  const Tree tree = testing::make_clump_tree();
  const TubeMesh all = make_tubes(tree, coarse());
  const std::vector<StemTree> stems = split_stems(tree);
  for (std::size_t k = 0; k < stems.size(); ++k) {
    const TubeMesh alone = make_tubes(stems[k].tree, coarse());
    std::vector<glm::vec3> in_clump, by_itself;
    for (const TubePiece& p : all.pieces) {
      if (std::find(stems[k].branches.begin(), stems[k].branches.end(), p.branches.front()) == stems[k].branches.end())
        continue;
      in_clump.insert(in_clump.end(), all.mesh.positions.begin() + p.first_vertex,
                      all.mesh.positions.begin() + p.first_vertex + p.vertex_count);
    }
    for (const TubePiece& p : alone.pieces)
      by_itself.insert(by_itself.end(), alone.mesh.positions.begin() + p.first_vertex,
                       alone.mesh.positions.begin() + p.first_vertex + p.vertex_count);
    EXPECT_EQ(in_clump, by_itself) << "stem " << k;
    EXPECT_GT(by_itself.size(), 0u);
  }
}

TEST(ClumpTubes, LeavesSitOnTheirOwnStemsBranches) {
  const Tree tree = testing::make_clump_tree();
  const std::vector<LeafInstance> leaves = leaf_instances(tree);
  ASSERT_EQ(leaves.size(), tree.leaves.size());
  for (const LeafInstance& l : leaves) {
    const Leaf& leaf = tree.leaves[l.leaf];
    const Branch& b = tree.branches[leaf.branch];
    EXPECT_LT(glm::length(l.position - evaluate_position(make_curve(b.cvs), leaf.u)), 1e-5f) << "leaf " << l.leaf;
  }
}

}  // namespace
}  // namespace treekit
