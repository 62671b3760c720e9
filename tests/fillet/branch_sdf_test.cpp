#include "treekit/fillet/branch_sdf.h"

#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "test_trees.h"
#include "treekit/fillet/fillet.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

Tree straight_trunk(float radius0, float radius1, std::uint8_t lobes = 0, float depth = 0.0f) {
  Tree tree;
  Branch b;
  b.lobes = lobes;
  b.lobe_depth = depth;
  b.cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 2.0f, 5, radius0, radius1);
  tree.branches.push_back(b);
  return tree;
}

TEST(BranchSdf, ExactDistanceToATaperedTrunk) {
  const Tree tree = straight_trunk(0.2f, 0.1f);
  BranchUnionOptions options;
  options.voxel = 0.01f;
  const BranchUnion u = make_branch_union(tree, options);
  ASSERT_EQ(u.shapes.size(), 1u);
  // Halfway up, a point 0.3 m from the axis: the cone's slant makes the distance
  // (0.3 - r) cos(atan(dr/dz)).
  const float slope = 0.1f / 2.0f;
  const float r = 0.15f;
  const float expected = (0.3f - r) / std::sqrt(1.0f + slope * slope);
  EXPECT_NEAR(union_distance(u, {0.3f, 0.0f, 1.0f}), expected, 1e-4f);
  EXPECT_NEAR(union_distance(u, {0.0f, 0.0f, 1.0f}), -r / std::sqrt(1.0f + slope * slope), 1e-3f);
  // Regression: the trunk ended in the round cap of its first cone, a ball below the
  // ground as wide as the base. It is cut flat by the plane through its first CV: below
  // it the distance is the plane's, and just above it inside, too.
  EXPECT_NEAR(union_distance(u, {0.0f, 0.0f, -0.5f}), 0.5f, 1e-5f);
  EXPECT_NEAR(union_distance(u, {0.05f, 0.0f, -0.01f}), 0.01f, 1e-5f);
  EXPECT_NEAR(union_distance(u, {0.0f, 0.0f, 0.05f}), -0.05f, 1e-5f);
  // A branch with a parent keeps its round cap; only trunks are cut.
  EXPECT_TRUE(u.shapes[0].flat_base);
}

// keep_bricks: a patch's band limited to where it is needed gives the same distances
// there and none elsewhere.
TEST(BranchSdf, KeptBricksGiveTheSameDistancesAndTheOthersNone) {
  const Tree tree = straight_trunk(0.2f, 0.1f);
  BranchUnionOptions options;
  options.voxel = 0.01f;
  const BranchUnion u = make_branch_union(tree, options);
  const BrickIndex all = build_brick_index(u, {}, 3.0f);
  const BrickIndex upper =
      keep_bricks(all, [](std::size_t, glm::vec3 lo, glm::vec3 hi) { return 0.5f * (lo.z + hi.z) > 1.0f; });
  ASSERT_GT(upper.keys.size(), 0u);
  ASSERT_LT(upper.keys.size(), all.keys.size());
  EXPECT_EQ(upper.offsets.size(), upper.keys.size() + 1);
  EXPECT_EQ(upper.interior.size(), upper.keys.size());
  for (const float z : {1.2f, 1.5f, 1.8f}) {
    const glm::vec3 p(0.15f - 0.025f * (z - 1.0f), 0.0f, z);  // near the surface
    EXPECT_EQ(indexed_distance(u, {}, upper, p), indexed_distance(u, {}, all, p)) << "z = " << z;
  }
  const glm::vec3 below(0.18f, 0.0f, 0.4f);
  EXPECT_LT(std::abs(indexed_distance(u, {}, all, below)), all.band);
  EXPECT_EQ(indexed_distance(u, {}, upper, below), upper.band);
}

TEST(BranchSdf, LobesModulateTheRadius) {
  const Tree tree = straight_trunk(0.2f, 0.2f, 4, 0.1f);
  BranchUnionOptions options;
  options.voxel = 0.01f;
  const BranchUnion u = make_branch_union(tree, options);
  // The surface in some direction lies at 0.2 (1 + 0.1 sin(4 angle)): find the extremes.
  float lo = 1.0f, hi = 0.0f;
  for (int i = 0; i < 360; ++i) {
    const float a = float(i) * 3.14159265f / 180.0f;
    const glm::vec3 dir(std::cos(a), std::sin(a), 0.0f);
    float inside = 0.0f, outside = 0.5f;
    for (int it = 0; it < 40; ++it) {
      const float mid = 0.5f * (inside + outside);
      (union_distance(u, glm::vec3(0, 0, 1) + mid * dir) < 0.0f ? inside : outside) = mid;
    }
    lo = std::min(lo, inside);
    hi = std::max(hi, inside);
  }
  EXPECT_NEAR(lo, 0.18f, 5e-4f);
  EXPECT_NEAR(hi, 0.22f, 5e-4f);
}

TEST(BranchSdf, LobedUnionMovesWithTheTree) {
  // The lobes' phase is measured in each branch's frame, which follows the tree: the
  // distance at a turned and moved point of the turned and moved tree is the distance at
  // the point (the analytic union does not depend on any lattice).
  Tree tree = testing::make_test_tree(6, 3);
  tree.branches[0].lobe_depth = 0.1f;
  tree.branches[1].lobes = 3;
  tree.branches[1].lobe_depth = 0.15f;
  BranchUnionOptions options;
  options.voxel = 0.01f;
  const BranchUnion base = make_branch_union(tree, options);
  ASSERT_GE(base.shape_of_branch[1], 0);
  const glm::quat q = glm::angleAxis(0.8f, glm::normalize(glm::vec3(1.0f, 0.4f, -0.7f)));
  const glm::vec3 move(-2.0f, 0.75f, 3.5f);
  Tree moved = tree;
  for (Branch& b : moved.branches)
    for (ControlVertex& cv : b.cvs) cv.position = q * cv.position + move;
  const BranchUnion m = make_branch_union(moved, options);
  ASSERT_EQ(m.shapes.size(), base.shapes.size());
  ASSERT_EQ(m.pieces.size(), base.pieces.size());
  // Points around the surface of the two lobed branches, at every angle.
  float worst = 0.0f;
  int checked = 0;
  for (std::uint32_t branch : {0u, 1u}) {
    const BranchCurve curve = make_curve(tree.branches[branch].cvs);
    for (float u : {0.05f, 0.3f, 0.55f}) {
      const CurvePoint at = evaluate(curve, u);
      const glm::vec3 side = glm::normalize(glm::cross(at.tangent, glm::vec3(0.3f, 0.5f, 0.8f)));
      const glm::vec3 other = glm::cross(at.tangent, side);
      for (int k = 0; k < 48; ++k) {
        const float a = 6.2831853f * float(k) / 48.0f;
        const glm::vec3 p = at.position + at.radius * (std::cos(a) * side + std::sin(a) * other);
        const float d = union_distance(base, p);
        if (std::abs(d) > 0.5f * at.radius) continue;
        worst = std::max(worst, std::abs(union_distance(m, q * p + move) - d));
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 200);
  EXPECT_LT(worst, 1e-4f);
}

TEST(BranchSdf, ThinPartsAndThinBranchesStayOut) {
  const Tree tree = testing::make_test_tree(6, 3);
  BranchUnionOptions options;
  options.voxel = 0.025f;
  const BranchUnion u = make_branch_union(tree, options);
  ASSERT_GE(u.shapes.size(), 2u);
  const float r_min = options.min_radius_voxels * options.voxel;
  for (const BranchShape& s : u.shapes) {
    for (std::uint32_t i = 0; i < s.piece_count; ++i) {
      const ShapePiece& p = u.pieces[s.first_piece + i];
      EXPECT_GE(p.rb, r_min * 0.99f);
      EXPECT_LE(p.ub, s.cut_u + 1e-6f);
    }
    if (s.parent_shape >= 0) {
      const Branch& b = tree.branches[s.branch];
      EXPECT_LE(b.parent_u, u.shapes[static_cast<std::size_t>(s.parent_shape)].cut_u);
    }
  }
  for (std::size_t bi = 0; bi < tree.branches.size(); ++bi)
    if (tree.branches[bi].cvs.front().radius < r_min) {
      EXPECT_EQ(u.shape_of_branch[bi], -1);
    }
}

TEST(BranchSdf, ABranchCrossingAnotherStaysATube) {
  // Two branches leaving the trunk on opposite sides; the second bends back across the
  // first: voxelizing both would close a loop, so the second stays a tube.
  const Tree tree = testing::make_crossing_limbs_tree();
  BranchUnionOptions options;
  options.voxel = 0.02f;
  const BranchUnion u = make_branch_union(tree, options);
  EXPECT_EQ(u.crossing_branches, 1u);
  EXPECT_GE(u.shape_of_branch[1], 0);
  EXPECT_EQ(u.shape_of_branch[2], -1);
  options.avoid_crossings = false;
  EXPECT_EQ(make_branch_union(tree, options).shape_of_branch[2], 2);
}

// The whole-tree hero's choice: a limb whose contact with another lies far out along it is
// voxelized up to a cut before the contact, the rest a tube.
TEST(BranchSdf, ABranchCrossingAnotherFarFromItsBaseIsCutShortBeforeIt) {
  const Tree tree = testing::make_crossing_limbs_tree();
  BranchUnionOptions options;
  options.voxel = 0.02f;
  options.cut_radius_voxels = 0.0f;  // whole branches, as the whole-tree hero sweeps them
  options.cut_before_crossings = true;
  const BranchUnion u = make_branch_union(tree, options);
  EXPECT_EQ(u.crossing_branches, 0u);
  EXPECT_EQ(u.cut_branches, 1u);
  ASSERT_GE(u.shape_of_branch[2], 0);
  const BranchShape& cut = u.shapes[static_cast<std::size_t>(u.shape_of_branch[2])];
  EXPECT_LT(cut.cut_u, 0.9f);
  EXPECT_GT(cut.cut_u, 0.2f);  // past its junction with the trunk
  // The cut shape keeps clear of the branch it crossed.
  const std::uint32_t other = static_cast<std::uint32_t>(u.shape_of_branch[1]);
  for (std::uint32_t i = 0; i < cut.piece_count; ++i) {
    const ShapePiece& p = u.pieces[cut.first_piece + i];
    for (float t : {0.0f, 0.5f, 1.0f}) {
      const glm::vec3 q = p.a + t * (p.b - p.a);
      EXPECT_GT(shape_distance(u, other, q), p.ra + p.rb) << "piece " << i;
    }
  }
}

// A child leaving its parent at a shallow angle stays in contact with it well past the
// first two parent radii: one region of contact from its base, no loop.
TEST(BranchSdf, AChildLeavingItsParentAtAShallowAngleIsNoCrossing) {
  Tree tree;
  Branch trunk;
  trunk.cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 3.0f, 4, 0.2f, 0.15f);
  tree.branches.push_back(trunk);
  tree.branches.push_back(testing::make_child(tree, 0, 0.3f, {0.35f, 0, 1}, 2.0f, 5, 0.4f));
  BranchUnionOptions options;
  options.voxel = 0.02f;
  options.cut_radius_voxels = 0.0f;
  options.min_emergence_radii = 0.0f;
  EXPECT_EQ(make_branch_union(tree, options).crossing_branches, 1u);  // the contact past 2R + 3r
  options.cut_before_crossings = true;
  const BranchUnion u = make_branch_union(tree, options);
  EXPECT_EQ(u.crossing_branches, 0u);
  EXPECT_EQ(u.cut_branches, 0u);
  ASSERT_GE(u.shape_of_branch[1], 0);
  EXPECT_FLOAT_EQ(u.shapes[static_cast<std::size_t>(u.shape_of_branch[1])].cut_u, 1.0f);
}

// Regression: on the weeping willow a branch ran alongside the limb it hangs from at 1.7
// voxels; the crevice between them folded the extracted surface (171° dihedral) and
// closed under wind. A gap under two voxels now counts as touching.
TEST(BranchSdf, ABranchRunningWithinTwoVoxelsOfAnotherStaysATube) {
  Tree tree;
  Branch trunk;
  trunk.cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 3.0f, 4, 0.2f, 0.15f);
  tree.branches.push_back(trunk);
  const auto horizontal = [&](float u, float z) {
    Branch b = testing::make_child(tree, 0, u, {1, 0, 0}, 1.2f, 3, 0.4f);
    const glm::vec3 start = b.cvs.front().position;
    b.cvs = {{start, 0.06f}, {glm::vec3(0.6f, 0, z), 0.06f}, {glm::vec3(1.2f, 0, z), 0.06f}};
    return b;
  };
  // Axes 0.15 m apart, radii 0.06: a gap of 0.03 m, 1.5 voxels of 0.02 m.
  tree.branches.push_back(horizontal(0.5f, 1.5f));
  tree.branches.push_back(horizontal(0.45f, 1.35f));
  tree.branches[2].id = 2;
  BranchUnionOptions options;
  options.voxel = 0.02f;
  const BranchUnion u = make_branch_union(tree, options);
  EXPECT_GE(u.shape_of_branch[1], 0);
  EXPECT_EQ(u.shape_of_branch[2], -1);
  EXPECT_EQ(u.crossing_branches, 1u);
  options.min_gap_voxels = 1.0f;
  EXPECT_GE(make_branch_union(tree, options).shape_of_branch[2], 0);
}

// Regression: a child only just thicker than the voxel limit, tapering fast, was voxelized
// as a stub whose round cap barely left the trunk; no crease was found for it, and the cap
// met the trunk in an unfilleted ring of 86° dihedral angles.
TEST(BranchSdf, AStubThatBarelyLeavesItsParentStaysATube) {
  Tree tree;
  Branch trunk;
  trunk.cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 3.0f, 4, 0.2f, 0.15f);
  tree.branches.push_back(trunk);
  // Radius 2.1 voxels at the base, under 2 voxels 0.22 m out: the voxelized part ends
  // 0.04 m outside a trunk of radius about 0.18 m, less than 1.5 base radii.
  Branch stub = testing::make_child(tree, 0, 0.5f, {1, 0, 0}, 2.0f, 4, 0.3f);
  for (std::size_t i = 0; i < stub.cvs.size(); ++i) stub.cvs[i].radius = i == 0 ? 0.042f : 0.01f;
  stub.cvs[1].position = stub.cvs[0].position + glm::vec3(0.66f, 0, 0);
  tree.branches.push_back(stub);
  // A long child of the same thickness, for contrast.
  tree.branches.push_back(testing::make_child(tree, 0, 0.3f, {-1, 0, 0}, 1.5f, 4, 0.4f));
  tree.branches.back().cvs.back().radius = 0.05f;
  BranchUnionOptions options;
  options.voxel = 0.02f;
  const BranchUnion u = make_branch_union(tree, options);
  EXPECT_EQ(u.stub_branches, 1u);
  EXPECT_EQ(u.shape_of_branch[1], -1);
  EXPECT_GE(u.shape_of_branch[2], 0);
  options.min_emergence_radii = 0.0f;
  const BranchUnion all = make_branch_union(tree, options);
  EXPECT_EQ(all.stub_branches, 0u);
  ASSERT_GE(all.shape_of_branch[1], 0);
  // It really is a stub: its voxelized axis ends within 1.5 base radii of the trunk.
  const BranchShape& s = all.shapes[static_cast<std::size_t>(all.shape_of_branch[1])];
  const glm::vec3 end = all.pieces[s.first_piece + s.piece_count - 1].b;
  EXPECT_LT(shape_distance(all, 0, end), 1.5f * 0.042f);
  options.min_emergence_radii = -1.0f;
  EXPECT_THROW((void)make_branch_union(tree, options), InvalidParameter);
}

TEST(BranchSdf, NothingThickEnoughIsAClearError) {
  const Tree tree = straight_trunk(0.01f, 0.005f);
  BranchUnionOptions options;
  options.voxel = 0.01f;
  try {
    (void)make_branch_union(tree, options);
    FAIL() << "expected InvalidTree";
  } catch (const InvalidTree& e) {
    EXPECT_NE(std::string(e.what()).find("no branch has a radius of at least"), std::string::npos) << e.what();
  }
  options.voxel = -1.0f;
  EXPECT_THROW((void)make_branch_union(tree, options), InvalidParameter);
}

TEST(BranchSdf, RefusesTooManyVoxelsUpFrontWithTheFigure) {
  const Tree tree = testing::make_test_tree(6, 3);
  BranchUnionOptions options;
  options.voxel = 0.001f;
  const BranchUnion u = make_branch_union(tree, options);
  RasterizeOptions raster;
  raster.max_voxels = 1'000'000;
  const std::uint64_t needed = estimate_band_voxels(u, raster.band_voxels);
  ASSERT_GT(needed, raster.max_voxels);
  try {
    (void)rasterize(u, {}, raster);
    FAIL() << "expected InvalidParameter";
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string(e.what()).find(std::to_string(needed)), std::string::npos) << e.what();
  }
}

TEST(BranchSdf, BandMatchesTheAnalyticUnionAndIsSparse) {
  const Tree tree = testing::make_test_tree(6, 3);
  BranchUnionOptions options;
  options.voxel = 0.02f;
  const BranchUnion u = make_branch_union(tree, options);
  const SparseDistanceField field = rasterize(u, {});
  ASSERT_FALSE(field.bricks.empty());
  std::size_t checked = 0;
  for (std::size_t b = 0; b < field.bricks.size(); b += 7)
    for (int i = 0; i < 512; i += 37) {
      const float v = field.bricks[b][static_cast<std::size_t>(i)];
      if (std::abs(v) >= field.band) continue;
      const glm::ivec3 idx = field.brick_origins[b] + glm::ivec3(i / 64, (i / 8) % 8, i % 8);
      EXPECT_NEAR(v, union_distance(u, glm::vec3(idx) * field.voxel), 2e-3f * field.voxel);
      ++checked;
    }
  EXPECT_GT(checked, 100u);
  // Memory follows the surface: the bricks hold a few band widths per unit of area,
  // nowhere near the bounding box.
  const double stored = double(field.bricks.size()) * 512.0;
  const TreeBounds box = bounds(tree);
  const glm::vec3 extent = (box.max - box.min) / field.voxel;
  EXPECT_LT(stored, 0.05 * double(extent.x) * double(extent.y) * double(extent.z));
  const double estimate = double(estimate_band_voxels(u, 3.0f));
  EXPECT_GT(double(field.active_voxels()), 0.5 * estimate);
  EXPECT_LT(double(field.active_voxels()), 2.0 * estimate);
}

// The rasterizer evaluates a brick entry by entry over its voxels; the fit evaluates one
// point at a time (indexed_distance). Both must give the same float at every voxel, fillets
// and all, or the fitted surface would not be the one extracted.
TEST(BranchSdf, EveryVoxelHoldsTheIndexedDistanceOfItsCentre) {
  const Tree tree = testing::make_test_tree(6, 3);
  BranchUnionOptions options;
  options.voxel = 0.02f;
  const BranchUnion u = make_branch_union(tree, options);
  const std::vector<JunctionFillet> fillets = make_junction_fillets(u);
  ASSERT_FALSE(fillets.empty());
  const BrickIndex index = build_brick_index(u, fillets);
  const SparseDistanceField field = rasterize(u, fillets, index);
  ASSERT_FALSE(field.bricks.empty());
  const float nudge = 1e-3f * field.voxel;
  std::size_t near_fillets = 0;
  for (std::size_t b = 0; b < field.bricks.size(); ++b)
    for (int i = 0; i < 512; ++i) {
      const glm::vec3 p = glm::vec3(field.brick_origins[b] + glm::ivec3(i / 64, (i / 8) % 8, i % 8)) * field.voxel;
      float expected = indexed_distance(u, fillets, index, p);
      if (std::abs(expected) < nudge) expected = expected < 0.0f ? -nudge : nudge;
      ASSERT_EQ(field.bricks[b][static_cast<std::size_t>(i)], expected) << "brick " << b << ", voxel " << i;
      for (const JunctionFillet& f : fillets) near_fillets += glm::length(p - f.centre) < f.reach ? 1 : 0;
    }
  EXPECT_GT(near_fillets, 1000u);
}

// A patch vertex's branch is looked up among the pieces its brick lists (brick_entries):
// wherever the nearest piece of all is within half the band, it is among them, and the
// first of the listed ones as near is the first of all.
TEST(BranchSdf, ABricksEntriesHoldTheNearestPieceWithinHalfTheBand) {
  const Tree tree = testing::make_test_tree(6, 3);
  BranchUnionOptions options;
  options.voxel = 0.02f;
  const BranchUnion u = make_branch_union(tree, options);
  const BrickIndex index = build_brick_index(u, make_junction_fillets(u));
  const auto distance = [&](const ShapePiece& piece, glm::vec3 p) {
    return std::abs(piece_distance(piece, u.shapes[static_cast<std::size_t>(u.shape_of_branch[piece.branch])], p));
  };
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> jitter(-1.0f, 1.0f);
  std::size_t checked = 0;
  for (const ShapePiece& on : u.pieces)
    for (int k = 0; k < 40; ++k) {
      // Points round the piece's surface, some inside it and some out.
      const glm::vec3 axis = glm::mix(on.a, on.b, 0.5f * (jitter(rng) + 1.0f));
      const glm::vec3 off = glm::normalize(glm::vec3(jitter(rng), jitter(rng), jitter(rng)) + glm::vec3(0, 0, 1e-3f));
      const glm::vec3 p = axis + off * (on.ra * (1.0f + 0.3f * jitter(rng)));
      std::size_t nearest = 0;
      for (std::size_t i = 1; i < u.pieces.size(); ++i)
        if (distance(u.pieces[i], p) < distance(u.pieces[nearest], p)) nearest = i;
      if (distance(u.pieces[nearest], p) >= 0.5f * index.band) continue;
      float best = std::numeric_limits<float>::max();
      std::uint32_t chosen = UINT32_MAX;
      for (const std::uint32_t entry : brick_entries(index, p)) {
        if (entry & BrickIndex::kFilletEntry) continue;
        if (const float d = distance(u.pieces[entry], p); d < best) best = d, chosen = entry;
      }
      ASSERT_EQ(chosen, nearest) << "piece " << &on - u.pieces.data() << ", point " << k;
      ++checked;
    }
  EXPECT_GT(checked, 200u);
}

TEST(BranchSdf, DeterministicForAnyThreadCount) {
  const Tree tree = testing::make_test_tree(6, 3);
  BranchUnionOptions options;
  options.voxel = 0.025f;
  const BranchUnion u = make_branch_union(tree, options);
  const std::vector<JunctionFillet> fillets = make_junction_fillets(u);
  SparseDistanceField one, two;
  {
    tbb::global_control single(tbb::global_control::max_allowed_parallelism, 1);
    one = rasterize(u, make_junction_fillets(u));
  }
  two = rasterize(u, fillets);
  ASSERT_EQ(one.brick_origins, two.brick_origins);
  ASSERT_EQ(one.bricks.size(), two.bricks.size());
  for (std::size_t b = 0; b < one.bricks.size(); ++b) ASSERT_EQ(one.bricks[b], two.bricks[b]);
}

}  // namespace
}  // namespace treekit
