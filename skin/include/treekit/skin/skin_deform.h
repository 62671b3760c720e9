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
// few dual-quaternion multiply-adds over a table that stays in cache. Vertices go in groups
// of eight side by side, one per SIMD lane (four lanes with SSE2, eight with AVX where the
// CPU has it, the same bytes out either way), streamed in order. At rest every M is the
// identity and the rest mesh comes back; under a rigid motion of the tree every M is that
// motion.
//
// Determinism: each vertex is computed on its own from the same inputs, in a fixed order of
// its terms, so the output is identical for any number of threads.

#include <cstdint>
#include <span>
#include <vector>

#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>

#include "treekit/mesh/curve_frames.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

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
  // Eight lanes (AVX) where the CPU has them, else four (SSE2 on any x86-64); the result
  // is the same either way.
  bool wide_simd = true;
};

// Everything deformation needs from a binding and its rest tree, computed once.
struct SkinRig {
  Tree rest;
  SkeletonSampling sampling;
  SkeletonCurves rest_skeleton;
  std::vector<CurveFrame> rest_frames;  // at every sample

  // One influence: the blend of two neighbouring samples of its branch, `sample` and
  // `sample + 1` (both always exist; a weight is zero where u falls on a sample), so a
  // vertex reads one contiguous pair of transforms per influence.
  struct Influence {
    std::uint32_t sample = 0;
    float weight0 = 0.0f;  // of `sample`
    float weight1 = 0.0f;  // of `sample + 1`
  };
  // Eight consecutive vertices side by side (lane k: vertex 8 g + k), everything they read
  // but the transforms, so that deformation runs on four or eight lanes without
  // reshuffling its inputs. The first influence of each vertex is inline; `more` holds the
  // index of its further ones in `extra_influences` shifted left by 2, plus their count
  // (0 .. 3). The lanes of the last group past the vertex count repeat its last vertex.
  static constexpr std::size_t kGroupSize = 8;
  struct alignas(32) VertexGroup {
    float position[3][kGroupSize] = {};  // x, y, z rows
    float normal[3][kGroupSize] = {};
    std::uint32_t sample[kGroupSize] = {};
    float weight0[kGroupSize] = {};
    float weight1[kGroupSize] = {};
    std::uint32_t more[kGroupSize] = {};
  };
  std::size_t vertex_count = 0;
  std::vector<VertexGroup> groups;  // (vertex_count + kGroupSize - 1) / kGroupSize
  std::vector<Influence> extra_influences;

  // The influences of one vertex, first one first (for exporters and tests).
  std::vector<Influence> influences(std::size_t vertex) const;
};

// Throws InvalidParameter when `skin` was bound to another tree (checksum or branch count
// differ), naming both checksums, or a vertex has no influence or more than
// kMaxSkinInfluences.
SkinRig make_skin_rig(const SkinBinding& skin, const Tree& rest, const SkinDeformOptions& options = {});

// The transforms of one pose.
struct SkinPose {
  SkeletonCurves skeleton;  // posed curves and initial normals
  // Per sample: F' F^-1, its sign chosen so that neighbouring samples of a branch lie in
  // one hemisphere (q and -q are the same motion; a blend of the two would cancel).
  std::vector<DualQuaternion> sample_motion;
};

// `posed` must have the branches of the rig's rest tree (throws InvalidTree otherwise).
SkinPose make_skin_pose(const SkinRig& rig, const Tree& posed, const SkinDeformOptions& options = {});

// Writes the deformed positions (and normals, when `normals` is not empty) of every vertex.
// Both spans have the rig's vertex count.
void deform_skin(const SkinRig& rig, const SkinPose& pose, std::span<glm::vec3> positions, std::span<glm::vec3> normals,
                 const SkinDeformOptions& options = {});

// The bound mesh posed: `skin.mesh` with deformed positions and normals.
Mesh deformed_mesh(const SkinBinding& skin, const SkinRig& rig, const SkinPose& pose,
                   const SkinDeformOptions& options = {});

// The blended motion of one vertex (what deform_skin applies), for exporters and tests.
DualQuaternion vertex_motion(const SkinRig& rig, const SkinPose& pose, std::size_t vertex);

// Every leaf of the rig's rest tree (Tree::leaves order) at its (branch, u) on the posed
// curves, rotated by the posed frame there composed with the leaf's orientation, in the
// prototype convention of leaves.h. With the rest pose, the rest instances.
std::vector<LeafInstance> posed_leaves(const SkinRig& rig, const SkinPose& pose, const SkinDeformOptions& options = {});

// Which leaves of the rest tree (Tree::leaves order) sit on bark the binding carries: a leaf
// at u on branch b is kept when some vertex is bound to b at u or beyond (less `margin`).
// A mesh that leaves a branch out, or ends it early (a hero surface without its twigs, a
// trunk alone), would otherwise get leaves floating in the air.
struct CarriedLeavesOptions {
  float margin = 0.05f;
};
std::vector<char> carried_leaves(const SkinBinding& skin, const Tree& rest, const CarriedLeavesOptions& options = {});

}  // namespace treekit
