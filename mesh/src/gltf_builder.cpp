#include "treekit/mesh/gltf_builder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include <tiny_gltf.h>
#include <glm/geometric.hpp>

#include "treekit/tree/errors.h"

namespace treekit::gltf {

std::vector<glm::vec3> unit_normals(const std::vector<glm::vec3>& normals) {
  std::vector<glm::vec3> unit(normals.size());
  for (std::size_t i = 0; i < unit.size(); ++i) {
    const float len = glm::length(normals[i]);
    unit[i] = len > 0.0f && std::isfinite(len) ? normals[i] / len : glm::vec3(0, 1, 0);
  }
  return unit;
}

Builder::Builder() : model_(std::make_unique<tinygltf::Model>()) {
  model_->asset.version = "2.0";
  model_->asset.generator = "treekit";
  model_->buffers.emplace_back();
  model_->scenes.emplace_back();
  model_->defaultScene = 0;
}

Builder::~Builder() = default;

int Builder::view(const void* data, std::size_t bytes, int target) {
  std::vector<unsigned char>& buffer = model_->buffers[0].data;
  while (buffer.size() % 4 != 0) buffer.push_back(0);
  const std::size_t offset = buffer.size();
  buffer.resize(offset + bytes);
  if (bytes) std::memcpy(buffer.data() + offset, data, bytes);
  tinygltf::BufferView v;
  v.buffer = 0;
  v.byteOffset = offset;
  v.byteLength = bytes;
  if (target) v.target = target;
  model_->bufferViews.push_back(v);
  return static_cast<int>(model_->bufferViews.size() - 1);
}

int Builder::accessor(int view, std::size_t byte_offset, std::size_t count, int component, int type,
                      std::vector<double> min, std::vector<double> max) {
  tinygltf::Accessor a;
  a.bufferView = view;
  a.byteOffset = byte_offset;
  a.componentType = component;
  a.count = count;
  a.type = type;
  a.minValues = std::move(min);
  a.maxValues = std::move(max);
  model_->accessors.push_back(a);
  return static_cast<int>(model_->accessors.size() - 1);
}

int Builder::vec3(const std::vector<glm::vec3>& v, int target, bool bounds) {
  std::vector<double> lo, hi;
  if (bounds) {
    lo.assign(3, std::numeric_limits<double>::max());
    hi.assign(3, std::numeric_limits<double>::lowest());
    for (const glm::vec3& p : v)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], double(p[k]));
        hi[k] = std::max(hi[k], double(p[k]));
      }
  }
  return data(v, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, target, std::move(lo), std::move(hi));
}

int Builder::uvs(const std::vector<glm::vec2>& uv) {
  std::vector<glm::vec2> flipped(uv.size());
  for (std::size_t i = 0; i < uv.size(); ++i) flipped[i] = {uv[i].x, 1.0f - uv[i].y};
  return data(flipped, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, TINYGLTF_TARGET_ARRAY_BUFFER);
}

int Builder::indices(const std::vector<glm::uvec3>& triangles) {
  return accessor(view(triangles.data(), triangles.size() * sizeof(glm::uvec3), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
                  0, 3 * triangles.size(), TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR);
}

int Builder::material(const std::string& name, glm::vec3 srgb, double roughness, bool double_sided) {
  tinygltf::Material m;
  m.name = name;
  m.pbrMetallicRoughness.baseColorFactor = {srgb_to_linear(srgb.x), srgb_to_linear(srgb.y), srgb_to_linear(srgb.z),
                                            1.0};
  m.pbrMetallicRoughness.metallicFactor = 0.0;
  m.pbrMetallicRoughness.roughnessFactor = roughness;
  m.doubleSided = double_sided;
  model_->materials.push_back(m);
  return static_cast<int>(model_->materials.size() - 1);
}

int Builder::node(const tinygltf::Node& n) {
  model_->nodes.push_back(n);
  return static_cast<int>(model_->nodes.size() - 1);
}

int Builder::mesh(const std::string& name, const Mesh& m, int material, bool normals, bool uvs) {
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.material = material;
  prim.attributes["POSITION"] = vec3(m.positions, TINYGLTF_TARGET_ARRAY_BUFFER, true);
  if (normals && !m.normals.empty())
    prim.attributes["NORMAL"] = vec3(unit_normals(m.normals), TINYGLTF_TARGET_ARRAY_BUFFER, false);
  if (uvs && !m.uvs.empty()) prim.attributes["TEXCOORD_0"] = this->uvs(m.uvs);
  prim.indices = indices(m.triangles);
  tinygltf::Mesh mesh;
  mesh.name = name;
  mesh.primitives.push_back(prim);
  model_->meshes.push_back(mesh);
  return static_cast<int>(model_->meshes.size() - 1);
}

void Builder::instance(tinygltf::Node& node, const std::vector<glm::vec3>& translation,
                       const std::vector<glm::vec4>& rotation, const std::vector<glm::vec3>& scale) {
  tinygltf::Value::Object attributes;
  attributes["TRANSLATION"] = tinygltf::Value(vec3(translation, 0, false));
  attributes["ROTATION"] = tinygltf::Value(data(rotation, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, 0));
  attributes["SCALE"] = tinygltf::Value(vec3(scale, 0, false));
  tinygltf::Value::Object extension;
  extension["attributes"] = tinygltf::Value(attributes);
  node.extensions["EXT_mesh_gpu_instancing"] = tinygltf::Value(extension);
}

void Builder::use_extension(const std::string& name) {
  auto& used = model_->extensionsUsed;
  if (std::find(used.begin(), used.end(), name) == used.end()) used.push_back(name);
}

std::vector<std::byte> Builder::encode_glb(std::string_view what) {
  model_->buffers[0].data.resize((model_->buffers[0].data.size() + 3) / 4 * 4, 0);
  tinygltf::TinyGLTF writer;
  std::ostringstream stream;
  if (!writer.WriteGltfSceneToStream(model_.get(), stream, false, true))
    throw FileError("glb: tinygltf could not encode the " + std::string(what));
  const std::string bytes = stream.str();
  std::vector<std::byte> out(bytes.size());
  std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

}  // namespace treekit::gltf
