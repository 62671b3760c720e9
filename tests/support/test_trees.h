#pragma once
// Trees built in code for tests: a curved trunk with branches and twigs on it, every
// child starting exactly on its parent.

#include <cmath>
#include <cstdint>

#include <glm/geometric.hpp>

#include "treekit/tree/curve.h"
#include "treekit/tree/tree.h"

namespace treekit::testing {

// A curve of `n` CVs from `base` along `direction`, bending sideways by `bend` (metres at
// the tip), tapering from `r0` to `r1`.
inline std::vector<ControlVertex> make_curve_cvs(glm::vec3 base, glm::vec3 direction, float length, int n, float r0,
                                                 float r1, glm::vec3 bend = glm::vec3(0.0f)) {
  std::vector<ControlVertex> cvs(static_cast<std::size_t>(n));
  const glm::vec3 d = glm::normalize(direction);
  for (int i = 0; i < n; ++i) {
    const float s = float(i) / float(n - 1);
    cvs[i].position = base + d * (length * s) + bend * (s * s);
    cvs[i].radius = r0 + (r1 - r0) * s;
  }
  return cvs;
}

inline Branch make_child(const Tree& tree, std::uint32_t parent_index, float u, glm::vec3 direction, float length,
                         int n, float radius_fraction) {
  const Branch& parent = tree.branches[parent_index];
  const BranchCurve curve = make_curve(parent.cvs);
  const CurvePoint at = evaluate(curve, u);
  Branch b;
  b.id = static_cast<std::uint32_t>(tree.branches.size());
  b.parent = static_cast<std::int32_t>(parent.id);
  b.parent_u = u;
  b.level = static_cast<std::uint8_t>(parent.level + 1);
  b.cvs = make_curve_cvs(at.position, direction, length, n, at.radius * radius_fraction, 0.0f,
                         glm::vec3(0, 0, 0.1f * length));
  b.cvs.front().position = evaluate_position(curve, u);  // exactly on the parent
  return b;
}

// Trunk (level 0) with `branches` level-1 children spiralling up it, each with `twigs`
// level-2 children, and a leaf on every twig.
// A leaf at u = 0.8 on the branch added last, tilted 0.7 rad about its frame's normal.
inline void add_leaf_near_tip(Tree& tree, float scale) {
  Leaf leaf;
  leaf.branch = static_cast<std::uint32_t>(tree.branches.size() - 1);
  leaf.u = 0.8f;
  leaf.orientation = glm::angleAxis(0.7f, glm::vec3(1, 0, 0));
  leaf.scale = scale;
  tree.leaves.push_back(leaf);
}

inline Tree make_test_tree(int branches = 6, int twigs = 3) {
  Tree tree;
  Branch trunk;
  trunk.id = 0;
  trunk.lobes = 3;
  trunk.lobe_depth = 0.05f;
  trunk.cvs = make_curve_cvs({0, 0, 0}, {0, 0, 1}, 6.0f, 8, 0.25f, 0.02f, {0.4f, 0.1f, 0});
  tree.branches.push_back(trunk);
  for (int i = 0; i < branches; ++i) {
    const float u = 0.3f + 0.6f * float(i) / float(std::max(1, branches - 1)) * 0.9f;
    const float a = 2.4f * float(i);
    tree.branches.push_back(make_child(tree, 0, u, {std::cos(a), std::sin(a), 0.6f}, 2.0f, 6, 0.5f));
    const std::uint32_t bi = static_cast<std::uint32_t>(tree.branches.size() - 1);
    for (int k = 0; k < twigs; ++k) {
      const float v = 0.35f + 0.5f * float(k) / float(std::max(1, twigs - 1));
      const float b = a + 1.3f * float(k + 1);
      tree.branches.push_back(make_child(tree, bi, v, {std::cos(b), std::sin(b), 0.8f}, 0.5f, 4, 0.6f));
      add_leaf_near_tip(tree, 0.1f);
    }
  }
  tree.style.species = "test";
  return tree;
}

// A tree of straight branches (two CVs each): a 2 m trunk, `limbs` limbs spiralling up it,
// two twigs on each. Posed, every branch moves rigidly (the shader-wind model, wind_data.h).
inline Tree make_straight_tree(int limbs = 4) {
  Tree tree;
  Branch trunk;
  trunk.id = 0;
  trunk.cvs = make_curve_cvs({0, 0, 0}, {0.05f, 0.0f, 1.0f}, 2.0f, 2, 0.08f, 0.03f);
  tree.branches.push_back(trunk);
  for (int i = 0; i < limbs; ++i) {
    const float u = 0.35f + 0.55f * float(i) / float(std::max(1, limbs - 1));
    const float a = 2.4f * float(i);
    Branch limb = make_child(tree, 0, u, {std::cos(a), std::sin(a), 0.5f}, 0.8f, 2, 0.5f);
    limb.cvs.back().position =
        limb.cvs.front().position + 0.8f * glm::normalize(glm::vec3(std::cos(a), std::sin(a), 0.5f));
    tree.branches.push_back(limb);
    const std::uint32_t li = static_cast<std::uint32_t>(tree.branches.size() - 1);
    for (int k = 0; k < 2; ++k) {
      const float b = a + 1.1f * float(2 * k - 1);
      Branch twig = make_child(tree, li, 0.5f + 0.3f * float(k), {std::cos(b), std::sin(b), 0.9f}, 0.3f, 2, 0.5f);
      twig.cvs.back().position =
          twig.cvs.front().position + 0.3f * glm::normalize(glm::vec3(std::cos(b), std::sin(b), 0.9f));
      tree.branches.push_back(twig);
      add_leaf_near_tip(tree, 0.06f);
    }
  }
  tree.style.species = "test";
  return tree;
}

// A straight-ish trunk of `trunk_radius` with `count` limbs of `limb_radius` at their base,
// one above the other `u_step` apart in the trunk's curve parameter (the trunk is 8 m
// long), each turned `turn` radians round it from the last (by default the golden angle,
// as the limbs of a Weber-Penn tree sit).
inline Tree make_stacked_limbs_tree(float trunk_radius, float limb_radius, int count, float u_step,
                                    float turn = 2.39996f) {
  Tree tree;
  Branch trunk;
  trunk.id = 0;
  trunk.cvs = make_curve_cvs({0, 0, 0}, {0, 0, 1}, 8.0f, 9, trunk_radius, 0.3f * trunk_radius, {0.2f, 0.1f, 0});
  tree.branches.push_back(trunk);
  for (int i = 0; i < count; ++i) {
    const float u = 0.25f + u_step * float(i);
    const float a = turn * float(i);
    const BranchCurve curve = make_curve(tree.branches[0].cvs);
    const float fraction = limb_radius / evaluate(curve, u).radius;
    tree.branches.push_back(make_child(tree, 0, u, {std::cos(a), std::sin(a), 0.3f}, 1.5f, 5, fraction));
  }
  tree.style.species = "test";
  return tree;
}

// Four limbs of `limb_radius` spiralling far apart up a trunk of `trunk_radius` (the
// whole-tree hero's windows).
inline Tree make_thick_trunk_tree(float trunk_radius, float limb_radius) {
  return make_stacked_limbs_tree(trunk_radius, limb_radius, 4, 0.15f, 2.4f);
}

// A trunk with two limbs: the first (branch 1) leaves at half height; the second (branch 2)
// leaves below it, runs out 0.6 m along x and then straight up through the first, about
// a metre from its own base.
inline Tree make_crossing_limbs_tree() {
  Tree tree;
  Branch trunk;
  trunk.cvs = make_curve_cvs({0, 0, 0}, {0, 0, 1}, 3.0f, 4, 0.2f, 0.15f);
  tree.branches.push_back(trunk);
  tree.branches.push_back(make_child(tree, 0, 0.5f, {1, 0, 0.2f}, 1.5f, 4, 0.4f));
  for (Branch& b : tree.branches) b.cvs.back().radius = 0.05f;
  Branch crossing = make_child(tree, 0, 0.3f, {1, 0, 0}, 1.5f, 4, 0.4f);
  const glm::vec3 start = crossing.cvs.front().position;
  crossing.cvs = {{start, 0.07f},
                  {start + glm::vec3(0.6f, 0, 0), 0.07f},
                  {start + glm::vec3(0.6f, 0, 0.7f), 0.06f},
                  {start + glm::vec3(0.6f, 0, 1.3f), 0.05f}};
  tree.branches.push_back(crossing);
  return tree;
}

// A clump: several stems (level-0 roots) side by side, as rushes, grasses or a multi-stem
// shrub grow. Stem k stands on a circle of `base_spread` about the origin at z = 0, tilted
// outward by min_tilt..max_tilt degrees (spread over the stems) towards its own azimuth,
// each a little shorter than the last, with 2 or 3 (alternately) level-1 children and a leaf
// on every child. With the default spread the bases are closer than two base radii: the
// stems touch and overlap at the root. Negative tilts lean the stems inward, so that they
// cross each other above the root.
struct ClumpOptions {
  int stems = 5;
  float base_spread = 0.03f;  // metres from the origin to each stem's base
  float base_radius = 0.04f;  // every stem's base radius, metres
  float length = 2.0f;        // the first stem's length, metres
  float min_tilt_degrees = 10.0f;
  float max_tilt_degrees = 30.0f;
  bool leaves = true;
};

inline Tree make_clump_tree(const ClumpOptions& options = {}) {
  Tree tree;
  const float two_pi = 6.28318531f;
  for (int k = 0; k < options.stems; ++k) {
    const float azimuth = two_pi * float(k) / float(options.stems) + 0.2f;
    const glm::vec3 out(std::cos(azimuth), std::sin(azimuth), 0.0f);
    const float t = options.stems > 1 ? float(k) / float(options.stems - 1) : 0.0f;
    const float tilt =
        (options.min_tilt_degrees + t * (options.max_tilt_degrees - options.min_tilt_degrees)) * (two_pi / 360.0f);
    const glm::vec3 direction = std::sin(tilt) * out + glm::vec3(0, 0, std::cos(tilt));
    const float length = options.length * (1.0f - 0.08f * float(k));
    Branch stem;
    stem.id = static_cast<std::uint32_t>(tree.branches.size());
    stem.cvs = make_curve_cvs(options.base_spread * out, direction, length, 7, options.base_radius,
                              0.15f * options.base_radius, 0.08f * length * out);
    tree.branches.push_back(stem);
    const std::uint32_t si = stem.id;
    const int children = 2 + k % 2;
    for (int c = 0; c < children; ++c) {
      const float u = 0.35f + 0.45f * float(c) / float(children - 1);
      const float a = azimuth + 2.1f * float(c + 1);
      tree.branches.push_back(make_child(tree, si, u, {std::cos(a), std::sin(a), 0.9f}, 0.35f * length, 5, 0.6f));
      if (options.leaves) add_leaf_near_tip(tree, 0.08f);
    }
  }
  tree.style.species = "test clump";
  return tree;
}

}  // namespace treekit::testing
