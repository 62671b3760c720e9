#pragma once
// Bark texture coordinates for a bark mesh of any origin (a whole-tree hero surface with
// its fillets, tubes, a sculpted trunk), from where each vertex sits on the curves.
//
// Every triangle is mapped in the chart of one branch, the one that holds its three corners
// most (the sum of their skin weights, skin_bind.h): the chart of a branch is its rest
// rotation-minimising frame unrolled at a fixed scale,
//
//   u = angle around the curve from the frame normal × r(t) / texture_size
//   v = (arc length from the root of the branch's line of descent to t
//        + the offset along the tangent beyond either end) / texture_size
//
// so one texture repeat covers texture_size metres of bark both ways on a trunk and on a
// twig alike (a tube is mapped without distortion, a taper with the shear of a cone), and
// a child's v starts at the v of the point it leaves its parent from, so the bark runs on
// from the trunk into each limb and through a stitched chain without a jump. The chart of
// a junction's child holds the child's side of the fillet, its parent's the rest: the UV
// seam between them runs round the fillet where the two surfaces are equally near (the
// middle of the collar), as it must somewhere, since a tube cannot be unrolled onto the
// side of another without a cut. Seams are per-corner texture coordinates
// (Mesh::corner_uvs): positions stay shared, so the mesh stays watertight by index, and
// writers split vertices only where a format needs it. The other seams are the line at
// angle 0 of each chart, and the flat cut at a trunk's base, mapped in its own plane.
// Charts overlap in UV space: this is a tiling bark texture's mapping, not an atlas.
//
// Cost: one binding (skin_bind.h) and a constant per triangle, in parallel; the result does
// not depend on the number of threads.

#include <cstddef>
#include <vector>

#include <glm/vec2.hpp>

#include "treekit/mesh/mesh.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct BarkUvOptions {
  // Metres of bark one repeat of the texture covers, around and along.
  float texture_size = 0.5f;
  // How vertices find their branches: reach, blend and may_hold (a hero surface is held by
  // the branches the fillet voxelized, a tube by its own branch) as for skinning.
  BindOptions bind;
};

struct BarkUvReport {
  std::size_t charts = 0;             // branches whose chart maps at least one triangle
  std::size_t base_triangles = 0;     // mapped in the plane of a trunk's flat base
  std::size_t seam_vertices = 0;      // vertices whose triangles give them more than one UV
  std::size_t projected_corners = 0;  // corners the chart's branch does not hold (projected onto it)
  // Texel density, sqrt(UV area / surface area) × texture_size per triangle: 1 where the
  // bark is mapped at its scale. The area-weighted median, and the fraction of the surface
  // area within 2× of it.
  float density_median = 0.0f;
  float area_within_2x = 0.0f;
};

struct BarkUvResult {
  std::vector<glm::vec2> corner_uvs;  // three per triangle, as Mesh::corner_uvs
  BarkUvReport report;
};

// Preconditions: `rest` passes validate(); the mesh as for bind_skin. Throws
// InvalidParameter for a texture size that is not positive and finite.
BarkUvResult bark_uvs(const Mesh& mesh, const Tree& rest, const BarkUvOptions& options = {});

}  // namespace treekit
