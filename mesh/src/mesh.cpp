#include "treekit/mesh/mesh.h"

namespace treekit {

void append(Mesh& mesh, const Mesh& other) {
  const bool was_empty = mesh.positions.empty();
  const auto offset = static_cast<std::uint32_t>(mesh.positions.size());
  const bool keep_normals = was_empty ? !other.normals.empty() : (!mesh.normals.empty() && !other.normals.empty());
  const bool keep_uvs = was_empty ? !other.uvs.empty() : (!mesh.uvs.empty() && !other.uvs.empty());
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

}  // namespace treekit
