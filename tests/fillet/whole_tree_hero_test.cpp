#include "treekit/fillet/whole_tree_hero.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "test_trees.h"
#include "treekit/fillet/branch_sdf.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

namespace treekit {
namespace {

// The shared test tree: a lobed trunk (base radius 0.25 m) with six branches and three
// twigs on each. From 3 cm up, the six branches and some of the twigs are on the hero.
constexpr float kMinRadius = 0.03f;

WholeTreeHeroOptions options_at(float min_radius) {
  WholeTreeHeroOptions options;
  options.min_radius = min_radius;
  return options;
}

const HeroMesh& hero() {
  static const HeroMesh h = make_whole_tree_hero(testing::make_test_tree(6, 3), options_at(kMinRadius));
  return h;
}

const HeroMesh& unfilleted_hero() {
  static const HeroMesh h = [] {
    WholeTreeHeroOptions options = options_at(kMinRadius);
    options.fillet.fillet = 0.0f;
    // Fine enough that the sharp crease is not rounded as far as the probes.
    options.voxels_per_radius = 12.0f;
    return make_whole_tree_hero(testing::make_test_tree(6, 3), options);
  }();
  return h;
}

// Whether p is inside the closed mesh: crossings of a ray in a direction no face is
// parallel to.
bool inside(const Mesh& mesh, glm::vec3 p) {
  const glm::vec3 dir = glm::normalize(glm::vec3(0.5727f, 0.3141f, 0.7573f));
  int crossings = 0;
  for (const glm::uvec3& t : mesh.triangles) {
    const glm::vec3 a = mesh.positions[t.x], b = mesh.positions[t.y], c = mesh.positions[t.z];
    const glm::vec3 e1 = b - a, e2 = c - a, q = glm::cross(dir, e2);
    const float det = glm::dot(e1, q);
    if (std::abs(det) < 1e-12f) continue;
    const glm::vec3 s = p - a;
    const float u = glm::dot(s, q) / det;
    if (u < 0.0f || u > 1.0f) continue;
    const glm::vec3 r = glm::cross(s, e1);
    const float v = glm::dot(dir, r) / det;
    if (v < 0.0f || u + v > 1.0f) continue;
    if (glm::dot(e2, r) / det > 0.0f) ++crossings;
  }
  return crossings % 2 == 1;
}

TEST(WholeTreeHero, IsOneClosedManifoldGenusZeroSurfaceWithoutSelfIntersections) {
  const HeroMesh& h = hero();
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  const ComponentReport& c = report.components.front();
  EXPECT_TRUE(c.passed()) << (c.problems.empty() ? "" : c.problems.front());
  EXPECT_TRUE(c.closed && c.edge_manifold && c.vertex_manifold && c.outward_oriented);
  EXPECT_EQ(c.self_intersections, 0u);
  EXPECT_EQ(c.genus, 0);
  EXPECT_LT(report.dihedral_p99, 20.0) << summary_line(h.summary);
}

TEST(WholeTreeHero, FilletsEveryJunctionOfTheBranchesAboveTheLimit) {
  const HeroMeshSummary& s = hero().summary;
  // Six branches on the trunk, and the twigs of 3 cm or more on them.
  EXPECT_GE(s.eligible_junctions, 6u);
  EXPECT_EQ(s.junctions, s.eligible_junctions) << summary_line(s);
  EXPECT_EQ(s.unjoined_junctions + s.hugging_junctions + s.base_junctions + s.thin_junctions, 0u);
  EXPECT_EQ(s.detached_components, 0u);
  EXPECT_GE(s.patches, 1u);
  // The patches' voxels follow their children, not the trunk (0.25 m / 24 ≈ 1 cm).
  EXPECT_LT(s.finest_voxel, 0.25f / 24.0f);
}

// Where a child meets its parent, the plain union has a crease; the fillet adds material
// there. A point a tenth of the child's radius out of the crease (along the bisector of the
// two surfaces) is inside the filleted hero and outside the hero made without fillets.
TEST(WholeTreeHero, TheFilletFillsTheCreaseAtEveryJunction) {
  const Tree tree = testing::make_test_tree(6, 3);
  const BranchUnion& shapes = hero().shapes;
  BranchUnion fine = shapes;
  fine.voxel = 0.004f;
  const std::vector<JunctionFillet> creases = make_junction_fillets(fine);
  ASSERT_FALSE(creases.empty());
  int tested = 0;
  for (const JunctionFillet& f : creases) {
    if (f.between_siblings || f.crease.empty()) continue;
    const glm::vec3 p = f.crease[f.crease.size() / 4];
    const auto grad = [&](std::uint32_t shape) {
      const float e = 1e-4f;
      const auto d = [&](glm::vec3 q) { return shape_distance(fine, shape, q); };
      return glm::normalize(glm::vec3(d(p + glm::vec3(e, 0, 0)) - d(p - glm::vec3(e, 0, 0)),
                                      d(p + glm::vec3(0, e, 0)) - d(p - glm::vec3(0, e, 0)),
                                      d(p + glm::vec3(0, 0, e)) - d(p - glm::vec3(0, 0, e))));
    };
    const glm::vec3 out = glm::normalize(grad(f.child_shape) + grad(f.parent_shape));
    const glm::vec3 probe = p + 0.1f * f.child_radius * out;
    EXPECT_TRUE(inside(hero().hero, probe)) << "junction of shape " << f.child_shape;
    EXPECT_FALSE(inside(unfilleted_hero().hero, probe)) << "junction of shape " << f.child_shape;
    ++tested;
  }
  EXPECT_GE(tested, 6);
  (void)tree;
}

TEST(WholeTreeHero, TheTrunkEndsInAFlatCutAtItsBase) {
  // The trunk's base CV is at z = 0: nothing of the surface is below it (no ball), and
  // the cut is a disk there.
  const Mesh& m = hero().hero;
  float lowest = 1e9f;
  int on_base = 0;
  for (const glm::vec3& p : m.positions) {
    lowest = std::min(lowest, p.z);
    on_base += std::abs(p.z) < 1e-5f;
  }
  EXPECT_GT(lowest, -1e-5f);
  EXPECT_GE(on_base, 32);  // the base ring (at least tube_sides) and its centre
}

TEST(WholeTreeHero, MovesWithTheTree) {
  Tree moved = testing::make_test_tree(6, 3);
  const glm::vec3 offset(3.0f, -2.0f, 1.5f);
  for (Branch& b : moved.branches)
    for (ControlVertex& cv : b.cvs) cv.position += offset;
  const HeroMesh h = make_whole_tree_hero(moved, options_at(kMinRadius));
  EXPECT_EQ(h.summary.junctions, hero().summary.junctions);
  const double v0 = signed_volume(hero().hero), v1 = signed_volume(h.hero);
  EXPECT_NEAR(v1, v0, 2e-3 * v0);
  glm::vec3 lo0(1e9f), lo1(1e9f), hi0(-1e9f), hi1(-1e9f);
  for (const glm::vec3& p : hero().hero.positions) lo0 = glm::min(lo0, p), hi0 = glm::max(hi0, p);
  for (const glm::vec3& p : h.hero.positions) lo1 = glm::min(lo1, p), hi1 = glm::max(hi1, p);
  EXPECT_LT(glm::length(lo1 - (lo0 + offset)), 0.01f);
  EXPECT_LT(glm::length(hi1 - (hi0 + offset)), 0.01f);
}

// Away from the junctions (where the fillets add material on purpose) the surface is the
// union of the branch shapes: tubes within their tolerance, patches within the fit and their
// own decimation's bound. Face centroids are measured, not vertices: neither a tube's rings
// nor a decimated patch's surviving vertices leave the surface, the faces between do.
TEST(WholeTreeHero, AwayFromTheJunctionsTheSurfaceIsWithinHalfAVoxelOfTheUnion) {
  const HeroMesh& h = hero();
  const BranchUnion& shapes = h.shapes;
  struct Near {
    glm::vec3 centre;
    float reach;
  };
  std::vector<Near> junctions;
  for (std::uint32_t s = 0; s < shapes.shapes.size(); ++s) {
    const BranchShape& shape = shapes.shapes[s];
    if (shape.parent_shape < 0) continue;
    const ShapePiece& base = shapes.pieces[shape.first_piece];
    const float parent_radius =
        std::max(0.0f, -shape_distance(shapes, static_cast<std::uint32_t>(shape.parent_shape), base.a));
    junctions.push_back({base.a, 2.0f * parent_radius + 4.0f * base.ra});
  }
  const float bound = 0.5f * h.summary.finest_voxel;  // the finest patch's: the strictest
  std::size_t measured = 0, worst_face = 0;
  float worst = 0.0f;
  for (std::size_t t = 0; t < h.hero.triangles.size(); ++t) {
    const glm::uvec3& f = h.hero.triangles[t];
    const glm::vec3 c = (h.hero.positions[f.x] + h.hero.positions[f.y] + h.hero.positions[f.z]) / 3.0f;
    if (std::any_of(junctions.begin(), junctions.end(),
                    [&](const Near& j) { return glm::length(c - j.centre) < j.reach; }))
      continue;
    const float d = std::abs(union_distance(shapes, c));
    if (d > worst) worst = d, worst_face = t;
    ++measured;
  }
  EXPECT_GT(measured, 2000u);
  EXPECT_LE(worst, bound) << "face " << worst_face << " of " << h.hero.triangles.size();
}

// A patch's voxel resolves its child's collar; the side of the parent round it needs far
// fewer faces. Each patch is decimated inside its cut loops, which stay as they are.
TEST(WholeTreeHero, PatchesAreDecimatedInsideTheirCutsAndStillJoinTheTubes) {
  WholeTreeHeroOptions plain = options_at(kMinRadius);
  plain.patch_tolerance_voxels = 0.0f;
  const HeroMesh undecimated = make_whole_tree_hero(testing::make_test_tree(6, 3), plain);
  const HeroMeshSummary& s = hero().summary;
  EXPECT_EQ(undecimated.summary.patch_faces, undecimated.summary.patch_faces_extracted);
  EXPECT_EQ(s.patch_faces_extracted, undecimated.summary.patch_faces_extracted);
  EXPECT_LT(2 * s.patch_faces, s.patch_faces_extracted) << summary_line(s);
  EXPECT_EQ(s.junctions, undecimated.summary.junctions);
  EXPECT_LT(hero().hero.triangles.size(), undecimated.hero.triangles.size());
  // Zipped as before: still one closed surface (the checks of the first test).
  EXPECT_EQ(check_mesh(hero().hero).components.size(), 1u);
  EXPECT_NEAR(signed_volume(hero().hero), signed_volume(undecimated.hero), 2e-3 * signed_volume(undecimated.hero));
}

// The black tupelo (seed 1, the demo's) cut down to the branches with these ids: a junction
// that went wrong on the whole tree, in seconds.
Tree tupelo_branches(std::initializer_list<std::uint32_t> ids) {
  GrowOptions grow;
  grow.seed = 1;
  grow.leaves = false;
  const Tree grown = grow_tree(bundled_species_params("black_tupelo"), grow);
  Tree tree;
  for (const Branch& b : grown.branches)
    if (std::find(ids.begin(), ids.end(), b.id) != ids.end()) tree.branches.push_back(b);
  return tree;
}

// Regression: a child of two CVs tapering to a point (as many of a Weber-Penn tree's are)
// got no tube ring but its base's, because the close rings round where it leaves its parent
// were asked for only at the middle of its one segment. Its span then ran to its tip, the
// whole child went into the patch at the patch's fine voxel, and the seed of the patch's
// flood was read from a ring that did not exist (on the black tupelo from 1 cm: a crash,
// or 4 times the patch faces).
TEST(WholeTreeHero, AChildOfTwoCvsIsATubeAwayFromItsJunction) {
  Tree tree;
  Branch trunk;
  trunk.cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 3.0f, 4, 0.2f, 0.15f);
  tree.branches.push_back(trunk);
  tree.branches.push_back(testing::make_child(tree, 0, 0.5f, {1, 0, 0.5f}, 1.5f, 4, 0.4f));
  Branch twig = testing::make_child(tree, 1, 0.4f, {0.3f, 1, 0.6f}, 0.8f, 2, 0.4f);
  // make_child bends a twig up towards its tip; straight, its one segment needs no ring.
  twig.cvs.back().position = twig.cvs.front().position + 0.8f * glm::normalize(glm::vec3(0.3f, 1, 0.6f));
  tree.branches.push_back(twig);
  WholeTreeHeroOptions options = options_at(0.01f);
  options.twigs = false;
  options.patch_tolerance_voxels = 0.0f;  // the patch as extracted, to count its vertices
  const HeroMesh h = make_whole_tree_hero(tree, options);
  ASSERT_EQ(h.summary.eligible_junctions, 2u) << summary_line(h.summary);
  EXPECT_EQ(h.summary.junctions, 2u) << summary_line(h.summary);
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_TRUE(report.passed()) << summary_line(h.summary) << "\n" << to_text(report);
  // The outer half of the twig is tube: a few rings of at most 48 sides, not a patch's
  // vertex per voxel (its voxel is a fifth of the twig's base radius, about 3 mm).
  const glm::vec3 tip = twig.cvs.back().position;
  const auto near_tip = std::count_if(h.hero.positions.begin(), h.hero.positions.end(),
                                      [&](glm::vec3 p) { return glm::length(p - tip) < 0.4f; });
  EXPECT_GT(near_tip, 0);
  EXPECT_LT(near_tip, 300) << summary_line(h.summary);
}

// Regression: the black tupelo's first limb (7.5 cm) with one of its children and a
// grandchild of 1.1 cm near its base, all in one patch (its voxel the grandchild's, 2.2 mm;
// the trunk a window of it). In the crease between limb and trunk the fillet's surface
// stands farther from both than a band, and the bricks there were left out with the
// trunk's away from its window: a hole in the patch inside its cut loops ("a boundary off
// the cuts"), and none of its junctions was joined (from 1 cm, 8 such patches, 80 junctions).
TEST(WholeTreeHero, AThickLimbInOnePatchWithAThinGrandchildKeepsTheCreaseOfItsFillet) {
  const Tree tree = tupelo_branches({0, 1, 14, 26, 27});
  ASSERT_EQ(tree.branches.size(), 5u);
  WholeTreeHeroOptions options = options_at(0.01f);
  options.twigs = false;
  const HeroMesh h = make_whole_tree_hero(tree, options);
  ASSERT_EQ(h.summary.eligible_junctions, 4u) << summary_line(h.summary);
  EXPECT_EQ(h.summary.patches, 1u) << summary_line(h.summary);  // the case: one patch, a window
  EXPECT_EQ(h.summary.junctions, 4u) << summary_line(h.summary);
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_TRUE(report.passed()) << summary_line(h.summary) << "\n" << to_text(report);
}

// Regression: on the black tupelo from 1 cm a limb's child and grandchild, in one patch with
// the limb's own junction, touch beyond their junctions: zipped in, the patch gave the hero a
// handle (genus 1, check passing). A patch that is not a sphere with one hole per cut loop is
// refused; its junctions stay tubes, counted with the reason.
TEST(WholeTreeHero, APatchWithAHandleIsRefusedAndTheHeroKeepsGenusZero) {
  const Tree tree = tupelo_branches({0, 2609, 2622, 2623});
  ASSERT_EQ(tree.branches.size(), 4u);
  WholeTreeHeroOptions options = options_at(0.01f);
  options.twigs = false;
  const HeroMesh h = make_whole_tree_hero(tree, options);
  ASSERT_EQ(h.summary.eligible_junctions, 3u) << summary_line(h.summary);
  EXPECT_NE(h.summary.unjoined_reasons.find("a handle"), std::string::npos) << summary_line(h.summary);
  EXPECT_EQ(h.summary.junctions + h.summary.unjoined_junctions, 3u) << summary_line(h.summary);
  EXPECT_GE(h.summary.junctions, 1u) << summary_line(h.summary);
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_EQ(report.components.front().genus, 0) << summary_line(h.summary);
  EXPECT_TRUE(report.passed()) << summary_line(h.summary) << "\n" << to_text(report);
}

// A limb crossing another far from its base is on the hero up to a cut before the contact,
// filleted at its junction; the rest of it is a twig tube (it was all a tube).
TEST(WholeTreeHero, ALimbCrossingAnotherIsOnTheHeroUpToACutBeforeTheContact) {
  const Tree tree = testing::make_crossing_limbs_tree();
  WholeTreeHeroOptions options = options_at(0.04f);
  const HeroMesh h = make_whole_tree_hero(tree, options);
  EXPECT_EQ(h.summary.cut_branches, 1u) << summary_line(h.summary);
  EXPECT_EQ(h.summary.crossing_branches, 0u);
  EXPECT_EQ(h.summary.eligible_junctions, 2u);
  EXPECT_EQ(h.summary.junctions, 2u) << summary_line(h.summary);
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_TRUE(report.passed()) << to_text(report);
  const std::size_t rest = std::size_t(std::count(h.twig_branch.begin(), h.twig_branch.end(), 2u));
  EXPECT_GT(rest, 0u);  // the part beyond the cut
  EXPECT_TRUE(check_mesh(h.twigs).passed());
}

TEST(WholeTreeHero, IsDeterministic) {
  const HeroMesh again = make_whole_tree_hero(testing::make_test_tree(6, 3), options_at(kMinRadius));
  EXPECT_EQ(again.hero.positions, hero().hero.positions);
  EXPECT_EQ(again.hero.triangles, hero().hero.triangles);
  EXPECT_EQ(again.twigs.triangles, hero().twigs.triangles);
}

TEST(WholeTreeHero, ThinnerBranchesStayTubesWithTheirOwnBranch) {
  const HeroMesh& h = hero();
  ASSERT_FALSE(h.twigs.empty());
  EXPECT_EQ(h.twig_branch.size(), h.twigs.positions.size());
  const VertexHolders holders = hero_vertex_holders(testing::make_test_tree(6, 3), h);
  EXPECT_EQ(holders.branch.size(), h.hero.positions.size() + h.twigs.positions.size());
  EXPECT_EQ(holders.hero_branches.size(), h.summary.shapes);
}

// Regression: on the black tupelo from 5 cm, the cut loop of the trunk's patch wobbled back
// by 0.011 rad (a twentieth of a voxel) at one point, and the whole patch was refused ("a
// loop that turns back"): 0 of 19 junctions filleted, the hero only the trunk's tube.
TEST(WholeTreeHero, ALoopThatWobblesBackIsStillJoined) {
  const Tree tree = grow_tree(bundled_species_params("black_tupelo"));
  const HeroMesh h = make_whole_tree_hero(tree, options_at(0.05f));
  EXPECT_GE(h.summary.eligible_junctions, 10u);
  EXPECT_EQ(h.summary.junctions, h.summary.eligible_junctions) << summary_line(h.summary);
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_TRUE(report.passed());
}

// The cost of a junction follows its child: a limb's patch covers a window of the trunk's
// tube a few limb radii wide, not the trunk's whole cross-section, so doubling the trunk
// leaves the patches' size nearly as it was (whole cross-sections doubled it).
TEST(WholeTreeHero, AThinLimbOnAThickTrunkIsMeshedInAWindowOfTheTrunk) {
  const auto make = [](float trunk_radius) {
    return make_whole_tree_hero(testing::make_thick_trunk_tree(trunk_radius, 0.015f), options_at(0.01f));
  };
  const HeroMesh thin = make(0.3f), thick = make(0.6f);
  for (const HeroMesh* h : {&thin, &thick}) {
    EXPECT_EQ(h->summary.junctions, 4u) << summary_line(h->summary);
    EXPECT_EQ(h->summary.patches, 4u) << summary_line(h->summary);
    EXPECT_EQ(h->summary.window_junctions, 4u) << summary_line(h->summary);
    const MeshCheckReport report = check_mesh(h->hero);
    ASSERT_EQ(report.components.size(), 1u);
    EXPECT_TRUE(report.passed()) << summary_line(h->summary);
    EXPECT_EQ(report.components[0].genus, 0);
  }
  EXPECT_LT(double(thick.summary.active_voxels), 1.4 * double(thin.summary.active_voxels))
      << thin.summary.active_voxels << " voxels on a 0.3 m trunk, " << thick.summary.active_voxels << " on 0.6 m";
}

// Regression: the black tupelo's limbs, 3 to 7 cm one above the other on a trunk of 10 to
// 28 cm, joined their windows all round it into one patch of whole cross-sections (324
// junctions at a 4.6 mm voxel from 1 cm), because the trunk's rings, placed only by the
// tolerance on a straight trunk, stood so far apart that every window was several of them
// tall and touched its neighbours'. Rings close together round each child's base keep
// every limb in a window of its own.
TEST(WholeTreeHero, LimbsOneAboveTheOtherOnAStraightTrunkKeepWindowsOfTheirOwn) {
  const Tree tree = testing::make_stacked_limbs_tree(0.28f, 0.04f, 6, 0.025f);
  const HeroMesh h = make_whole_tree_hero(tree, options_at(0.03f));
  EXPECT_EQ(h.summary.junctions, 6u) << summary_line(h.summary);
  EXPECT_EQ(h.summary.patches, 6u) << summary_line(h.summary);
  EXPECT_EQ(h.summary.window_junctions, 6u) << summary_line(h.summary);
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_TRUE(report.passed()) << summary_line(h.summary);
  EXPECT_EQ(report.components[0].genus, 0);
  // With the rings the tolerance alone places, the windows touch and join.
  WholeTreeHeroOptions sparse_rings = options_at(0.03f);
  sparse_rings.window_ring_spacing = 0.0f;
  const HeroMesh joined = make_whole_tree_hero(tree, sparse_rings);
  EXPECT_LT(joined.summary.patches, 6u) << summary_line(joined.summary);
}

// Regression: the weeping willow from the default limit, whose one junction's patch holds
// whole cross-sections, lost its parent side when the flood that keeps a patch started on
// the child's surface (191 boundary edges, 651 intersecting pairs); it starts at the
// child's base again, as it did.
TEST(WholeTreeHero, TheWeepingWillowFromTheDefaultLimitIsOneClosedSurface) {
  const Tree tree = grow_tree(bundled_species_params("weeping_willow"));
  const HeroMesh h = make_whole_tree_hero(tree);
  // Its hanging limbs leave the trunk at shallow angles: a contact with the parent that runs
  // on from the base is junction, not a crossing, so they are on the hero too (1 junction
  // before). One of them runs along its parent and stays a tube, counted.
  EXPECT_GE(h.summary.eligible_junctions, 10u);
  EXPECT_EQ(h.summary.junctions + h.summary.hugging_junctions, h.summary.eligible_junctions) << summary_line(h.summary);
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_TRUE(report.passed()) << summary_line(h.summary);
}

// Regression: the quaking aspen's hero from 2.5 cm (its 35 junctions in one patch of whole
// cross-sections round its thin trunk) crossed itself where the fit to the union jumped
// onto another sheet, and relaxing did not undo it; check failed.
TEST(WholeTreeHero, TheQuakingAspenFromTwoAndAHalfCentimetresDoesNotCrossItself) {
  GrowOptions grow;
  grow.seed = 1;
  grow.leaves = false;
  const Tree tree = grow_tree(bundled_species_params("quaking_aspen"), grow);
  WholeTreeHeroOptions options = options_at(0.025f);
  options.twigs = false;
  const HeroMesh h = make_whole_tree_hero(tree, options);
  EXPECT_EQ(h.summary.junctions, h.summary.eligible_junctions) << summary_line(h.summary);
  EXPECT_EQ(h.summary.refine_rejected, 0u) << summary_line(h.summary);
  const MeshCheckReport report = check_mesh(h.hero);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_TRUE(report.passed()) << summary_line(h.summary) << "\n" << to_text(report);
}

TEST(WholeTreeHero, RefusesABudgetUpFrontWithTheFigure) {
  WholeTreeHeroOptions options = options_at(kMinRadius);
  options.max_faces = 1000;
  try {
    make_whole_tree_hero(testing::make_test_tree(6, 3), options);
    FAIL() << "no error";
  } catch (const InvalidParameter& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("faces"), std::string::npos) << what;
    EXPECT_NE(what.find("--max-faces"), std::string::npos) << what;
  }
}

// The default limit gives way to the budget: raised until the hero fits, and said so; the
// same limit asked for is refused with the figures instead.
TEST(WholeTreeHero, ALimitOverTheBudgetIsRaisedUntilTheHeroFits) {
  const Tree tree = testing::make_test_tree(6, 3);
  const std::size_t full = hero().summary.faces_before;
  WholeTreeHeroOptions options = options_at(kMinRadius);
  options.max_faces = full / 2;
  try {
    make_whole_tree_hero(tree, options);
    FAIL() << "no error";
  } catch (const HeroOverBudget& e) {
    EXPECT_GT(e.estimated_faces, double(options.max_faces));
    EXPECT_EQ(e.max_faces, options.max_faces);
  }
  options.coarsen_to_budget = true;
  const HeroMesh raised = make_whole_tree_hero(tree, options);
  EXPECT_EQ(raised.summary.coarsened_from_min_radius, kMinRadius);
  EXPECT_GT(raised.summary.hero_min_radius, kMinRadius);
  EXPECT_LE(raised.summary.faces_before, options.max_faces);
  EXPECT_LT(raised.summary.shapes, hero().summary.shapes);
  EXPECT_TRUE(check_mesh(raised.hero).passed()) << summary_line(raised.summary);
  EXPECT_NE(summary_line(raised.summary).find("limit raised from 0.03 m"), std::string::npos)
      << summary_line(raised.summary);
  // Within the budget nothing is raised.
  options.max_faces = 2 * full;
  const HeroMesh kept = make_whole_tree_hero(tree, options);
  EXPECT_EQ(kept.summary.coarsened_from_min_radius, 0.0f);
  EXPECT_EQ(kept.hero, hero().hero);
}

TEST(WholeTreeHero, RefusesAPatchToleranceOrConeThatIsNotANumberInRange) {
  for (const float bad : {-0.5f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    WholeTreeHeroOptions options = options_at(kMinRadius);
    options.patch_tolerance_voxels = bad;
    EXPECT_THROW(make_whole_tree_hero(testing::make_test_tree(6, 3), options), InvalidParameter) << bad;
    options = options_at(kMinRadius);
    options.patch_normal_cone_degrees = bad;
    EXPECT_THROW(make_whole_tree_hero(testing::make_test_tree(6, 3), options), InvalidParameter) << bad;
  }
}

TEST(WholeTreeHero, RefusesAWindowRingSpacingThatIsNotANonNegativeNumber) {
  for (const float bad : {-0.5f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    WholeTreeHeroOptions options = options_at(kMinRadius);
    options.window_ring_spacing = bad;
    EXPECT_THROW(make_whole_tree_hero(testing::make_test_tree(6, 3), options), InvalidParameter) << bad;
    options = options_at(kMinRadius);
    options.window_ring_reach = bad;
    EXPECT_THROW(make_whole_tree_hero(testing::make_test_tree(6, 3), options), InvalidParameter) << bad;
  }
}

TEST(WholeTreeHero, ATreeWithNoBranchAboveTheLimitIsAnError) {
  try {
    make_whole_tree_hero(testing::make_test_tree(6, 3), options_at(1.0f));
    FAIL() << "no error";
  } catch (const InvalidTree& e) {
    EXPECT_NE(std::string(e.what()).find("--hero-min-radius"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace treekit
