#include "treekit/render/render_scene.h"

#include <glm/common.hpp>

namespace treekit {

void Box3::extend(glm::vec3 p) {
  min = glm::min(min, p);
  max = glm::max(max, p);
}

void Box3::extend(const Box3& b) {
  if (b.empty()) return;
  extend(b.min);
  extend(b.max);
}

Box3 scene_bounds(const RenderScene& scene) {
  Box3 box;
  for (const SceneMesh& m : scene.meshes)
    for (const glm::uvec3& t : m.mesh.triangles)
      for (int k = 0; k < 3; ++k) box.extend(m.mesh.positions[t[k]]);
  for (const InstancedMesh& group : scene.instanced) {
    Box3 local;
    for (const glm::uvec3& t : group.prototype.triangles)
      for (int k = 0; k < 3; ++k) local.extend(group.prototype.positions[t[k]]);
    if (local.empty()) continue;
    for (const glm::mat4& m : group.transforms)
      for (int corner = 0; corner < 8; ++corner) {
        const glm::vec3 p((corner & 1) ? local.max.x : local.min.x, (corner & 2) ? local.max.y : local.min.y,
                          (corner & 4) ? local.max.z : local.min.z);
        box.extend(glm::vec3(m * glm::vec4(p, 1.0f)));
      }
  }
  return box;
}

std::size_t triangle_count(const RenderScene& scene) {
  std::size_t n = 0;
  for (const SceneMesh& m : scene.meshes) n += m.mesh.triangles.size();
  for (const InstancedMesh& g : scene.instanced) n += g.prototype.triangles.size() * g.transforms.size();
  return n;
}

std::size_t stored_triangle_count(const RenderScene& scene) {
  std::size_t n = 0;
  for (const SceneMesh& m : scene.meshes) n += m.mesh.triangles.size();
  for (const InstancedMesh& g : scene.instanced) n += g.prototype.triangles.size();
  return n;
}

double ray_tracer_bytes(const RenderScene& scene) {
  double bytes = 0.0;
  for (const SceneMesh& m : scene.meshes) bytes += double(m.mesh.triangles.size()) * kRayTracerBytesPerTriangle;
  for (const InstancedMesh& g : scene.instanced)
    bytes += double(g.prototype.triangles.size()) * kRayTracerBytesPerTriangle +
             double(g.transforms.size()) * kRayTracerBytesPerInstance;
  return bytes;
}

std::size_t instance_count(const RenderScene& scene) {
  std::size_t n = 0;
  for (const InstancedMesh& g : scene.instanced) n += g.transforms.size();
  return n;
}

}  // namespace treekit
