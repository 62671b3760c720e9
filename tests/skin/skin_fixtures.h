#pragma once
// Shared shapes for the skinning tests: a test tree, its tube mesh, poses made with the
// posing module's bend rule, rigid motions, and a few measures.

#include <cmath>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "test_trees.h"
#include "treekit/mesh/mesh.h"
#include "treekit/mesh/tubes.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/pose_rig.h"
#include "treekit/tree/tree.h"

namespace treekit::testing {

// A small test tree (trunk, 4 branches, 2 twigs each) and its coarse tube mesh.
inline Tree skin_test_tree() { return make_test_tree(4, 2); }

inline Mesh skin_test_tubes(const Tree& tree) {
  TubeOptions o;
  o.tolerance = 0.01f;
  o.max_sides = 24;
  return make_tubes(tree, o).mesh;
}

// The tree posed with one bend vector per branch (bend.h rule, rotations accumulated).
inline Tree pose_with(const Tree& tree, const std::vector<glm::vec3>& bends) {
  const PoseRig rig = make_pose_rig(tree);
  PosedFrame frame;
  pose_with_bends(rig, bends, frame);
  return posed_tree(tree, rig, frame);
}

// A breeze-like pose: every branch bent along +x (a little sideways too), more for thinner
// levels, scaled by `strength`.
inline Tree breeze(const Tree& tree, float strength, float phase = 0.0f) {
  std::vector<glm::vec3> bends(tree.branches.size());
  for (std::size_t b = 0; b < bends.size(); ++b) {
    const float level = float(tree.branches[b].level);
    const float s = strength * (0.6f + 0.4f * level) * (1.0f + 0.3f * std::sin(phase + 1.7f * float(b)));
    bends[b] = glm::vec3(1.0f, 0.3f * std::cos(phase + float(b)), 0.0f) * s;
  }
  return pose_with(tree, bends);
}

inline Tree rigidly_moved(const Tree& tree, const glm::quat& rotation, glm::vec3 translation) {
  Tree out = tree;
  for (Branch& b : out.branches)
    for (ControlVertex& cv : b.cvs) cv.position = rotation * cv.position + translation;
  return out;
}

inline float bbox_diagonal(const Mesh& mesh) {
  glm::vec3 lo(1e30f), hi(-1e30f);
  for (const glm::vec3& p : mesh.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  return glm::length(hi - lo);
}

// Volume of the cones from `apex` over the triangles listed: a local volume that the
// patch encloses with the apex (a junction's collar seen from its centre).
inline double cone_volume(const Mesh& mesh, const std::vector<std::uint32_t>& triangles, glm::dvec3 apex) {
  double v = 0.0;
  for (std::uint32_t t : triangles) {
    const glm::dvec3 a = glm::dvec3(mesh.positions[mesh.triangles[t][0]]) - apex;
    const glm::dvec3 b = glm::dvec3(mesh.positions[mesh.triangles[t][1]]) - apex;
    const glm::dvec3 c = glm::dvec3(mesh.positions[mesh.triangles[t][2]]) - apex;
    v += glm::dot(a, glm::cross(b, c)) / 6.0;
  }
  return v;
}

}  // namespace treekit::testing
