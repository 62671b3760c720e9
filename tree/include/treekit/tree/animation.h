#pragma once
// The animation cache (.treeanim): a pose is fixed by one bend vector per branch (pose.h),
// so a cache stores, per frame, exactly those — the bends after collider refinement, so
// posing from the cache reproduces the posed CVs of pose() bit for bit (float32 storage;
// the 16-bit option stores half floats, 1e-3 relative). One cache can animate several
// trees (a forest's instances); each is tied to its tree by branch count and a checksum of
// the tree's hierarchy, rest CVs and leaves (posed leaves are placed from the rest tree's
// leaf records), and a cache is refused for any other tree.
//
// Layout, little-endian:
//   header  magic "\x89TKA\r\n\x1a\n" (8) · version u32 · flags u32 (1: half floats,
//           2: baked without accumulation) · fps f64 · first frame i32 · frame count u32 ·
//           tree count u32 · reserved u32 · payload bytes u64 · CRC-32 of payload u32 ·
//           reserved u32                                                         (56 bytes)
//   payload per tree: branch count u32 · tree checksum u32; then per frame, per tree, per
//           branch (storage order): bend x y z (3 × f32, or 3 × f16)
//   tree checksum: CRC-32 over, per branch in storage order, id u32 · parent i32 ·
//           parent_u f32 · level u8 · CV count u32 · CVs (x y z radius, 4 × f32); then
//           leaf count u32 and, per leaf in storage order, branch id u32 · u f32 ·
//           orientation w x y z (4 × f32) · scale f32
//   Version 2 added the leaves to the tree checksum; version 1 files are refused (bake
//   them again), since their checksums cannot be checked against a tree.
//
// Quantised caches (animation_quantize.h) are version 3, flag 4: after the tree table, one
// step f32 per branch (storage order, every tree), one prediction order u8 per branch, the
// byte count u64 of the residual stream, and the stream deflated (zlib). Each bend component
// is a whole number k of its branch's steps (the bend is float(k · step)); the stream holds,
// per frame, per branch, per component, k minus its prediction from the frames before
// (order 0: 0, 1: k[f-1], 2: 2 k[f-1] - k[f-2]; the order drops to f in frame f), zigzag-coded
// as a LEB128 varint. Float caches are still written as version 2, byte for byte as before.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/tree/forces.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/pose_rig.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

inline constexpr std::uint32_t kAnimationFileVersion = 2;
inline constexpr std::uint32_t kQuantizedAnimationFileVersion = 3;
// A quantisation step holds its branch's largest bend within this many steps, so k · step
// comes back through a float exactly (|k| < 2^23).
inline constexpr double kMaxBendSteps = 4194304.0;  // 2^22
// Frame numbers are int32; the last frame of an animation is below this, so a loop can
// always count one past it.
inline constexpr std::int32_t kMaxAnimationFrameNumber = 2147483647;

struct TreeSignature {
  std::uint32_t branch_count = 0;
  std::uint32_t checksum = 0;  // CRC-32 of ids, parents, parent_u, levels, rest CVs and leaves
  friend bool operator==(const TreeSignature&, const TreeSignature&) = default;
};

TreeSignature tree_signature(const Tree& tree);

struct TreeAnimation {
  double fps = 24.0;
  std::int32_t first_frame = 0;
  std::uint32_t frame_count = 0;
  bool half_floats = false;  // how it is (to be) stored
  bool accumulate = true;    // the pose mode it was baked for
  // Quantised (animation_quantize.h): one step per branch (all trees, storage order), every
  // bend component a whole number of its branch's step. Empty: bends stored as floats.
  std::vector<float> steps;
  std::vector<TreeSignature> trees;
  // bends[(frame - first_frame) * total_branches + tree_offset(k) + branch]
  std::vector<glm::vec3> bends;

  std::size_t total_branches() const;
  std::size_t tree_offset(std::size_t tree) const;
  // The bends of one tree at one frame (throws InvalidParameter for a frame not stored).
  std::span<const glm::vec3> frame_bends(std::int32_t frame, std::size_t tree) const;
};

// One tree to animate: its rig (made from the tree the signature describes) and where it
// stands in the force field.
struct AnimatedTree {
  const PoseRig* rig = nullptr;
  TreeSignature signature;
  SampleOptions sample;
};

struct BakeOptions {
  double fps = 24.0;
  std::int32_t first_frame = 0;
  std::int32_t last_frame = 0;  // inclusive
  bool half_floats = false;
  PoseOptions pose;  // accumulate and bend settings used for collider refinement
  const Progress* progress = nullptr;
};

// Frame f is the pose at t = f / fps. Frames are computed independently (in parallel) and
// each equals pose() at its time. Reports progress over frames; throws Cancelled.
TreeAnimation bake_animation(std::span<const AnimatedTree> trees, const ForceField& field, const BakeOptions& options);

std::vector<std::byte> encode_animation(const TreeAnimation& animation);
// `progress` is checked (Cancelled) while a large cache is read and its bends allocated.
TreeAnimation decode_animation(std::span<const std::byte> bytes, std::string_view source = "<memory>",
                               const Progress* progress = nullptr);
TreeAnimation read_animation(const std::filesystem::path& path, const Progress* progress = nullptr);
void write_animation(const TreeAnimation& animation, const std::filesystem::path& path);

// Throws FileError "<source>: tree <k>: ..." when tree k of the cache is not `tree`.
void check_animation_matches(const TreeAnimation& animation, std::size_t k, const Tree& tree, std::string_view source);

// Cache size per tree per frame, against baking the same tree every frame.
struct AnimationFootprint {
  double cache_bytes = 0.0;       // bend vectors only
  double baked_cv_bytes = 0.0;    // every CV, 16 bytes
  double baked_mesh_bytes = 0.0;  // tube mesh positions: one ring of `ring_sides` vertices per CV, 12 bytes each
};
AnimationFootprint animation_footprint(const Tree& tree, bool half_floats, int ring_sides = 8);

}  // namespace treekit
