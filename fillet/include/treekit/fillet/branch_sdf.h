#pragma once
// The signed distance of the union of branch shapes, rasterized into a sparse narrow band.
//
// Each branch that is thick enough is swept along its Hermite curve as a chain of round
// cones (tapered capsules), a trunk's cut flat at its base: the curve is split into pieces short enough that the chord
// deviates from the curve by less than `chord_tolerance_voxels`, and each piece's distance
// is exact (Quílez's round-cone distance) up to the lobes, which modulate the radius by
// 1 + lobe_depth · sin(lobes · angle) in the branch's rotation-minimising frame (the frame
// the tubes use, from branch_initial_normals, so the lobes turn with the tree) and are
// divided by their Lipschitz factor so the band stays a distance.
//
// A branch is voxelized where its radius is at least `min_radius_voxels` voxels: from its
// base to the first parameter where the radius falls below that, ending there with a
// round cap; the thinner rest stays a tube. A branch takes part only if its parent does at
// its attachment point, so the voxelized part of the tree is always connected, and only if
// it crosses no other voxelized branch (see avoid_crossings), so it stays genus 0.
//
// Rasterization works on 8³ bricks (OpenVDB's leaf size): every piece lists the bricks it
// can reach within the band, the lists are merged sorted by brick, and every brick is then
// evaluated by one task as the minimum over its pieces (plus the junction fillets), so
// the result does not depend on the number of threads. Memory is proportional to the
// surface: bricks deep inside or far outside are never stored.

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct JunctionFillet;  // fillet.h

struct BranchUnionOptions {
  // Voxel size in metres; 0: trunk base radius / voxels_per_trunk_radius.
  float voxel = 0.0f;
  float voxels_per_trunk_radius = 24.0f;
  // Branch parts thinner than this many voxels (radius) stay tubes.
  float min_radius_voxels = 2.0f;
  // Where a shape ends: at the first parameter where the radius falls below this many
  // voxels; negative: min_radius_voxels; 0: every shape runs to its branch's tip (the
  // whole-tree hero, whose junction patches need the branches whole).
  float cut_radius_voxels = -1.0f;
  // Largest distance between a piece's chord and the curve.
  float chord_tolerance_voxels = 0.05f;
  // Longest piece; shorter pieces cull bricks more tightly.
  float max_piece_voxels = 12.0f;
  // A branch that would touch an already voxelized branch other than at its own base
  // (crossing another branch, or falling back onto its parent) would close a loop in the
  // union, a handle: it stays a tube instead, with everything hanging from it.
  bool avoid_crossings = true;
  // Where the contact lies beyond the junction zone, the branch is instead cut short before
  // it (its round cap two radii and two gaps back) and voxelized up to there; the rest of it,
  // and everything hanging from that rest, stay tubes. The whole-tree hero's choice: most
  // crossings are far out along a limb, where its tip meets another's. With it, a child's
  // contact with its parent that runs on unbroken from its base (a child leaving at a
  // shallow angle) is all junction, not only its first 2 parent radii + 3 own radii: one
  // region of contact closes no loop.
  bool cut_before_crossings = false;
  // Closer than this many voxels counts as touching: a gap narrower than about two voxels
  // is below what the band resolves (a crevice that folds the extracted surface), and
  // under wind the two sides move apart differently and meet.
  float min_gap_voxels = 2.0f;
  // A child is voxelized only if the end of its voxelized axis stands this many of its base
  // radii outside its parent: a stub that barely pokes out has no room for a collar and
  // would leave an unfilleted bump (a crease ring); it stays a tube with a buried base.
  // 0: every child thick enough is voxelized.
  float min_emergence_radii = 1.5f;
  // Checked for cancellation between and inside the branches (nothing is reported).
  const Progress* progress = nullptr;
};

// One round cone of a branch sweep, with the frame the lobes are measured in.
struct ShapePiece {
  glm::vec3 a{0.0f}, b{0.0f};  // axis end points
  // End sphere radii (without lobes): the branch radius divided by sqrt(1 + taper²), so
  // the hull's cross-section radius is the branch's, as a tube's rings are.
  float ra = 0.0f, rb = 0.0f;
  glm::vec3 normal_a{1, 0, 0}, normal_b{1, 0, 0};  // frame normals at a and b
  float ua = 0.0f, ub = 0.0f;                      // curve parameters at a and b
  std::uint32_t branch = 0;                        // branch index in the tree
};

struct BranchShape {
  std::uint32_t branch = 0;        // branch index in the tree
  std::int32_t parent_shape = -1;  // index into BranchUnion::shapes, -1 for the trunk
  float cut_u = 1.0f;              // voxelized from u = 0 to here
  std::uint8_t lobes = 0;
  float lobe_depth = 0.0f;
  std::uint32_t first_piece = 0, piece_count = 0;
  // A trunk (a branch with no parent in the tree) ends at its first CV in a flat cut, the
  // plane through it across the curve: every piece of it is cut there, not only the first,
  // whose round cap (and those of the short pieces after it) hung below the ground as a
  // ball as wide as the root flare.
  bool flat_base = false;
  glm::vec3 base_point{0.0f}, base_normal{0.0f, 0.0f, 1.0f};  // the cut plane; the normal points up the trunk
  float base_rounding = 0.0f;  // radius the rim is rounded over, metres (two voxels of the union)
};

struct BranchUnion {
  float voxel = 0.0f;
  std::vector<BranchShape> shapes;            // parent before child
  std::vector<ShapePiece> pieces;             // grouped by shape
  std::vector<std::int32_t> shape_of_branch;  // per branch index: shape index or -1
  double lateral_area = 0.0;                  // surface area of the voxelized sweeps, m²
  std::size_t crossing_branches = 0;          // thick enough, but left as tubes (avoid_crossings)
  std::size_t stub_branches = 0;              // thick enough, but too short outside their parent
  std::size_t cut_branches = 0;               // cut short before a crossing (cut_before_crossings)
};

// Throws InvalidParameter for a non-positive voxel size and InvalidTree when no branch
// is thick enough ("no branch has a radius of at least R voxels of S m").
BranchUnion make_branch_union(const Tree& tree, const BranchUnionOptions& options = {});

// Distance from p to one piece (negative inside), lobes included.
float piece_distance(const ShapePiece& piece, const BranchShape& shape, glm::vec3 p);
// Distance from p to one shape (minimum over its pieces).
float shape_distance(const BranchUnion& shapes, std::uint32_t shape, glm::vec3 p);
// Distance from p to the union of all shapes (brute force; for tests and checks).
float union_distance(const BranchUnion& shapes, glm::vec3 p);

inline constexpr int kBrickSize = 8;  // voxels per brick edge

// A narrow band of signed distances in world units, stored as 8³ bricks. Voxel (i, j, k)
// sits at world position (i, j, k) · voxel. Values are clamped to ±band; a voxel is in
// the band ("active") when |value| < band.
struct SparseDistanceField {
  float voxel = 0.0f;
  float band = 0.0f;                           // metres
  std::vector<glm::ivec3> brick_origins;       // index-space origin of each brick, sorted
  std::vector<std::array<float, 512>> bricks;  // x-major: [(x * 8 + y) * 8 + z]

  std::size_t active_voxels() const;
};

struct RasterizeOptions {
  float band_voxels = 3.0f;
  // Estimated narrow-band voxels above which rasterization is refused up front.
  std::uint64_t max_voxels = 0;  // 0: default_max_voxels()
  const Progress* progress = nullptr;
};

// Bytes per narrow-band voxel over the whole pipeline: the bricks themselves, the surface
// extracted from them, its halfedge mesh and the decimation copies.
inline constexpr double kBytesPerBandVoxel = 64.0;

// Narrow-band voxel count the union would need (from the lateral area), for refusing up
// front; also what max_voxels is compared with.
std::uint64_t estimate_band_voxels(const BranchUnion& shapes, float band_voxels);
// The base radius of the thickest trunk: what voxels_per_trunk_radius and the whole-tree
// hero's min_radius_fraction are relative to.
float thickest_trunk_radius(const Tree& tree);
// The voxel size `options` give for `tree` (voxel, or the trunk radius over
// voxels_per_trunk_radius); throws InvalidParameter when not positive.
float resolve_voxel(const Tree& tree, const BranchUnionOptions& options);
// The same estimate straight from the tree, before any piece is built: the lateral area of
// every branch thick enough for the voxels (as far as it stays so), whose parent is too,
// crossings and stubs not yet taken out. What make_hero_mesh refuses up front.
std::uint64_t estimate_band_voxels(const Tree& tree, const BranchUnionOptions& options, float band_voxels);
// The default max_voxels: what fits in the memory budget (treekit/budget.h).
std::uint64_t default_max_voxels();
// Throws InvalidParameter naming the estimate (voxels and bytes) and the budget when
// `needed` voxels of `voxel` metres exceed max_voxels (0: the default).
void check_voxel_budget(std::uint64_t needed, float voxel, std::uint64_t max_voxels);

// Which pieces and fillets can decide the distance within the band of each brick: what
// rasterize evaluates, kept for exact queries near the surface afterwards.
struct BrickIndex {
  float voxel = 0.0f;
  float band = 0.0f;
  std::vector<std::uint64_t> keys;     // sorted brick keys
  std::vector<std::uint32_t> offsets;  // CSR: entries of brick i are [offsets[i], offsets[i+1])
  std::vector<std::uint32_t> entries;  // piece index, or kFilletEntry | fillet index
  std::vector<char> interior;          // per brick: deeper than the band inside a piece
  static constexpr std::uint32_t kFilletEntry = 0x80000000u;
};

// Throws Cancelled when `progress` asks.
BrickIndex build_brick_index(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets,
                             float band_voxels = 3.0f, const Progress* progress = nullptr);

// The index without the bricks for which `keep(brick, lo, hi)` is false (lo, hi: the
// brick's world box; brick: its position in `index`): a junction patch that needs only
// the part of its shapes' band near the junction.
BrickIndex keep_bricks(const BrickIndex& index,
                       const std::function<bool(std::size_t brick, glm::vec3 lo, glm::vec3 hi)>& keep);

// The filleted union's distance at p, exact within the band (clamped to ±band outside it;
// +band where no brick is indexed).
float indexed_distance(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets, const BrickIndex& index,
                       glm::vec3 p);

// The entries of the brick holding `p` (pieces in increasing order, and fillets flagged
// kFilletEntry), or none when the index has no such brick or it is interior. A piece not
// listed is farther than the band less the brick's diagonal from every point of it.
std::span<const std::uint32_t> brick_entries(const BrickIndex& index, glm::vec3 p);

// Throws InvalidParameter when the estimate exceeds max_voxels (naming the figure).
SparseDistanceField rasterize(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets,
                              const BrickIndex& index, const RasterizeOptions& options = {});
// Throws InvalidParameter when the estimated band exceeds max_voxels (the check rasterize
// makes before any allocation).
void check_voxel_budget(const BranchUnion& shapes, const RasterizeOptions& options);
// Builds the index itself.
SparseDistanceField rasterize(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets,
                              const RasterizeOptions& options = {});

}  // namespace treekit
