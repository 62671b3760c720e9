#include "treekit/tree/pose.h"

#include <cmath>
#include <cstring>
#include <random>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "test_trees.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/validate.h"

namespace treekit {
namespace {

std::vector<glm::vec3> random_bends(std::size_t n, float scale, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<glm::vec3> b(n);
  for (auto& v : b) v = scale * glm::vec3(u(rng), u(rng), u(rng));
  return b;
}

Tree posed_with(const Tree& tree, std::span<const glm::vec3> bends, const PoseOptions& o = {}) {
  const PoseRig rig = make_pose_rig(tree);
  PosedFrame frame;
  pose_with_bends(rig, bends, frame, o);
  return posed_tree(tree, rig, frame);
}

// Angle between each child's tangent at its base and its parent's tangent at parent_u.
std::vector<float> junction_angles(const Tree& tree) {
  std::vector<float> out;
  for (const Branch& b : tree.branches) {
    if (b.parent == kNoParent) continue;
    const Branch& p = tree.branches[static_cast<std::size_t>(find_branch(tree, std::uint32_t(b.parent)))];
    const glm::vec3 tp = evaluate(make_curve(p.cvs), b.parent_u).tangent;
    const glm::vec3 tc = evaluate(make_curve(b.cvs), 0.0f).tangent;
    out.push_back(std::acos(std::clamp(glm::dot(tp, tc), -1.0f, 1.0f)));
  }
  return out;
}

TEST(Pose, ZeroBendsGiveTheRestTreeExactly) {
  const Tree tree = testing::make_test_tree();
  const std::vector<glm::vec3> zero(tree.branches.size(), glm::vec3(0.0f));
  EXPECT_EQ(posed_with(tree, zero), tree);
  EXPECT_EQ(pose(tree, ForceField{}, 3.0).posed, tree);
}

TEST(Pose, RandomBendsKeepEverySegmentLength) {
  const Tree tree = testing::make_test_tree();
  for (unsigned seed = 0; seed < 20; ++seed) {
    const float scale = seed < 10 ? 0.5f : 50.0f;
    const Tree posed = posed_with(tree, random_bends(tree.branches.size(), scale, seed));
    for (std::size_t b = 0; b < tree.branches.size(); ++b)
      for (std::size_t i = 1; i < tree.branches[b].cvs.size(); ++i) {
        const float rest = glm::length(tree.branches[b].cvs[i].position - tree.branches[b].cvs[i - 1].position);
        const float now = glm::length(posed.branches[b].cvs[i].position - posed.branches[b].cvs[i - 1].position);
        ASSERT_NEAR(now / rest, 1.0f, 1e-5f) << "seed " << seed << " branch " << b << " segment " << i;
      }
  }
}

TEST(Pose, EveryChildStartsOnItsPosedParent) {
  const Tree tree = testing::make_test_tree();
  for (bool accumulate : {true, false}) {
    PoseOptions o;
    o.accumulate = accumulate;
    const Tree posed = posed_with(tree, random_bends(tree.branches.size(), 0.8f, 11), o);
    for (const Branch& b : posed.branches) {
      if (b.parent == kNoParent) continue;
      const Branch& p = posed.branches[static_cast<std::size_t>(find_branch(posed, std::uint32_t(b.parent)))];
      const glm::vec3 on_parent = evaluate_position(make_curve(p.cvs), b.parent_u);
      EXPECT_LT(glm::length(b.cvs.front().position - on_parent), 2e-6f) << "branch " << b.id;
    }
    EXPECT_NO_THROW(validate(posed));
  }
}

TEST(Pose, RigidRotationOfTheBaseCarriesTheWholeTree) {
  const Tree tree = testing::make_test_tree();
  PoseOptions o;
  o.base_rotation = glm::angleAxis(0.6f, glm::normalize(glm::vec3(1, 0.3f, 0)));
  const Tree posed = posed_with(tree, std::vector<glm::vec3>(tree.branches.size(), glm::vec3(0.0f)), o);
  const glm::vec3 root = tree.branches[0].cvs[0].position;
  float worst = 0.0f;
  for (std::size_t b = 0; b < tree.branches.size(); ++b)
    for (std::size_t i = 0; i < tree.branches[b].cvs.size(); ++i) {
      const glm::vec3 expected = root + o.base_rotation * (tree.branches[b].cvs[i].position - root);
      worst = std::max(worst, glm::length(posed.branches[b].cvs[i].position - expected));
    }
  EXPECT_LT(worst, 1e-5f);

  // Without accumulation the children keep their rest directions: not rigid.
  o.accumulate = false;
  const Tree loose = posed_with(tree, std::vector<glm::vec3>(tree.branches.size(), glm::vec3(0.0f)), o);
  float moved = 0.0f;
  for (std::size_t b = 0; b < tree.branches.size(); ++b) {
    const glm::vec3 expected = root + o.base_rotation * (tree.branches[b].cvs.back().position - root);
    moved = std::max(moved, glm::length(loose.branches[b].cvs.back().position - expected));
  }
  EXPECT_GT(moved, 0.1f);
}

TEST(Pose, RotatingTreeAndBendsTogetherRotatesThePose) {
  const Tree tree = testing::make_test_tree();
  const glm::quat q = glm::angleAxis(1.1f, glm::normalize(glm::vec3(0.2f, -0.5f, 1.0f)));
  Tree turned = tree;
  for (Branch& b : turned.branches)
    for (ControlVertex& cv : b.cvs) cv.position = q * cv.position;
  auto bends = random_bends(tree.branches.size(), 0.6f, 5);
  auto turned_bends = bends;
  for (auto& b : turned_bends) b = q * b;
  const Tree a = posed_with(tree, bends);
  const Tree b = posed_with(turned, turned_bends);
  for (std::size_t k = 0; k < a.branches.size(); ++k)
    for (std::size_t i = 0; i < a.branches[k].cvs.size(); ++i)
      ASSERT_LT(glm::length(q * a.branches[k].cvs[i].position - b.branches[k].cvs[i].position), 2e-5f);
}

TEST(Pose, AccumulationKeepsJunctionAnglesThatNoAccumulationLoses) {
  const Tree tree = testing::make_test_tree();
  std::vector<glm::vec3> bends(tree.branches.size(), glm::vec3(0.0f));
  bends[0] = glm::vec3(0.8f, 0.3f, 0.0f);  // only the trunk bends: about 40° at its tip
  PoseOptions with, without;
  without.accumulate = false;
  const auto rest = junction_angles(tree);
  const auto acc = junction_angles(posed_with(tree, bends, with));
  const auto no_acc = junction_angles(posed_with(tree, bends, without));
  double change_acc = 0.0, change_no = 0.0;
  for (std::size_t k = 0; k < rest.size(); ++k) {
    change_acc += std::abs(acc[k] - rest[k]);
    change_no += std::abs(no_acc[k] - rest[k]);
  }
  change_acc /= double(rest.size());
  change_no /= double(rest.size());
  RecordProperty("mean_junction_angle_change_accumulated_deg", std::to_string(change_acc * 57.29578));
  RecordProperty("mean_junction_angle_change_unaccumulated_deg", std::to_string(change_no * 57.29578));
  std::printf("mean junction angle change: accumulated %.5f deg, not accumulated %.3f deg\n", change_acc * 57.29578,
              change_no * 57.29578);
  EXPECT_GT(change_no, 0.05);  // several degrees
  EXPECT_LT(change_acc, 0.01 * change_no);
}

TEST(Pose, ForcesFarTooStrongGiveFiniteUnfoldedBranches) {
  const Tree tree = testing::make_test_tree();
  ForceField field;
  field.wind.speed = 5000.0f;  // 1000 × a breeze
  field.wind.direction = glm::normalize(glm::vec3(1, 1, -0.5f));
  for (double t : {0.0, 0.37, 2.5}) {
    const PoseResult r = pose(tree, field, t);
    const PoseRig rig = make_pose_rig(tree);
    for (std::size_t b = 0; b < tree.branches.size(); ++b) {
      const auto& cvs = r.posed.branches[b].cvs;
      for (std::size_t i = 1; i < cvs.size(); ++i) {
        const glm::vec3 d = cvs[i].position - cvs[i - 1].position;
        ASSERT_TRUE(std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.z));
        const glm::vec3 carried = r.branch_orientation[b] * rig.directions[rig.branches[b].first_cv + i];
        ASSERT_GT(glm::dot(glm::normalize(d), carried), 0.0f) << "branch " << b << " segment " << i << " folds back";
        const float rest = rig.lengths[rig.branches[b].first_cv + i];
        ASSERT_NEAR(glm::length(d) / rest, 1.0f, 1e-5f);
      }
    }
    EXPECT_NO_THROW(validate(r.posed));
  }
}

TEST(Pose, ColliderSpherePushesTouchedBranchesOut) {
  const Tree tree = testing::make_test_tree();
  // A sphere through the middle of the first level-1 branch.
  const Branch& target = tree.branches[1];
  const glm::vec3 mid = target.cvs[3].position;
  const Collider sphere{mid + glm::vec3(0.05f, 0.05f, 0.0f), mid + glm::vec3(0.05f, 0.05f, 0.0f), 0.3f};
  PoseOptions o;
  o.colliders = std::span(&sphere, 1);
  const PoseRig rig = make_pose_rig(tree);
  PosedFrame frame;
  pose_with_bends(rig, std::vector<glm::vec3>(tree.branches.size(), glm::vec3(0.0f)), frame, o);
  const Tree posed = posed_tree(tree, rig, frame);
  EXPECT_LE(frame.collision_residual, o.collision.tolerance);
  int touched = 0;
  for (std::size_t b = 0; b < tree.branches.size(); ++b) {
    bool was_inside = false;
    for (std::size_t i = 1; i < tree.branches[b].cvs.size(); ++i)
      was_inside |= signed_distance(sphere, tree.branches[b].cvs[i].position) < tree.branches[b].cvs[i].radius;
    touched += was_inside;
    for (std::size_t i = 1; i < posed.branches[b].cvs.size(); ++i) {
      const ControlVertex& cv = posed.branches[b].cvs[i];
      ASSERT_GE(signed_distance(sphere, cv.position) - cv.radius, -o.collision.tolerance)
          << "branch " << b << " cv " << i;
    }
    for (std::size_t i = 1; i < posed.branches[b].cvs.size(); ++i) {
      const float rest = rig.lengths[rig.branches[b].first_cv + i];
      ASSERT_NEAR(glm::length(posed.branches[b].cvs[i].position - posed.branches[b].cvs[i - 1].position) / rest, 1.0f,
                  1e-5f);
    }
  }
  EXPECT_GE(touched, 1);
  // The refined bends alone reproduce the pose.
  PosedFrame again;
  pose_with_bends(rig, frame.bends, again);
  EXPECT_EQ(posed_tree(tree, rig, again), posed);
}

// Without colliders the branches of a generation are posed four at a time, step by step
// across them; with a collider (here one nowhere near the tree, so it changes no bend) one
// at a time. The two must give the same floats: moderate bends, bends past the exact turn
// limit, a turned base, no accumulation, some branches at rest among moving ones.
TEST(Pose, FourBranchesAtATimeGiveTheFloatsOfOneAtATime) {
  const Tree tree = testing::make_test_tree(7, 3);  // 29 branches: generations not multiples of four
  const PoseRig rig = make_pose_rig(tree);
  const Collider far_away{glm::vec3(1e4f), glm::vec3(1e4f + 1.0f), 0.5f};
  for (unsigned seed = 0; seed < 12; ++seed) {
    std::vector<glm::vec3> bends = random_bends(tree.branches.size(), seed < 6 ? 0.4f : 20.0f, seed);
    if (seed % 3 == 0)
      for (std::size_t b = 0; b < bends.size(); b += 2) bends[b] = glm::vec3(0.0f);
    PoseOptions batched;
    batched.parallel = false;
    if (seed % 4 == 1) batched.base_rotation = glm::angleAxis(0.3f, glm::normalize(glm::vec3(1, 2, 0)));
    if (seed % 4 == 2) batched.accumulate = false;
    PoseOptions single = batched;
    single.colliders = std::span(&far_away, 1);
    PosedFrame a, b;
    pose_with_bends(rig, bends, a, batched);
    pose_with_bends(rig, bends, b, single);
    ASSERT_EQ(a.cvs.size(), b.cvs.size());
    EXPECT_EQ(std::memcmp(a.cvs.data(), b.cvs.data(), a.cvs.size() * sizeof(ControlVertex)), 0) << "seed " << seed;
    EXPECT_EQ(a.orientation, b.orientation) << "seed " << seed;
    EXPECT_EQ(a.bends, b.bends) << "seed " << seed;
    EXPECT_EQ(a.moved, b.moved) << "seed " << seed;
  }
}

TEST(Pose, IdenticalWithOneAndTwoThreads) {
  const Tree tree = testing::make_test_tree(120, 4);  // generations wide enough to run in parallel
  const auto bends = random_bends(tree.branches.size(), 0.7f, 9);
  const PoseRig rig = make_pose_rig(tree);
  auto run = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    PosedFrame f;
    pose_with_bends(rig, bends, f);
    return f;
  };
  const PosedFrame one = run(1), two = run(2);
  ASSERT_EQ(one.cvs.size(), two.cvs.size());
  EXPECT_EQ(std::memcmp(one.cvs.data(), two.cvs.data(), one.cvs.size() * sizeof(ControlVertex)), 0);
  EXPECT_EQ(std::memcmp(one.orientation.data(), two.orientation.data(), one.orientation.size() * sizeof(glm::mat3)), 0);
}

TEST(Pose, LeavesFollowTheirBranches) {
  const Tree tree = testing::make_test_tree();
  const auto rest = posed_leaf_transforms(tree, tree, {});
  ASSERT_EQ(rest.size(), tree.leaves.size());
  for (std::size_t l = 0; l < tree.leaves.size(); ++l) {
    const Leaf& leaf = tree.leaves[l];
    const Branch& b = tree.branches[static_cast<std::size_t>(find_branch(tree, leaf.branch))];
    EXPECT_LT(glm::length(rest[l].position - evaluate_position(make_curve(b.cvs), leaf.u)), 1e-6f);
    EXPECT_EQ(rest[l].scale, leaf.scale);
  }
  // A rigid rotation of the base turns every leaf with the tree.
  PoseOptions o;
  o.base_rotation = glm::angleAxis(0.9f, glm::vec3(0, 1, 0));
  const PoseRig rig = make_pose_rig(tree);
  PosedFrame frame;
  pose_with_bends(rig, std::vector<glm::vec3>(tree.branches.size(), glm::vec3(0.0f)), frame, o);
  const auto turned = posed_leaf_transforms(tree, posed_tree(tree, rig, frame), orientations(frame));
  const glm::vec3 root = tree.branches[0].cvs[0].position;
  for (std::size_t l = 0; l < rest.size(); ++l) {
    EXPECT_LT(glm::length(turned[l].position - (root + o.base_rotation * (rest[l].position - root))), 1e-5f);
    const glm::quat expected = o.base_rotation * rest[l].orientation;
    EXPECT_GT(std::abs(glm::dot(turned[l].orientation, expected)), 1.0f - 1e-5f) << l;
  }
}

TEST(Pose, RestLeavesOfAMovedTreeAreTheMovedLeaves) {
  // The rest frames a leaf's orientation is read in follow the tree, not the world axes.
  const Tree tree = testing::make_test_tree();
  const auto rest = posed_leaf_transforms(tree, tree, {});
  const glm::quat q = glm::angleAxis(2.0f, glm::normalize(glm::vec3(0.5f, -0.25f, 1.0f)));
  const glm::vec3 move(4.0f, 1.0f, -2.0f);
  Tree moved = tree;
  for (Branch& b : moved.branches)
    for (ControlVertex& cv : b.cvs) cv.position = q * cv.position + move;
  const auto turned = posed_leaf_transforms(moved, moved, {});
  ASSERT_EQ(turned.size(), rest.size());
  for (std::size_t l = 0; l < rest.size(); ++l) {
    EXPECT_LT(glm::length(turned[l].position - (q * rest[l].position + move)), 1e-4f) << l;
    EXPECT_GT(std::abs(glm::dot(turned[l].orientation, q * rest[l].orientation)), 1.0f - 1e-6f) << l;
  }
}

}  // namespace
}  // namespace treekit
