#include "treekit/fillet/hero_mesh.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <string_view>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "test_trees.h"
#include "treekit/meshops/decimate.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

namespace treekit {
namespace {

constexpr float kVoxel = 0.02f;

// The shared test tree, its twigs long enough to stay tubes and its branches thick
// enough to be voxelized with fillets at kVoxel.
Tree test_tree() { return testing::make_test_tree(6, 3); }

HeroMeshOptions coarse() {
  HeroMeshOptions options;
  options.shape.voxel = kVoxel;
  return options;
}

const HeroMesh& hero() {
  static const HeroMesh h = make_hero_mesh(test_tree(), coarse());
  return h;
}

const ComponentReport& only_component(const MeshCheckReport& r) {
  EXPECT_EQ(r.components.size(), 1u);
  return r.components.front();
}

TEST(HeroMesh, OneClosedOutwardManifoldOfGenusZero) {
  const HeroMesh& h = hero();
  ASSERT_GE(h.summary.shapes, 3u);
  ASSERT_GE(h.summary.junctions, 2u);
  const MeshCheckReport r = check_mesh(h.hero);
  const ComponentReport& c = only_component(r);
  EXPECT_TRUE(r.passed()) << to_text(r);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.edge_manifold);
  EXPECT_TRUE(c.vertex_manifold);
  EXPECT_TRUE(c.outward_oriented);
  EXPECT_EQ(c.self_intersections, 0u);
  EXPECT_EQ(c.degenerate_triangles, 0u);
  EXPECT_EQ(c.euler_characteristic, 2);
  EXPECT_EQ(c.genus, 0);
}

// Smallest distance from p to any junction's crease, in units of that junction's child radius.
float crease_distance_in_child_radii(const HeroMesh& h, glm::vec3 p) {
  float nearest = 1e9f;
  for (const JunctionFillet& f : h.fillets) nearest = std::min(nearest, crease_distance(f, p) / f.child_radius);
  return nearest;
}

TEST(HeroMesh, WithinHalfAVoxelOfTheUnionAwayFromJunctions) {
  const HeroMesh& h = hero();
  std::size_t far = 0;
  for (const glm::vec3& p : h.hero.positions) {
    const float d = union_distance(h.shapes, p);
    // Material is added, never removed.
    EXPECT_GE(d, -0.5f * kVoxel) << p.x << " " << p.y << " " << p.z;
    if (crease_distance_in_child_radii(h, p) > 2.0f) {
      ++far;
      EXPECT_LE(std::abs(d), 0.5f * kVoxel) << p.x << " " << p.y << " " << p.z;
    }
  }
  EXPECT_GT(far, h.hero.positions.size() / 2);
}

TEST(HeroMesh, EveryJunctionHasItsFillet) {
  // Measure: each crease point (the union's concave edge) lies inside the hero surface
  // and at least 15% of the fillet size from it; the smooth minimum predicts k/4 = 25%
  // for w = 1, and without fillets the surface passes through the crease.
  const HeroMesh& h = hero();
  for (const JunctionFillet& f : h.fillets) {
    ASSERT_GT(f.size, 2.0f * kVoxel);
    const std::vector<double> d = distances_to_surface(h.hero, f.crease);
    for (std::size_t i = 0; i < d.size(); ++i) {
      EXPECT_GE(d[i], 0.15 * f.size) << "junction of shape " << f.child_shape << " point " << i;
      EXPECT_LT(filleted_union_distance(h.shapes, h.fillets, f.crease[i]), 0.0f);
    }
  }
  HeroMeshOptions none = coarse();
  none.fillet.fillet = 0.0f;
  none.twigs = false;
  const HeroMesh plain = make_hero_mesh(test_tree(), none);
  EXPECT_EQ(plain.summary.junctions, 0u);
  for (const JunctionFillet& f : h.fillets) {
    const std::vector<double> d = distances_to_surface(plain.hero, f.crease);
    EXPECT_LT(*std::max_element(d.begin(), d.end()), 0.5 * kVoxel + 0.1 * f.size);
  }
}

TEST(HeroMesh, SmoothBeforeDecimation) {
  const MeshCheckReport r = check_mesh(hero().hero);
  EXPECT_LE(r.dihedral_p99, 15.0);
  EXPECT_LE(r.dihedral_max, 40.0);
}

TEST(HeroMesh, TenTimesDecimationKeepsQualityAndTheBound) {
  HeroMeshOptions options = coarse();
  options.twigs = false;
  options.target_faces = hero().summary.faces_before / 10;
  options.max_error = 0.5 * kVoxel;
  const HeroMesh d = make_hero_mesh(test_tree(), options);
  EXPECT_LE(d.summary.faces_after, options.target_faces + 2);
  EXPECT_LE(d.summary.decimation_error, options.max_error);
  EXPECT_LE(surface_distance(hero().hero, d.hero).max, options.max_error);
  const MeshCheckReport r = check_mesh(d.hero);
  EXPECT_TRUE(r.passed()) << to_text(r);
  EXPECT_EQ(only_component(r).genus, 0);
  std::size_t below_10 = 0, total = 0;
  for (std::size_t bin = 0; bin < r.min_angle_histogram.size(); ++bin) {
    total += r.min_angle_histogram[bin];
    if ((double(bin) + 1.0) * r.histogram_bin_degrees <= 10.0) below_10 += r.min_angle_histogram[bin];
  }
  EXPECT_EQ(total, d.hero.triangles.size());
  EXPECT_LE(double(below_10), 0.01 * double(total));
  EXPECT_GE(r.min_angle_min, 1.0);
}

TEST(HeroMesh, MovesWithTheTree) {
  // Lobes deep enough to stand out of a voxel (their phase is measured in frames that
  // follow the tree), on the trunk and on a branch; the lattice does not move with the
  // tree, so allow a voxel.
  Tree tree = test_tree();
  tree.branches.front().lobes = 3;
  tree.branches.front().lobe_depth = 0.15f;
  tree.branches[1].lobes = 3;
  tree.branches[1].lobe_depth = 0.2f;
  const glm::quat rotation = glm::angleAxis(0.65f, glm::normalize(glm::vec3(0.3f, -0.5f, 1.0f)));
  const glm::vec3 offset(1.234f, -0.567f, 0.089f);
  Tree moved = tree;
  for (Branch& b : moved.branches)
    for (ControlVertex& cv : b.cvs) cv.position = rotation * cv.position + offset;
  HeroMeshOptions options = coarse();
  options.twigs = false;
  const HeroMesh base = make_hero_mesh(tree, options);
  const HeroMesh m = make_hero_mesh(moved, options);
  Mesh expected = base.hero;
  for (glm::vec3& p : expected.positions) p = rotation * p + offset;
  EXPECT_LE(surface_distance(expected, m.hero).max, kVoxel);
  EXPECT_NEAR(signed_volume(m.hero), signed_volume(base.hero), 0.01 * signed_volume(base.hero));
  EXPECT_EQ(m.summary.junctions, base.summary.junctions);
}

TEST(HeroMesh, ThinBranchesStayTubesBuriedInTheHero) {
  const HeroMesh& h = hero();
  ASSERT_GT(h.twigs.triangles.size(), 0u);
  // Every tube vertex is outside the voxelized shapes or on their surface: nothing of a
  // voxelized part was left as a tube.
  std::size_t inside = 0;
  for (const glm::vec3& p : h.twigs.positions)
    if (union_distance(h.shapes, p) < -0.25f * kVoxel) ++inside;
  // Only the bases of twigs (inside their parent) may be inside.
  EXPECT_LT(inside, h.twigs.positions.size() / 5);
}

// Regression: the tube continuing a voxelized branch beyond its cut was open at the cut, so
// a fillet output with its twigs failed `treekit check`.
TEST(HeroMesh, TwigTubesAreClosedWhereTheyContinueAVoxelizedBranch) {
  const HeroMesh& h = hero();
  std::size_t continued = 0;
  for (const BranchShape& shape : h.shapes.shapes) continued += shape.cut_u < 1.0f;
  ASSERT_GT(continued, 0u) << "the fixture must have a branch voxelized only part of its length";
  const MeshCheckReport twigs = check_mesh(h.twigs, {.check_self_intersections = false});
  EXPECT_TRUE(twigs.passed()) << to_text(twigs);
  for (const ComponentReport& c : twigs.components) EXPECT_TRUE(c.outward_oriented) << c.index;
}

TEST(HeroMesh, CancelsCleanly) {
  std::atomic<bool> cancel{true};
  Progress progress;
  progress.cancel = &cancel;
  HeroMeshOptions options = coarse();
  options.progress = &progress;
  EXPECT_THROW((void)make_hero_mesh(test_tree(), options), Cancelled);
}

// A voxel far too fine is refused before the shapes are built, naming voxels and bytes: the
// old check came after minutes of shapes and fillets.
TEST(HeroMesh, AVoxelBudgetIsRefusedBeforeTheShapes) {
  GrowOptions grow;
  grow.leaves = false;
  const Tree tree = grow_tree(bundled_species_params("black_tupelo"), grow);
  HeroMeshOptions options;
  options.shape.voxel = 1e-4f;
  std::vector<std::string> stages;
  Progress progress;
  progress.report = [&](std::string_view stage, double) { stages.emplace_back(stage); };
  options.progress = &progress;
  try {
    (void)make_hero_mesh(tree, options);
    FAIL() << "not refused";
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string(e.what()).find("narrow-band voxels (about"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("TiB"), std::string::npos) << e.what();
  }
  // Refused before any stage started: the estimate comes from the curves alone.
  EXPECT_TRUE(stages.empty()) << "refused after the " << stages.front() << " stage started";
}

// Cancelled while the branch union is being built: it stops inside the stage, not after it.
TEST(HeroMesh, CancelsInsideTheShapesStage) {
  std::atomic<bool> cancel{false};
  std::vector<std::string> reports;
  Progress progress;
  progress.cancel = &cancel;
  progress.report = [&](std::string_view stage, double fraction) {
    reports.push_back(std::string(stage) + " " + std::to_string(fraction));
    if (stage == "shapes" && fraction == 0.0) cancel = true;
  };
  HeroMeshOptions options = coarse();
  options.progress = &progress;
  EXPECT_THROW((void)make_hero_mesh(test_tree(), options), Cancelled);
  ASSERT_FALSE(reports.empty());
  EXPECT_EQ(reports.back(), "shapes 0.000000");
}

TEST(HeroMesh, ReportsEveryStage) {
  const HeroMeshSummary& s = hero().summary;
  std::vector<std::string> names;
  for (const HeroStage& st : s.stages) names.push_back(st.name);
  EXPECT_EQ(names, (std::vector<std::string>{"shapes", "fillets", "voxelize", "extract", "clean", "refine", "decimate",
                                             "twigs"}));
  // Peak memory per stage: the process's, so it never falls from one stage to the next.
  for (std::size_t k = 0; k < s.stages.size(); ++k) {
    EXPECT_GT(s.stages[k].peak_bytes, 0u) << s.stages[k].name;
    if (k > 0) {
      EXPECT_GE(s.stages[k].peak_bytes, s.stages[k - 1].peak_bytes) << s.stages[k].name;
    }
  }
  const std::string line = summary_line(s);
  EXPECT_NE(line.find("(peak "), std::string::npos) << line;
  EXPECT_NE(line.find("voxels"), std::string::npos);
  EXPECT_NE(line.find("voxelize"), std::string::npos);
  EXPECT_GT(s.active_voxels, 0u);
  EXPECT_EQ(s.faces_before, s.faces_after);
}

// Regression: the hero's trunk ended in a ball below the ground, as wide as the flare (a
// Blender render of the tupelo showed a bulb). It ends in a flat cut at its first CV, here
// at z = 0 on an upright trunk: nothing below it but the extraction's fraction of a voxel,
// and a disk of vertices on it as wide as the base.
TEST(HeroMesh, TheTrunkEndsInAFlatCutAtItsBase) {
  const Tree tree = test_tree();
  const HeroMesh& h = hero();
  const float voxel = h.summary.voxel, base_radius = tree.branches[0].cvs[0].radius;
  float lowest = 1e9f, widest_on_base = 0.0f;
  for (const glm::vec3& p : h.hero.positions) {
    lowest = std::min(lowest, p.z);
    if (std::abs(p.z) < 0.25f * voxel) widest_on_base = std::max(widest_on_base, glm::length(glm::vec2(p)));
  }
  EXPECT_GT(lowest, -0.5f * voxel);
  EXPECT_GT(widest_on_base, base_radius - 3.0f * voxel) << "the flat reaches the rim, rounded over two voxels";
  const MeshCheckReport r = check_mesh(h.hero);
  EXPECT_TRUE(r.passed()) << to_text(r);
}

TEST(HeroMesh, SpeciesTreeAtCoarseVoxelsIsOneGenusZeroComponent) {
  GrowOptions grow;
  grow.leaves = false;
  const Tree tree = grow_tree(bundled_species_params("black_tupelo"), grow);
  HeroMeshOptions options;
  options.shape.voxels_per_trunk_radius = 8.0f;
  options.twigs = false;
  const HeroMesh h = make_hero_mesh(tree, options);
  const MeshCheckReport r = check_mesh(h.hero);
  EXPECT_TRUE(r.passed()) << to_text(r);
  EXPECT_EQ(only_component(r).genus, 0);
}

// Budgets, not surprises: the voxel a slender plant's trunk gives would make millions of
// faces; it is coarsened to the face budget, said in the summary, and the surface fits it.
TEST(HeroMesh, AVoxelFromTheTrunkIsCoarsenedToTheFaceBudget) {
  const Tree tree = test_tree();
  HeroMeshOptions options;
  options.shape.voxels_per_trunk_radius = 24.0f;
  const HeroMesh free = make_hero_mesh(tree, options);
  EXPECT_EQ(free.summary.coarsened_from_voxel, 0.0f);
  ASSERT_GT(free.summary.faces_before, 40'000u);
  options.max_faces = free.summary.faces_before / 4;
  const HeroMesh fitted = make_hero_mesh(tree, options);
  EXPECT_EQ(fitted.summary.coarsened_from_voxel, free.summary.voxel);
  EXPECT_GT(fitted.summary.voxel, 1.5f * free.summary.voxel);  // faces go with 1 / voxel²
  EXPECT_LE(fitted.summary.estimated_faces, options.max_faces);
  EXPECT_LE(fitted.summary.faces_before, options.max_faces);
  EXPECT_GT(fitted.summary.faces_before, options.max_faces / 4);  // not coarser than it needs
  EXPECT_TRUE(check_mesh(fitted.hero).passed());
  EXPECT_NE(summary_line(fitted.summary).find("voxel coarsened from"), std::string::npos);
  // A voxel the user chose is not overridden: refused, with the figure.
  options.shape.voxel = free.summary.voxel;
  try {
    make_hero_mesh(tree, options);
    FAIL() << "no exception";
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string_view(e.what()).find("faces at the voxel of"), std::string_view::npos) << e.what();
    EXPECT_NE(std::string_view(e.what()).find("give a coarser --voxel or a higher --max-faces"),
              std::string_view::npos);
  }
}

}  // namespace
}  // namespace treekit
