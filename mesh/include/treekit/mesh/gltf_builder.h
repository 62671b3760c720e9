#pragma once
// Assembles a tinygltf model (one buffer, 4-byte aligned views) and encodes it as GLB, for
// the static scene writer (mesh) and the skinned writer (skin) alike. tinygltf's types are
// only declared here: a caller that touches the model includes <tiny_gltf.h> itself.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

#include "treekit/mesh/mesh.h"
#include "treekit/mesh/mesh_io.h"

namespace tinygltf {
class Model;
class Node;
}  // namespace tinygltf

namespace treekit::gltf {

// Z-up to glTF's Y-up: -90 degrees about x, (x, y, z) -> (x, z, -y).
inline glm::vec3 to_y_up(glm::vec3 v) { return {v.x, v.z, -v.y}; }

// glTF colour factors are linear; treekit's style colours are sRGB. (Inline: the streamed
// writer uses it without pulling in tinygltf.)
inline double srgb_to_linear(float c) {
  const double x = std::clamp(static_cast<double>(c), 0.0, 1.0);
  return x <= 0.04045 ? x / 12.92 : std::pow((x + 0.055) / 1.055, 2.4);
}

// Normals scaled to unit length; a zero or non-finite one becomes +Y.
std::vector<glm::vec3> unit_normals(const std::vector<glm::vec3>& normals);

// The bytes of write_glb's model built through tinygltf's Model and writer: the same
// buffer views, accessors, materials and nodes in the same order (JSON spelt otherwise),
// the reference the streamed writer is checked and timed against.
std::vector<std::byte> encode_glb_with_tinygltf(const MeshScene& scene, const MeshWriteOptions& options = {});

class Builder {
 public:
  Builder();
  ~Builder();
  Builder(const Builder&) = delete;
  Builder& operator=(const Builder&) = delete;

  // Appends raw bytes as a bufferView; returns its index.
  int view(const void* data, std::size_t bytes, int target);
  int accessor(int view, std::size_t byte_offset, std::size_t count, int component, int type,
               std::vector<double> min = {}, std::vector<double> max = {});
  template <class T>
  int data(const std::vector<T>& v, int component, int type, int target, std::vector<double> min = {},
           std::vector<double> max = {}) {
    return accessor(view(v.data(), v.size() * sizeof(T), target), 0, v.size(), component, type, std::move(min),
                    std::move(max));
  }
  // Float VEC3 data, with the min/max bounds glTF requires on positions when `bounds`.
  int vec3(const std::vector<glm::vec3>& v, int target, bool bounds);
  // Flipped v (glTF's image rows run downwards).
  int uvs(const std::vector<glm::vec2>& uv);
  // Triangle indices as an element-array SCALAR accessor of 3 × count entries.
  int indices(const std::vector<glm::uvec3>& triangles);
  int material(const std::string& name, glm::vec3 srgb, double roughness, bool double_sided);
  int node(const tinygltf::Node& n);
  // A triangle mesh of one primitive whose positions (and normals) are already in glTF
  // space: positions with bounds, unit normals and UVs when asked for and present.
  int mesh(const std::string& name, const Mesh& m, int material, bool normals = true, bool uvs = true);
  // Draws `node`'s mesh once per instance (EXT_mesh_gpu_instancing), in the node's space.
  void instance(tinygltf::Node& node, const std::vector<glm::vec3>& translation, const std::vector<glm::vec4>& rotation,
                const std::vector<glm::vec3>& scale);
  // Lists an extension as used (once).
  void use_extension(const std::string& name);
  tinygltf::Model& model() { return *model_; }

  // Pads the buffer and encodes the model as binary glTF; `what` names it in errors.
  std::vector<std::byte> encode_glb(std::string_view what);

 private:
  std::unique_ptr<tinygltf::Model> model_;
};

}  // namespace treekit::gltf
