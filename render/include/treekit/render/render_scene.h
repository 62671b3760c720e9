#pragma once
// What the renderer draws, as plain data: triangle meshes placed in the world (bark tubes,
// hero meshes) and instanced meshes (leaves: one prototype, one transform per instance).
// Units are metres, Z is up. Nothing here depends on the ray tracer.

#include <cstdint>
#include <limits>
#include <vector>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "treekit/mesh/mesh.h"

namespace treekit {

struct Material {
  glm::vec3 color{0.6f};  // diffuse albedo, linear
  // Fraction of the light from behind a thin surface that shines through it (leaves).
  float translucency = 0.0f;
  // Per-instance brightness and hue jitter of instanced meshes, so a canopy of identical
  // leaves does not read as one flat colour. 0: every instance has `color`.
  float instance_variation = 0.0f;
  // Draw triangle edges on this surface when RenderOptions::wireframe is set.
  bool wireframe = true;
  // Bark: RenderOptions::bark_checker shows its texture coordinates.
  bool bark = false;
};

// A mesh in world coordinates. Normals are used for shading when present (one per
// position); otherwise faces are shaded flat. Texture coordinates (corner UVs, else vertex
// UVs) only for RenderOptions::bark_checker.
struct SceneMesh {
  Mesh mesh;
  Material material;
};

// One prototype mesh drawn at many places: memory is the prototype plus one transform
// per instance, however many instances there are.
struct InstancedMesh {
  Mesh prototype;                     // in its own frame
  std::vector<glm::mat4> transforms;  // prototype frame to world, affine
  Material material;
  // >0: the prototype is many parts merged, each this many consecutive triangles (a tree's
  // leaves in one mesh), and instance_variation varies per part of every instance.
  std::uint32_t triangles_per_part = 0;
};

struct RenderScene {
  std::vector<SceneMesh> meshes;
  std::vector<InstancedMesh> instanced;
};

struct Box3 {
  glm::vec3 min{std::numeric_limits<float>::max()};
  glm::vec3 max{std::numeric_limits<float>::lowest()};

  bool empty() const { return min.x > max.x || min.y > max.y || min.z > max.z; }
  void extend(glm::vec3 p);
  void extend(const Box3& b);
  glm::vec3 center() const { return 0.5f * (min + max); }
  glm::vec3 size() const { return max - min; }
};

// Bounds of every triangle vertex of the scene, instances transformed.
Box3 scene_bounds(const RenderScene& scene);

std::size_t triangle_count(const RenderScene& scene);         // every instance's triangles counted
std::size_t stored_triangle_count(const RenderScene& scene);  // each prototype's counted once
std::size_t instance_count(const RenderScene& scene);

// What the ray tracer holds for the scene, measured on Embree 3 here: about 128 bytes a
// stored triangle (vertex and index buffers, BVH nodes, primitive references), the
// prototypes counted once, and about 640 bytes an instance (its geometry object, its
// transform and its place in the top-level BVH).
inline constexpr double kRayTracerBytesPerTriangle = 128.0;
inline constexpr double kRayTracerBytesPerInstance = 640.0;
double ray_tracer_bytes(const RenderScene& scene);

}  // namespace treekit
