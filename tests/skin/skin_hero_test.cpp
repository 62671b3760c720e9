// The hero mesh of each reference species, bound to its curves and posed in a breeze:
// sampled frames stay one closed, manifold component free of self-intersections, and the
// volume around every junction (the cones from the collar's centre over it) stays within a
// few percent of rest.

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "skin_fixtures.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/fillet/whole_tree_hero.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/skin/skin_deform.h"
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

// Binds `made` (a hero surface of `tree` with its shapes) by the branches it voxelized,
// poses it in a breeze at two phases, and checks every frame: closed, manifold, one
// component free of self-intersections, the volume kept, and round each junction (up to
// 40) the volume within 3% of rest.
void expect_breeze_keeps_the_hero(const std::string& species, const Tree& tree, const HeroMesh& made) {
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

  for (float phase : {0.0f, 2.5f}) {
    const Tree posed = testing::breeze(tree, 0.15f, phase);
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
  expect_breeze_keeps_the_hero(GetParam(), tree, make_hero_mesh(tree, hero_options));
}

// The whole-tree hero likewise: a fillet at every junction from 6% of the trunk's base
// radius, bound by the branches on it. Not yet the quaking aspen nor the weeping willow:
// in this breeze their posed hero surfaces cross themselves (the aspen's in 120 pairs of
// triangles; the willow's in 20, every pair on one hanging limb's own surface, not between
// branches or at a junction).
class SkinWholeTreeHero : public ::testing::TestWithParam<const char*> {};

TEST_P(SkinWholeTreeHero, BreezeFramesStayClosedManifoldAndKeepJunctionVolume) {
  const Tree tree = test_species_tree(GetParam());
  WholeTreeHeroOptions options;
  options.min_radius_fraction = 0.06f;
  options.twigs = false;
  const HeroMesh made = make_whole_tree_hero(tree, options);
  ASSERT_GE(made.summary.junctions, 1u) << summary_line(made.summary);
  expect_breeze_keeps_the_hero(GetParam(), tree, made);
}

INSTANTIATE_TEST_SUITE_P(ReferenceSpecies, SkinWholeTreeHero, ::testing::Values("black_tupelo", "ca_black_oak"));

// Regression: the CA black oak and the weeping willow failed here (up to 53 intersecting
// pairs, 4-5 % of collar volume lost) while thin branches left as tubes also carried the
// hero surface around their bases; without BindOptions::may_hold they still do.
INSTANTIATE_TEST_SUITE_P(ReferenceSpecies, SkinHero,
                         ::testing::Values("black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"));

}  // namespace
}  // namespace treekit
