// GLB export through tinygltf (Debian's libtinygltf, linked as a shared library).

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <tiny_gltf.h>

#include "treekit/errors.h"
#include "treekit/file_util.h"
#include "treekit/mesh_io.h"

namespace treekit {
namespace {

// Z-up to glTF's Y-up: a rotation by -90 degrees about x, (x, y, z) -> (x, z, -y).
glm::vec3 to_y_up(glm::vec3 v) { return {v.x, v.z, -v.y}; }
const glm::quat kToYUp = glm::angleAxis(-0.5f * 3.14159265358979f, glm::vec3(1, 0, 0));

double srgb_to_linear(float c) {
  const double x = std::clamp(static_cast<double>(c), 0.0, 1.0);
  return x <= 0.04045 ? x / 12.92 : std::pow((x + 0.055) / 1.055, 2.4);
}

class GltfBuilder {
 public:
  GltfBuilder() {
    model_.asset.version = "2.0";
    model_.asset.generator = "treekit";
    model_.buffers.emplace_back();
    model_.scenes.emplace_back();
    model_.defaultScene = 0;
  }

  // Appends raw data as a bufferView (4-byte aligned) and an accessor over it.
  int accessor(const void* data, std::size_t count, int component_type, int type, std::size_t element_bytes, int target,
               std::vector<double> min = {}, std::vector<double> max = {}) {
    std::vector<unsigned char>& bytes = model_.buffers[0].data;
    while (bytes.size() % 4 != 0) bytes.push_back(0);
    const std::size_t offset = bytes.size();
    bytes.resize(offset + count * element_bytes);
    std::memcpy(bytes.data() + offset, data, count * element_bytes);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = offset;
    view.byteLength = count * element_bytes;
    if (target) view.target = target;
    model_.bufferViews.push_back(view);
    tinygltf::Accessor a;
    a.bufferView = static_cast<int>(model_.bufferViews.size() - 1);
    a.byteOffset = 0;
    a.componentType = component_type;
    a.count = count;
    a.type = type;
    a.minValues = std::move(min);
    a.maxValues = std::move(max);
    model_.accessors.push_back(a);
    return static_cast<int>(model_.accessors.size() - 1);
  }

  int vec3_accessor(const std::vector<glm::vec3>& v, int target, bool bounds) {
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
    return accessor(v.data(), v.size(), TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, sizeof(glm::vec3), target,
                    std::move(lo), std::move(hi));
  }

  int material(const std::string& name, glm::vec3 srgb, double roughness, bool double_sided) {
    tinygltf::Material m;
    m.name = name;
    m.pbrMetallicRoughness.baseColorFactor = {srgb_to_linear(srgb.x), srgb_to_linear(srgb.y), srgb_to_linear(srgb.z), 1.0};
    m.pbrMetallicRoughness.metallicFactor = 0.0;
    m.pbrMetallicRoughness.roughnessFactor = roughness;
    m.doubleSided = double_sided;
    model_.materials.push_back(m);
    return static_cast<int>(model_.materials.size() - 1);
  }

  // A mesh whose positions and normals are already in glTF space.
  int mesh(const std::string& name, const Mesh& m, int material, const MeshWriteOptions& options) {
    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    prim.material = material;
    prim.attributes["POSITION"] = vec3_accessor(m.positions, TINYGLTF_TARGET_ARRAY_BUFFER, true);
    if (options.normals && !m.normals.empty()) {
      std::vector<glm::vec3> unit(m.normals.size());
      for (std::size_t i = 0; i < unit.size(); ++i) {
        const float len = glm::length(m.normals[i]);
        unit[i] = len > 0.0f && std::isfinite(len) ? m.normals[i] / len : glm::vec3(0, 1, 0);
      }
      prim.attributes["NORMAL"] = vec3_accessor(unit, TINYGLTF_TARGET_ARRAY_BUFFER, false);
    }
    if (options.uvs && !m.uvs.empty()) {
      // glTF's v runs downwards in the image.
      std::vector<glm::vec2> uv(m.uvs.size());
      for (std::size_t i = 0; i < uv.size(); ++i) uv[i] = {m.uvs[i].x, 1.0f - m.uvs[i].y};
      prim.attributes["TEXCOORD_0"] = accessor(uv.data(), uv.size(), TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2,
                                               sizeof(glm::vec2), TINYGLTF_TARGET_ARRAY_BUFFER);
    }
    prim.indices = accessor(m.triangles.data(), 3 * m.triangles.size(), TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                            TINYGLTF_TYPE_SCALAR, sizeof(std::uint32_t), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    tinygltf::Mesh mesh;
    mesh.name = name;
    mesh.primitives.push_back(prim);
    model_.meshes.push_back(mesh);
    return static_cast<int>(model_.meshes.size() - 1);
  }

  tinygltf::Node& node(const std::string& name, int mesh) {
    tinygltf::Node n;
    n.name = name;
    n.mesh = mesh;
    model_.nodes.push_back(n);
    model_.scenes[0].nodes.push_back(static_cast<int>(model_.nodes.size() - 1));
    return model_.nodes.back();
  }

  tinygltf::Model& model() { return model_; }

 private:
  tinygltf::Model model_;
};

Mesh to_y_up(const Mesh& m) {
  Mesh out = m;
  for (glm::vec3& p : out.positions) p = to_y_up(p);
  for (glm::vec3& n : out.normals) n = to_y_up(n);
  return out;
}

}  // namespace

std::vector<std::byte> encode_glb(const MeshScene& scene, const MeshWriteOptions& options) {
  GltfBuilder b;
  const int bark_material = b.material("bark", scene.bark_color, 0.9, false);
  const bool leaves = !scene.merged_leaves.empty() || (!scene.leaf_instances.empty() && !scene.leaf_prototype.empty());
  const int leaf_material = leaves ? b.material("leaf", scene.leaf_color, 0.7, true) : -1;
  if (!scene.bark.empty()) b.node("bark", b.mesh("bark", to_y_up(split_uv_seams(scene.bark, scene.bark_uv_poles)), bark_material, options));
  if (!scene.merged_leaves.empty())
    b.node("leaves", b.mesh("leaves", to_y_up(scene.merged_leaves), leaf_material, options));
  if (!scene.leaf_instances.empty() && !scene.leaf_prototype.empty()) {
    // The prototype stays in its own space; each instance maps it into Y-up world space:
    // world' = C p + (C R) s v, C the Z-up to Y-up rotation.
    const int prototype = b.mesh("leaf", scene.leaf_prototype, leaf_material, options);
    const std::size_t n = scene.leaf_instances.size();
    std::vector<glm::vec3> translation(n), scale(n);
    std::vector<glm::vec4> rotation(n);
    for (std::size_t i = 0; i < n; ++i) {
      const LeafInstance& inst = scene.leaf_instances[i];
      translation[i] = to_y_up(inst.position);
      const glm::quat q = glm::normalize(kToYUp * inst.rotation);
      rotation[i] = {q.x, q.y, q.z, q.w};
      scale[i] = glm::vec3(inst.scale);
    }
    b.node("leaf_instances", prototype);
    tinygltf::Value::Object attributes;
    attributes["TRANSLATION"] = tinygltf::Value(b.vec3_accessor(translation, 0, false));
    const int rot = b.accessor(rotation.data(), n, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, sizeof(glm::vec4), 0);
    attributes["ROTATION"] = tinygltf::Value(rot);
    attributes["SCALE"] = tinygltf::Value(b.vec3_accessor(scale, 0, false));
    tinygltf::Value::Object extension;
    extension["attributes"] = tinygltf::Value(attributes);
    b.model().nodes.back().extensions["EXT_mesh_gpu_instancing"] = tinygltf::Value(extension);
    b.model().extensionsUsed.push_back("EXT_mesh_gpu_instancing");
  }
  b.model().buffers[0].data.resize((b.model().buffers[0].data.size() + 3) / 4 * 4, 0);

  tinygltf::TinyGLTF writer;
  std::ostringstream stream;
  if (!writer.WriteGltfSceneToStream(&b.model(), stream, false, true))
    throw FileError("glb: tinygltf could not encode the scene");
  const std::string bytes = stream.str();
  std::vector<std::byte> out(bytes.size());
  std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

void write_glb(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options) {
  write_file_atomically(path, encode_glb(scene, options));
}

}  // namespace treekit
