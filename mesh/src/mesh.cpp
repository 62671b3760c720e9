#include "treekit/mesh/mesh.h"

#include "render_split.h"

namespace treekit {

void append(Mesh& mesh, const Mesh& other) {
  const bool was_empty = mesh.positions.empty();
  const auto offset = static_cast<std::uint32_t>(mesh.positions.size());
  const bool keep_normals = was_empty ? !other.normals.empty() : (!mesh.normals.empty() && !other.normals.empty());
  const bool keep_uvs = was_empty ? !other.uvs.empty() : (!mesh.uvs.empty() && !other.uvs.empty());
  // Corner UVs when either has them and both have texture coordinates of some kind (the
  // same rule as the other attributes, corner or vertex UVs both counting): the side with
  // vertex UVs only gives its corners those, as the writers read them (across a tube's
  // u = 0 seam, u + 1), so its texture looks as it did. Vertex UVs follow their own rule.
  const auto has_texture = [](const Mesh& m) { return !m.uvs.empty() || !m.corner_uvs.empty(); };
  const bool keep_corner_uvs =
      was_empty ? !other.corner_uvs.empty()
                : (has_texture(mesh) && has_texture(other) && (!mesh.corner_uvs.empty() || !other.corner_uvs.empty()));
  if (keep_corner_uvs) {
    if (mesh.corner_uvs.empty()) mesh.corner_uvs = detail::seam_corner_uvs(mesh);
    const std::vector<glm::vec2> derived =
        other.corner_uvs.empty() ? detail::seam_corner_uvs(other) : std::vector<glm::vec2>{};
    const std::vector<glm::vec2>& added = other.corner_uvs.empty() ? derived : other.corner_uvs;
    mesh.corner_uvs.insert(mesh.corner_uvs.end(), added.begin(), added.end());
  } else {
    mesh.corner_uvs.clear();
  }
  mesh.positions.insert(mesh.positions.end(), other.positions.begin(), other.positions.end());
  if (keep_normals)
    mesh.normals.insert(mesh.normals.end(), other.normals.begin(), other.normals.end());
  else
    mesh.normals.clear();
  if (keep_uvs)
    mesh.uvs.insert(mesh.uvs.end(), other.uvs.begin(), other.uvs.end());
  else
    mesh.uvs.clear();
  mesh.triangles.reserve(mesh.triangles.size() + other.triangles.size());
  for (const glm::uvec3& t : other.triangles) mesh.triangles.push_back(t + glm::uvec3(offset));
}

VertexTriangles vertex_triangles(const Mesh& mesh) {
  VertexTriangles out;
  out.offsets.assign(mesh.positions.size() + 1, 0);
  for (const glm::uvec3& t : mesh.triangles)
    for (int c = 0; c < 3; ++c) ++out.offsets[t[c] + 1];
  for (std::size_t v = 0; v < mesh.positions.size(); ++v) out.offsets[v + 1] += out.offsets[v];
  out.triangles.resize(out.offsets.back());
  std::vector<std::uint32_t> fill(out.offsets.begin(), out.offsets.end() - 1);
  for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t)
    for (int c = 0; c < 3; ++c) out.triangles[fill[mesh.triangles[t][c]]++] = t;
  return out;
}

}  // namespace treekit
