// The scene's GLB through tinygltf's model and writer (Debian's libtinygltf): the reference
// the streamed writer (glb_writer.cpp) is checked against in the tests and timed against
// in the benchmarks.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include <tiny_gltf.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "treekit/mesh/mesh_io.h"
#include "treekit/tree/errors.h"

#include "treekit/mesh/gltf_builder.h"

namespace treekit {
namespace {

using gltf::to_y_up;

const glm::quat kToYUp = glm::angleAxis(-0.5f * 3.14159265358979f, glm::vec3(1, 0, 0));

// A mesh whose positions and normals are already in glTF space.
int add_mesh(gltf::Builder& b, const std::string& name, const Mesh& m, int material, const MeshWriteOptions& options) {
  return b.mesh(name, m, material, options.normals, options.uvs);
}

// A root node of scene `scene` showing `mesh`.
tinygltf::Node& add_scene_node(gltf::Builder& b, const std::string& name, int mesh, std::size_t scene = 0) {
  tinygltf::Node n;
  n.name = name;
  n.mesh = mesh;
  const int index = b.node(std::move(n));
  if (b.model().scenes.size() <= scene) b.model().scenes.resize(scene + 1);
  b.model().scenes[scene].nodes.push_back(index);
  return b.model().nodes.back();
}

Mesh mesh_to_y_up(const Mesh& m) {
  Mesh out = m;
  for (glm::vec3& p : out.positions) p = to_y_up(p);
  for (glm::vec3& n : out.normals) n = to_y_up(n);
  return out;
}

}  // namespace

std::vector<std::byte> gltf::encode_glb_with_tinygltf(const MeshScene& scene, const MeshWriteOptions& options) {
  gltf::Builder b;
  const int bark_material = b.material("bark", scene.bark_color, 0.9, false);
  const bool leaves = !scene.merged_leaves.empty() || (!scene.leaf_instances.empty() && !scene.leaf_prototype.empty());
  const int leaf_material = leaves ? b.material("leaves", scene.leaf_color, 0.7, true) : -1;
  const bool instanced = !scene.leaf_instances.empty() && !scene.leaf_prototype.empty();
  // Both merged and instanced: the instances in a second scene (see glb_writer.cpp).
  const std::size_t instance_scene = !scene.merged_leaves.empty() && instanced ? 1 : 0;
  int bark_mesh = -1;
  if (!scene.bark.empty()) {
    bark_mesh =
        add_mesh(b, "bark", mesh_to_y_up(split_for_render(scene.bark, scene.bark_uv_poles, scene.bark_faceted).mesh),
                 bark_material, options);
    add_scene_node(b, "bark", bark_mesh);
  }
  if (!scene.merged_leaves.empty())
    add_scene_node(b, "leaves", add_mesh(b, "leaves", mesh_to_y_up(scene.merged_leaves), leaf_material, options));
  if (instanced) {
    // The prototype stays in its own space; each instance maps it into Y-up world space:
    // world' = C p + (C R) s v, C the Z-up to Y-up rotation.
    const int prototype = add_mesh(b, "leaves", scene.leaf_prototype, leaf_material, options);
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
    b.instance(add_scene_node(b, "leaves", prototype, instance_scene), translation, rotation, scale);
    b.use_extension("EXT_mesh_gpu_instancing");
  }
  if (instance_scene == 1) {
    if (bark_mesh >= 0) {
      // After the instanced leaves' node, as the streamed writer orders its nodes.
      add_scene_node(b, "bark", bark_mesh, 1);
      auto& nodes = b.model().scenes[1].nodes;
      std::rotate(nodes.begin(), nodes.end() - 1, nodes.end());
    }
    b.model().scenes[0].name = "leaves merged";
    b.model().scenes[1].name = "leaves instanced";
  }
  return b.encode_glb("scene");
}

}  // namespace treekit
