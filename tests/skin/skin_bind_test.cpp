#include "treekit/skin/skin_bind.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>

#include "skin_fixtures.h"
#include "treekit/mesh/curve_frames.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using testing::bbox_diagonal;
using testing::rigidly_moved;
using testing::skin_test_tree;
using testing::skin_test_tubes;

TEST(SkinBind, WeightsArePositiveSumToOneAndAtMostFour) {
  const Tree tree = skin_test_tree();
  const BindResult r = bind_skin(skin_test_tubes(tree), tree);
  const SkinBinding& skin = r.skin;
  ASSERT_EQ(skin.influence_offsets.size(), skin.vertex_count() + 1);
  for (std::size_t v = 0; v < skin.vertex_count(); ++v) {
    const std::uint32_t n = skin.influence_offsets[v + 1] - skin.influence_offsets[v];
    ASSERT_GE(n, 1u);
    ASSERT_LE(n, 4u);
    float sum = 0.0f;
    for (std::uint32_t k = skin.influence_offsets[v]; k < skin.influence_offsets[v + 1]; ++k) {
      EXPECT_GT(skin.influences[k].weight, 0.0f);
      EXPECT_LT(skin.influences[k].branch, tree.branches.size());
      sum += skin.influences[k].weight;
    }
    EXPECT_NEAR(sum, 1.0f, 1e-5f);
  }
  EXPECT_EQ(r.report.far_vertices, 0u);
  EXPECT_GT(r.report.blended_vertices, 0u) << "junctions should blend parent and child";
  EXPECT_EQ(skin.tree_checksum, skin_tree_checksum(tree));
}

TEST(SkinBind, OffsetsInTheRestFramesGiveTheVertexBack) {
  const Tree tree = skin_test_tree();
  const BindResult r = bind_skin(skin_test_tubes(tree), tree);
  const SkeletonCurves rest = rest_skeleton(tree);
  const float tol = 1e-5f * bbox_diagonal(r.skin.mesh);
  for (std::size_t v = 0; v < r.skin.vertex_count(); v += 7)
    for (std::uint32_t k = r.skin.influence_offsets[v]; k < r.skin.influence_offsets[v + 1]; ++k) {
      const SkinInfluence& in = r.skin.influences[k];
      const float u[] = {in.u};
      const CurveFrame f = branch_frames(rest, in.branch, u)[0];
      const glm::vec3 x = f.position + in.offset.x * f.normal + in.offset.y * f.binormal + in.offset.z * f.tangent;
      ASSERT_LT(glm::length(x - r.skin.mesh.positions[v]), tol) << "vertex " << v;
    }
}

TEST(SkinBind, AMovedTreeAndMeshBindToTheSameOffsets) {
  // The rest frames follow the tree: binding the turned and moved mesh to the turned and
  // moved tree gives every vertex the same influences, offsets in the frames included.
  const Tree tree = skin_test_tree();
  const Mesh mesh = skin_test_tubes(tree);
  const glm::quat q = glm::angleAxis(1.2f, glm::normalize(glm::vec3(0.7f, 0.3f, -0.5f)));
  const glm::vec3 move(2.0f, -1.0f, 0.5f);
  Mesh moved_mesh = mesh;
  for (glm::vec3& p : moved_mesh.positions) p = q * p + move;
  for (glm::vec3& n : moved_mesh.normals) n = q * n;
  const BindResult a = bind_skin(mesh, tree);
  const BindResult b = bind_skin(moved_mesh, rigidly_moved(tree, q, move));
  ASSERT_EQ(a.skin.influence_offsets, b.skin.influence_offsets);
  // u comes from a closest-point search, good to float noise along the curve; the offset
  // along the tangent absorbs it.
  const float tol = 1e-4f * bbox_diagonal(mesh);
  float worst = 0.0f;
  for (std::size_t k = 0; k < a.skin.influences.size(); ++k) {
    const SkinInfluence &x = a.skin.influences[k], &y = b.skin.influences[k];
    ASSERT_EQ(x.branch, y.branch) << k;
    EXPECT_NEAR(x.u, y.u, 1e-4f);
    EXPECT_NEAR(x.weight, y.weight, 2e-3f);  // blends of distances, float noise across a junction
    worst = std::max(worst, glm::length(x.offset - y.offset));
  }
  EXPECT_LT(worst, tol);
}

TEST(SkinBind, AwayFromJunctionsEachTubeVertexBindsToItsOwnBranchAlone) {
  const Tree tree = skin_test_tree();
  TubeOptions o;
  o.tolerance = 0.01f;
  o.max_sides = 24;
  o.junctions = TubeOptions::Junctions::Overlap;
  const TubeMesh tubes = make_tubes(tree, o);
  const BindResult r = bind_skin(tubes.mesh, tree);
  const TreeTopology topo = build_topology(tree);
  std::size_t checked = 0;
  for (std::size_t v = 0; v < tubes.mesh.positions.size(); ++v) {
    const std::uint32_t b = tubes.vertex_branch[v];
    const BranchCurve curve = make_curve(tree.branches[b].cvs);
    const float s = arc_length(curve, 0.0f, tubes.vertex_u[v]);
    // Beyond 2.5 parent radii from the base, and clear of every child's base by as much.
    const std::int32_t parent = topo.parent_index[b];
    const float parent_radius = parent >= 0 ? make_curve(tree.branches[parent].cvs).radii.front() : 0.0f;
    if (parent >= 0 && s < 2.5f * parent_radius) continue;
    bool near_child = false;
    for (std::uint32_t k = topo.child_offsets[b]; k < topo.child_offsets[b + 1]; ++k) {
      const Branch& child = tree.branches[topo.children[k]];
      const float along = std::abs(arc_length(curve, 0.0f, child.parent_u) - s);
      if (along < 3.0f * curve.radii.front()) near_child = true;
    }
    if (near_child) continue;
    const std::uint32_t first = r.skin.influence_offsets[v];
    ASSERT_EQ(r.skin.influence_offsets[v + 1] - first, 1u) << "vertex " << v << " of branch " << b;
    EXPECT_EQ(r.skin.influences[first].branch, b) << "vertex " << v;
    ++checked;
  }
  EXPECT_GT(checked, tubes.mesh.positions.size() / 3);
}

TEST(SkinBind, ThinBranchNearAThickOneNeverBindsToIt) {
  // A thin branch hanging from the trunk's top and running down beside the trunk, 2.3-3
  // trunk radii from its axis: within the trunk's reach, but far from its surface.
  Tree tree;
  Branch trunk;
  trunk.cvs = testing::make_curve_cvs({0, 0, 0}, {0, 0, 1}, 4.0f, 6, 0.2f, 0.15f);
  tree.branches.push_back(trunk);
  Branch thin;
  thin.id = 1;
  thin.parent = 0;
  thin.parent_u = 1.0f;
  thin.level = 1;
  thin.cvs = {{{0, 0, 4}, 0.02f},
              {{0.45f, 0, 3.9f}, 0.02f},
              {{0.45f, 0, 3.0f}, 0.02f},
              {{0.45f, 0, 2.0f}, 0.015f},
              {{0.45f, 0, 1.0f}, 0.01f}};
  tree.branches.push_back(thin);
  TubeOptions o;
  o.tolerance = 0.005f;
  o.junctions = TubeOptions::Junctions::Overlap;
  const TubeMesh tubes = make_tubes(tree, o);
  const BindResult r = bind_skin(tubes.mesh, tree);
  for (std::size_t v = 0; v < tubes.mesh.positions.size(); ++v) {
    if (tubes.vertex_branch[v] != 1 || tubes.mesh.positions[v].z > 3.8f) continue;
    for (std::uint32_t k = r.skin.influence_offsets[v]; k < r.skin.influence_offsets[v + 1]; ++k)
      ASSERT_EQ(r.skin.influences[k].branch, 1u) << "thin vertex " << v << " bound to the trunk";
  }
  // And the trunk's own vertices stay on the trunk.
  for (std::size_t v = 0; v < tubes.mesh.positions.size(); ++v) {
    if (tubes.vertex_branch[v] == 0 && tubes.mesh.positions[v].z < 3.5f) {
      ASSERT_EQ(r.skin.influences[r.skin.influence_offsets[v]].branch, 0u);
    }
  }
}

TEST(SkinBind, SameResultForAnyThreadCount) {
  const Tree tree = skin_test_tree();
  const Mesh mesh = skin_test_tubes(tree);
  BindResult one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = bind_skin(mesh, tree);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = bind_skin(mesh, tree);
  }
  ASSERT_EQ(one.skin.influences.size(), two.skin.influences.size());
  EXPECT_EQ(one.skin.influence_offsets, two.skin.influence_offsets);
  for (std::size_t k = 0; k < one.skin.influences.size(); ++k) {
    const SkinInfluence &a = one.skin.influences[k], &b = two.skin.influences[k];
    ASSERT_EQ(a.branch, b.branch);
    ASSERT_EQ(a.u, b.u);
    ASSERT_EQ(a.weight, b.weight);
    ASSERT_EQ(a.offset, b.offset);
  }
}

TEST(SkinBind, FarVerticesAreBoundToTheNearestTubeAndCounted) {
  const Tree tree = skin_test_tree();
  Mesh mesh;
  mesh.positions = {{20.0f, 0.0f, 1.0f}, {0.0f, 0.3f, 1.0f}, {0.1f, 0.0f, 0.1f}};
  mesh.triangles = {{0, 1, 2}};
  const BindResult r = bind_skin(mesh, tree);
  EXPECT_EQ(r.report.far_vertices, 1u);
  ASSERT_EQ(r.skin.influence_offsets[1], 1u);
  EXPECT_EQ(r.skin.influences[0].weight, 1.0f);
  // Bound to the branch whose tube surface is nearest, over all branches.
  float nearest = 1e30f;
  std::uint32_t nearest_branch = 0;
  for (std::uint32_t b = 0; b < tree.branches.size(); ++b) {
    const BranchCurve curve = make_curve(tree.branches[b].cvs);
    for (int i = 0; i <= 2000; ++i) {
      const CurvePoint p = evaluate(curve, float(i) / 2000.0f);
      const float e = glm::length(mesh.positions[0] - p.position) - p.radius;
      if (e < nearest) {
        nearest = e;
        nearest_branch = b;
      }
    }
  }
  EXPECT_EQ(r.skin.influences[0].branch, nearest_branch);
}

TEST(SkinBind, BadInputIsRefused) {
  const Tree tree = skin_test_tree();
  EXPECT_THROW(bind_skin(Mesh{}, tree), InvalidParameter);
  Mesh nan;
  nan.positions = {{0.0f, std::nanf(""), 0.0f}};
  EXPECT_THROW(bind_skin(nan, tree), InvalidParameter);
  BindOptions o;
  o.max_influences = 5;
  EXPECT_THROW(bind_skin(skin_test_tubes(tree), tree, o), InvalidParameter);
  BindOptions none;
  none.may_hold = [](std::uint32_t, std::uint32_t) { return false; };
  EXPECT_THROW(bind_skin(skin_test_tubes(tree), tree, none), InvalidParameter);
}

TEST(SkinBind, OnlyTheBranchesAllowedHoldAVertex) {
  const Tree tree = skin_test_tree();
  const Mesh tubes = skin_test_tubes(tree);
  BindOptions trunk_only;
  trunk_only.may_hold = [](std::uint32_t, std::uint32_t branch) { return branch == 0; };
  const SkinBinding skin = bind_skin(tubes, tree, trunk_only).skin;
  for (const SkinInfluence& i : skin.influences) EXPECT_EQ(i.branch, 0u);
  const SkinBinding free = bind_skin(tubes, tree).skin;
  EXPECT_TRUE(std::any_of(free.influences.begin(), free.influences.end(),
                          [](const SkinInfluence& i) { return i.branch != 0; }));
}

}  // namespace
}  // namespace treekit
