// Skinning a clump: several stems rooted side by side (touching at the root), bound and
// deformed in a breeze. Every stem's skin follows its own stem, the roots stay put, and
// every piece stays closed and free of self-intersections.

#include <set>

#include <gtest/gtest.h>

#include "skin_fixtures.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/skin/skin_deform.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/stems.h"

namespace treekit {
namespace {

constexpr const char* kBreeze = R"({"format": "treekit-forces", "version": 1, "seed": 1,
  "wind": {"direction": [1.0, 0.35, 0.0], "speed": 5.0}})";

TubeMesh clump_tubes(const Tree& tree) {
  TubeOptions o;
  o.tolerance = 0.003f;
  o.max_sides = 24;
  return make_tubes(tree, o);
}

std::vector<Tree> breeze_poses(const Tree& tree) {
  const ForceField breeze = forces_from_json(kBreeze);
  std::vector<Tree> poses;
  for (double t : {0.7, 2.1}) poses.push_back(pose(tree, breeze, t).posed);
  return poses;
}

// The stems of a vertex's influences.
std::set<std::uint32_t> influence_stems(const SkinBinding& skin, const std::vector<std::uint32_t>& stem,
                                        std::size_t v) {
  std::set<std::uint32_t> out;
  for (std::uint32_t k = skin.influence_offsets[v]; k < skin.influence_offsets[v + 1]; ++k)
    out.insert(stem[skin.influences[k].branch]);
  return out;
}

// Each tube is one piece of the mesh, and held by its own stem only, even where it passes
// through another stem's tube (at the root, or where stems cross).
TEST(ClumpSkin, EveryPieceIsCarriedByItsOwnStem) {
  for (const testing::ClumpOptions& clump :
       {testing::ClumpOptions{}, testing::ClumpOptions{.min_tilt_degrees = -12.0f, .max_tilt_degrees = -20.0f}}) {
    const Tree tree = testing::make_clump_tree(clump);
    const TubeMesh tubes = clump_tubes(tree);
    const SkinBinding skin = bind_skin(tubes.mesh, tree).skin;
    const std::vector<std::uint32_t> stem = stem_of_branch(tree, build_topology(tree));
    for (std::size_t v = 0; v < skin.vertex_count(); ++v) {
      const std::set<std::uint32_t> stems = influence_stems(skin, stem, v);
      ASSERT_EQ(stems, std::set<std::uint32_t>{stem[tubes.vertex_branch[v]]})
          << "vertex " << v << " of stem " << stem[tubes.vertex_branch[v]] << ", tilt " << clump.min_tilt_degrees;
    }
  }
}

// One mesh round two stems (here their tubes joined by a sliver) has no one stem: its
// vertices are bound one by one, each to the stem it lies on, not all to the larger stem.
TEST(ClumpSkin, APieceSpanningTwoStemsIsBoundVertexByVertex) {
  const Tree tree = testing::make_clump_tree({.base_spread = 1.0f});
  TubeMesh tubes = clump_tubes(tree);
  const std::vector<std::uint32_t> roots = stem_roots(tree);
  const TubePiece *a = nullptr, *b = nullptr;
  for (const TubePiece& p : tubes.pieces) {
    if (p.branches.front() == roots[0]) a = &p;
    if (p.branches.front() == roots[1]) b = &p;
  }
  ASSERT_TRUE(a && b);
  tubes.mesh.triangles.emplace_back(a->first_vertex, b->first_vertex, a->first_vertex + 1);
  const SkinBinding skin = bind_skin(tubes.mesh, tree).skin;
  const std::vector<std::uint32_t> stem = stem_of_branch(tree, build_topology(tree));
  for (const TubePiece* p : {a, b})
    for (std::uint32_t v = p->first_vertex; v < p->first_vertex + p->vertex_count; ++v)
      ASSERT_EQ(influence_stems(skin, stem, v), std::set<std::uint32_t>{stem[tubes.vertex_branch[v]]})
          << "vertex " << v;
}

// Stems leaning inward cross above the root: each one's tubes still sway with it alone,
// closed and free of self-intersections.
TEST(ClumpSkin, CrossingStemsEachSwayWithTheirOwnBark) {
  const Tree tree = testing::make_clump_tree({.min_tilt_degrees = -12.0f, .max_tilt_degrees = -20.0f});
  const TubeMesh tubes = clump_tubes(tree);
  const SkinBinding skin = bind_skin(tubes.mesh, tree).skin;
  const SkinRig rig = make_skin_rig(skin, tree);
  const std::vector<std::uint32_t> stem = stem_of_branch(tree, build_topology(tree));
  for (const Tree& posed : breeze_poses(tree)) {
    const SkinPose pose = make_skin_pose(rig, posed);
    const Mesh deformed = deformed_mesh(skin, rig, pose);
    const MeshCheckReport report = check_mesh(deformed);
    EXPECT_TRUE(report.passed()) << to_text(report);
    // Every vertex keeps its distance to its own branch's posed curve where one branch
    // carries it (away from the junctions).
    for (std::size_t v = 0; v < deformed.positions.size(); ++v) {
      if (skin.influence_offsets[v + 1] - skin.influence_offsets[v] != 1) continue;
      const SkinInfluence& in = skin.influences[skin.influence_offsets[v]];
      ASSERT_EQ(stem[in.branch], stem[tubes.vertex_branch[v]]) << "vertex " << v;
      const float now = glm::length(deformed.positions[v] - evaluate_position(pose.skeleton.curves[in.branch], in.u));
      EXPECT_NEAR(now, glm::length(in.offset), 2e-3f * tree.branches[in.branch].cvs.front().radius) << "vertex " << v;
    }
  }
}

TEST(ClumpSkin, BreezeKeepsRootsPutAndEveryPieceClosedWithoutSelfIntersections) {
  const Tree tree = testing::make_clump_tree();
  const TubeMesh tubes = clump_tubes(tree);
  const SkinBinding skin = bind_skin(tubes.mesh, tree).skin;
  const SkinRig rig = make_skin_rig(skin, tree);
  const std::vector<std::uint32_t> roots = stem_roots(tree);
  const MeshCheckReport rest = check_mesh(skin.mesh, {.check_self_intersections = false});
  for (const Tree& posed : breeze_poses(tree)) {
    const SkinPose pose = make_skin_pose(rig, posed);
    const Mesh deformed = deformed_mesh(skin, rig, pose);
    const MeshCheckReport report = check_mesh(deformed);
    EXPECT_TRUE(report.passed()) << to_text(report);
    EXPECT_EQ(report.components.size(), tree.branches.size());
    EXPECT_NEAR(report.volume, rest.volume, 0.02 * rest.volume);
    // Every stem stands where it stood: the centre of its base cap stays put, and its base
    // ring only tilts with the stem's base tangent (a fraction of a millimetre).
    std::size_t centres = 0;
    for (std::size_t v = 0; v < deformed.positions.size(); ++v) {
      const std::uint32_t b = tubes.vertex_branch[v];
      if (tubes.vertex_u[v] != 0.0f || std::find(roots.begin(), roots.end(), b) == roots.end()) continue;
      const float moved = glm::length(deformed.positions[v] - skin.mesh.positions[v]);
      EXPECT_LT(moved, 0.01f * tree.branches[b].cvs.front().radius) << "vertex " << v;
      if (skin.mesh.positions[v] == tree.branches[b].cvs.front().position) {
        EXPECT_LT(moved, 1e-6f) << "base centre of stem " << b;
        ++centres;
      }
    }
    EXPECT_EQ(centres, roots.size());
    // Every stem's tip goes with its own posed stem: its distance to the stem's posed tip
    // is what it was at rest.
    for (std::size_t v = 0; v < deformed.positions.size(); ++v) {
      const std::uint32_t b = tubes.vertex_branch[v];
      if (tubes.vertex_u[v] < 0.999f || std::find(roots.begin(), roots.end(), b) == roots.end()) continue;
      const float at_rest = glm::length(skin.mesh.positions[v] - tree.branches[b].cvs.back().position);
      const float now = glm::length(deformed.positions[v] - posed.branches[b].cvs.back().position);
      EXPECT_NEAR(now, at_rest, 2e-4f) << "vertex " << v << " of stem " << b;
    }
  }
}

TEST(ClumpSkin, TheClumpHeroBoundByItsHoldersStaysClosedInABreeze) {
  const Tree tree = testing::make_clump_tree();
  HeroMeshOptions o;
  o.shape.voxels_per_trunk_radius = 5.0f;
  o.target_faces = 30000;
  const HeroMesh hero = make_hero_mesh(tree, o);
  Mesh mesh = hero.hero;
  append(mesh, hero.twigs);
  const VertexHolders holders = hero_vertex_holders(tree, hero);
  BindOptions bind;
  bind.may_hold = holders_may_hold(tree, holders, mesh.positions.size());
  const SkinBinding skin = bind_skin(mesh, tree, bind).skin;
  const SkinRig rig = make_skin_rig(skin, tree);
  const std::vector<std::uint32_t> stem = stem_of_branch(tree, build_topology(tree));
  for (std::size_t v = 0; v < skin.vertex_count(); ++v)
    ASSERT_EQ(influence_stems(skin, stem, v).size(), 1u) << "vertex " << v;
  const MeshCheckReport rest = check_mesh(mesh, {.check_self_intersections = false});
  ASSERT_TRUE(rest.passed()) << to_text(rest);
  for (const Tree& posed : breeze_poses(tree)) {
    const Mesh deformed = deformed_mesh(skin, rig, make_skin_pose(rig, posed));
    MeshCheckOptions check;
    check.max_components_listed = SIZE_MAX;
    const MeshCheckReport report = check_mesh(deformed, check);
    EXPECT_TRUE(report.passed()) << to_text(report);
    EXPECT_EQ(report.components.size(), rest.components.size());
  }
}

}  // namespace
}  // namespace treekit
