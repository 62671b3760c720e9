#pragma once
// Junction fillets: where a child leaves its parent, the two distances are blended with a
// polynomial smooth minimum, restricted to the junction's neighbourhood.
//
// Why this and not a closing. smin(a, b; k) = min(a, b) − k·h²/4, h = max(0, 1 − |a − b|/k),
// is never above min(a, b), so it only adds material; it adds it only where both surfaces
// are within k of each other, i.e. in the crease; and it is evaluated for one (child,
// parent) pair at a time, so it can never bridge a branch to a neighbour the way a closing
// of the whole union does (FINDINGS: closing webbed branches, χ fell from 2 to 0). In the
// crease between two surfaces the blend meets each of them at distance k from the other
// one — the collar size — so k = fillet × child radius. The smooth minimum's k is further
// multiplied by a weight that is 1 near the crease curve and falls smoothly (C¹) to 0 at
// `falloff_outer` × k from it, so nothing changes more than two child radii away, and it is
// reduced where another branch comes close to the crease (`clearance_fraction`). The
// clones of a split get the same blend against each other, which rounds the crotch of
// the fork.
//
// OpenVDB 10 has no LevelSetFilter::fillet (v12) and no tube-complex level sets (v12.1);
// its offset() moves half a voxel per pass (slow for large closings) and a closing is not
// local. The analytic blend needs none of them and costs one more distance per voxel near
// junctions.

#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/fillet/branch_sdf.h"

#include "treekit/tree/progress.h"

namespace treekit {

struct FilletOptions {
  // Collar size as a multiple of the child's radius at the crease; 0: no fillets.
  float fillet = 1.0f;
  // The blend weight is 1 within falloff_inner · k of the crease and 0 beyond
  // falloff_outer · k.
  float falloff_inner = 1.25f;
  float falloff_outer = 2.0f;
  // k is reduced so that the collar stays this fraction of the clearance away from any
  // branch other than the child, its parent and branches attached to either nearby.
  float clearance_fraction = 0.8f;
  // Points around the crease curve.
  int crease_samples = 32;
  // Checked for cancellation inside every junction (nothing is reported).
  const Progress* progress = nullptr;
};

struct JunctionFillet {
  // Indices into BranchUnion::shapes: the child and the surface it leaves, its parent or,
  // in the crotch of a split, an earlier clone of the same split (between_siblings).
  std::uint32_t child_shape = 0, parent_shape = 0;
  bool between_siblings = false;
  float child_radius = 0.0f;  // child radius where its axis leaves the parent, metres
  float size = 0.0f;          // k: collar size in metres (after clearance limiting)
  float requested_size = 0.0f;
  glm::vec3 centre{0.0f};     // mean of the crease points
  float reach = 0.0f;         // every point the blend changes is within this of `centre`
  float weight_inner = 0.0f;  // the weight is 1 within this distance of the crease (metres)
  float weight_outer = 0.0f;  // and 0 beyond this one
  // The crease: where the child's surface meets the parent's, a closed loop around the
  // child (on the union's surface, its concave edge).
  std::vector<glm::vec3> crease;
  // Pieces of the child and of the parent that can matter within `reach` of `centre`.
  std::vector<std::uint32_t> child_pieces, parent_pieces;
};

std::vector<JunctionFillet> make_junction_fillets(const BranchUnion& shapes, const FilletOptions& options = {});

// Blend weight in [0, 1] at p for one junction (1 at the crease, 0 far from it).
float fillet_weight(const JunctionFillet& fillet, glm::vec3 p);
// Distance from p to the crease loop.
float crease_distance(const JunctionFillet& fillet, glm::vec3 p);

// The filleted distance of one junction at p: the smooth minimum of child and parent
// distances, at most k/4 below min(child, parent); +max() where the weight is 0 (the
// plain union decides there).
float fillet_distance(const BranchUnion& shapes, const JunctionFillet& fillet, glm::vec3 p);

// Distance of the whole filleted shape at p (brute force; for tests and checks).
float filleted_union_distance(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets, glm::vec3 p);

inline float smooth_min(float a, float b, float k) {
  if (k <= 0.0f) return a < b ? a : b;
  const float d = a > b ? a - b : b - a;
  const float h = d < k ? 1.0f - d / k : 0.0f;
  return (a < b ? a : b) - 0.25f * k * h * h;
}

}  // namespace treekit
