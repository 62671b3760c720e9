#pragma once
// split_for_render (mesh_io.h) as a plan over the input mesh, for a writer that streams the
// render mesh to its file instead of building it: the input's vertices whose UV or normal
// change (to those of their first corner), the copies appended after them, and the
// triangle corners that move to a copy. Each list is short next to the mesh (a seam, cap
// rims, apices). Internal to the mesh library.
//
// A mesh with corner UVs (Mesh::corner_uvs) is split where they differ, as they are: the
// u = 0 seam and pole rules are for per-vertex UVs only.

#include <cstdint>
#include <utility>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "treekit/mesh/mesh.h"

namespace treekit::detail {

struct RenderSplit {
  // What the input has, and so the output: uvs also when it has only corner UVs (the
  // unchanged vertices' UVs are then (0, 0), Mesh::uvs being empty).
  bool uvs = false, normals = false;
  // Input vertices that take their first corner's attributes, in increasing order.
  std::vector<std::uint32_t> changed_vertices;
  std::vector<glm::vec2> changed_uvs;      // per changed vertex (when uvs)
  std::vector<glm::vec3> changed_normals;  // per changed vertex (when normals)
  // Copies, as output vertices positions.size() + i.
  std::vector<std::uint32_t> copy_source;
  std::vector<glm::vec2> copy_uvs;
  std::vector<glm::vec3> copy_normals;
  // (corner 3 t + k, output vertex), in increasing corner order.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> moved_corners;
};

// `faceted`: per triangle, nonzero for flat shading (its corners take the face's normal);
// empty or short: smooth.
RenderSplit plan_render_split(const Mesh& mesh, const std::vector<std::uint32_t>& poles,
                              const std::vector<char>& faceted = {});

// Throws std::logic_error naming `who` unless the corner UVs are empty or three per triangle:
// every maker of a Mesh keeps them so (mesh.h), so a mismatch is a bug, not bad input.
void check_corner_uvs(const Mesh& mesh, const char* who);

// Per-vertex UVs as corners, the way the writers read them (`poles` as plain vertices):
// across the u = 0 seam of a tube a corner takes u + 1, so each triangle interpolates
// continuously. Three per triangle.
std::vector<glm::vec2> seam_corner_uvs(const Mesh& mesh);

}  // namespace treekit::detail
