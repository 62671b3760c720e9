#include "treekit/render/tree_scene.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

namespace treekit {
namespace {

float srgb_channel_to_linear(float c) {
  c = std::clamp(c, 0.0f, 1.0f);
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

Mesh transformed(Mesh mesh, const glm::mat4& m) {
  const glm::mat3 normal_matrix = glm::transpose(glm::inverse(glm::mat3(m)));
  for (glm::vec3& p : mesh.positions) p = glm::vec3(m * glm::vec4(p, 1.0f));
  for (glm::vec3& n : mesh.normals) n = glm::normalize(normal_matrix * n);
  return mesh;
}

bool is_identity(const glm::mat4& m) { return m == glm::mat4(1.0f); }

}  // namespace

float preview_tube_tolerance(const Camera& camera, int image_height) {
  const float pixel = camera.projection == Projection::Orthographic
                          ? camera.ortho_height / float(std::max(1, image_height))
                          : 2.0f * glm::distance(camera.position, camera.target) *
                                std::tan(glm::radians(0.5f * camera.vertical_fov_degrees)) / float(std::max(1, image_height));
  return std::clamp(pixel / 3.0f, 2e-4f, 0.05f);
}

glm::vec3 srgb_to_linear(glm::vec3 srgb) {
  return {srgb_channel_to_linear(srgb.x), srgb_channel_to_linear(srgb.y), srgb_channel_to_linear(srgb.z)};
}

std::vector<LeafTransform> rest_leaf_transforms(const Tree& tree) {
  // The rest pose through the posing code's own leaf placement, so a branch that a pose
  // leaves alone keeps its leaves bit for bit.
  return posed_leaf_transforms(tree, tree, {});
}

void add_tree(RenderScene& scene, const Tree& tree, std::span<const LeafTransform> leaves, const glm::mat4& placement,
              const TreeSceneOptions& options) {
  TubeMesh tubes = make_tubes(tree, options.tubes);
  SceneMesh bark;
  bark.mesh = is_identity(placement) ? std::move(tubes.mesh) : transformed(std::move(tubes.mesh), placement);
  bark.material.color = srgb_to_linear(tree.style.bark_color);
  scene.meshes.push_back(std::move(bark));

  if (!options.leaves || leaves.empty()) return;
  InstancedMesh group;
  LeafPrototypeOptions proto;
  proto.aspect = tree.style.leaf_aspect;
  group.prototype = options.leaf_prototype.empty() ? make_leaf_prototype(tree.style.leaf_shape, proto)
                                                   : options.leaf_prototype;
  if (group.prototype.normals.empty()) group.prototype.normals = vertex_normals(group.prototype);
  group.material.color = srgb_to_linear(tree.style.leaf_color);
  group.material.translucency = options.leaf_translucency;
  group.material.instance_variation = options.leaf_variation;
  group.material.wireframe = false;
  group.transforms.reserve(leaves.size());
  for (const LeafTransform& leaf : leaves) {
    if (!(leaf.scale > 0.0f)) continue;
    const glm::mat4 local = glm::translate(glm::mat4(1.0f), leaf.position) * glm::mat4_cast(leaf.orientation) *
                            glm::scale(glm::mat4(1.0f), glm::vec3(leaf.scale));
    group.transforms.push_back(placement * local);
  }
  scene.instanced.push_back(std::move(group));
}

RenderScene tree_scene(const Tree& tree, const TreeSceneOptions& options) {
  RenderScene scene;
  const std::vector<LeafTransform> leaves = options.leaves ? rest_leaf_transforms(tree) : std::vector<LeafTransform>{};
  add_tree(scene, tree, leaves, glm::mat4(1.0f), options);
  return scene;
}

}  // namespace treekit
