// The hero mesh of each reference species, bound to its curves and posed in a breeze:
// sampled frames stay one closed, manifold component free of self-intersections, and the
// volume around every junction (the cones from the collar's centre over it) stays within a
// few percent of rest.

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "skin_fixtures.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/fillet/whole_tree_hero.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/skin/skin_deform.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

namespace treekit {
namespace {

// The mean of the patch's corners: a point that moves with the collar, for a local volume
// that a rigid motion of the collar keeps and a collapse shrinks.
glm::dvec3 patch_centre(const Mesh& mesh, const std::vector<std::uint32_t>& triangles) {
  glm::dvec3 c(0.0);
  for (std::uint32_t t : triangles)
    for (int k = 0; k < 3; ++k) c += glm::dvec3(mesh.positions[mesh.triangles[t][k]]);
  return c / double(3 * triangles.size());
}

// The test breeze at two phases: every branch bent along +x and a little sideways, each by
// its own amount, so that siblings and a parent and its child bend apart.
std::vector<Tree> test_breeze_poses(const Tree& tree) {
  return {testing::breeze(tree, 0.15f, 0.0f), testing::breeze(tree, 0.15f, 2.5f)};
}

// The bundled breeze (data/forces/breeze.json: 5 m/s with gusts, turbulence and sway) at a
// few times across a gust.
std::vector<Tree> bundled_breeze_poses(const Tree& tree) {
  const ForceField breeze = forces_from_json(R"({"format": "treekit-forces", "version": 1, "seed": 1,
    "wind": {"direction": [1.0, 0.35, 0.0], "speed": 5.0, "gust_strength": 0.4, "gust_length": 25.0,
             "gust_width": 40.0, "gust_time": 8.0, "turbulence": 0.25, "turbulence_length": 3.0,
             "turbulence_time": 1.5, "sway": 0.35, "damping_ratio": 0.15}})");
  std::vector<Tree> poses;
  for (double t : {0.7, 2.1, 3.5, 4.9}) poses.push_back(pose(tree, breeze, t).posed);
  return poses;
}

// The mean distance the branch tips move from rest over the poses: a pose that leaves the
// tree still would pass every check below.
double mean_tip_travel(const Tree& tree, const std::vector<Tree>& poses) {
  double sum = 0.0;
  for (const Tree& posed : poses)
    for (std::size_t b = 0; b < tree.branches.size(); ++b)
      sum += glm::length(posed.branches[b].cvs.back().position - tree.branches[b].cvs.back().position);
  return sum / double(poses.size() * tree.branches.size());
}

// Binds `made` (a hero surface of `tree` with its shapes) by the branches it voxelized,
// deforms it to each pose, and checks every frame: closed, manifold, one component free of
// self-intersections, the volume kept, and round each junction (up to 40) the volume within
// 3% of rest.
void expect_breeze_keeps_the_hero(const std::string& species, const Tree& tree, const HeroMesh& made,
                                  const std::vector<Tree>& poses) {
  const Mesh& hero = made.hero;
  ASSERT_TRUE(check_mesh(hero).passed()) << species;
  // Only the branches the hero voxelized carry it (BindOptions::may_hold).
  BindOptions bind;
  bind.may_hold = [&](std::uint32_t, std::uint32_t b) { return made.shapes.shape_of_branch[b] >= 0; };
  const SkinBinding skin = bind_skin(hero, tree, bind).skin;
  const SkinRig rig = make_skin_rig(skin, tree);

  // Junction neighbourhoods: triangles near the base of each child the hero surface holds.
  const TreeTopology topo = build_topology(tree);
  struct Junction {
    std::size_t child;
    std::vector<std::uint32_t> triangles;
  };
  std::vector<Junction> junctions;
  for (std::size_t c = 0; c < tree.branches.size() && junctions.size() < 40; ++c) {
    if (topo.parent_index[c] < 0 || tree.branches[c].continues_parent) continue;
    if (made.shapes.shape_of_branch[c] < 0) continue;  // a tube: no collar in the hero
    const glm::vec3 apex = tree.branches[c].cvs.front().position;
    const float parent_radius = make_curve(tree.branches[topo.parent_index[c]].cvs).radii.front();
    const float reach = 1.5f * std::max(parent_radius, 2.0f * tree.branches[c].cvs.front().radius);
    Junction j{c, {}};
    for (std::uint32_t t = 0; t < hero.triangles.size(); ++t) {
      const glm::uvec3 tri = hero.triangles[t];
      const glm::vec3 centre = (hero.positions[tri[0]] + hero.positions[tri[1]] + hero.positions[tri[2]]) / 3.0f;
      if (glm::length(centre - apex) < reach) j.triangles.push_back(t);
    }
    if (j.triangles.size() >= 50) junctions.push_back(std::move(j));
  }
  ASSERT_GE(junctions.size(), 1u) << species;

  for (const Tree& posed : poses) {
    const Mesh mesh = deformed_mesh(skin, rig, make_skin_pose(rig, posed));
    const MeshCheckReport report = check_mesh(mesh);
    EXPECT_TRUE(report.passed()) << species << ": " << to_text(report);
    EXPECT_EQ(report.components.size(), 1u);
    EXPECT_NEAR(report.volume, check_mesh(hero, {.check_self_intersections = false}).volume, 0.01 * report.volume);
    for (const Junction& j : junctions) {
      const double v0 = testing::cone_volume(hero, j.triangles, patch_centre(hero, j.triangles));
      const double v1 = testing::cone_volume(mesh, j.triangles, patch_centre(mesh, j.triangles));
      EXPECT_NEAR(v1, v0, 0.03 * std::abs(v0)) << species << " junction of branch " << j.child;
    }
  }
}

Tree test_species_tree(const char* species) {
  GrowOptions grow;
  grow.seed = 7;
  grow.leaves = false;
  return grow_tree(bundled_species_params(species), grow);
}

class SkinHero : public ::testing::TestWithParam<const char*> {};

TEST_P(SkinHero, BreezeFramesStayClosedManifoldAndKeepJunctionVolume) {
  const Tree tree = test_species_tree(GetParam());
  HeroMeshOptions hero_options;
  // Default voxels, so that the children the fillet voxelizes are there, but the surface
  // as extracted (no fit): a test, not a render.
  hero_options.chord_tolerance_voxels = 0.0f;
  hero_options.twigs = false;
  expect_breeze_keeps_the_hero(GetParam(), tree, make_hero_mesh(tree, hero_options), test_breeze_poses(tree));
}

// The whole-tree hero likewise: a fillet at every junction from 6% of the trunk's base
// radius, bound by the branches on it.
HeroMesh whole_tree_hero_from_six_percent(const Tree& tree) {
  WholeTreeHeroOptions options;
  options.min_radius_fraction = 0.06f;
  options.twigs = false;
  HeroMesh made = make_whole_tree_hero(tree, options);
  EXPECT_GE(made.summary.junctions, 1u) << summary_line(made.summary);
  return made;
}

// In the bundled breeze, all four species. The tips move 0.1 to 0.7 m on average there; at
// 8 m/s the quaking aspen's posed branches start to pass through each other (two limbs 4 cm
// apart at rest), as its tubes do: posing does not keep branches apart.
class SkinWholeTreeHeroInTheBundledBreeze : public ::testing::TestWithParam<const char*> {};

TEST_P(SkinWholeTreeHeroInTheBundledBreeze, FramesStayClosedManifoldAndKeepJunctionVolume) {
  const Tree tree = test_species_tree(GetParam());
  const std::vector<Tree> poses = bundled_breeze_poses(tree);
  EXPECT_GT(mean_tip_travel(tree, poses), 0.05);
  expect_breeze_keeps_the_hero(GetParam(), tree, whole_tree_hero_from_six_percent(tree), poses);
}

INSTANTIATE_TEST_SUITE_P(ReferenceSpecies, SkinWholeTreeHeroInTheBundledBreeze,
                         ::testing::Values("black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"));

// And in the test breeze, which bends a parent and its child apart far more (on the weeping
// willow the tips move 2.3 m on average): the black tupelo and the CA black oak. Not the
// quaking aspen nor the weeping willow, whose posed hero surfaces cross themselves there:
// the aspen's where two limbs pass through each other, the willow's where the two limbs of
// a fork 33° apart close the gap between them beyond the fillet of their crotch.
class SkinWholeTreeHero : public ::testing::TestWithParam<const char*> {};

TEST_P(SkinWholeTreeHero, BreezeFramesStayClosedManifoldAndKeepJunctionVolume) {
  const Tree tree = test_species_tree(GetParam());
  expect_breeze_keeps_the_hero(GetParam(), tree, whole_tree_hero_from_six_percent(tree), test_breeze_poses(tree));
}

INSTANTIATE_TEST_SUITE_P(ReferenceSpecies, SkinWholeTreeHero, ::testing::Values("black_tupelo", "ca_black_oak"));

// Regression: the CA black oak and the weeping willow failed here (up to 53 intersecting
// pairs, 4-5 % of collar volume lost) while thin branches left as tubes also carried the
// hero surface around their bases; without BindOptions::may_hold they still do.
INSTANTIATE_TEST_SUITE_P(ReferenceSpecies, SkinHero,
                         ::testing::Values("black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"));

}  // namespace
}  // namespace treekit
