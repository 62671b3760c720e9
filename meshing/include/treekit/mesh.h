#pragma once
// Plain triangle meshes shared by every meshing, fillet and skinning algorithm.

#include <cstdint>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

namespace treekit {

struct Mesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;  // empty, or one per position
  std::vector<glm::vec2> uvs;      // empty, or one per position
  std::vector<glm::uvec3> triangles;  // counter-clockwise seen from outside

  bool empty() const { return triangles.empty(); }
  friend bool operator==(const Mesh&, const Mesh&) = default;
};

// A mesh with its leaf cards kept apart from the bark: leaf cards are open surfaces by
// design, the bark a set of closed solids (mesh_io.h reads files into this).
struct MeshParts {
  Mesh bark;
  Mesh leaves;
};

// Appends `other` to `mesh`, offsetting its indices. Attributes are kept only when both
// meshes have them (or `mesh` was empty).
void append(Mesh& mesh, const Mesh& other);

}  // namespace treekit
