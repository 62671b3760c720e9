#include "treekit/mesh/leaves.h"

#include <gtest/gtest.h>
#include <glm/gtc/quaternion.hpp>

#include "../support/test_trees.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

glm::vec3 area_normal(const Mesh& m) {
  glm::vec3 sum(0.0f);
  for (const glm::uvec3& t : m.triangles)
    sum += glm::cross(m.positions[t[1]] - m.positions[t[0]], m.positions[t[2]] - m.positions[t[0]]);
  return sum;
}

TEST(Leaves, PrototypesSpanTheUnitLengthAndFacePlusY) {
  for (const Mesh& m : {make_quad_leaf({.aspect = 0.4f}), make_blade_leaf({.aspect = 0.4f})}) {
    float zmin = 1e9f, zmax = -1e9f, xmax = 0.0f;
    for (const glm::vec3& p : m.positions) {
      zmin = std::min(zmin, p.z);
      zmax = std::max(zmax, p.z);
      xmax = std::max(xmax, std::abs(p.x));
      EXPECT_EQ(p.y, 0.0f);
    }
    EXPECT_FLOAT_EQ(zmin, 0.0f);
    EXPECT_FLOAT_EQ(zmax, 1.0f);
    EXPECT_LE(xmax, 0.2f + 1e-6f);
    // Every triangle faces +y, the side the normals point to.
    for (const glm::uvec3& t : m.triangles)
      EXPECT_GT(glm::cross(m.positions[t[1]] - m.positions[t[0]], m.positions[t[2]] - m.positions[t[0]]).y, 0.0f);
    EXPECT_GT(area_normal(m).y, 0.0f);
    EXPECT_EQ(m.normals.size(), m.positions.size());
    EXPECT_EQ(m.uvs.size(), m.positions.size());
  }
}

TEST(Leaves, InstancesSitOnTheirBranchInItsFrame) {
  const Tree tree = testing::make_test_tree(3, 2);
  const std::vector<LeafInstance> instances = leaf_instances(tree);
  ASSERT_EQ(instances.size(), tree.leaves.size());
  for (const LeafInstance& inst : instances) {
    const Leaf& leaf = tree.leaves[inst.leaf];
    const BranchCurve curve = make_curve(tree.branches[static_cast<std::size_t>(find_branch(tree, leaf.branch))].cvs);
    const CurvePoint at = evaluate(curve, leaf.u);
    EXPECT_LT(glm::distance(inst.position, at.position), 1e-5f);
    EXPECT_FLOAT_EQ(inst.scale, leaf.scale);
    // The leaf's frame is the branch frame turned by its orientation: the stalk-to-tip axis
    // (local z) keeps the angle the orientation gives it to the branch tangent.
    const glm::vec3 tip_axis = inst.rotation * glm::vec3(0, 0, 1);
    const float expected = (glm::normalize(leaf.orientation) * glm::vec3(0, 0, 1)).z;
    EXPECT_NEAR(glm::dot(tip_axis, at.tangent), expected, 1e-4f);
    EXPECT_NEAR(glm::length(inst.rotation), 1.0f, 1e-5f);
  }
}

TEST(Leaves, InstancesMoveWithTheTree) {
  // A leaf's frame is its branch's frame: turning and moving the tree any way turns and
  // moves every leaf with it (the twigs here start in every direction around the trunk).
  Tree tree = testing::make_test_tree(4, 3);
  tree.leaves.push_back({0, 0.5f, glm::angleAxis(0.3f, glm::vec3(0, 1, 0)), 0.2f});  // on the trunk
  tree.leaves.push_back({1, 0.7f, glm::angleAxis(-0.8f, glm::vec3(0, 0, 1)), 0.2f});
  const std::vector<LeafInstance> a = leaf_instances(tree);
  for (const glm::quat& q :
       {glm::angleAxis(1.3f, glm::normalize(glm::vec3(0.2f, 1.0f, -0.4f))), glm::angleAxis(3.0f, glm::vec3(1, 0, 0))}) {
    const glm::vec3 move(0.5f, -3.0f, 7.0f);
    Tree moved = tree;
    for (Branch& b : moved.branches)
      for (ControlVertex& cv : b.cvs) cv.position = q * cv.position + move;
    const std::vector<LeafInstance> b = leaf_instances(moved);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      EXPECT_LT(glm::distance(q * a[i].position + move, b[i].position), 1e-4f) << "leaf " << i;
      for (const glm::vec3 axis : {glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), glm::vec3(0, 0, 1)})
        EXPECT_LT(glm::distance(q * (a[i].rotation * axis), b[i].rotation * axis), 1e-4f) << "leaf " << i;
    }
  }
}

TEST(Leaves, MergedLeavesAreTheTransformedPrototypes) {
  const Tree tree = testing::make_test_tree(2, 2);
  const Mesh prototype = make_quad_leaf();
  const std::vector<LeafInstance> instances = leaf_instances(tree);
  const Mesh merged = merge_leaves(prototype, instances);
  ASSERT_EQ(merged.positions.size(), prototype.positions.size() * instances.size());
  ASSERT_EQ(merged.triangles.size(), prototype.triangles.size() * instances.size());
  for (std::size_t i = 0; i < instances.size(); ++i)
    for (std::size_t v = 0; v < prototype.positions.size(); ++v) {
      const glm::vec4 by_matrix = instances[i].matrix() * glm::vec4(prototype.positions[v], 1.0f);
      EXPECT_LT(glm::distance(glm::vec3(by_matrix), merged.positions[i * prototype.positions.size() + v]), 1e-5f);
    }
}

TEST(Leaves, MaxLevelLeavesOutLeavesOfDeeperBranches) {
  const Tree tree = testing::make_test_tree(2, 2);
  LeafInstanceOptions options;
  options.max_level = 1;
  EXPECT_TRUE(leaf_instances(tree, options).empty());
}

TEST(Leaves, UserPrototypeIsReadFromAFile) {
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("treekit_leaf_" + std::to_string(::getpid()) + ".obj");
  {
    MeshScene scene;
    Mesh m = make_blade_leaf();
    m.normals.clear();
    scene.bark = m;
    write_obj(file, scene);
  }
  const Mesh m = read_leaf_prototype(file);
  EXPECT_EQ(m.normals.size(), m.positions.size());
  for (const glm::vec3& n : m.normals) EXPECT_NEAR(n.y, 1.0f, 1e-5f);
  std::filesystem::remove(file);
  std::filesystem::path mtl = file;
  std::filesystem::remove(mtl.replace_extension(".mtl"));
}

}  // namespace
}  // namespace treekit

namespace treekit {
namespace {

// The mesh command computes the frames' initial normals once for tubes and leaves: given
// them, both make exactly what they make alone; given the wrong count, both refuse.
TEST(Leaves, SharedInitialNormalsGiveTheSameTubesAndLeaves) {
  const Tree tree = testing::make_test_tree(4, 3);
  const std::vector<glm::vec3> normals = branch_initial_normals(tree);
  const std::vector<LeafInstance> alone = leaf_instances(tree);
  const std::vector<LeafInstance> shared = leaf_instances(tree, {.initial_normals = normals});
  ASSERT_EQ(alone.size(), shared.size());
  for (std::size_t i = 0; i < alone.size(); ++i) {
    EXPECT_EQ(alone[i].position, shared[i].position);
    EXPECT_EQ(alone[i].rotation, shared[i].rotation);
  }
  TubeOptions o;
  o.initial_normals = normals;
  EXPECT_EQ(make_tubes(tree).mesh, make_tubes(tree, o).mesh);
  const std::vector<glm::vec3> short_by_one(normals.begin(), normals.end() - 1);
  o.initial_normals = short_by_one;
  EXPECT_THROW(make_tubes(tree, o), InvalidParameter);
  EXPECT_THROW(leaf_instances(tree, {.initial_normals = short_by_one}), InvalidParameter);
}

// Arbaro's LeafStemLen: a virtual stalk between the branch's axis and the leaf.
TEST(Leaves, ALeafStalkMovesEveryLeafAlongItselfByThatFractionOfItsLength) {
  Tree tree = testing::make_test_tree(3, 2);
  const std::vector<LeafInstance> on_axis = leaf_instances(tree);
  for (const float stalk : {0.5f, -1.1f}) {
    tree.style.leaf_stalk = stalk;
    const std::vector<LeafInstance> moved = leaf_instances(tree);
    ASSERT_EQ(moved.size(), on_axis.size());
    for (std::size_t i = 0; i < moved.size(); ++i) {
      EXPECT_EQ(moved[i].rotation, on_axis[i].rotation);
      const glm::vec3 along = moved[i].rotation * glm::vec3(0, 0, 1);
      const glm::vec3 shift = moved[i].position - on_axis[i].position;
      EXPECT_NEAR(glm::dot(shift, along), stalk * moved[i].scale, 1e-5f);
      EXPECT_NEAR(glm::length(shift), std::abs(stalk) * moved[i].scale, 1e-5f);
    }
  }
}

}  // namespace
}  // namespace treekit
