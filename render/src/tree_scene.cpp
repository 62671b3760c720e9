#include "treekit/render/tree_scene.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/tree/curve.h"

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

constexpr float kPi = std::numbers::pi_v<float>;

}  // namespace

float preview_tube_tolerance(const Camera& camera, int image_height) {
  const float pixel = camera.projection == Projection::Orthographic
                          ? camera.ortho_height / float(std::max(1, image_height))
                          : 2.0f * glm::distance(camera.position, camera.target) *
                                std::tan(glm::radians(0.5f * camera.vertical_fov_degrees)) /
                                float(std::max(1, image_height));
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
  // Levels the tree's style does not smooth (Arbaro's Smooth) are shaded flat, as the mesh
  // files write them: each faceted triangle's corners get their own vertex and its normal.
  if (const std::vector<char> faceted = faceted_triangles(tree, tubes); !faceted.empty() || options.continuous_bark_uvs)
    tubes.mesh = split_for_render(tubes.mesh, tubes.poles, faceted).mesh;
  SceneMesh bark;
  bark.mesh = is_identity(placement) ? std::move(tubes.mesh) : transformed(std::move(tubes.mesh), placement);
  bark.material.color = srgb_to_linear(tree.style.bark_color);
  bark.material.bark = true;
  scene.meshes.push_back(std::move(bark));

  if (!options.leaves || leaves.empty()) return;
  InstancedMesh group;
  LeafPrototypeOptions proto;
  proto.aspect = tree.style.leaf_aspect;
  group.prototype =
      options.leaf_prototype.empty() ? make_leaf_prototype(tree.style.leaf_shape, proto) : options.leaf_prototype;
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

std::size_t estimated_triangles(const Tree& tree, const TreeSceneOptions& options) {
  const TubeOptions& tubes = options.tubes;
  const float tolerance = tubes.tolerance;
  constexpr int kFull = 512;  // the mesher refines a CV segment at most 9 times
  std::size_t triangles = 0;
  // Chains as the mesher makes them: a continuation shares its parent's end ring, and only
  // a chain's ends are capped.
  for (const std::vector<std::uint32_t>& chain : tube_chains(tree, tubes)) {
    std::size_t last_sides = 0;
    float last_radius = 0.0f, last_outer = 0.0f;
    for (std::size_t k = 0; k < chain.size(); ++k) {
      const Branch& branch = tree.branches[chain[k]];
      if (branch.cvs.size() < 2) continue;
      const BranchCurve curve = make_curve(branch.cvs);
      const float lobe_scale = branch.lobes > 0 ? 1.0f + std::abs(branch.lobe_depth) : 1.0f;
      const auto sides = [&](float radius) {
        return std::size_t(ring_sides(radius, branch.lobes, branch.lobe_depth, tubes));
      };
      CurvePoint p0 = evaluate(curve, curve.knots.front());
      if (k == 0) triangles += sides(p0.radius);  // the base cap
      for (std::size_t s = 0; s + 1 < curve.knots.size(); ++s) {
        // The mesher's own refinement (tubes.cpp): halve the segment until the midpoint's
        // distance from the chord plus the outer fibre's share of the bend is within the
        // tolerance, at most 9 times. Each piece is a band of two triangles per side of its
        // widest ring.
        const float k0 = curve.knots[s], h = curve.knots[s + 1] - k0;
        const auto at = [&](int n) { return n == kFull ? curve.knots[s + 1] : k0 + h * (float(n) / float(kFull)); };
        const auto bands = [&](const auto& self, int n0, int n1, const CurvePoint& a,
                               const CurvePoint& b) -> std::size_t {
          const int nm = (n0 + n1) / 2;
          const CurvePoint m = evaluate(curve, at(nm));
          const float radius = std::max({a.radius, m.radius, b.radius});
          const float half_bend = 0.5f * std::acos(std::clamp(glm::dot(a.tangent, b.tangent), -1.0f, 1.0f));
          const float deviation = glm::length(m.position - 0.5f * (a.position + b.position)) +
                                  radius * lobe_scale * (1.0f - std::cos(half_bend));
          if (n1 - n0 > 1 && deviation > tolerance) return self(self, n0, nm, a, m) + self(self, nm, n1, m, b);
          return 2 * sides(radius);
        };
        const CurvePoint p1 = evaluate(curve, curve.knots[s + 1]);
        triangles += bands(bands, 0, kFull, p0, p1);
        p0 = p1;
      }
      last_sides = sides(p0.radius);
      last_radius = p0.radius;
      last_outer = p0.radius * lobe_scale;
    }
    if (last_radius < std::max(1e-6f, 1e-3f * tolerance)) {
      // A tip that tapers to nothing ends in a cone from the last ring: its band is a fan,
      // and there is no cap.
      triangles -= last_sides;
      continue;
    }
    // The rounded tip: a ring every angle step whose chord stays within the tolerance, then
    // a fan.
    const float step = 2.0f * std::acos(std::clamp(1.0f - tolerance / std::max(last_outer, 1e-12f), -1.0f, 1.0f));
    const auto tip_rings = std::size_t(std::max(1.0f, std::ceil(0.5f * kPi / std::max(step, 1e-3f))));
    triangles += (2 * (tip_rings - 1) + 1) * last_sides;
  }
  if (options.leaves && !tree.leaves.empty()) {
    LeafPrototypeOptions proto;
    proto.aspect = tree.style.leaf_aspect;
    const std::size_t per_leaf = options.leaf_prototype.empty()
                                     ? make_leaf_prototype(tree.style.leaf_shape, proto).triangles.size()
                                     : options.leaf_prototype.triangles.size();
    triangles += per_leaf * tree.leaves.size();
  }
  return triangles;
}

RenderScene tree_scene(const Tree& tree, const TreeSceneOptions& options) {
  RenderScene scene;
  const std::vector<LeafTransform> leaves = options.leaves ? rest_leaf_transforms(tree) : std::vector<LeafTransform>{};
  add_tree(scene, tree, leaves, glm::mat4(1.0f), options);
  return scene;
}

}  // namespace treekit
