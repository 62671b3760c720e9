#pragma once
// Curve-parameter skinning, deformation: a bound mesh (skin_bind.h) follows a posed tree.
//
// Each influence (branch, u, offset, weight) carries its vertex by the rigid motion of the
// branch frame at u from rest to pose, M(u) = F'(u) F(u)^-1, i.e. to "posed curve point at
// u + posed frame × offset" (frames from curve_frames.h). A vertex's influences are blended
// as dual quaternions (linear blend, normalised: Kavan et al. 2007), so where parent and
// child turn apart the collar rotates instead of collapsing towards the chord, as a linear
// blend of positions would; the rotation of the blend turns the normals.
//
// Speed. M is evaluated exactly at fixed samples along every curve (curve_frames.h: the same
// material points in every pose, `samples_per_segment` per CV segment) and blended between
// the two samples around u, so a pose costs one frame evaluation per sample, and a vertex a
// few dual-quaternion multiply-adds over a table that stays in cache, streamed over an
// interleaved vertex record. At rest every M is the identity and the rest mesh comes back;
// under a rigid motion of the tree every M is that motion.
//
// Determinism: each vertex is computed on its own from the same inputs, in a fixed order of
// its terms, so the output is identical for any number of threads.

#include <cstdint>
#include <span>
#include <vector>

#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>

#include "treekit/curve_frames.h"
#include "treekit/leaves.h"
#include "treekit/mesh.h"
#include "treekit/progress.h"
#include "treekit/skin_bind.h"
#include "treekit/tree.h"

namespace treekit {

// A rigid motion x -> rotation x + translation as a unit dual quaternion: real = rotation
// (x, y, z, w), dual = 1/2 (translation, 0) * real.
struct alignas(32) DualQuaternion {
  float real[4] = {0.0f, 0.0f, 0.0f, 1.0f};
  float dual[4] = {0.0f, 0.0f, 0.0f, 0.0f};
};

DualQuaternion make_dual_quaternion(const glm::dquat& rotation, const glm::dvec3& translation);
// Applies a unit dual quaternion to a point / to a direction.
glm::vec3 transform_point(const DualQuaternion& q, glm::vec3 p);
glm::vec3 transform_direction(const DualQuaternion& q, glm::vec3 d);

struct SkinDeformOptions {
  SkeletonSamplingOptions sampling;
  FrameOptions frames;
  // Spread vertices over TBB workers (the result is the same either way).
  bool parallel = true;
};

// Everything deformation needs from a binding and its rest tree, computed once.
struct SkinRig {
  Tree rest;
  SkeletonSampling sampling;
  SkeletonCurves rest_skeleton;
  std::vector<CurveFrame> rest_frames;  // at every sample

  // One term: a sample's transform with a weight. A vertex's terms are consecutive.
  struct Term {
    std::uint32_t sample = 0;
    float weight = 0.0f;
  };
  // Interleaved, 32 bytes: everything one vertex reads besides its terms.
  struct Vertex {
    glm::vec3 position{0.0f};
    std::uint32_t first_term = 0;
    glm::vec3 normal{0.0f};
    std::uint32_t term_count = 0;
  };
  std::vector<Vertex> vertices;
  std::vector<Term> terms;
};

// Throws InvalidParameter when `skin` was bound to another tree (checksum or branch count
// differ), naming both checksums.
SkinRig make_skin_rig(const SkinBinding& skin, const Tree& rest, const SkinDeformOptions& options = {});

// The transforms of one pose.
struct SkinPose {
  SkeletonCurves skeleton;                     // posed curves and initial normals
  std::vector<DualQuaternion> sample_motion;   // per sample: F' F^-1
};

// `posed` must have the branches of the rig's rest tree (throws InvalidTree otherwise).
SkinPose make_skin_pose(const SkinRig& rig, const Tree& posed, const SkinDeformOptions& options = {});

// Writes the deformed positions (and normals, when `normals` is not empty) of every vertex.
// Both spans have the rig's vertex count.
void deform_skin(const SkinRig& rig, const SkinPose& pose, std::span<glm::vec3> positions,
                 std::span<glm::vec3> normals, const SkinDeformOptions& options = {});

// The bound mesh posed: `skin.mesh` with deformed positions and normals.
Mesh deformed_mesh(const SkinBinding& skin, const SkinRig& rig, const SkinPose& pose,
                   const SkinDeformOptions& options = {});

// The blended motion of one vertex (what deform_skin applies), for exporters and tests.
DualQuaternion vertex_motion(const SkinRig& rig, const SkinPose& pose, std::size_t vertex);

// Every leaf of the rig's rest tree (Tree::leaves order) at its (branch, u) on the posed
// curves, rotated by the posed frame there composed with the leaf's orientation, in the
// prototype convention of leaves.h. With the rest pose, the rest instances.
std::vector<LeafInstance> posed_leaves(const SkinRig& rig, const SkinPose& pose, const SkinDeformOptions& options = {});

}  // namespace treekit
