#include "treekit/tree/curve.h"
#include "treekit/tree/segment_distance.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "test_trees.h"

namespace treekit {
namespace {

std::vector<ControlVertex> arc_cvs(float radius, float angle, int n) {
  std::vector<ControlVertex> cvs(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const float a = angle * float(i) / float(n - 1);
    cvs[i] = {{radius * std::cos(a), radius * std::sin(a), 0.0f}, 0.1f};
  }
  return cvs;
}

std::vector<ControlVertex> helix_cvs(int n) {
  std::vector<ControlVertex> cvs(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const float a = 0.5f * float(i);
    cvs[i] = {{std::cos(a), std::sin(a), 0.3f * float(i)}, 0.2f - 0.01f * float(i)};
  }
  return cvs;
}

TEST(Curve, PassesThroughEveryControlVertex) {
  const auto cvs = helix_cvs(9);
  const BranchCurve c = make_curve(cvs);
  for (std::size_t i = 0; i < cvs.size(); ++i) {
    const CurvePoint p = evaluate(c, c.knots[i]);
    EXPECT_LT(glm::length(p.position - cvs[i].position), 1e-5f) << "CV " << i;
    EXPECT_NEAR(p.radius, cvs[i].radius, 1e-6f);
  }
  EXPECT_EQ(c.knots.front(), 0.0f);
  EXPECT_EQ(c.knots.back(), 1.0f);
}

TEST(Curve, KnotsFollowChordLength) {
  const std::vector<ControlVertex> cvs = {{{0, 0, 0}, 1}, {{0, 0, 1}, 1}, {{0, 0, 4}, 1}};
  const BranchCurve c = make_curve(cvs);
  EXPECT_FLOAT_EQ(c.knots[1], 0.25f);
  EXPECT_FLOAT_EQ(c.polyline_length, 4.0f);
  // A straight polyline stays straight and is traversed at constant speed.
  EXPECT_NEAR(evaluate(c, 0.5f).position.z, 2.0f, 1e-5f);
}

TEST(Curve, TangentIsContinuousAcrossKnots) {
  const auto cvs = helix_cvs(7);
  const BranchCurve c = make_curve(cvs);
  for (std::size_t i = 1; i + 1 < cvs.size(); ++i) {
    const glm::vec3 before = evaluate(c, c.knots[i] - 1e-4f).tangent;
    const glm::vec3 after = evaluate(c, c.knots[i] + 1e-4f).tangent;
    EXPECT_GT(glm::dot(before, after), 0.9999f) << "knot " << i;
  }
}

TEST(Curve, ArcLengthOfStraightLineAndCircle) {
  const std::vector<ControlVertex> line = {{{0, 0, 0}, 1}, {{3, 4, 0}, 1}};
  EXPECT_NEAR(arc_length(make_curve(line)), 5.0f, 1e-5f);
  const BranchCurve quarter = make_curve(arc_cvs(2.0f, std::numbers::pi_v<float> / 2, 9));
  EXPECT_NEAR(arc_length(quarter), std::numbers::pi_v<float>, 2e-3f);
  EXPECT_NEAR(arc_length(quarter, 0.0f, 0.5f) + arc_length(quarter, 0.5f, 1.0f), arc_length(quarter), 1e-5f);
}

TEST(Curve, AStraightTaperStaysStraightAndNeverNegative) {
  const std::vector<ControlVertex> cvs = {{{0, 0, 0}, 0.4f}, {{0, 0, 1}, 0.2f}, {{0, 0, 2}, 0.0f}};
  const BranchCurve c = make_curve(cvs);
  EXPECT_NEAR(evaluate(c, 0.25f).radius, 0.3f, 1e-6f);
  EXPECT_NEAR(evaluate(c, 0.8f).radius, 0.08f, 1e-6f);
  for (int i = 0; i <= 100; ++i) EXPECT_GE(evaluate(c, float(i) / 100.0f).radius, 0.0f);
}

// Regression: the radius was linear between CVs, so a root flare (the radius falling fast
// over the first CVs, then slowly) had a kink at every CV, a crease ring in every mesh.
// It is C1 now, and monotone: between two CVs it stays between their radii.
TEST(Curve, RadiusIsC1AndStaysBetweenItsCVs) {
  const std::vector<ControlVertex> cvs = {{{0, 0, 0}, 0.6f},      {{0, 0, 0.15f}, 0.38f}, {{0, 0, 0.5f}, 0.3f},
                                          {{0, 0, 1.5f}, 0.27f},  {{0, 0, 2.0f}, 0.27f},  {{0, 0.1f, 4.0f}, 0.1f},
                                          {{0, 0.3f, 5.0f}, 0.0f}};
  const BranchCurve c = make_curve(cvs);
  // The slope just before and just after every interior CV: linear radii would jump there
  // by the difference of the two secants; a tenth of it is left for the curvature over the
  // finite differences.
  const float h = 1e-4f;
  const auto slope = [&](float u0, float u1) { return (evaluate(c, u1).radius - evaluate(c, u0).radius) / (u1 - u0); };
  int kinks_tested = 0;
  for (std::size_t i = 1; i + 1 < cvs.size(); ++i) {
    const float k = c.knots[i];
    const float secant_jump = std::abs((cvs[i + 1].radius - cvs[i].radius) / (c.knots[i + 1] - k) -
                                       (cvs[i].radius - cvs[i - 1].radius) / (k - c.knots[i - 1]));
    if (secant_jump < 0.05f) continue;
    ++kinks_tested;
    EXPECT_NEAR(slope(k - h, k), slope(k, k + h), 0.1f * secant_jump) << "a kink at CV " << i;
  }
  EXPECT_GE(kinks_tested, 4);
  for (std::size_t i = 0; i + 1 < cvs.size(); ++i)
    for (int j = 0; j <= 20; ++j) {
      const float u = c.knots[i] + (c.knots[i + 1] - c.knots[i]) * float(j) / 20.0f;
      const float r = evaluate(c, u).radius;
      EXPECT_GE(r, std::min(cvs[i].radius, cvs[i + 1].radius) - 1e-6f) << u;
      EXPECT_LE(r, std::max(cvs[i].radius, cvs[i + 1].radius) + 1e-6f) << u;
    }
  // Where the radius stops falling (CVs 3 and 4 equal) it is flat, not overshooting.
  EXPECT_NEAR(evaluate(c, 0.5f * (c.knots[3] + c.knots[4])).radius, 0.27f, 1e-6f);
}

TEST(Frames, AreOrthonormalAndRightHanded) {
  const BranchCurve c = make_curve(helix_cvs(12));
  std::vector<float> us;
  for (int i = 0; i <= 50; ++i) us.push_back(float(i) / 50.0f);
  const auto frames = rotation_minimising_frames(c, us, default_normal(evaluate(c, 0).tangent));
  for (const CurveFrame& f : frames) {
    EXPECT_NEAR(glm::length(f.tangent), 1.0f, 1e-5f);
    EXPECT_NEAR(glm::length(f.normal), 1.0f, 1e-5f);
    EXPECT_NEAR(glm::dot(f.tangent, f.normal), 0.0f, 1e-5f);
    EXPECT_LT(glm::length(glm::cross(f.normal, f.binormal) - f.tangent), 1e-5f);
  }
}

TEST(Frames, DoNotTwistOnAPlanarCurve) {
  // On a planar curve the rotation-minimising frame keeps its normal perpendicular to the
  // plane when it starts so: no twist at all.
  const BranchCurve c = make_curve(arc_cvs(1.5f, 2.5f, 10));
  std::vector<float> us;
  for (int i = 0; i <= 40; ++i) us.push_back(float(i) / 40.0f);
  const auto frames = rotation_minimising_frames(c, us, {0, 0, 1});
  for (const CurveFrame& f : frames) EXPECT_GT(std::abs(f.normal.z), 0.99999f) << "u=" << f.u;
}

TEST(Frames, DependOnTheParameterAloneNotOnWhatElseWasAsked) {
  const BranchCurve c = make_curve(helix_cvs(10));
  const glm::vec3 n0 = default_normal(evaluate(c, 0).tangent);
  const std::vector<float> dense = {0.1f, 0.2f, 0.37f, 0.5f, 0.77f, 0.9f};
  const std::vector<float> alone = {0.77f};
  const CurveFrame a = rotation_minimising_frames(c, dense, n0)[4];
  const CurveFrame b = rotation_minimising_frames(c, alone, n0)[0];
  EXPECT_EQ(a.normal, b.normal);
  EXPECT_EQ(a.position, b.position);
}

// Regression: a parameter one float step away from the frame grid made a step of pure
// rounding noise, and reflecting across it turned the normal by 60-90 degrees.
TEST(Frames, ParameterNextToAGridPointGivesTheGridFrame) {
  // Far from the origin, float spacing (6e-5 m) dwarfs the true step of a few ulps of u.
  auto cvs = helix_cvs(10);
  for (auto& cv : cvs) cv.position += glm::vec3(1000.0f, -1000.0f, 0.0f);
  const BranchCurve c = make_curve(cvs);
  const glm::vec3 n0 = default_normal(evaluate(c, 0).tangent);
  const FrameOptions options;
  int checked = 0;
  for (std::size_t seg = 0; seg + 1 < c.knots.size(); ++seg)
    for (int j = 1; j < options.steps_per_segment; ++j) {
      const float on_grid =
          c.knots[seg] + (c.knots[seg + 1] - c.knots[seg]) * (float(j) / float(options.steps_per_segment));
      std::vector<float> us = {on_grid};
      float u = on_grid;
      for (int k = 0; k < 64; ++k) us.push_back(u = std::nextafter(u, 1.0f));
      const auto f = rotation_minimising_frames(c, us, n0, options);
      for (std::size_t k = 1; k < f.size(); ++k, ++checked)
        ASSERT_GT(glm::dot(f[0].normal, f[k].normal), 0.9999f)
            << "segment " << seg << " step " << j << " +" << k << " ulp";
    }
  EXPECT_GT(checked, 100);
}

TEST(Frames, RotateWithTheCurve) {
  const auto cvs = helix_cvs(10);
  const glm::quat q = glm::angleAxis(1.1f, glm::normalize(glm::vec3(1, 2, 3)));
  auto rotated = cvs;
  for (auto& cv : rotated) cv.position = q * cv.position;
  const BranchCurve c = make_curve(cvs), cr = make_curve(rotated);
  const glm::vec3 n0 = default_normal(evaluate(c, 0).tangent);
  const std::vector<float> us = {0.0f, 0.3f, 0.6f, 1.0f};
  const auto f = rotation_minimising_frames(c, us, n0);
  const auto fr = rotation_minimising_frames(cr, us, q * n0);
  for (std::size_t i = 0; i < us.size(); ++i) {
    EXPECT_LT(glm::length(q * f[i].position - fr[i].position), 1e-4f);
    EXPECT_LT(glm::length(q * f[i].normal - fr[i].normal), 1e-4f);
  }
}

TEST(Frames, DefaultNormalIsPerpendicular) {
  for (glm::vec3 t : {glm::vec3(0, 0, 1), glm::vec3(1, 0, 0), glm::normalize(glm::vec3(0.3f, -0.2f, 0.9f))}) {
    const glm::vec3 n = default_normal(t);
    EXPECT_NEAR(glm::dot(n, t), 0.0f, 1e-6f);
    EXPECT_NEAR(glm::length(n), 1.0f, 1e-6f);
  }
}

// ---- branch_initial_normals ------------------------------------------------------------

Tree moved_tree(Tree tree, const glm::quat& q, glm::vec3 offset) {
  for (Branch& b : tree.branches)
    for (ControlVertex& cv : b.cvs) cv.position = q * cv.position + offset;
  return tree;
}

Branch straight_branch(std::uint32_t id, std::int32_t parent, float parent_u, glm::vec3 from, glm::vec3 to) {
  Branch b;
  b.id = id;
  b.parent = parent;
  b.parent_u = parent_u;
  b.cvs = {{from, 0.1f}, {glm::mix(from, to, 0.5f), 0.08f}, {to, 0.05f}};
  return b;
}

TEST(InitialNormals, TurnAndMoveWithTheTree) {
  const Tree tree = testing::make_test_tree(6, 3);
  const std::vector<glm::vec3> n = branch_initial_normals(tree);
  ASSERT_EQ(n.size(), tree.branches.size());
  for (const glm::quat& q : {glm::angleAxis(1.1f, glm::normalize(glm::vec3(1, 2, 0.5f))),
                             glm::angleAxis(3.1f, glm::vec3(0, 1, 0)), glm::angleAxis(0.3f, glm::vec3(0, 0, 1))}) {
    const std::vector<glm::vec3> m = branch_initial_normals(moved_tree(tree, q, {5.0f, -2.0f, 1.0f}));
    for (std::size_t b = 0; b < n.size(); ++b) EXPECT_LT(glm::distance(q * n[b], m[b]), 1e-4f) << "branch " << b;
  }
}

TEST(InitialNormals, AChildCarriesItsParentsNormalAtParentU) {
  const Tree tree = testing::make_test_tree(6, 3);
  const std::vector<glm::vec3> n = branch_initial_normals(tree);
  for (std::size_t c = 1; c < tree.branches.size(); ++c) {
    const Branch& child = tree.branches[c];
    const std::size_t p = static_cast<std::size_t>(find_branch(tree, static_cast<std::uint32_t>(child.parent)));
    const float u[] = {child.parent_u};
    const CurveFrame f = rotation_minimising_frames(make_curve(tree.branches[p].cvs), u, n[p])[0];
    const glm::vec3 t = evaluate(make_curve(child.cvs), 0.0f).tangent;
    const glm::vec3 expected = glm::normalize(f.normal - glm::dot(f.normal, t) * t);
    EXPECT_LT(glm::distance(n[c], expected), 1e-5f) << "branch " << c;
    EXPECT_NEAR(glm::dot(n[c], t), 0.0f, 1e-5f);
  }
}

TEST(InitialNormals, ATrunkFacesTheFirstBranchThatLeavesIt) {
  Tree tree;
  tree.branches.push_back(straight_branch(0, kNoParent, 0.0f, {0, 0, 0}, {0, 0, 4}));
  // Lowest: nearly along the trunk (under asin 0.1 off it), so it does not count.
  tree.branches.push_back(straight_branch(1, 0, 0.2f, {0, 0, 0.8f}, {0.05f, 0.05f, 2.8f}));
  // Higher, stored first among the rest: leaves towards -y (and up).
  tree.branches.push_back(straight_branch(2, 0, 0.7f, {0, 0, 2.8f}, {0, -1, 3.5f}));
  tree.branches.push_back(straight_branch(3, 0, 0.5f, {0, 0, 2.0f}, {1, 1, 2.5f}));
  const std::vector<glm::vec3> n = branch_initial_normals(tree);
  EXPECT_LT(glm::distance(n[0], glm::normalize(glm::vec3(1, 1, 0))), 1e-5f);  // branch 3: lower than 2
  tree.branches[3].parent_u = 0.9f;
  tree.branches[3].cvs = straight_branch(3, 0, 0.9f, {0, 0, 3.6f}, {1, 1, 4.1f}).cvs;
  EXPECT_LT(glm::distance(branch_initial_normals(tree)[0], glm::vec3(0, -1, 0)), 1e-5f);
}

TEST(InitialNormals, ALoneTrunkFacesItsBendOrTakesTheDefaultWhenStraight) {
  Tree tree;
  tree.branches.push_back(straight_branch(0, kNoParent, 0.0f, {1, 2, 0}, {1, 2, 3}));
  EXPECT_LT(glm::distance(branch_initial_normals(tree)[0], default_normal(glm::vec3(0, 0, 1))), 1e-6f);
  // Bending towards -x: the normal points there (perpendicular to the base tangent).
  tree.branches[0].cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 3.0f, 6, 0.2f, 0.1f, {-0.6f, 0.0f, 0.0f});
  const glm::vec3 n = branch_initial_normals(tree)[0];
  const glm::vec3 t = evaluate(make_curve(tree.branches[0].cvs), 0.0f).tangent;
  const glm::vec3 towards = glm::vec3(-1, 0, 0) - glm::dot(glm::vec3(-1, 0, 0), t) * t;
  EXPECT_LT(glm::distance(n, glm::normalize(towards)), 1e-5f);
  // The default would have been another direction: the bend decides.
  EXPECT_GT(glm::distance(n, default_normal(t)), 0.5f);
}

TEST(InitialNormals, AChildAlongItsParentsNormalStillGetsAPerpendicularNormal) {
  Tree tree;
  tree.branches.push_back(straight_branch(0, kNoParent, 0.0f, {0, 0, 0}, {0, 0, 4}));
  tree.branches.push_back(straight_branch(1, 0, 0.5f, {0, 0, 2}, {1, 1, 2}));  // the trunk's normal
  const std::vector<glm::vec3> n = branch_initial_normals(tree);
  const glm::vec3 t = glm::normalize(glm::vec3(1, 1, 0));
  ASSERT_LT(glm::distance(n[0], t), 1e-5f);  // the trunk faces it
  // The parent's normal projects to nothing: the smallest rotation from the trunk's tangent
  // onto the child's carries the normal to minus the trunk's tangent.
  EXPECT_LT(glm::distance(n[1], glm::vec3(0, 0, -1)), 1e-5f);
}

TEST(Topology, OrdersParentsBeforeChildren) {
  Tree tree = testing::make_test_tree(3, 2);
  std::swap(tree.branches[0], tree.branches.back());  // storage order no longer parent-first
  const TreeTopology topo = build_topology(tree);
  std::vector<int> position(tree.branches.size());
  for (std::size_t k = 0; k < topo.order.size(); ++k) position[topo.order[k]] = int(k);
  for (std::size_t i = 0; i < tree.branches.size(); ++i)
    if (topo.parent_index[i] >= 0) {
      EXPECT_LT(position[topo.parent_index[i]], position[i]);
    }
}

}  // namespace
}  // namespace treekit

namespace treekit {
namespace {

TEST(SegmentClosestPoints, CrossingParallelAndDegenerateSegments) {
  // Crossing at right angles, one above the other.
  SegmentClosestPoints c = segment_closest_points({-1, 0, 0}, {1, 0, 0}, {0, -1, 2}, {0, 1, 2});
  EXPECT_FLOAT_EQ(c.distance, 2.0f);
  EXPECT_FLOAT_EQ(c.s, 0.5f);
  EXPECT_FLOAT_EQ(c.t, 0.5f);
  // Beyond the ends: the closest points are clamped to both segments.
  c = segment_closest_points({0, 0, 0}, {1, 0, 0}, {3, 1, 0}, {5, 1, 0});
  EXPECT_FLOAT_EQ(c.distance, std::sqrt(5.0f));
  EXPECT_FLOAT_EQ(c.s, 1.0f);
  EXPECT_FLOAT_EQ(c.t, 0.0f);
  // Parallel, overlapping: the distance between the lines.
  EXPECT_FLOAT_EQ(segment_closest_points({0, 0, 0}, {2, 0, 0}, {1, 0.5f, 0}, {3, 0.5f, 0}).distance, 0.5f);
  // A point against a segment, and two points.
  EXPECT_FLOAT_EQ(segment_closest_points({1, 1, 0}, {1, 1, 0}, {0, 0, 0}, {2, 0, 0}).distance, 1.0f);
  EXPECT_FLOAT_EQ(segment_closest_points({0, 0, 0}, {0, 0, 0}, {0, 3, 4}, {0, 3, 4}).distance, 5.0f);
}

}  // namespace
}  // namespace treekit
