#include "treekit/mesh/tubes.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <tuple>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <glm/gtc/quaternion.hpp>

#include "../support/test_trees.h"
#include "mesh_shapes.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/validate.h"

namespace treekit {
namespace {

using testing::make_chain_tree;
using testing::make_test_tree;

TubeOptions coarse(float tolerance = 0.005f) {
  TubeOptions o;
  o.tolerance = tolerance;
  return o;
}

// Every piece a closed, 2-manifold, outward-oriented component free of self-intersections.
void expect_valid_pieces(const TubeMesh& tubes) {
  const MeshCheckReport report = check_mesh(tubes.mesh);
  ASSERT_EQ(report.components.size(), tubes.pieces.size());
  for (const ComponentReport& c : report.components) {
    EXPECT_TRUE(c.passed()) << "component " << c.index << ": " << (c.problems.empty() ? "" : c.problems.front());
    EXPECT_EQ(c.genus, 0);
    EXPECT_GT(c.volume, 0.0);
  }
  EXPECT_EQ(tubes.triangle_branch.size(), tubes.mesh.triangles.size());
  EXPECT_EQ(tubes.vertex_branch.size(), tubes.mesh.positions.size());
  EXPECT_EQ(tubes.vertex_u.size(), tubes.mesh.positions.size());
  ASSERT_EQ(tubes.mesh.normals.size(), tubes.mesh.positions.size());
  ASSERT_EQ(tubes.mesh.uvs.size(), tubes.mesh.positions.size());
  for (const glm::vec3& n : tubes.mesh.normals) EXPECT_NEAR(glm::length(n), 1.0f, 1e-4f);
}

// Distance from p to a branch curve and the radius there, by dense sampling then a local
// golden-section refinement.
std::pair<float, float> distance_to_curve(const BranchCurve& curve, glm::vec3 p) {
  constexpr int kSamples = 400;
  float best_u = 0.0f, best = 1e30f;
  for (int i = 0; i <= kSamples; ++i) {
    const float u = float(i) / kSamples;
    const float d = glm::distance(evaluate_position(curve, u), p);
    if (d < best) best = d, best_u = u;
  }
  float lo = std::max(0.0f, best_u - 1.0f / kSamples), hi = std::min(1.0f, best_u + 1.0f / kSamples);
  for (int it = 0; it < 40; ++it) {
    const float a = lo + 0.382f * (hi - lo), b = lo + 0.618f * (hi - lo);
    if (glm::distance(evaluate_position(curve, a), p) < glm::distance(evaluate_position(curve, b), p))
      hi = b;
    else
      lo = a;
  }
  const CurvePoint at = evaluate(curve, 0.5f * (lo + hi));
  return {glm::distance(at.position, p), at.radius};
}

TEST(Tubes, EveryTubeOfATestTreeIsAClosedOutwardManifold) {
  const Tree tree = make_test_tree(6, 3);
  validate(tree);
  const TubeMesh tubes = make_tubes(tree, coarse());
  EXPECT_EQ(tubes.pieces.size(), tree.branches.size());  // no continuations: a piece per branch
  expect_valid_pieces(tubes);
  const MeshCheckReport report = check_mesh(tubes.mesh);
  EXPECT_TRUE(report.passed());
  EXPECT_EQ(report.isolated_vertices, 0u);
}

// The whole-tree hero ends a limb cut short before a crossing at its cut, round.
TEST(Tubes, ATubeEndsWhereItsEndParameterSaysWithItsTipCapThere) {
  const Tree tree = make_test_tree(6, 3);
  TubeOptions options = coarse();
  options.end_parameter = [](std::uint32_t branch) { return branch == 1 ? 0.6f : 1.0f; };
  const TubeMesh tubes = make_tubes(tree, options);
  expect_valid_pieces(tubes);
  const BranchCurve curve = make_curve(tree.branches[1].cvs);
  const CurvePoint cut = evaluate(curve, 0.6f);
  float farthest = 0.0f, last_u = 0.0f;
  for (std::size_t v = 0; v < tubes.mesh.positions.size(); ++v) {
    if (tubes.vertex_branch[v] != 1) continue;
    last_u = std::max(last_u, tubes.vertex_u[v]);
    farthest = std::max(farthest, glm::dot(tubes.mesh.positions[v] - cut.position, cut.tangent));
  }
  EXPECT_FLOAT_EQ(last_u, 0.6f);
  // Nothing beyond the cut but the rounded cap, one radius deep.
  EXPECT_LE(farthest, cut.radius * 1.01f);
  EXPECT_GT(farthest, cut.radius * 0.9f);
}

TEST(Tubes, StitchedChainIsOneWatertightPieceSharingItsJointRings) {
  const Tree tree = make_chain_tree(3);
  validate(tree);
  const TubeMesh stitched = make_tubes(tree, coarse());
  ASSERT_EQ(stitched.pieces.size(), 1u);
  EXPECT_EQ(stitched.pieces[0].branches, (std::vector<std::uint32_t>{0, 1, 2}));
  expect_valid_pieces(stitched);
  const MeshCheckReport report = check_mesh(stitched.mesh);
  ASSERT_EQ(report.components.size(), 1u);
  EXPECT_EQ(report.components[0].boundary_edges, 0u);

  // No two vertices at the same place: the joint ring exists once.
  std::set<std::tuple<float, float, float>> seen;
  for (const glm::vec3& p : stitched.mesh.positions) EXPECT_TRUE(seen.emplace(p.x, p.y, p.z).second);

  // Every branch owns triangles, and the joint is a ring of the parent shared by the child.
  for (std::uint32_t b = 0; b < 3; ++b)
    EXPECT_GT(std::count(stitched.triangle_branch.begin(), stitched.triangle_branch.end(), b), 0);

  TubeOptions overlap = coarse();
  overlap.junctions = TubeOptions::Junctions::Overlap;
  const TubeMesh separate = make_tubes(tree, overlap);
  EXPECT_EQ(separate.pieces.size(), 3u);
  expect_valid_pieces(separate);
  // Stitching drops two caps and one ring per joint.
  EXPECT_LT(stitched.mesh.positions.size(), separate.mesh.positions.size());
}

TEST(Tubes, SplitKeepsTheBestAlignedCloneInTheChainAndTheOtherAsItsOwnTube) {
  Tree tree = make_chain_tree(2);
  Branch clone = tree.branches[1];
  clone.id = 2;
  clone.parent = 0;
  const glm::vec3 joint = clone.cvs.front().position;
  for (std::size_t i = 1; i < clone.cvs.size(); ++i) {
    const glm::vec3 d = clone.cvs[i].position - joint;
    clone.cvs[i].position = joint + glm::angleAxis(0.6f, glm::vec3(0, 1, 0)) * d;
  }
  tree.branches.push_back(clone);
  validate(tree);
  const TubeMesh tubes = make_tubes(tree, coarse());
  ASSERT_EQ(tubes.pieces.size(), 2u);
  EXPECT_EQ(tubes.pieces[0].branches, (std::vector<std::uint32_t>{0, 1}));
  EXPECT_EQ(tubes.pieces[1].branches, (std::vector<std::uint32_t>{2}));
  expect_valid_pieces(tubes);
}

TEST(Tubes, VerticesLieOnTheAnalyticTubeWithinTheTolerance) {
  Tree tree = make_test_tree(4, 2);
  tree.branches[0].lobes = 0;  // the analytic surface below is a plain round tube
  const float tolerance = 0.004f;
  const TubeMesh tubes = make_tubes(tree, coarse(tolerance));
  std::vector<char> is_centre(tubes.mesh.positions.size(), 0);
  for (std::uint32_t c : tubes.cap_centres) is_centre[c] = 1;
  std::vector<BranchCurve> curves;
  for (const Branch& b : tree.branches) curves.push_back(make_curve(b.cvs));
  float worst = 0.0f;
  for (std::size_t v = 0; v < tubes.mesh.positions.size(); v += 3) {
    if (is_centre[v]) continue;
    const auto [distance, radius] = distance_to_curve(curves[tubes.vertex_branch[v]], tubes.mesh.positions[v]);
    worst = std::max(worst, std::abs(distance - radius));
  }
  EXPECT_LE(worst, tolerance);
  // Flat-cap centres sit on the axis.
  for (std::uint32_t c : tubes.cap_centres)
    EXPECT_LT(distance_to_curve(curves[tubes.vertex_branch[c]], tubes.mesh.positions[c]).first, 1e-4f);
}

TEST(Tubes, ResolutionFollowsRadiusAndTolerance) {
  const TubeOptions options = coarse(0.002f);
  EXPECT_GT(ring_sides(0.3f, 0, 0.0f, options), ring_sides(0.05f, 0, 0.0f, options));
  EXPECT_EQ(ring_sides(0.0005f, 0, 0.0f, options), options.min_sides);
  EXPECT_GE(ring_sides(0.3f, 5, 0.1f, options), ring_sides(0.3f, 0, 0.0f, options));
  const Tree tree = make_test_tree(3, 2);
  const TubeMesh fine = make_tubes(tree, coarse(0.001f));
  const TubeMesh rough = make_tubes(tree, coarse(0.02f));
  EXPECT_GT(fine.mesh.triangles.size(), 2 * rough.mesh.triangles.size());
  expect_valid_pieces(rough);
  TubeOptions trunk_only = coarse();
  trunk_only.max_level = 0;
  const TubeMesh trunk = make_tubes(tree, trunk_only);
  ASSERT_EQ(trunk.pieces.size(), 1u);
  for (std::uint32_t b : trunk.triangle_branch) EXPECT_EQ(b, 0u);
}

// Side counts of the rings along a one-branch tube, base to tip (caps and poles left out).
std::vector<std::pair<float, int>> ring_counts(const TubeMesh& tubes) {
  std::set<std::uint32_t> poles(tubes.poles.begin(), tubes.poles.end());
  std::vector<std::pair<float, int>> rings;
  for (std::uint32_t v = 0; v < tubes.mesh.positions.size(); ++v) {
    if (poles.count(v)) continue;
    if (!rings.empty() && v > 0 && !poles.count(v - 1) && tubes.vertex_u[v] == tubes.vertex_u[v - 1])
      ++rings.back().second;
    else
      rings.emplace_back(tubes.vertex_u[v], 1);
  }
  return rings;
}

TEST(Tubes, SteppedSidesHalveOnlyInStepsAndStayWithinTheTolerance) {
  const Tree tree = make_test_tree(3, 2);  // a lobed trunk tapering from 0.25 to 0.02 m
  TubeOptions options = coarse(0.001f);
  options.max_level = 0;
  options.tip_cap = TipCap::Flat;
  const TubeMesh free_sides = make_tubes(tree, options);
  options.stepped_sides = true;
  const TubeMesh stepped = make_tubes(tree, options);
  expect_valid_pieces(stepped);
  const std::vector<std::pair<float, int>> rings = ring_counts(stepped);
  ASSERT_GT(rings.size(), 4u);
  const int widest = rings.front().second;
  const BranchCurve curve = make_curve(tree.branches[0].cvs);
  std::set<int> counts;
  for (std::size_t i = 0; i < rings.size(); ++i) {
    const auto [u, count] = rings[i];
    counts.insert(count);
    if (i > 0) {
      EXPECT_LE(count, rings[i - 1].second) << "at u = " << u;
    }
    EXPECT_GE(count,
              ring_sides(evaluate(curve, u).radius, tree.branches[0].lobes, tree.branches[0].lobe_depth, options))
        << "at u = " << u;
    if (count != options.min_sides) {
      int halved = widest;
      while (halved > count) halved >>= 1;
      EXPECT_EQ(halved, count) << "at u = " << u << ": not the widest ring's " << widest << " sides halved";
    }
  }
  // A radius falling 12.5 times: at most two halvings (and the minimum), where the free
  // count changes at many rings.
  EXPECT_LE(counts.size(), 4u);
  std::set<int> free_counts;
  for (const auto& ring : ring_counts(free_sides)) free_counts.insert(ring.second);
  EXPECT_GT(free_counts.size(), counts.size());
}

TEST(Tubes, RingSpacingIsKeptWhereAskedAndNowhereElse) {
  const Tree tree = make_chain_tree(1);  // one straight branch
  TubeOptions options = coarse(0.001f);
  options.max_level = 0;
  options.tip_cap = TipCap::Flat;
  const TubeMesh plain = make_tubes(tree, options);
  const BranchCurve curve = make_curve(tree.branches[0].cvs);
  const glm::vec3 centre = evaluate(curve, 0.5f).position;
  constexpr float kNear = 0.2f, kSpacing = 0.01f;
  options.max_ring_spacing = [&](std::uint32_t branch, glm::vec3 p, float) {
    EXPECT_EQ(branch, 0u);
    return glm::length(p - centre) < kNear ? kSpacing : std::numeric_limits<float>::infinity();
  };
  const TubeMesh dense = make_tubes(tree, options);
  expect_valid_pieces(dense);
  std::vector<glm::vec3> centres;
  for (const auto& [u, count] : ring_counts(dense)) {
    (void)count;
    centres.push_back(evaluate(curve, u).position);
  }
  int near_rings = 0;
  for (std::size_t i = 0; i + 1 < centres.size(); ++i) {
    const glm::vec3 middle = 0.5f * (centres[i] + centres[i + 1]);
    if (glm::length(middle - centre) > 0.5f * kNear) continue;
    ++near_rings;
    EXPECT_LE(glm::length(centres[i + 1] - centres[i]), kSpacing * 1.001f);
  }
  EXPECT_GE(near_rings, int(kNear / kSpacing));
  // Away from the centre the rings are the tolerance's: the same count as without the limit
  // plus those near it.
  EXPECT_LT(ring_counts(plain).size() + 0, ring_counts(dense).size());
  EXPECT_LE(ring_counts(dense).size(), ring_counts(plain).size() + std::size_t(2.0f * kNear / kSpacing) * 2 + 4);
}

// Regression: the spacing was asked only at the middle of the chord being split, so a zone
// at one end of a long segment (a child of two CVs, its close rings round where it leaves
// its parent) got no ring, and the whole-tree hero put the whole child in its patch.
TEST(Tubes, RingSpacingIsKeptInAZoneAtOneEndOfALongSegment) {
  Tree tree;
  Branch branch;
  branch.cvs = {{{0.0f, 0.0f, 0.0f}, 0.05f}, {{0.0f, 0.0f, 2.0f}, 0.02f}};  // one straight segment
  tree.branches.push_back(branch);
  TubeOptions options = coarse(0.001f);
  options.tip_cap = TipCap::Flat;
  constexpr float kNear = 0.2f, kSpacing = 0.01f;
  options.max_ring_spacing = [&](std::uint32_t, glm::vec3 p, float) {
    return glm::length(p) < kNear ? kSpacing : std::numeric_limits<float>::infinity();
  };
  const TubeMesh tubes = make_tubes(tree, options);
  expect_valid_pieces(tubes);
  const BranchCurve curve = make_curve(tree.branches[0].cvs);
  std::vector<glm::vec3> centres;
  for (const auto& [u, count] : ring_counts(tubes)) {
    (void)count;
    centres.push_back(evaluate(curve, u).position);
  }
  int near_rings = 0;
  for (std::size_t i = 0; i + 1 < centres.size(); ++i) {
    if (glm::length(centres[i + 1]) > kNear) continue;
    ++near_rings;
    EXPECT_LE(glm::length(centres[i + 1] - centres[i]), kSpacing * 1.001f);
  }
  EXPECT_GE(near_rings, int(kNear / kSpacing) - 1);
  // Beyond the zone the straight cone needs no ring but its tip's, those of the halvings on
  // the way to the zone (at 1, 0.5 and 0.25 m) and a chord or two across the zone's edge.
  EXPECT_LE(std::count_if(centres.begin(), centres.end(), [&](glm::vec3 c) { return glm::length(c) > kNear; }), 6);
}

Tree transformed(Tree tree, const glm::quat& rotation, glm::vec3 translation) {
  for (Branch& b : tree.branches)
    for (ControlVertex& cv : b.cvs) cv.position = rotation * cv.position + translation;
  return tree;
}

TEST(Tubes, RotatedTreeGivesTheRotatedMesh) {
  // A tilted trunk turned about z (lobed trees turned any way: LobedTreeMovedAnyWay...).
  Tree tree = make_test_tree(4, 2);
  for (ControlVertex& cv : tree.branches[0].cvs) cv.position += glm::vec3(0.8f, 0.0f, 0.0f) * cv.position.z;
  for (std::size_t i = 1; i < tree.branches.size(); ++i) {
    const Branch& parent =
        tree.branches[static_cast<std::size_t>(find_branch(tree, static_cast<std::uint32_t>(tree.branches[i].parent)))];
    const glm::vec3 shift =
        evaluate_position(make_curve(parent.cvs), tree.branches[i].parent_u) - tree.branches[i].cvs.front().position;
    for (ControlVertex& cv : tree.branches[i].cvs) cv.position += shift;
  }
  validate(tree);
  const glm::quat spin = glm::angleAxis(0.7f, glm::vec3(0, 0, 1));
  const glm::vec3 move(3.0f, -2.0f, 0.5f);
  const TubeMesh a = make_tubes(tree, coarse());
  const TubeMesh b = make_tubes(transformed(tree, spin, move), coarse());
  ASSERT_EQ(a.mesh.triangles, b.mesh.triangles);
  ASSERT_EQ(a.mesh.positions.size(), b.mesh.positions.size());
  for (std::size_t v = 0; v < a.mesh.positions.size(); ++v) {
    EXPECT_LT(glm::distance(spin * a.mesh.positions[v] + move, b.mesh.positions[v]), 1e-4f) << "vertex " << v;
    EXPECT_LT(glm::distance(spin * a.mesh.normals[v], b.mesh.normals[v]), 1e-3f);
  }

  // Any rotation: the same surface (volume, triangle count).
  const glm::quat tilt = glm::angleAxis(1.1f, glm::normalize(glm::vec3(1, 2, 0.5f)));
  const TubeMesh c = make_tubes(transformed(tree, tilt, move), coarse());
  const double va = check_mesh(a.mesh, {.check_self_intersections = false}).volume;
  const double vc = check_mesh(c.mesh, {.check_self_intersections = false}).volume;
  EXPECT_NEAR(vc, va, 1e-3 * va);
  EXPECT_EQ(a.pieces.size(), c.pieces.size());
}

// A lobed trunk with lobed children: the lobes' phase is the frame's, so a mesh that moves
// with the tree needs frames that follow the tree.
Tree lobed_tree() {
  Tree tree = make_test_tree(4, 2);
  tree.branches[0].lobes = 5;
  tree.branches[0].lobe_depth = 0.1f;
  tree.branches[1].lobes = 3;
  tree.branches[1].lobe_depth = 0.15f;
  tree.branches[2].lobes = 4;
  tree.branches[2].lobe_depth = 0.1f;
  validate(tree);
  return tree;
}

TEST(Tubes, LobedTreeMovedAnyWayGivesTheMovedMesh) {
  const Tree tree = lobed_tree();
  const TubeMesh a = make_tubes(tree, coarse());
  for (const glm::quat& q :
       {glm::angleAxis(1.1f, glm::normalize(glm::vec3(1, 2, 0.5f))),
        glm::angleAxis(2.5f, glm::normalize(glm::vec3(-0.3f, 0.2f, -1))), glm::angleAxis(0.4f, glm::vec3(0, 0, 1))}) {
    const glm::vec3 move(-1.5f, 4.0f, 2.25f);
    const TubeMesh b = make_tubes(transformed(tree, q, move), coarse());
    ASSERT_EQ(a.mesh.triangles, b.mesh.triangles);
    ASSERT_EQ(a.triangle_branch, b.triangle_branch);
    ASSERT_EQ(a.mesh.positions.size(), b.mesh.positions.size());
    float worst = 0.0f, worst_normal = 0.0f;
    for (std::size_t v = 0; v < a.mesh.positions.size(); ++v) {
      worst = std::max(worst, glm::distance(q * a.mesh.positions[v] + move, b.mesh.positions[v]));
      worst_normal = std::max(worst_normal, glm::distance(q * a.mesh.normals[v], b.mesh.normals[v]));
    }
    EXPECT_LT(worst, 1e-4f);
    EXPECT_LT(worst_normal, 1e-3f);
  }
}

TEST(Tubes, OutputDoesNotDependOnThreadCount) {
  const Tree tree = make_test_tree(6, 3);
  TubeMesh serial;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    serial = make_tubes(tree, coarse());
  }
  const TubeMesh parallel = make_tubes(tree, coarse());
  EXPECT_EQ(serial.mesh, parallel.mesh);
  EXPECT_EQ(serial.triangle_branch, parallel.triangle_branch);
}

Tree single_branch(std::vector<ControlVertex> cvs) {
  Tree tree;
  Branch b;
  b.cvs = std::move(cvs);
  tree.branches.push_back(b);
  return tree;
}

TEST(Tubes, NearCoincidentControlVerticesStillGiveAValidTube) {
  const Tree tree =
      single_branch({{{0, 0, 0}, 0.1f}, {{0, 0, 1}, 0.09f}, {{0, 1e-6f, 1.0000005f}, 0.09f}, {{0, 0.3f, 2}, 0.05f}});
  validate(tree);
  const TubeMesh tubes = make_tubes(tree, coarse(0.002f));
  expect_valid_pieces(tubes);
}

TEST(Tubes, ZeroRadiusTipsBecomeConeApices) {
  const Tree tree = single_branch({{{0, 0, 0}, 0.05f}, {{0, 0, 1}, 0.02f}, {{0, 0, 2}, 0.0f}});
  validate(tree);
  for (TipCap cap : {TipCap::Rounded, TipCap::Flat}) {
    TubeOptions options = coarse();
    options.tip_cap = cap;
    const TubeMesh tubes = make_tubes(tree, options);
    expect_valid_pieces(tubes);
    EXPECT_EQ(tubes.cap_centres.size(), 1u);  // only the base: the tip is an apex
  }
}

TEST(Tubes, HairpinTighterThanTheRadiusStaysValid) {
  // A sharp V: the curve turns by about 150 degrees within less than the tube radius.
  const Tree tree =
      single_branch({{{0, 0, 0}, 0.08f}, {{0, 0, 1}, 0.08f}, {{0.05f, 0, 1.02f}, 0.08f}, {{0.6f, 0, 0.0f}, 0.06f}});
  validate(tree);
  for (float tolerance : {0.001f, 0.005f, 0.02f}) {
    const TubeMesh tubes = make_tubes(tree, coarse(tolerance));
    expect_valid_pieces(tubes);
  }
}

TEST(Tubes, FilterAndMinRadiusLeaveBranchesOut) {
  const Tree tree = make_test_tree(4, 2);
  TubeOptions options = coarse();
  options.branch_filter = [](const Branch& b) { return b.level != 1; };
  const TubeMesh tubes = make_tubes(tree, options);
  for (std::uint32_t b : tubes.triangle_branch) EXPECT_NE(tree.branches[b].level, 1);
  options.branch_filter = {};
  options.min_radius = 0.1f;
  const TubeMesh thick = make_tubes(tree, options);
  ASSERT_EQ(thick.pieces.size(), 1u);
  const std::vector<std::vector<std::uint32_t>> chains = tube_chains(tree, options);
  ASSERT_EQ(chains.size(), 1u);
  const TubeMesh one = make_chain_tube(tree, chains[0], options);
  EXPECT_EQ(one.mesh, thick.mesh);
}

TEST(Tubes, BadOptionsAreRejected) {
  const Tree tree = make_test_tree(1, 1);
  TubeOptions options;
  options.tolerance = 0.0f;
  EXPECT_THROW(make_tubes(tree, options), InvalidParameter);
  options = {};
  options.min_sides = 2;
  EXPECT_THROW(make_tubes(tree, options), InvalidParameter);
}

}  // namespace
}  // namespace treekit
