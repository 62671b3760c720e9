// Trees with several stems (a clump): the test clump itself, splitting a tree into stems,
// the figures per stem (compute_stats, and what a .tree file's summary gives for them), and
// posing, where every stem is carried by its own root.

#include "treekit/tree/stems.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "test_trees.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/tree_stats.h"
#include "treekit/tree/validate.h"

namespace treekit {
namespace {

constexpr const char* kBreeze = R"({"format": "treekit-forces", "version": 1, "seed": 1,
  "wind": {"direction": [1.0, 0.35, 0.0], "speed": 5.0}})";

// The highest CV of each stem, found by walking parents, independently of stems.cpp.
std::vector<float> stem_tops(const Tree& tree, const std::vector<std::uint32_t>& roots) {
  std::vector<float> top(roots.size(), -1e30f);
  for (const Branch& b : tree.branches) {
    std::int32_t i = find_branch(tree, b.id);
    while (tree.branches[static_cast<std::size_t>(i)].parent != kNoParent)
      i = find_branch(tree, static_cast<std::uint32_t>(tree.branches[static_cast<std::size_t>(i)].parent));
    const auto k = static_cast<std::size_t>(std::find(roots.begin(), roots.end(), std::uint32_t(i)) - roots.begin());
    for (const ControlVertex& cv : b.cvs) top[k] = std::max(top[k], cv.position.z);
  }
  return top;
}

TEST(ClumpTree, FiveStemsRootedAtTheOriginTiltedOutwardAndTouching) {
  const Tree tree = testing::make_clump_tree();
  EXPECT_NO_THROW(validate(tree, "clump"));
  for (std::size_t i = 0; i < tree.branches.size(); ++i) {
    EXPECT_EQ(tree.branches[i].id, i);
    if (tree.branches[i].parent != kNoParent) {
      EXPECT_LT(std::size_t(tree.branches[i].parent), i);
    }
  }
  const std::vector<std::uint32_t> roots = stem_roots(tree);
  ASSERT_EQ(roots.size(), 5u);
  std::vector<glm::vec3> bases;
  for (std::uint32_t r : roots) {
    const Branch& stem = tree.branches[r];
    EXPECT_EQ(stem.level, 0);
    const glm::vec3 base = stem.cvs.front().position;
    EXPECT_EQ(base.z, 0.0f);
    EXPECT_LT(glm::length(base), 0.05f);
    const glm::vec3 axis = glm::normalize(stem.cvs[1].position - base);
    const float tilt = std::acos(axis.z) * 180.0f / 3.14159265f;
    EXPECT_GT(tilt, 9.0f);
    EXPECT_LT(tilt, 32.0f);
    // Outward: the stem leans away from the origin.
    EXPECT_GT(glm::dot(glm::vec2(axis), glm::vec2(base)), 0.0f);
    bases.push_back(base);
  }
  // Neighbouring stems overlap at the root (bases nearer than two base radii).
  for (std::size_t k = 0; k < bases.size(); ++k)
    EXPECT_LT(glm::length(bases[k] - bases[(k + 1) % bases.size()]), 2.0f * 0.04f);
  EXPECT_EQ(tree.leaves.size(), tree.branches.size() - roots.size());
}

TEST(Stems, SplitGivesEachStemWithItsChildrenAndLeaves) {
  const Tree tree = testing::make_clump_tree();
  const std::vector<StemTree> stems = split_stems(tree);
  ASSERT_EQ(stems.size(), 5u);
  const std::vector<std::uint32_t> of = stem_of_branch(tree, build_topology(tree));
  std::size_t branches = 0, leaves = 0;
  for (std::size_t k = 0; k < stems.size(); ++k) {
    const StemTree& s = stems[k];
    EXPECT_NO_THROW(validate(s.tree, "stem"));
    EXPECT_EQ(stem_roots(s.tree).size(), 1u);
    // Stem k has 2 children when k is even, 3 when odd, and a leaf on every child.
    EXPECT_EQ(s.tree.branches.size(), 3u + k % 2) << k;
    EXPECT_EQ(s.tree.leaves.size(), 2u + k % 2) << k;
    for (std::size_t i = 0; i < s.branches.size(); ++i) {
      EXPECT_EQ(s.tree.branches[i], tree.branches[s.branches[i]]);
      EXPECT_EQ(of[s.branches[i]], k);
    }
    branches += s.tree.branches.size();
    leaves += s.tree.leaves.size();
  }
  EXPECT_EQ(branches, tree.branches.size());
  EXPECT_EQ(leaves, tree.leaves.size());
}

TEST(Stems, StatsCountEveryStemApart) {
  const Tree tree = testing::make_clump_tree();
  const TreeStats s = compute_stats(tree);
  const std::vector<std::uint32_t> roots = stem_roots(tree);
  ASSERT_EQ(s.stems.size(), 5u);
  const std::vector<float> tops = stem_tops(tree, roots);
  for (std::size_t k = 0; k < roots.size(); ++k) {
    const Branch& root = tree.branches[roots[k]];
    const StemStats& st = s.stems[k];
    EXPECT_EQ(st.root, root.id);
    EXPECT_EQ(st.branches, 3u + k % 2) << k;
    EXPECT_EQ(st.leaves, 2u + k % 2) << k;
    EXPECT_EQ(st.base, root.cvs.front().position);
    EXPECT_EQ(st.base_radius, root.cvs.front().radius);
    EXPECT_EQ(st.height, tops[k] - root.cvs.front().position.z) << k;
  }
  // Each stem is shorter than the last and leans further: the heights all differ.
  for (std::size_t k = 1; k < s.stems.size(); ++k) EXPECT_LT(s.stems[k].height, s.stems[k - 1].height);
  EXPECT_EQ(s.height, *std::max_element(tops.begin(), tops.end()));
}

TEST(Stems, OneTrunkIsOneStemHoldingTheWholeTree) {
  const Tree tree = testing::make_test_tree();
  const TreeStats s = compute_stats(tree);
  ASSERT_EQ(s.stems.size(), 1u);
  EXPECT_EQ(s.stems[0].root, 0u);
  EXPECT_EQ(s.stems[0].branches, s.branches);
  EXPECT_EQ(s.stems[0].cvs, s.cvs);
  EXPECT_EQ(s.stems[0].leaves, s.leaves);
  EXPECT_EQ(s.stems[0].height, s.height);
  EXPECT_EQ(s.stems[0].base_radius, s.trunk_base_radius);
}

TEST(Stems, StatsOfABrokenHierarchyLeaveItsBranchesOut) {
  // encode_tree computes the figures of whatever it is given: a cycle must not hang or throw.
  Tree tree = testing::make_clump_tree();
  // Stem 1 is branch 3 with children 4, 5 and 6: 4 and 5 made each other's parent.
  ASSERT_EQ(tree.branches[4].parent, 3);
  ASSERT_EQ(tree.branches[6].parent, 3);
  tree.branches[4].parent = 5;
  tree.branches[5].parent = 4;
  const TreeStats s = compute_stats(tree);
  ASSERT_EQ(s.stems.size(), 5u);
  EXPECT_EQ(s.stems[1].branches, 2u);
  std::size_t counted = 0;
  for (const StemStats& st : s.stems) counted += st.branches;
  EXPECT_EQ(counted, tree.branches.size() - 2);
}

// The figures a .tree file's summary gives for its stems are compute_stats' (one stem), and a
// clump's file is decoded instead (the summary holds no figures per stem).
TEST(Stems, FileSummaryGivesTheStemOfOneTrunkAndDecodesAClump) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("treekit_stems_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  std::filesystem::create_directories(dir);
  const Tree one = testing::make_test_tree();
  write_tree(one, dir / "one.tree");
  const auto summary = read_tree_summary(dir / "one.tree");
  ASSERT_TRUE(summary.has_value());
  const TreeStats direct = compute_stats(one);
  ASSERT_EQ(summary->stats.stems.size(), 1u);
  const StemStats &a = summary->stats.stems[0], &b = direct.stems[0];
  EXPECT_EQ(a.root, b.root);
  EXPECT_EQ(a.branches, b.branches);
  EXPECT_EQ(a.cvs, b.cvs);
  EXPECT_EQ(a.leaves, b.leaves);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.base_radius, b.base_radius);
  EXPECT_EQ(a.base, b.base);

  write_tree(testing::make_clump_tree(), dir / "clump.tree");
  EXPECT_FALSE(read_tree_summary(dir / "clump.tree").has_value());
  std::filesystem::remove_all(dir);
}

TEST(Stems, PosingAClumpInABreezeKeepsSegmentsAndRootsAndMovesEveryStem) {
  const Tree tree = testing::make_clump_tree();
  const ForceField breeze = forces_from_json(kBreeze);
  const std::vector<std::uint32_t> roots = stem_roots(tree);
  for (double t : {0.5, 1.7, 3.0}) {
    const PoseResult result = pose(tree, breeze, t);
    const Tree& posed = result.posed;
    EXPECT_NO_THROW(validate(posed, "posed clump"));  // every child still starts on its parent
    for (std::size_t b = 0; b < tree.branches.size(); ++b)
      for (std::size_t i = 1; i < tree.branches[b].cvs.size(); ++i) {
        const float rest = glm::length(tree.branches[b].cvs[i].position - tree.branches[b].cvs[i - 1].position);
        const float now = glm::length(posed.branches[b].cvs[i].position - posed.branches[b].cvs[i - 1].position);
        EXPECT_NEAR(now, rest, 1e-5f * rest) << "branch " << b << " segment " << i;
      }
    for (std::uint32_t r : roots) {
      EXPECT_EQ(posed.branches[r].cvs.front().position, tree.branches[r].cvs.front().position) << "stem " << r;
      // Each stem sways on its own root: its tip moves downwind.
      const glm::vec3 moved = posed.branches[r].cvs.back().position - tree.branches[r].cvs.back().position;
      EXPECT_GT(glm::length(moved), 1e-3f) << "stem " << r << " at t = " << t;
      EXPECT_GT(moved.x, 0.0f) << "stem " << r << " at t = " << t;
    }
  }
}

TEST(Stems, ABaseRotationTurnsEveryStemAboutItsOwnRoot) {
  const Tree tree = testing::make_clump_tree();
  PoseOptions o;
  o.base_rotation = glm::angleAxis(0.2f, glm::vec3(0, 1, 0));
  const PoseRig rig = make_pose_rig(tree);
  PosedFrame frame;
  pose_with_bends(rig, std::vector<glm::vec3>(tree.branches.size(), glm::vec3(0.0f)), frame, o);
  const Tree posed = posed_tree(tree, rig, frame);
  for (std::uint32_t r : stem_roots(tree)) {
    const glm::vec3 base = tree.branches[r].cvs.front().position;
    EXPECT_EQ(posed.branches[r].cvs.front().position, base);
    const glm::vec3 expect = base + o.base_rotation * (tree.branches[r].cvs.back().position - base);
    EXPECT_LT(glm::length(posed.branches[r].cvs.back().position - expect), 1e-4f) << "stem " << r;
  }
}

}  // namespace
}  // namespace treekit
