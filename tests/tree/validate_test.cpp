#include "treekit/tree/validate.h"

#include <cmath>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_trees.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using ::testing::HasSubstr;

std::string first_problem(const Tree& tree) {
  const auto problems = find_problems(tree);
  return problems.empty() ? std::string("(valid)") : problems.front();
}

TEST(Validate, AcceptsAWellFormedTree) {
  const Tree tree = testing::make_test_tree();
  EXPECT_TRUE(find_problems(tree).empty()) << first_problem(tree);
  EXPECT_NO_THROW(validate(tree));
}

TEST(Validate, RejectsNaNPosition) {
  Tree tree = testing::make_test_tree();
  tree.branches[2].cvs[3].position.y = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THAT(first_problem(tree), HasSubstr("branch 2: cvs[3].y: not a finite number"));
}

TEST(Validate, RejectsNegativeRadius) {
  Tree tree = testing::make_test_tree();
  tree.branches[1].cvs[2].radius = -0.01f;
  EXPECT_THAT(first_problem(tree), HasSubstr("branch 1: cvs[2].radius: negative"));
}

TEST(Validate, RejectsZeroLengthSegment) {
  Tree tree = testing::make_test_tree();
  tree.branches[0].cvs[4].position = tree.branches[0].cvs[3].position;
  EXPECT_THAT(first_problem(tree), HasSubstr("branch 0: cvs[4]: zero-length segment"));
}

TEST(Validate, RejectsCycle) {
  Tree tree = testing::make_test_tree(2, 1);
  tree.branches[0].parent = 2;  // trunk's parent is a twig of its own
  EXPECT_THAT(first_problem(tree), HasSubstr("cycle"));
}

TEST(Validate, RejectsSelfParent) {
  Tree tree = testing::make_test_tree(2, 1);
  tree.branches[1].parent = 1;
  EXPECT_THAT(first_problem(tree), HasSubstr("branch 1: parent: cycle (branch is its own parent)"));
}

TEST(Validate, RejectsMissingParent) {
  Tree tree = testing::make_test_tree();
  tree.branches[3].parent = 999;
  EXPECT_THAT(first_problem(tree), HasSubstr("branch 3: parent: no branch has id 999"));
}

TEST(Validate, RejectsDuplicateIds) {
  Tree tree = testing::make_test_tree();
  tree.branches[3].id = 7;
  tree.branches[4].id = 7;
  EXPECT_THAT(first_problem(tree), HasSubstr("duplicate id"));
}

TEST(Validate, RejectsParentUOutsideUnitInterval) {
  Tree tree = testing::make_test_tree();
  tree.branches[1].parent_u = 1.5f;
  EXPECT_THAT(first_problem(tree), HasSubstr("branch 1: parent_u: 1.5 is outside [0, 1]"));
}

TEST(Validate, RejectsChildNotStartingOnItsParent) {
  Tree tree = testing::make_test_tree();
  tree.branches[1].cvs[0].position.x += 0.05f;
  EXPECT_THAT(first_problem(tree), HasSubstr("branch 1: cvs[0]: does not start on its parent (branch 0"));
}

TEST(Validate, RejectsBranchWithOneCv) {
  Tree tree = testing::make_test_tree();
  tree.branches[5].cvs.resize(1);
  EXPECT_THAT(first_problem(tree), HasSubstr("branch 5: cvs: needs at least 2 control vertices"));
}

TEST(Validate, RejectsAbsurdCoordinates) {
  Tree tree = testing::make_test_tree();
  tree.branches[0].cvs[1].position.z = 1e9f;
  EXPECT_THAT(first_problem(tree), HasSubstr("beyond the largest accepted coordinate"));
}

TEST(Validate, RejectsContinuationNotAtParentEnd) {
  Tree tree = testing::make_test_tree();
  tree.branches[1].continues_parent = true;
  EXPECT_THAT(first_problem(tree), HasSubstr("a continuation must start at the parent's end"));
}

TEST(Validate, RejectsLeafOnMissingBranch) {
  Tree tree = testing::make_test_tree();
  tree.leaves[0].branch = 4242;
  EXPECT_THAT(first_problem(tree), HasSubstr("leaf 0: branch: no branch has id 4242"));
}

TEST(Validate, RejectsLeafWithNonUnitOrientation) {
  Tree tree = testing::make_test_tree();
  tree.leaves[1].orientation = glm::quat(2, 0, 0, 0);
  EXPECT_THAT(first_problem(tree), HasSubstr("leaf 1: orientation: not a unit quaternion"));
}

TEST(Validate, ThrowsWithTheSourceNameAndCountsTheRest) {
  Tree tree = testing::make_test_tree();
  tree.branches[1].cvs[2].radius = -1.0f;
  tree.branches[2].cvs[2].radius = -1.0f;
  try {
    validate(tree, "oak.tree");
    FAIL() << "expected InvalidTree";
  } catch (const InvalidTree& e) {
    EXPECT_THAT(e.what(), HasSubstr("oak.tree: branch 1: cvs[2].radius: negative"));
    EXPECT_THAT(e.what(), HasSubstr("(and 1 more)"));
  }
}

}  // namespace
}  // namespace treekit
