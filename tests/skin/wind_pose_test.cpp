// Shader wind reproduces treekit's own deformation: a vertex posed from nothing but what the
// GLB and the Pivot Painter textures hold (its texel, the pivots, axes and parents) and the
// tree's bends at one frame lands where `treekit deform` puts it, for branches that move
// rigidly (straight ones, as wind_data.h says).

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <glm/geometric.hpp>
#include <glm/gtc/packing.hpp>
#include <glm/gtc/quaternion.hpp>

#include "glb_model.h"
#include "skin_fixtures.h"
#include "treekit/mesh/gltf_builder.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/mesh/wind_data.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/skin/skin_deform.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/pose_rig.h"

namespace treekit {
namespace {

std::uint64_t key(glm::vec3 p) {
  std::uint32_t b[3];
  std::memcpy(b, &p, sizeof b);
  return (std::uint64_t(b[0]) * 0x9E3779B97F4A7C15ull) ^ (std::uint64_t(b[1]) << 21) ^ std::uint64_t(b[2]);
}

// What a wind shader knows of one element, read from a texture pair (half floats) or from
// the vertex attributes (floats).
struct ShaderElement {
  glm::vec3 pivot;
  glm::vec3 axis;
  std::uint32_t parent;  // itself for a root
};

std::vector<ShaderElement> from_textures(const PivotPainterTextures& t, std::size_t count) {
  std::vector<ShaderElement> out(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint16_t* p = t.pivot_parent.rgba.data() + 4 * i;
    const std::uint16_t* a = t.axis_extent.rgba.data() + 4 * i;
    out[i].pivot = {glm::unpackHalf1x16(p[0]), glm::unpackHalf1x16(p[1]), glm::unpackHalf1x16(p[2])};
    out[i].axis =
        glm::normalize(glm::vec3(glm::unpackHalf1x16(a[0]), glm::unpackHalf1x16(a[1]), glm::unpackHalf1x16(a[2])));
    out[i].parent = pivot_painter_index(p[3]);
  }
  return out;
}

// The shader's walk down the hierarchy (wind_data.h), memoised per element.
class ShaderPose {
 public:
  ShaderPose(std::vector<ShaderElement> elements, std::vector<glm::vec3> bends)
      : elements_(std::move(elements)),
        bends_(std::move(bends)),
        done_(elements_.size(), 0),
        rotation_(elements_.size()),
        pivot_(elements_.size()) {}

  glm::vec3 vertex(std::uint32_t e, glm::vec3 v) {
    solve(e);
    return pivot_[e] + rotation_[e] * (v - elements_[e].pivot);
  }

 private:
  void solve(std::uint32_t e) {
    if (done_[e]) return;
    const ShaderElement& el = elements_[e];
    glm::quat parent_rotation(1, 0, 0, 0);
    glm::vec3 pivot = el.pivot;
    if (el.parent != e) {
      solve(el.parent);
      parent_rotation = rotation_[el.parent];
      pivot = pivot_[el.parent] + parent_rotation * (el.pivot - elements_[el.parent].pivot);
    }
    const glm::vec3 z = parent_rotation * el.axis;
    const glm::vec3 w = glm::normalize(z + bends_[e]);
    const glm::vec3 c = glm::cross(z, w);  // shortest arc from z to w (less than 90° here)
    const glm::quat turn = glm::normalize(glm::quat(1.0f + glm::dot(z, w), c.x, c.y, c.z));
    rotation_[e] = glm::normalize(turn * parent_rotation);
    pivot_[e] = pivot;
    done_[e] = 1;
  }

  std::vector<ShaderElement> elements_;
  std::vector<glm::vec3> bends_;
  std::vector<char> done_;
  std::vector<glm::quat> rotation_;
  std::vector<glm::vec3> pivot_;
};

TEST(WindPose, AShaderPosedFromTheWindDataMatchesDeformForRigidBranches) {
  const Tree tree = testing::make_straight_tree(4);
  TubeOptions tube;
  tube.tolerance = 0.005f;
  const TubeMesh tubes = make_tubes(tree, tube);

  // treekit's own path: bind the tubes (each vertex carried by its own branch, as a PLY
  // from `treekit mesh` says), pose with bends, deform.
  VertexHolders holders;
  for (const std::uint32_t b : tubes.vertex_branch)
    holders.branch.push_back(static_cast<std::int32_t>(tree.branches[b].id));
  BindOptions bind;
  bind.may_hold = holders_may_hold(tree, holders, tubes.mesh.positions.size());
  const SkinBinding skin = bind_skin(tubes.mesh, tree, bind).skin;
  const SkinRig skin_rig = make_skin_rig(skin, tree);
  std::vector<glm::vec3> bends(tree.branches.size());
  for (std::size_t b = 0; b < bends.size(); ++b) {
    // Up to about 20° a branch: inside the bend's exact range.
    const float s = 0.12f + 0.2f * float((b * 7) % 5) / 4.0f;
    bends[b] = s * glm::normalize(glm::vec3(std::cos(1.3f * float(b)), std::sin(0.7f * float(b) + 0.4f), 0.2f));
  }
  const PoseRig rig = make_pose_rig(tree);
  PosedFrame frame;
  pose_with_bends(rig, bends, frame);
  const Mesh deformed = deformed_mesh(skin, skin_rig, make_skin_pose(skin_rig, posed_tree(tree, rig, frame)));

  // The shader's path: the GLB with wind data and the Pivot Painter textures.
  MeshScene scene;
  scene.bark = tubes.mesh;
  scene.bark_uv_poles = tubes.poles;
  scene.wind.elements = wind_elements(tree);
  scene.wind.bark = tubes.vertex_branch;
  const tinygltf::Model model = testing::load_glb(encode_glb(scene));
  const tinygltf::Primitive& bark = model.meshes.at(0).primitives.at(0);
  const std::vector<glm::vec3> position = testing::accessor_floats<glm::vec3>(model, bark.attributes.at("POSITION"));
  const std::vector<glm::vec4> pivot = testing::accessor_floats<glm::vec4>(model, bark.attributes.at("_PIVOT"));
  const std::vector<glm::vec4> axis = testing::accessor_floats<glm::vec4>(model, bark.attributes.at("_AXIS"));
  const std::vector<glm::vec2> texel = testing::accessor_floats<glm::vec2>(model, bark.attributes.at("TEXCOORD_1"));
  const std::size_t count = scene.wind.elements.size();
  const glm::ivec2 size = pivot_painter_size(count);
  std::vector<glm::vec3> shader_bends(count);  // the engine's bends are in the file's axes
  for (std::size_t e = 0; e < count; ++e) shader_bends[e] = gltf::to_y_up(bends[e]);

  // Hierarchy from the textures; the vertex's own element also from its attributes.
  ShaderPose from_texture(from_textures(pivot_painter_textures(scene.wind.elements), count), shader_bends);
  std::vector<ShaderElement> attribute_elements = from_textures(pivot_painter_textures(scene.wind.elements), count);
  for (std::size_t v = 0; v < position.size(); ++v) {
    const std::uint32_t e =
        static_cast<std::uint32_t>(int(texel[v].y * float(size.y)) * size.x + int(texel[v].x * float(size.x)));
    attribute_elements[e].pivot = glm::vec3(pivot[v]);
    attribute_elements[e].axis = glm::vec3(axis[v]);
  }
  ShaderPose from_attributes(attribute_elements, shader_bends);

  std::unordered_map<std::uint64_t, std::uint32_t> mesh_vertex;
  for (std::uint32_t v = 0; v < tubes.mesh.positions.size(); ++v)
    mesh_vertex.emplace(key(gltf::to_y_up(tubes.mesh.positions[v])), v);
  float worst_texture = 0.0f, worst_attribute = 0.0f, worst_inside = 0.0f, largest_motion = 0.0f;
  for (std::size_t v = 0; v < position.size(); ++v) {
    const std::uint32_t e =
        static_cast<std::uint32_t>(int(texel[v].y * float(size.y)) * size.x + int(texel[v].x * float(size.x)));
    const auto found = mesh_vertex.find(key(position[v]));
    ASSERT_NE(found, mesh_vertex.end()) << "GLB vertex " << v;
    const glm::vec3 expected = gltf::to_y_up(deformed.positions[found->second]);
    const float length = scene.wind.elements[e].length;
    worst_texture = std::max(worst_texture, glm::length(from_texture.vertex(e, position[v]) - expected) / length);
    const float err = glm::length(from_attributes.vertex(e, position[v]) - expected) / length;
    // Along the branch, 0 at its pivot and 1 at its tip.
    const ShaderElement& el = attribute_elements[e];
    const float along = glm::dot(position[v] - el.pivot, el.axis) / length;
    if (along > 0.02f && along < 0.98f) worst_inside = std::max(worst_inside, err);
    worst_attribute = std::max(worst_attribute, err);
    largest_motion = std::max(largest_motion, glm::length(expected - position[v]) / length);
  }
  EXPECT_GT(largest_motion, 0.3f);  // the pose moves branches by a good part of their length
  EXPECT_LT(worst_texture, 0.01f);  // half-float textures: within 1 % of the branch length
  // Float attributes: the same motion between a branch's end rings. On them deform eases
  // the motion into the parent's (the collar) and out at the tip, by up to 0.2 %.
  EXPECT_LT(worst_inside, 1e-4f);
  EXPECT_LT(worst_attribute, 5e-3f);
}

}  // namespace
}  // namespace treekit
