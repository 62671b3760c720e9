#pragma once
// split_for_render (mesh_io.h) as a plan over the input mesh, for a writer that streams the
// render mesh to its file instead of building it: the input's vertices whose UV or normal
// change (to those of their first corner), the copies appended after them, and the
// triangle corners that move to a copy. Each list is short next to the mesh (a seam, cap
// rims, apices). Internal to the mesh library.

#include <cstdint>
#include <utility>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "treekit/mesh/mesh.h"

namespace treekit::detail {

struct RenderSplit {
  bool uvs = false, normals = false;  // what the input has, and so the output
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

}  // namespace treekit::detail
