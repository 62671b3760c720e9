#pragma once
// Posing a tree: every branch bent by its own bend vector (bend.h), top-down, each child
// re-rooted on its posed parent at parent_u and carried rigidly by the accumulated
// orientation J of the course notes:
//
//   z'_i = J_{i-1} z_i,   J_i = R(z'_i × w_i, θ_i) J_{i-1}
//
// with z_i the parent's rest tangent at parent_u, w_i its posed tangent there and θ_i the
// angle between z'_i and w_i (R is written here in world axes, so it multiplies on the
// left; the notes' J_{i-1} R(...) is the same rotation with its axis in the parent's rest
// frame). A pose is a pure function of (rig, bends, options): nothing is carried between
// frames, every branch writes only its own slots, and the result is bit-identical for any
// number of threads.

#include <cstdint>
#include <span>
#include <vector>

#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include "treekit/tree/bend.h"
#include "treekit/tree/collider.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/pose_rig.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct PoseOptions {
  // false: the notes' "no accumulation" comparison — children are moved to their posed
  // attachment point but keep their rest directions.
  bool accumulate = true;
  // Rotation of every trunk about its first CV, applied before bending (J of a trunk).
  glm::quat base_rotation{1.0f, 0.0f, 0.0f, 0.0f};
  // Shapes the posed CVs must stay out of, in the tree's frame. Each branch's bend is
  // refined until its CVs (all but the first, which sits on the parent) are outside.
  std::span<const Collider> colliders;
  CollisionOptions collision;
  BendOptions bend;
  // Spread the branches of each generation over TBB workers (results are identical).
  bool parallel = true;
};

// A posed tree in flat form, laid out like PoseRig::rest_cvs; reused between frames so the
// per-frame loop allocates nothing.
struct PosedFrame {
  std::vector<ControlVertex> cvs;
  std::vector<glm::mat3> orientation;  // per branch: accumulated orientation J (a rotation)
  std::vector<glm::vec3> bends;        // per branch: bend applied (after collider refinement)
  std::vector<std::uint8_t> moved;     // per branch: 0 when it is exactly at rest
  float collision_residual = 0.0f;     // deepest penetration left by the colliders, metres
};

// Poses `rig` with one bend vector per branch (tree storage order) into `frame`.
void pose_with_bends(const PoseRig& rig, std::span<const glm::vec3> bends, PosedFrame& frame,
                     const PoseOptions& options = {});

// The orientations of a posed frame as unit quaternions.
std::vector<glm::quat> orientations(const PosedFrame& frame);

// The posed tree: `rest` with every CV position replaced (ids, radii, leaves unchanged).
Tree posed_tree(const Tree& rest, const PoseRig& rig, const PosedFrame& frame);

struct PoseResult {
  Tree posed;
  // Per branch (storage order): the rotation J carrying the branch's rest frame. The posed
  // rotation-minimising frame at u = 0 starts from J * (rest initial normal), projected
  // perpendicular to the posed tangent there; posed_leaf_transforms does exactly that.
  std::vector<glm::quat> branch_orientation;
  std::vector<glm::vec3> bends;
  float collision_residual = 0.0f;
};

// pose(tree, forces, t): samples the force field at time t (forces.h), turns the moving
// colliders at t into PoseOptions::colliders, and poses; the bend and collision settings
// are the field's. Pure: same inputs, same output. For many frames of one tree, make the
// rig once and call sample_bends / pose_with_bends with a reused PosedFrame.
PoseResult pose(const Tree& tree, const ForceField& forces, double time, const PoseOptions& options = {},
                const SampleOptions& sample = {});

// A leaf placed in the world: position on its branch, orientation (leaf frame to world),
// scale.
struct LeafTransform {
  glm::vec3 position{0.0f};
  glm::quat orientation{1.0f, 0.0f, 0.0f, 0.0f};
  float scale = 1.0f;
};

struct LeafTransformOptions {
  FrameOptions frames;
};

// Leaf transforms of `posed` (same branches and leaves as `rest`): each leaf at (branch, u)
// on the posed curve, its stored orientation taken in the branch's rotation-minimising
// frame, whose initial normal is the rest one (branch_initial_normals(rest), curve.h)
// turned by the branch's orientation. With the rest tree as `posed` and identity
// orientations (or an empty span) it gives the rest transforms.
std::vector<LeafTransform> posed_leaf_transforms(const Tree& rest, const Tree& posed,
                                                 std::span<const glm::quat> branch_orientation,
                                                 const LeafTransformOptions& options = {});

}  // namespace treekit
