#include "treekit/skin/skin_deform.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>

#include "skin_fixtures.h"
#include "treekit/mesh/leaves.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using namespace treekit::testing;

struct Bound {
  Tree tree;
  SkinBinding skin;
  SkinRig rig;
};

Bound bind_test_tree(TubeOptions::Junctions junctions = TubeOptions::Junctions::Stitch, float tolerance = 0.01f) {
  Bound b;
  b.tree = skin_test_tree();
  TubeOptions o;
  o.tolerance = tolerance;
  o.max_sides = 24;
  o.junctions = junctions;
  b.skin = bind_skin(make_tubes(b.tree, o).mesh, b.tree).skin;
  b.rig = make_skin_rig(b.skin, b.tree);
  return b;
}

TEST(SkinDeform, RestPoseReproducesTheBoundMesh) {
  const Bound b = bind_test_tree();
  const Mesh posed = deformed_mesh(b.skin, b.rig, make_skin_pose(b.rig, b.tree));
  const float tol = 1e-6f * bbox_diagonal(b.skin.mesh);
  float worst = 0.0f, worst_normal = 0.0f;
  for (std::size_t v = 0; v < posed.positions.size(); ++v) {
    worst = std::max(worst, glm::length(posed.positions[v] - b.skin.mesh.positions[v]));
    worst_normal = std::max(worst_normal, glm::length(posed.normals[v] - b.skin.mesh.normals[v]));
  }
  EXPECT_LE(worst, tol);
  EXPECT_LE(worst_normal, 1e-5f);
  EXPECT_EQ(posed.triangles, b.skin.mesh.triangles);
}

TEST(SkinDeform, RigidMotionOfTheTreeMovesTheMeshRigidly) {
  const Bound b = bind_test_tree();
  const glm::quat q = glm::angleAxis(0.9f, glm::normalize(glm::vec3(0.3f, -0.5f, 0.8f)));
  const glm::vec3 t(1.5f, -2.0f, 0.25f);
  const Mesh posed = deformed_mesh(b.skin, b.rig, make_skin_pose(b.rig, rigidly_moved(b.tree, q, t)));
  const float tol = 2e-6f * bbox_diagonal(b.skin.mesh);
  for (std::size_t v = 0; v < posed.positions.size(); ++v) {
    ASSERT_LT(glm::length(posed.positions[v] - (q * b.skin.mesh.positions[v] + t)), tol) << "vertex " << v;
    ASSERT_LT(glm::length(posed.normals[v] - q * b.skin.mesh.normals[v]), 1e-4f) << "vertex " << v;
  }
}

TEST(SkinDeform, AwayFromJunctionsVerticesKeepTheirDistanceToTheCurve) {
  const Bound b = bind_test_tree();
  const Tree posed_tree = breeze(b.tree, 0.6f);
  const SkinPose pose = make_skin_pose(b.rig, posed_tree);
  const Mesh posed = deformed_mesh(b.skin, b.rig, pose);
  std::size_t checked = 0;
  float worst = 0.0f;
  for (std::size_t v = 0; v < posed.positions.size(); ++v) {
    if (b.skin.influence_offsets[v + 1] - b.skin.influence_offsets[v] != 1) continue;
    const SkinInfluence& in = b.skin.influences[b.skin.influence_offsets[v]];
    const float rest_distance = glm::length(in.offset);
    const glm::vec3 on_curve = evaluate_position(pose.skeleton.curves[in.branch], in.u);
    const float posed_distance = glm::length(posed.positions[v] - on_curve);
    // Relative to the branch's thickest radius (tips taper to nothing).
    const float r = b.tree.branches[in.branch].cvs.front().radius;
    worst = std::max(worst, std::abs(posed_distance - rest_distance) / r);
    ++checked;
  }
  EXPECT_GT(checked, posed.positions.size() / 2);
  EXPECT_LT(worst, 2e-3f) << "relative to the branch radius";
}

TEST(SkinDeform, BreezeKeepsTubesClosedManifoldAndFreeOfSelfIntersections) {
  const Bound b = bind_test_tree();
  for (float phase : {0.0f, 2.0f}) {
    const SkinPose pose = make_skin_pose(b.rig, breeze(b.tree, 0.5f, phase));
    const Mesh posed = deformed_mesh(b.skin, b.rig, pose);
    const MeshCheckReport report = check_mesh(posed);
    EXPECT_TRUE(report.passed()) << to_text(report);
    const MeshCheckReport rest = check_mesh(b.skin.mesh, {.check_self_intersections = false});
    EXPECT_NEAR(report.volume, rest.volume, 0.02 * rest.volume);
  }
}

// The collar of every junction: triangles within 2.5 child radii of the attachment point,
// volume of the cones from the (posed) attachment point over them.
TEST(SkinDeform, JunctionVolumeStaysWithinAFewPercentOfRest) {
  const Bound b = bind_test_tree(TubeOptions::Junctions::Overlap, 0.003f);
  const Tree posed_tree = breeze(b.tree, 0.8f);
  const SkinPose pose = make_skin_pose(b.rig, posed_tree);
  const Mesh posed = deformed_mesh(b.skin, b.rig, pose);
  const TreeTopology topo = build_topology(b.tree);
  std::size_t junctions = 0;
  for (std::size_t c = 0; c < b.tree.branches.size(); ++c) {
    if (topo.parent_index[c] < 0) continue;
    const glm::vec3 rest_apex = b.tree.branches[c].cvs.front().position;
    const glm::vec3 posed_apex = posed_tree.branches[c].cvs.front().position;
    const float radius = 2.5f * std::max(b.tree.branches[c].cvs.front().radius,
                                         make_curve(b.tree.branches[topo.parent_index[c]].cvs).radii.front() * 0.5f);
    std::vector<std::uint32_t> patch;
    for (std::uint32_t t = 0; t < b.skin.mesh.triangles.size(); ++t) {
      const glm::uvec3 tri = b.skin.mesh.triangles[t];
      const glm::vec3 centre =
          (b.skin.mesh.positions[tri[0]] + b.skin.mesh.positions[tri[1]] + b.skin.mesh.positions[tri[2]]) / 3.0f;
      if (glm::length(centre - rest_apex) < radius) patch.push_back(t);
    }
    if (patch.size() < 8) continue;
    const double v0 = cone_volume(b.skin.mesh, patch, glm::dvec3(rest_apex));
    const double v1 = cone_volume(posed, patch, glm::dvec3(posed_apex));
    EXPECT_NEAR(v1, v0, 0.03 * std::abs(v0)) << "junction of branch " << c;
    ++junctions;
  }
  EXPECT_GT(junctions, 5u);
}

TEST(SkinDeform, SameOutputForAnyThreadCountAndSerial) {
  const Bound b = bind_test_tree();
  const SkinPose pose = make_skin_pose(b.rig, breeze(b.tree, 0.5f));
  Mesh one, two, serial;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = deformed_mesh(b.skin, b.rig, pose);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = deformed_mesh(b.skin, b.rig, pose);
  }
  SkinDeformOptions o;
  o.parallel = false;
  serial = deformed_mesh(b.skin, b.rig, pose, o);
  EXPECT_EQ(one, two);
  EXPECT_EQ(one, serial);
}

// The eight-lane kernel (where the CPU has AVX) and the four-lane one must agree to the
// byte, serial or not, or output would depend on the machine.
TEST(SkinDeform, SameOutputForFourAndEightLanes) {
  const Bound b = bind_test_tree(TubeOptions::Junctions::Overlap, 0.005f);
  const SkinPose pose = make_skin_pose(b.rig, breeze(b.tree, 0.7f, 1.0f));
  SkinDeformOptions four, eight, eight_serial;
  four.wide_simd = false;
  eight_serial.parallel = false;
  const Mesh a = deformed_mesh(b.skin, b.rig, pose, four), c = deformed_mesh(b.skin, b.rig, pose, eight),
             d = deformed_mesh(b.skin, b.rig, pose, eight_serial);
  EXPECT_EQ(a, c);
  EXPECT_EQ(c, d);
}

// Every vertex, the last partial group and vertices with several influences included, lands
// where its blended motion (the scalar path) takes it.
TEST(SkinDeform, EveryVertexFollowsItsBlendedMotion) {
  const Bound b = bind_test_tree(TubeOptions::Junctions::Overlap, 0.005f);
  const SkinPose pose = make_skin_pose(b.rig, breeze(b.tree, 0.7f, 1.0f));
  const float tol = 2e-6f * bbox_diagonal(b.skin.mesh);
  std::size_t blended = 0;
  for (bool wide : {false, true}) {
    SkinDeformOptions o;
    o.wide_simd = wide;
    const Mesh posed = deformed_mesh(b.skin, b.rig, pose, o);
    for (std::size_t v = 0; v < posed.positions.size(); ++v) {
      const DualQuaternion q = vertex_motion(b.rig, pose, v);
      ASSERT_LT(glm::length(posed.positions[v] - transform_point(q, b.skin.mesh.positions[v])), tol) << "vertex " << v;
      ASSERT_LT(glm::length(posed.normals[v] - transform_direction(q, b.skin.mesh.normals[v])), 1e-5f)
          << "vertex " << v;
      if (!wide) blended += b.rig.influences(v).size() > 1;
    }
  }
  EXPECT_GT(blended, 20u);
  EXPECT_NE(b.rig.vertex_count % SkinRig::kGroupSize, 0u) << "pick a mesh whose last group is partial";
}

TEST(SkinDeform, LeavesAtRestMatchTheLeafInstancesAndFollowARigidMotion) {
  const Bound b = bind_test_tree();
  const std::vector<LeafInstance> expected = leaf_instances(b.tree);
  const std::vector<LeafInstance> rest = posed_leaves(b.rig, make_skin_pose(b.rig, b.tree));
  ASSERT_EQ(rest.size(), expected.size());
  for (std::size_t i = 0; i < rest.size(); ++i) {
    EXPECT_LT(glm::length(rest[i].position - expected[i].position), 1e-5f);
    EXPECT_GT(std::abs(glm::dot(rest[i].rotation, expected[i].rotation)), 1.0f - 1e-5f);
  }
  const glm::quat q = glm::angleAxis(0.5f, glm::vec3(0, 1, 0));
  const glm::vec3 t(0.0f, 1.0f, 2.0f);
  const std::vector<LeafInstance> moved = posed_leaves(b.rig, make_skin_pose(b.rig, rigidly_moved(b.tree, q, t)));
  for (std::size_t i = 0; i < rest.size(); ++i) {
    EXPECT_LT(glm::length(moved[i].position - (q * rest[i].position + t)), 1e-4f);
    EXPECT_GT(std::abs(glm::dot(moved[i].rotation, q * rest[i].rotation)), 1.0f - 1e-4f);
  }
}

TEST(SkinDeform, ASkinBoundToAnotherTreeIsRefused) {
  const Bound b = bind_test_tree();
  Tree other = b.tree;
  other.branches[2].cvs.back().position.x += 0.01f;
  EXPECT_THROW(make_skin_rig(b.skin, other), InvalidParameter);
  Tree fewer = skin_test_tree();
  fewer.branches.pop_back();
  EXPECT_THROW(make_skin_pose(b.rig, fewer), InvalidTree);
}

TEST(SkinDeform, DualQuaternionsApplyTheirRigidMotion) {
  const glm::dquat r = glm::angleAxis(1.2, glm::normalize(glm::dvec3(1, 2, 3)));
  const glm::dvec3 t(0.5, -1.0, 2.0);
  const DualQuaternion q = make_dual_quaternion(r, t);
  const glm::vec3 p(0.3f, 0.7f, -1.1f);
  EXPECT_LT(glm::length(transform_point(q, p) - glm::vec3(r * glm::dvec3(p) + t)), 1e-5f);
  EXPECT_LT(glm::length(transform_direction(q, p) - glm::vec3(r * glm::dvec3(p))), 1e-5f);
}

// Posing moves vertices, not triangles: a hero's bark charts stay where they were.
TEST(SkinDeform, PosedMeshesKeepTheirTextureCoordinates) {
  Bound b = bind_test_tree();
  b.skin.mesh.corner_uvs.resize(3 * b.skin.mesh.triangles.size());
  for (std::size_t c = 0; c < b.skin.mesh.corner_uvs.size(); ++c)
    b.skin.mesh.corner_uvs[c] = glm::vec2(float(c % 5), float(c / 3) * 1e-3f);
  const Mesh posed = deformed_mesh(b.skin, b.rig, make_skin_pose(b.rig, breeze(b.tree, 0.3f, 0.5f)));
  EXPECT_NE(posed.positions, b.skin.mesh.positions);
  EXPECT_EQ(posed.corner_uvs, b.skin.mesh.corner_uvs);
  EXPECT_EQ(posed.uvs, b.skin.mesh.uvs);
}

}  // namespace
}  // namespace treekit
