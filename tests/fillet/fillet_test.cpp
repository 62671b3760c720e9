#include "treekit/fillet/fillet.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "test_trees.h"

namespace treekit {
namespace {

// A vertical trunk with one branch leaving it at a right angle and one at 45°.
Tree tee() {
  Tree tree;
  Branch trunk;
  trunk.cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 3.0f, 4, 0.2f, 0.15f);
  tree.branches.push_back(trunk);
  tree.branches.push_back(testing::make_child(tree, 0, 0.4f, {1, 0, 0}, 1.2f, 4, 0.5f));
  tree.branches.push_back(testing::make_child(tree, 0, 0.7f, {-1, 0.2f, 1}, 1.2f, 4, 0.5f));
  for (Branch& b : tree.branches) b.cvs.back().radius = 0.05f;  // stay voxelized to the tip
  return tree;
}

BranchUnion tee_union() {
  BranchUnionOptions options;
  options.voxel = 0.02f;
  return make_branch_union(tee(), options);
}

TEST(Fillet, SmoothMinOnlyAddsMaterialAndOnlyNearTheCrease) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  for (int i = 0; i < 1000; ++i) {
    const float a = value(rng), b = value(rng), k = 0.5f * (value(rng) + 1.0f);
    const float s = smooth_min(a, b, k);
    EXPECT_LE(s, std::min(a, b));
    EXPECT_GE(s, std::min(a, b) - 0.25f * k - 1e-6f);
    if (std::abs(a - b) >= k) {
      EXPECT_EQ(s, std::min(a, b));
    }
  }
}

TEST(Fillet, CreaseLiesOnBothSurfacesAroundEachChild) {
  const BranchUnion u = tee_union();
  ASSERT_EQ(u.shapes.size(), 3u);
  const std::vector<JunctionFillet> fillets = make_junction_fillets(u);
  ASSERT_EQ(fillets.size(), 2u);
  for (const JunctionFillet& f : fillets) {
    EXPECT_EQ(f.crease.size(), 32u);
    EXPECT_NEAR(f.size, f.child_radius, 1e-6f);  // fillet 1.0 × child radius, nothing in the way
    // The child tapers from half its parent's radius: where it leaves the parent it is a little thinner.
    EXPECT_GT(f.child_radius, 0.06f);
    EXPECT_LT(f.child_radius, 0.5f * 0.2f);
    for (const glm::vec3& p : f.crease) {
      EXPECT_NEAR(shape_distance(u, f.child_shape, p), 0.0f, 1e-3f);
      EXPECT_NEAR(shape_distance(u, f.parent_shape, p), 0.0f, 1e-3f);
      EXPECT_FLOAT_EQ(fillet_weight(f, p), 1.0f);
      // The blend stands off the crease by k/4 there (a = b = 0).
      EXPECT_NEAR(fillet_distance(u, f, p), -0.25f * f.size, 2e-3f);
    }
  }
}

TEST(Fillet, AddsMaterialOnlyWithinTwoFilletSizesOfTheCrease) {
  const BranchUnion u = tee_union();
  const std::vector<JunctionFillet> fillets = make_junction_fillets(u);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> x(-1.0f, 1.0f), z(0.0f, 3.0f);
  int changed = 0;
  for (int i = 0; i < 20000; ++i) {
    const glm::vec3 p(x(rng), 0.5f * x(rng), z(rng));
    const float plain = union_distance(u, p);
    const float filleted = filleted_union_distance(u, fillets, p);
    EXPECT_LE(filleted, plain);
    if (filleted < plain) {
      ++changed;
      float nearest = 1e9f;
      for (const JunctionFillet& f : fillets) nearest = std::min(nearest, crease_distance(f, p) / f.size);
      EXPECT_LE(nearest, 2.0f + 1e-4f);
    }
  }
  EXPECT_GT(changed, 50);
}

TEST(Fillet, ShrinksToKeepClearOfANeighbour) {
  Tree tree = tee();
  // A second trunk standing just beside the first junction's crease.
  Branch other;
  other.id = 3;
  other.cvs = testing::make_curve_cvs({0.35f, 0.25f, 0.0f}, {0, 0, 1}, 3.0f, 4, 0.1f, 0.1f);
  tree.branches.push_back(other);
  BranchUnionOptions options;
  options.voxel = 0.02f;
  const BranchUnion u = make_branch_union(tree, options);
  const std::vector<JunctionFillet> fillets = make_junction_fillets(u);
  ASSERT_EQ(fillets.size(), 2u);
  const JunctionFillet& near = fillets[0].child_radius > 0 && fillets[0].crease[0].z < 1.5f ? fillets[0] : fillets[1];
  EXPECT_LT(near.size, near.requested_size);
  // The blend never reaches the neighbour.
  const std::uint32_t neighbour = static_cast<std::uint32_t>(u.shape_of_branch[3]);
  for (float t = 0.0f; t < 1.0f; t += 0.01f)
    for (const glm::vec3& c : near.crease) {
      const glm::vec3 p = c + t * (glm::vec3(0.35f, 0.25f, c.z) - c);
      if (shape_distance(u, neighbour, p) < 0.0f) {
        EXPECT_FLOAT_EQ(fillet_weight(near, p), 0.0f);
      }
    }
}

// A trunk 2 m tall, tapering from 0.15 to 0.12 m.
Tree trunk_for_clones() {
  Tree tree;
  Branch trunk;
  trunk.cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 2.0f, 4, 0.15f, 0.12f);
  tree.branches.push_back(trunk);
  return tree;
}

// A clone continuing the trunk from its tip, turned by `degrees` towards +x (in x-z).
Branch clone_of_trunk(const Tree& tree, float degrees, float tip_radius) {
  Branch clone;
  clone.id = static_cast<std::uint32_t>(tree.branches.size());
  clone.parent = 0;
  clone.parent_u = 1.0f;
  clone.continues_parent = true;
  const float a = degrees * 3.14159265f / 180.0f;
  clone.cvs = testing::make_curve_cvs(tree.branches[0].cvs.back().position, {std::sin(a), 0, std::cos(a)}, 1.5f, 4,
                                      0.12f, tip_radius);
  return clone;
}

// A split: the trunk ends and two clones continue from its tip, 25° either side.
Tree fork() {
  Tree tree = trunk_for_clones();
  for (float degrees : {25.0f, -25.0f}) tree.branches.push_back(clone_of_trunk(tree, degrees, 0.06f));
  return tree;
}

// Regression: the crotch between the two clones of a split was a bare crease (dihedral
// angles over 100° on the CA black oak); each later clone now gets a fillet against each
// earlier one, as well as against the branch they split from.
TEST(Fillet, TheCrotchOfASplitIsFilleted) {
  BranchUnionOptions options;
  options.voxel = 0.01f;
  const BranchUnion u = make_branch_union(fork(), options);
  ASSERT_EQ(u.shapes.size(), 3u);
  const std::vector<JunctionFillet> fillets = make_junction_fillets(u);
  const auto crotch =
      std::find_if(fillets.begin(), fillets.end(), [](const JunctionFillet& f) { return f.between_siblings; });
  ASSERT_NE(crotch, fillets.end());
  EXPECT_EQ(crotch->child_shape, 2u);
  EXPECT_EQ(crotch->parent_shape, 1u);
  EXPECT_GT(crotch->size, 0.5f * crotch->requested_size);  // the trunk they share is no obstacle
  // Material is added in the crotch: above the fork, midway between the clones, the
  // filleted surface is closer than the plain union's.
  const glm::vec3 between = fork().branches[0].cvs.back().position + glm::vec3(0, 0, 0.35f);
  EXPECT_LT(filleted_union_distance(u, fillets, between), union_distance(u, between) - 0.1f * crotch->size);
  // And nowhere on the outside of the clones, far from the crotch.
  const glm::vec3 outside = u.pieces[u.shapes[1].first_piece + u.shapes[1].piece_count - 1].b + glm::vec3(0.2f, 0, 0);
  EXPECT_EQ(filleted_union_distance(u, fillets, outside), union_distance(u, outside));
}

// A branch continued end to end by one clone, bent by `degrees` at the joint.
Tree bent_chain(float degrees) {
  Tree tree = trunk_for_clones();
  tree.branches.push_back(clone_of_trunk(tree, degrees, 0.08f));
  return tree;
}

// Regression: a clone continuing its parent shares its surface on the outside of the bend,
// where a blend of two coinciding distances swells the joint by up to k/4; with k the
// full child radius every joint of a chain became a knuckle. The collar now follows the
// bend: none for a straight continuation, growing with the angle.
TEST(Fillet, AContinuationsCollarFollowsItsBend) {
  BranchUnionOptions options;
  options.voxel = 0.01f;
  const auto collar = [&](float degrees) {
    const BranchUnion u = make_branch_union(bent_chain(degrees), options);
    float size = 0.0f;
    for (const JunctionFillet& f : make_junction_fillets(u)) size = std::max(size, f.size);
    return size;
  };
  EXPECT_LT(collar(0.0f), 1e-3f);
  const float gentle = collar(10.0f), sharp = collar(40.0f);
  EXPECT_GT(gentle, 0.0f);
  EXPECT_LT(gentle, sharp);
  EXPECT_LT(sharp, 0.12f);  // less than the child's radius, a lateral child's collar
  // The swelling on the outside of a gentle bend: under 0.15 radii (it was a quarter).
  const BranchUnion u = make_branch_union(bent_chain(10.0f), options);
  const std::vector<JunctionFillet> fillets = make_junction_fillets(u);
  const glm::vec3 outside = bent_chain(10.0f).branches[0].cvs.back().position + glm::vec3(-0.12f, 0, 0);
  EXPECT_GT(filleted_union_distance(u, fillets, outside), union_distance(u, outside) - 0.15f * 0.12f);
}

TEST(Fillet, ZeroFilletMeansNone) {
  FilletOptions options;
  options.fillet = 0.0f;
  EXPECT_TRUE(make_junction_fillets(tee_union(), options).empty());
}

}  // namespace
}  // namespace treekit
