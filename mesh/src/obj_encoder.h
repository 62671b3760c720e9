#pragma once
// The body of an OBJ file (vertices, texture coordinates, normals and faces of named
// objects), written compactly. Internal to the mesh library: write_obj (mesh_io.cpp) works
// out the corner attributes and hands them here.
//
// What makes it compact, none of which changes what a reader builds:
//  - Pieces. Each connected piece (a tube, a leaf) writes its vertices and normals, then its
//    faces, so with relative indices a face names them by small negative numbers.
//  - One pool of texture coordinates at the top of the file, each distinct value once,
//    the most used first: the leaves' coordinates are the prototype's few, indexed 1, 2, ...
//  - Normals once per distinct value within a piece: a flat leaf writes one.
//  - Quads. Two consecutive triangles that share an edge, agree on its corners' attributes,
//    and form a flat, convex quad are written as one face whose fan from its first corner
//    gives the two triangles back, in order.
//  - Short numbers. With a precision, coordinates get the fewest decimals that keep every
//    vertex within it (more in a piece where rounding would turn a triangle over).

#include <span>
#include <string>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "treekit/mesh/mesh.h"

namespace treekit::detail {

struct ObjObject {
  std::string name;                          // the object and its material
  const Mesh* mesh = nullptr;                // positions and triangles
  std::vector<glm::vec3> normals;            // vn values; empty: no normals
  std::vector<glm::uvec3> triangle_normals;  // per triangle, indices into normals
  std::vector<glm::vec2> uvs;                // vt values; empty: no texture coordinates
  std::vector<glm::uvec3> triangle_uvs;      // per triangle, indices into uvs
};

struct ObjEncodeOptions {
  bool z_up = false;  // write treekit's axes; false: OBJ's Y up
  // Largest distance, metres, from a written vertex to its position; 0: every number in
  // its shortest exact form. With a precision, normals get 3 decimals and UVs 4.
  float precision = 0.0f;
  bool relative_indices = true;  // negative indices into the piece's own vertices and normals
};

// Appends the texture coordinate pool and every object to `out`.
void append_obj_objects(std::string& out, std::span<const ObjObject> objects, const ObjEncodeOptions& options = {});

// The decimals that keep a 3D point within `precision` when each coordinate is rounded
// to them (a half unit of the last decimal along each axis: √3/2 · 10^-d); -1 for 0 (exact).
int obj_position_decimals(float precision);

}  // namespace treekit::detail
