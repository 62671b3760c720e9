#include "treekit/meshops/tube_check.h"

#include <gtest/gtest.h>

#include "test_trees.h"

namespace treekit {
namespace {

TEST(TubeCheck, PassesTheTubesOfATree) {
  const Tree tree = testing::make_test_tree();
  const TubeMesh tubes = make_tubes(tree);
  const TubeCheckResult r = check_tubes(tree, tubes, {.search_every_piece = true});
  EXPECT_TRUE(r.passed) << r.piece << ": " << r.problem;
}

// A hole in one piece fails the proof and names that piece's branches.
TEST(TubeCheck, NamesThePieceWithAHole) {
  const Tree tree = testing::make_test_tree();
  TubeMesh tubes = make_tubes(tree);
  ASSERT_GE(tubes.pieces.size(), 2u);
  const TubePiece& last = tubes.pieces.back();
  tubes.mesh.triangles.erase(tubes.mesh.triangles.begin() + last.first_triangle + last.triangle_count / 2);
  const TubeCheckResult r = check_tubes(tree, tubes);
  ASSERT_FALSE(r.passed);
  std::string expected = last.branches.size() > 1 ? "branches " : "branch ";
  expected += std::to_string(tree.branches[last.branches.front()].id);
  EXPECT_EQ(r.piece.rfind(expected, 0), 0u) << r.piece;
  EXPECT_FALSE(r.problem.empty());
}

// Two pieces pushed into each other: found when every piece is searched, and, being
// straight, skipped by the default search (which relies on straight pieces never folding).
TEST(TubeCheck, SearchesStraightPiecesOnlyWhenAsked) {
  const Tree tree = testing::make_test_tree();
  TubeMesh tubes = make_tubes(tree);
  const TubePiece& piece = tubes.pieces.back();
  ASSERT_LT(piece.turning, 1.5f);
  // Fold the piece's far half back through its near half.
  const std::uint32_t mid = piece.first_vertex + piece.vertex_count / 2;
  const glm::vec3 pivot = tubes.mesh.positions[mid];
  for (std::uint32_t v = mid; v < piece.first_vertex + piece.vertex_count; ++v)
    tubes.mesh.positions[v] = pivot - (tubes.mesh.positions[v] - pivot) * 0.5f;
  EXPECT_FALSE(check_tubes(tree, tubes, {.search_every_piece = true}).passed);
  EXPECT_TRUE(check_tubes(tree, tubes).passed);
}

}  // namespace
}  // namespace treekit
