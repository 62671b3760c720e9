#pragma once
// Tube meshes: a circle (with optional lobes) swept along each branch curve with
// rotation-minimising frames, closed at both ends, so every piece is a closed,
// outward-oriented 2-manifold by construction.
//
// Chains. A branch that `continues_parent` is stitched to its parent: the two share one
// ring at the joint (no duplicated ring, no T-junction), and the whole chain is one
// watertight piece. When a parent has several continuations (a split into clones), the
// continuation whose start tangent is best aligned with the parent's end tangent carries
// the chain on (ties: lowest branch index); every other clone starts a chain of its own,
// a separate closed tube whose flat base cap sits at the joint, on the parent's axis,
// inside the main chain. A branch branching off the side of its parent is always a
// separate closed tube. With `Junctions::Overlap`, every branch is a tube of its own.
//
// Rings. Ring positions along a curve are chosen so that the outer fibre of the tube
// deviates from the mesh by at most `tolerance` (more rings where the curve bends), and the
// number of sides of a ring so that the polygon deviates from the circle (and the lobes)
// by at most `tolerance` (more sides on the trunk, `min_sides` at twigs). Consecutive
// rings never cross: a ring closer to the previous one than a tiny spacing is dropped,
// and where the curve bends tighter than the tube's radius (a hairpin) the radius of the
// rings there is clamped until each ring lies strictly in front of its neighbour's plane.
// Neighbouring rings with different side counts are joined by a zipper band, so the
// side count can fall along a tapering chain without T-junctions.
//
// Frames. Every branch uses rotation_minimising_frames from its initial normal in
// branch_initial_normals (curve.h), the convention leaves, skinning and the fillet share;
// for a stitched continuation that is its parent's frame normal at u = 1 carried onto its
// tangent, so a chain has no twist across its joints, and since the convention follows
// the tree, a turned and moved tree gives the turned and moved mesh, lobes included. The joint ring lies in the plane
// of the bisector of the two tangents.
//
// Attributes. Vertex normals are those of the analytic surface; UVs are
// (angle around / 2π, arc length along the chain in metres), u in [0, 1) with the seam at
// angle 0 (positions are shared across the seam; writers that need a seam split it).
// The base cap is flat (a fan around a centre vertex on the axis); the tip cap is a
// hemisphere or flat; a ring of zero radius at either end becomes a cone apex.
//
// Branches whose radius is zero everywhere (below 1e-3 · tolerance) have no tube.
// Degenerate input: a chain whose curve folds back onto itself at a joint (the two
// tangents opposite), or where no ring survives, throws InvalidTree naming the branch.

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "treekit/mesh/mesh.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

enum class TipCap : std::uint8_t { Rounded, Flat };

struct TubeOptions {
  // Largest distance, in metres, between the mesh and the analytic tube surface
  // (chordal deviation around and along the tube).
  float tolerance = 0.002f;
  // Branches above this level are left out (with everything hanging from them); -1: all.
  int max_level = -1;
  enum class Junctions { Overlap, Stitch } junctions = Junctions::Stitch;
  int min_sides = 3;
  int max_sides = 96;
  // The side count of a chain's rings (but a rounded tip's cap rings) changes only in
  // steps: the sides of its widest ring, halved each time the radius falls by 4 (never
  // below what the tolerance needs). So the bands between most rings are quads with vertex
  // k above vertex k: the whole-tree hero cuts windows of whole quads out of them.
  bool stepped_sides = false;
  // When set, neighbouring rings of branch `branch` (an index) are at most this many
  // metres apart around the point `position` of its axis, where its radius is `radius`
  // (a number that is not positive, or infinite: only the tolerance places them). The
  // whole-tree hero's windows are whole quads: short ones round each child's base keep the
  // windows of limbs one above the other apart on a straight trunk.
  std::function<float(std::uint32_t branch, glm::vec3 position, float radius)> max_ring_spacing;
  TipCap tip_cap = TipCap::Rounded;
  // Branches for which this returns false are left out (a continuation of a left-out
  // branch then starts a chain of its own). Empty: every branch.
  std::function<bool(const Branch& branch)> branch_filter;
  // When set, the tube of branch `branch` (an index) ends at this parameter, below 1, with
  // its tip cap there (a chain then ends with that branch: leave its continuations out
  // with branch_filter). The whole-tree hero ends a limb cut short before a crossing so.
  std::function<float(std::uint32_t branch)> end_parameter;
  // Branches whose largest radius is below this many metres are left out.
  float min_radius = 0.0f;
  const Progress* progress = nullptr;
  // branch_initial_normals(tree) when the caller has them (leaves use the same); empty:
  // computed here. Kept by the caller for the call.
  std::span<const glm::vec3> initial_normals;
};

// One closed piece: a chain of branches stitched end to end (or a single branch).
struct TubePiece {
  std::vector<std::uint32_t> branches;  // branch indices, base to tip
  std::uint32_t first_vertex = 0, vertex_count = 0;
  std::uint32_t first_triangle = 0, triangle_count = 0;
  // Total turning of the axis over the rings, radians. Neighbouring rings never cross, so
  // only a piece that turns far (more than 90 degrees) can come back onto itself.
  float turning = 0.0f;
  // False when the piece provably keeps clear of itself: between any two of its bands the
  // axis turns by at most 90 degrees, or their bounding capsules are apart. Only pieces
  // where this is true need the exact self-intersection search (tube_check.h).
  bool may_touch_itself = false;
};

struct TubeMesh {
  Mesh mesh;                                   // with normals and UVs
  std::vector<std::uint32_t> triangle_branch;  // per triangle: branch index
  std::vector<std::uint32_t> vertex_branch;    // per vertex: branch index
  std::vector<float> vertex_u;                 // per vertex: curve parameter on that branch
  std::vector<std::uint32_t> cap_centres;      // vertices at the centre of flat caps (on the axis)
  std::vector<std::uint32_t> poles;            // cap centres and apices: no angle around, UV u arbitrary
  std::vector<TubePiece> pieces;               // in the order of the tree's topology
};

// Branch indices of each chain, heads in parent-first order: what make_tubes meshes.
std::vector<std::vector<std::uint32_t>> tube_chains(const Tree& tree, const TubeOptions& options = {});

// Precondition: the tree passes validate().
TubeMesh make_tubes(const Tree& tree, const TubeOptions& options = {});

// The tube of one chain of branch indices (as tube_chains returns them), on its own (the
// frames' initial normals are computed for the whole tree on each call).
TubeMesh make_chain_tube(const Tree& tree, const std::vector<std::uint32_t>& chain, const TubeOptions& options = {});

// Per triangle of `tubes` (made from `tree`), 1 where its branch's level is at least the
// tree style's smooth_levels, so that it is flat-shaded (MeshScene::bark_faceted); empty
// when every level is smooth.
std::vector<char> faceted_triangles(const Tree& tree, const TubeMesh& tubes);

// Sides a ring of radius `radius` needs (with `lobes` lobes of relative depth `lobe_depth`).
int ring_sides(float radius, int lobes, float lobe_depth, const TubeOptions& options = {});

}  // namespace treekit
