#pragma once
// Plain triangle meshes shared by every meshing, fillet and skinning algorithm.

#include <cstdint>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

namespace treekit {

struct Mesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;     // empty, or one per position
  std::vector<glm::vec2> uvs;         // empty, or one per position
  std::vector<glm::uvec3> triangles;  // counter-clockwise seen from outside
  // Empty, or three per triangle (corner c of triangle t at 3t + c): texture coordinates
  // that may differ between the triangles of one vertex, so positions stay shared (the
  // surface stays watertight by index) across UV seams between charts. Where present they
  // are the texture coordinates (writers and renderers prefer them to `uvs`); an operation
  // that changes `triangles` must rebuild or clear them.
  std::vector<glm::vec2> corner_uvs;

  bool empty() const { return triangles.empty(); }
  friend bool operator==(const Mesh&, const Mesh&) = default;
};

// Which branches may carry each vertex of a bark mesh when it is bound to the curves
// (skin_bind.h). The mesh's maker knows: a tube vertex belongs to its own branch's tube, a
// hero-surface vertex to the branches the fillet voxelized. Geometry alone cannot tell
// where tubes cross or a child engulfs its parent's thin tip.
struct VertexHolders {
  static constexpr std::int32_t kHeroSurface = -1;
  static constexpr std::int32_t kLeaf = -2;  // a leaf vertex in a file (read apart from the bark)
  std::vector<std::int32_t> branch;          // per vertex: a branch id, or kHeroSurface
  std::vector<std::uint32_t> hero_branches;  // ids of the branches that carry the hero surface
  bool empty() const { return branch.empty(); }
  friend bool operator==(const VertexHolders&, const VertexHolders&) = default;
};

// A mesh with its leaf cards kept apart from the bark: leaf cards are open surfaces by
// design, the bark a set of closed solids (mesh_io.h reads files into this).
struct MeshParts {
  Mesh bark;
  Mesh leaves;
  VertexHolders bark_holders;  // when the file carries them (PLY written by treekit)
};

// Appends `other` to `mesh`, offsetting its indices. Attributes are kept only when both
// meshes have them (or `mesh` was empty); corner UVs when either has them and the other has
// UVs of either kind (vertex UVs become corners as the writers read them).
void append(Mesh& mesh, const Mesh& other);

// The triangles round each vertex, in index order: those of vertex v are
// triangles[offsets[v] .. offsets[v + 1]) (a triangle with a vertex twice is listed twice).
struct VertexTriangles {
  std::vector<std::uint32_t> offsets, triangles;
};
VertexTriangles vertex_triangles(const Mesh& mesh);

}  // namespace treekit
