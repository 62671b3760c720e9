// Hero meshes of a clump: several stems side by side, touching at the root or apart. Each
// stem is filleted on its own (clump_hero.h in the sources), on one grid sized from the
// thickest stem, so the hero is one closed surface per stem and every piece passes check.

#include <algorithm>
#include <set>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "test_trees.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/fillet/whole_tree_hero.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/stems.h"

namespace treekit {
namespace {

constexpr float kVoxelsPerRadius = 8.0f;

HeroMeshOptions coarse() {
  HeroMeshOptions o;
  o.shape.voxels_per_trunk_radius = kVoxelsPerRadius;
  return o;
}

// Children whose base radius is at least `r`: the junctions a hero from `r` up fillets.
std::size_t children_from(const Tree& tree, float r) {
  std::size_t n = 0;
  for (const Branch& b : tree.branches) n += b.parent != kNoParent && b.cvs.front().radius >= r ? 1 : 0;
  return n;
}

const HeroMesh& touching_hero() {
  static const HeroMesh h = make_hero_mesh(testing::make_clump_tree(), coarse());
  return h;
}

// Every branch radius of stem `k` (root and children) scaled by `factor`.
void scale_stem(Tree& tree, std::size_t k, float factor) {
  const std::vector<StemTree> stems = split_stems(tree);
  for (std::uint32_t b : stems[k].branches)
    for (ControlVertex& cv : tree.branches[b].cvs) cv.radius *= factor;
}

// Which stem each closed component of `mesh` belongs to: the stem of the voxelized branch
// nearest to its vertices (every vertex of a hero surface is within a voxel or two of its
// own stem's union, and far from the others' away from the root).
void expect_one_surface_per_stem(const Tree& tree, const HeroMesh& h, std::size_t stems_with_surface) {
  MeshCheckOptions all;
  all.max_components_listed = SIZE_MAX;
  const MeshCheckReport r = check_mesh(h.hero, all);
  EXPECT_TRUE(r.passed()) << to_text(r);
  ASSERT_EQ(r.components.size(), stems_with_surface);
  for (const ComponentReport& c : r.components) {
    EXPECT_TRUE(c.passed()) << "component " << c.index << ": " << (c.problems.empty() ? "" : c.problems.front());
    EXPECT_EQ(c.genus, 0);
  }
  // Each component is the surface of one stem: its highest vertex lies on that stem's
  // voxelized union, and no two components share a stem.
  const std::vector<std::uint32_t> of = stem_of_branch(tree, build_topology(tree));
  std::set<std::uint32_t> seen;
  for (const ComponentReport& c : r.components) {
    glm::vec3 top(0.0f, 0.0f, -1e30f);
    for (std::uint32_t t : c.triangle_indices)
      for (int i = 0; i < 3; ++i) {
        const glm::vec3 p = h.hero.positions[h.hero.triangles[t][i]];
        if (p.z > top.z) top = p;
      }
    float nearest = 1e30f;
    std::uint32_t stem = 0;
    for (std::uint32_t s = 0; s < h.shapes.shapes.size(); ++s) {
      const float d = std::abs(shape_distance(h.shapes, s, top));
      if (d < nearest) nearest = d, stem = of[h.shapes.shapes[s].branch];
    }
    EXPECT_LT(nearest, 2.0f * h.shapes.voxel);
    EXPECT_TRUE(seen.insert(stem).second) << "two surfaces for stem " << stem;
  }
}

TEST(ClumpHero, TouchingStemsGiveOneClosedSurfaceEach) {
  const Tree tree = testing::make_clump_tree();
  const HeroMesh& h = touching_hero();
  EXPECT_EQ(h.summary.stems, 5u);
  EXPECT_EQ(h.summary.tube_stems, 0u);
  // Every stem's root is voxelized: none was left a tube for touching another.
  for (std::uint32_t r : stem_roots(tree)) EXPECT_GE(h.shapes.shape_of_branch[r], 0) << "stem " << r;
  EXPECT_EQ(h.summary.crossing_branches, 0u);
  // Every child of at least two voxels is filleted onto its own stem (7 of the 13).
  const std::size_t thick = children_from(tree, 2.0f * h.summary.voxel);
  EXPECT_EQ(thick, 7u);
  EXPECT_EQ(h.summary.shapes, 5u + thick);
  EXPECT_EQ(h.summary.junctions, thick);
  expect_one_surface_per_stem(tree, h, 5);
  const MeshCheckReport twigs = check_mesh(h.twigs);
  EXPECT_TRUE(twigs.passed()) << to_text(twigs);
  EXPECT_NE(summary_line(h.summary).find("clump of 5 stems"), std::string::npos) << summary_line(h.summary);
}

// An OBJ of the clump's hero says nothing of who holds its vertices: every stem's surface
// must still be held only by the branches voxelized into it.
TEST(ClumpHero, EveryStemsSurfaceIsHeldByItsVoxelizedBranchesWithoutHolders) {
  const Tree tree = testing::make_clump_tree();
  const HeroMesh& h = touching_hero();
  Mesh mesh = h.hero;
  append(mesh, h.twigs);
  const auto may_hold = hero_surface_may_hold(tree, mesh, coarse().shape);
  const std::uint32_t hero_vertices = static_cast<std::uint32_t>(h.hero.positions.size());
  std::vector<std::uint32_t> thin;  // children too thin for the voxels: tubes through the surface
  for (std::uint32_t b = 0; b < tree.branches.size(); ++b)
    if (h.shapes.shape_of_branch[b] < 0) thin.push_back(b);
  ASSERT_FALSE(thin.empty());
  for (std::uint32_t v = 0; v < hero_vertices; ++v) {
    for (std::uint32_t b : thin) ASSERT_FALSE(may_hold(v, b)) << "hero vertex " << v << ", branch " << b;
    for (std::uint32_t r : stem_roots(tree)) ASSERT_TRUE(may_hold(v, r)) << "hero vertex " << v << ", stem " << r;
  }
  // The twigs' vertices may go with any branch.
  for (std::uint32_t v = hero_vertices; v < mesh.positions.size(); ++v) ASSERT_TRUE(may_hold(v, thin.front()));
}

TEST(ClumpHero, StemsApartGiveOneClosedSurfaceEach) {
  const Tree tree = testing::make_clump_tree({.base_spread = 1.0f});
  const HeroMesh h = make_hero_mesh(tree, coarse());
  EXPECT_EQ(h.summary.stems, 5u);
  // None dropped as a speck for not being the largest piece.
  EXPECT_EQ(h.summary.repair.dropped_components, 0u);
  expect_one_surface_per_stem(tree, h, 5);
}

// Stems leaning inward cross above the root: in one union each crossing would close a loop;
// stem by stem every surface is closed and of genus 0, and they pass through each other.
TEST(ClumpHero, CrossingStemsGiveOneClosedSurfaceEach) {
  const Tree tree = testing::make_clump_tree({.min_tilt_degrees = -12.0f, .max_tilt_degrees = -20.0f});
  HeroMeshOptions o = coarse();
  o.shape.voxels_per_trunk_radius = 6.0f;
  const HeroMesh h = make_hero_mesh(tree, o);
  EXPECT_EQ(h.summary.stems, 5u);
  for (std::uint32_t r : stem_roots(tree)) EXPECT_GE(h.shapes.shape_of_branch[r], 0) << "stem " << r;
  expect_one_surface_per_stem(tree, h, 5);
}

TEST(ClumpHero, TheVoxelIsSizedFromTheThickestStemAndAThinStemStaysTubes) {
  Tree tree = testing::make_clump_tree({.base_spread = 0.5f});
  scale_stem(tree, 3, 1.25f);  // the thickest: 5 cm at its base
  scale_stem(tree, 1, 0.2f);   // 8 mm: under two voxels of 6.25 mm
  HeroMeshOptions o = coarse();
  o.keep_field = true;
  const HeroMesh h = make_hero_mesh(tree, o);
  EXPECT_FLOAT_EQ(h.summary.voxel, 0.05f / kVoxelsPerRadius);
  EXPECT_EQ(h.summary.stems, 5u);
  EXPECT_EQ(h.summary.tube_stems, 1u);
  expect_one_surface_per_stem(tree, h, 4);
  // The thin stem is all tubes, with its own branches.
  const std::vector<StemTree> stems = split_stems(tree);
  std::set<std::uint32_t> twig_branches(h.twig_branch.begin(), h.twig_branch.end());
  for (std::uint32_t b : stems[1].branches) {
    EXPECT_LT(h.shapes.shape_of_branch[b], 0);
    EXPECT_TRUE(twig_branches.count(b)) << "branch " << b;
  }
  EXPECT_TRUE(check_mesh(h.twigs).passed());
  // One narrow band for the whole clump, on one grid: every stem's surface in it.
  EXPECT_EQ(h.field.voxel, h.summary.voxel);
  EXPECT_TRUE(std::is_sorted(h.field.brick_origins.begin(), h.field.brick_origins.end(),
                             [](const glm::ivec3& a, const glm::ivec3& b) {
                               return a.x != b.x ? a.x < b.x : a.y != b.y ? a.y < b.y : a.z < b.z;
                             }));
  EXPECT_EQ(std::adjacent_find(h.field.brick_origins.begin(), h.field.brick_origins.end()),
            h.field.brick_origins.end());
  // Hero holders: the voxelized branches of every thick stem carry the hero surface.
  const VertexHolders holders = hero_vertex_holders(tree, h);
  std::set<std::uint32_t> hero_ids(holders.hero_branches.begin(), holders.hero_branches.end());
  for (std::size_t k = 0; k < stems.size(); ++k)
    EXPECT_EQ(hero_ids.count(tree.branches[stems[k].branches.front()].id), k == 1 ? 0u : 1u) << "stem " << k;
}

TEST(ClumpHero, DecimatesTheClumpToOneTarget) {
  const Tree tree = testing::make_clump_tree();
  HeroMeshOptions o = coarse();
  o.shape.voxels_per_trunk_radius = 5.0f;
  o.target_faces = 8000;
  const HeroMesh h = make_hero_mesh(tree, o);
  EXPECT_LE(h.summary.faces_after, 8000u);
  EXPECT_GT(h.summary.faces_before, 16000u);
  EXPECT_EQ(h.summary.faces_after, h.hero.triangles.size());
  MeshCheckOptions no_search;
  no_search.check_self_intersections = false;
  const MeshCheckReport r = check_mesh(h.hero, no_search);
  EXPECT_TRUE(r.passed()) << to_text(r);
  EXPECT_EQ(r.components.size(), 5u);
}

TEST(ClumpHero, NoStemThickEnoughIsTheUsualError) {
  const Tree tree = testing::make_clump_tree();
  HeroMeshOptions o;
  o.shape.voxel = 0.05f;  // every stem under two voxels
  EXPECT_THROW(make_hero_mesh(tree, o), InvalidTree);
}

TEST(ClumpHero, WholeTreeHeroGivesOneClosedSurfacePerStem) {
  const Tree tree = testing::make_clump_tree();
  WholeTreeHeroOptions o;
  o.min_radius_fraction = 0.25f;  // 1 cm: the stems and their children
  const HeroMesh h = make_whole_tree_hero(tree, o);
  EXPECT_EQ(h.summary.stems, 5u);
  EXPECT_FLOAT_EQ(h.summary.hero_min_radius, 0.01f);
  const std::size_t thick = children_from(tree, 0.01f);
  EXPECT_EQ(thick, 7u);
  EXPECT_EQ(h.summary.eligible_junctions, thick);
  EXPECT_EQ(h.summary.junctions, thick) << summary_line(h.summary);
  expect_one_surface_per_stem(tree, h, 5);
  EXPECT_TRUE(check_mesh(h.twigs).passed());
}

TEST(ClumpHero, WholeTreeHeroSharesTheFaceBudget) {
  const Tree tree = testing::make_clump_tree();
  WholeTreeHeroOptions o;
  o.min_radius_fraction = 0.25f;
  o.patch_tolerance_voxels = 0.0f;  // the patches as extracted: the figure below is theirs
  o.max_faces = 60000;              // enough for a stem or two, not for five
  try {
    make_whole_tree_hero(tree, o);
    FAIL() << "expected the budget to be refused";
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string(e.what()).find("budget"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace treekit
