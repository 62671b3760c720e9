#pragma once
// Rest and posed rotation-minimising frames of a whole tree, consistent with each other,
// sampled at fixed curve parameters: what curve-parameter skinning and the skinned glTF
// export carry vertices and joints with.
//
// Rest frames. Every branch starts its rotation-minimising frame (curve.h) from its
// initial normal in branch_initial_normals(rest) (curve.h), the convention tubes, leaves,
// posing and the fillet share: a child's carried from its parent's frame at parent_u, a
// trunk's towards the first branch that leaves it, so the rest frames follow the tree.
//
// Posed frames are a pure function of (rest tree, posed tree): no orientation has to be
// shipped with a pose, so a posed tree read from any source (a .treeanim frame, a pose
// computed on a farm) can be skinned. A trunk's posed initial normal is its rest one turned
// by the rotation that best fits (least squares) the CVs of the whole tree hanging from it,
// rest to posed, then by the minimal rotation from that turned tangent to the posed tangent
// at u = 0: the tangent alone cannot tell the trunk's turn about its own axis, the tree
// around it can (a lone straight trunk, where nothing can, falls back to the minimal
// rotation). A child's rest initial
// normal and rest tangent are written in its parent's rest frame at parent_u and re-read in
// the parent's posed frame there (so a child turns with its parent, including the parent's
// twist about its own axis, which a tangent alone cannot tell); the carried normal is then
// turned by the minimal rotation from the carried tangent to the child's posed tangent.
// At rest this gives the rest frames back; under a rigid motion of the tree every frame
// moves with it.
//
// Sampling. The samples of a branch are `samples_per_segment` evenly spaced parameters in
// each CV segment (knots from the rest tree) plus u = 1. Posing keeps segment lengths, hence
// knots, so a sample names the same material point in every pose.

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "treekit/tree/curve.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct SkeletonSamplingOptions {
  int samples_per_segment = 16;
};

struct SkeletonSampling {
  // Samples of branch b are [first_sample[b], first_sample[b + 1]).
  std::vector<std::uint32_t> first_sample;
  std::vector<float> u;               // per sample, increasing within a branch, 0 .. 1
  std::vector<std::uint32_t> branch;  // per sample: branch index
  int samples_per_segment = 0;

  std::size_t sample_count() const { return u.size(); }
};

// Precondition: `rest` passes validate().
SkeletonSampling sample_skeleton(const Tree& rest, const SkeletonSamplingOptions& options = {});

// The sample interval of branch `branch` holding u: global index of its lower sample and
// the fraction of the way to the next one (0 at the last sample).
struct SampleInterval {
  std::uint32_t sample = 0;
  float fraction = 0.0f;
};
SampleInterval locate_sample(const SkeletonSampling& sampling, const BranchCurve& rest_curve, std::uint32_t branch,
                             float u);

// The curves of every branch (tree storage order) and the initial normal each one's frame
// starts from.
struct SkeletonCurves {
  std::vector<BranchCurve> curves;
  std::vector<glm::vec3> initial_normals;
};

SkeletonCurves rest_skeleton(const Tree& rest, const FrameOptions& options = {});

// Posed curves and initial normals, as described above. `posed` must have the same branches
// (ids, parents, CV counts) as `rest`; throws InvalidTree naming the branch otherwise.
SkeletonCurves posed_skeleton(const Tree& rest, const SkeletonCurves& rest_curves, const Tree& posed,
                              const FrameOptions& options = {});

// Frames at every sample, in sample order.
std::vector<CurveFrame> skeleton_frames(const SkeletonCurves& skeleton, const SkeletonSampling& sampling,
                                        const FrameOptions& options = {});

// Frames of branch `branch` at parameters `us`.
std::vector<CurveFrame> branch_frames(const SkeletonCurves& skeleton, std::uint32_t branch, std::span<const float> us,
                                      const FrameOptions& options = {});

// Throws InvalidTree when `posed` does not have the branches of `rest` (same count, ids,
// parents and CV counts); `source` names the posed tree in the message.
void require_same_branches(const Tree& rest, const Tree& posed, std::string_view source = "posed tree");

}  // namespace treekit
