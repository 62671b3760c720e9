#pragma once
// Curve-parameter skinning, binding: every vertex of a mesh (hero, tubes, a sculpted trunk)
// is tied to where it sits along the branch curves of the rest tree.
//
// An influence is (branch, u, offset, weight): the vertex seen from the branch's rest
// rotation-minimising frame at u (curve_frames.h) is `offset`, so deforming it is "posed
// curve point at u + posed frame × offset" (skin_deform.h).
//
// Choosing branches. For each branch whose tube the vertex is near, u is the nearest point
// of the curve and e = |x − c(u)| − r(u) the distance to that branch's tube surface. Only
// branches with |x − c(u)| ≤ reach × r(u) are candidates, so a thin part of a mesh never
// binds to a distant thick branch, however close it is in absolute terms. The primary
// branch has the smallest e (ties: the thinner branch). Every candidate then gets the weight
//
//   w = K((e − e_min) / (blend × min(r, r_primary)))       K(x) = 1 − smoothstep(0, 1, x)
//
// so away from junctions one branch carries the vertex alone, and across a fillet the
// parent's weight falls and the child's rises smoothly over `blend` child radii: the collar
// follows both and neither tears nor collapses. A child never influences vertices behind
// the plane of its base (it fades out over the same width). At most `max_influences`
// weights are kept (the largest; ties by branch index) and normalised.
//
// Clumps (several stems, stems.h). Stems sway apart, and they touch at the root or cross: a
// vertex of one stem's bark within reach of another (or inside it) would blend with it, or
// go with it, and the bark would stretch or fold between the two. Each connected piece of
// the mesh (a tube, a stem's hero surface) is held only by the branches of its stem: the
// stem of the tube surface its vertices lie on (nearest in absolute distance, so not a tube
// they are buried in) at a sample of them, when more than three quarters agree; a piece that spans stems (one mesh
// sculpted round the clump) is bound vertex by vertex as above. With one stem nothing changes.
//
// A vertex no candidate reaches (a sculpted part far from every curve) binds to the branch
// whose tube surface is nearest and is counted in BindReport::far_vertices.
//
// Search: a bounding-volume hierarchy over short pieces of every curve, each box inflated
// by reach × its radius; then a projection on the piece's chord refined by Newton steps on
// the Hermite curve. Vertices are bound in parallel; the result depends on nothing but the
// inputs (not on the number of threads).

#include <cstdint>
#include <functional>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/mesh/mesh.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

inline constexpr int kMaxSkinInfluences = 4;

struct SkinInfluence {
  std::uint32_t branch = 0;  // branch index in the rest tree
  float u = 0.0f;
  glm::vec3 offset{0.0f};  // in the branch's rest frame at u: (normal, binormal, tangent)
  float weight = 0.0f;     // the weights of a vertex sum to 1
};

struct SkinBinding {
  Mesh mesh;  // the bound mesh, rest pose
  // Influences of vertex v are influences[influence_offsets[v] .. influence_offsets[v + 1]).
  std::vector<std::uint32_t> influence_offsets;
  std::vector<SkinInfluence> influences;
  std::uint32_t tree_checksum = 0;  // skin_tree_checksum of the rest tree
  std::uint32_t branch_count = 0;

  std::size_t vertex_count() const { return mesh.positions.size(); }
};

struct BindOptions {
  // A branch can hold a vertex only within reach × its radius of its curve.
  float reach = 3.0f;
  // Width of the parent–child blend across a junction, in radii of the thinner branch.
  float blend = 1.0f;
  int max_influences = kMaxSkinInfluences;  // 1 .. 4
  // Curve pieces per CV segment in the search structure.
  int pieces_per_segment = 4;
  FrameOptions frames;
  // Whether a branch (by index) may hold a vertex; empty: any. A hero surface is held only
  // by the branches it voxelized: a thinner branch left as a tube passes through it without
  // a collar, and letting it carry the surface around its base folds it. Must be safe to
  // call from several threads; bind throws InvalidParameter if it leaves a vertex no branch.
  std::function<bool(std::uint32_t vertex, std::uint32_t branch)> may_hold;
  const Progress* progress = nullptr;
};

struct BindReport {
  std::size_t vertices = 0;
  std::size_t far_vertices = 0;       // reached by no candidate, bound to the nearest tube
  std::size_t blended_vertices = 0;   // more than one influence
  float max_surface_distance = 0.0f;  // largest |e| of a primary influence, metres
};

struct BindResult {
  SkinBinding skin;
  BindReport report;
};

// A checksum of what a binding depends on in the rest tree: branch count, ids, parents,
// parent_u and every CV (position and radius), in storage order. These also fix the rest
// frames the offsets are written in (branch_initial_normals, curve.h, reads nothing else);
// leaves are not part of a binding (deform places them from the tree it is given).
std::uint32_t skin_tree_checksum(const Tree& rest);

// BindOptions::may_hold from the holders a mesh file carries (mesh.h): a vertex with a
// branch id is held by that branch and, across a stitched joint, by the branch it continues
// or that continues it; a hero-surface vertex by the hero branches. Throws InvalidParameter
// when the holders do not fit the mesh's vertex count or name a branch `rest` lacks.
std::function<bool(std::uint32_t vertex, std::uint32_t branch)> holders_may_hold(const Tree& rest,
                                                                                 const VertexHolders& holders,
                                                                                 std::size_t vertex_count);

// Preconditions: `rest` passes validate(). Throws InvalidParameter for a mesh with no
// vertices, a non-finite position, or options out of range. Takes ownership of `mesh`.
BindResult bind_skin(Mesh mesh, const Tree& rest, const BindOptions& options = {});

}  // namespace treekit
