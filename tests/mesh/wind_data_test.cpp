// Shader-wind data: the elements follow the tree and its breeze, the Pivot Painter textures
// read back with OpenEXR's own reader, and a GLB carries every vertex's element.

#include "treekit/mesh/wind_data.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <vector>

#include <ImfArray.h>
#include <ImfRgbaFile.h>
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <glm/geometric.hpp>
#include <glm/gtc/packing.hpp>

#include "../support/glb_model.h"
#include "../support/test_trees.h"
#include "treekit/mesh/gltf_builder.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/pose_rig.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;

TEST(WindData, ElementsArePivotsAxesAndLevelsOfTheBranches) {
  const Tree tree = testing::make_test_tree(4, 3);
  const std::vector<WindElement> elements = wind_elements(tree);
  ASSERT_EQ(elements.size(), tree.branches.size());
  for (std::size_t i = 0; i < elements.size(); ++i) {
    const Branch& b = tree.branches[i];
    const WindElement& e = elements[i];
    EXPECT_EQ(e.pivot, b.cvs.front().position) << i;
    EXPECT_NEAR(glm::length(e.axis), 1.0f, 1e-5f) << i;
    EXPECT_NEAR(glm::dot(e.axis, glm::normalize(b.cvs.back().position - b.cvs.front().position)), 1.0f, 1e-5f) << i;
    float length = 0.0f;
    for (std::size_t k = 1; k < b.cvs.size(); ++k) length += glm::length(b.cvs[k].position - b.cvs[k - 1].position);
    EXPECT_NEAR(e.length, length, 1e-5f * length) << i;
    EXPECT_EQ(e.parent, b.parent < 0 ? -1 : find_branch(tree, static_cast<std::uint32_t>(b.parent))) << i;
    EXPECT_EQ(e.level, e.parent < 0 ? 0u : elements[static_cast<std::size_t>(e.parent)].level + 1) << i;
    EXPECT_GE(e.phase, 0.0f);
    EXPECT_LT(e.phase, 1.0f);
    EXPECT_GT(e.frequency, 0.0f);
    EXPECT_GT(e.flexibility, 0.0f);
  }
  EXPECT_EQ(elements[2].level, 2u);  // a twig
  // The breeze's response: steady bend ∝ (length / base radius)^1.5, frequency ∝ 1 / length
  // (within the ±10 % each branch's frequency is jittered by).
  const auto slenderness = [&](std::size_t i) { return elements[i].length / tree.branches[i].cvs.front().radius; };
  EXPECT_NEAR(elements[2].flexibility / elements[0].flexibility, std::pow(slenderness(2) / slenderness(0), 1.5f),
              1e-4f * elements[2].flexibility / elements[0].flexibility);
  const float frequency_ratio =
      (elements[2].frequency * elements[2].length) / (elements[0].frequency * elements[0].length);
  EXPECT_GT(frequency_ratio, 0.9f / 1.1f);
  EXPECT_LT(frequency_ratio, 1.1f / 0.9f);
}

// With neither gusts nor turbulence, the breeze's along-wind bend of a branch is its steady
// bend plus the exported sway partial: zero when the partial is, largest a quarter period on.
TEST(WindData, FrequencyAndPhaseAreThoseOfTheBreezeSway) {
  const Tree tree = testing::make_test_tree(4, 3);
  WindDataOptions options;
  options.field.wind.speed = 5.0f;
  options.field.wind.direction = {0.0f, 1.0f, 0.0f};
  options.field.wind.gust_strength = 0.0f;
  options.field.wind.turbulence = 0.0f;
  options.field.seed = 7;
  options.sample.seed = 3;
  const std::vector<WindElement> elements = wind_elements(tree, options);
  const PoseRig rig = make_pose_rig(tree);
  const glm::vec3 along = options.field.wind.direction;
  const float speed = options.field.wind.speed;
  for (std::size_t i = 0; i < elements.size(); ++i) {
    const WindElement& e = elements[i];
    const float steady = e.flexibility * speed * speed;  // bend along the wind with no sway
    const auto sway_at = [&](double cycles) {
      const double t = (cycles - double(e.phase)) / double(e.frequency);
      return glm::dot(sample_bends(rig, options.field, t, options.sample)[i], along) - steady;
    };
    const float peak = sway_at(1.25), zero = sway_at(1.0), trough = sway_at(1.75);
    EXPECT_GT(peak, 0.05f * steady) << "branch " << i;
    EXPECT_LT(std::abs(zero), 2e-3f * peak) << "branch " << i;
    EXPECT_NEAR(trough, -peak, 2e-3f * peak) << "branch " << i;
  }
  // Another tree seed is another phase.
  WindDataOptions other = options;
  other.sample.seed = 4;
  EXPECT_NE(wind_elements(tree, other)[3].phase, elements[3].phase);
}

TEST(WindData, PivotPainterIndexIsTheHalfWhoseBitsAreIndexPlus1024) {
  for (const std::uint32_t index : {0u, 1u, 1023u, 9927u, kMaxPivotPainterElements}) {
    const std::uint16_t bits = pivot_painter_index_bits(index);
    EXPECT_EQ(std::uint32_t(bits), index + 1024u);
    EXPECT_EQ(pivot_painter_index(bits), index);
    // A normal, finite half: the texture keeps it through any float conversion.
    const float value = glm::unpackHalf1x16(bits);
    EXPECT_TRUE(std::isnormal(value)) << index;
    EXPECT_EQ(glm::packHalf1x16(value), bits) << index;
  }
  EXPECT_EQ(pivot_painter_size(9928), glm::ivec2(100, 100));
  EXPECT_EQ(pivot_painter_size(10), glm::ivec2(4, 3));
  EXPECT_EQ(pivot_painter_size(1), glm::ivec2(1, 1));
  EXPECT_EQ(pivot_painter_uv(5, {4, 3}), glm::vec2(1.5f / 4.0f, 1.5f / 3.0f));
}

// Reads an EXR with OpenEXR (an independent reader) into floats, RGBA per texel.
std::vector<glm::vec4> read_exr(const fs::path& path, int& width, int& height) {
  Imf::RgbaInputFile file(path.c_str());
  const Imath::Box2i window = file.dataWindow();
  width = window.max.x - window.min.x + 1;
  height = window.max.y - window.min.y + 1;
  Imf::Array2D<Imf::Rgba> pixels(height, width);
  file.setFrameBuffer(&pixels[0][0] - window.min.x - window.min.y * width, 1, std::size_t(width));
  file.readPixels(window.min.y, window.max.y);
  std::vector<glm::vec4> out;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const Imf::Rgba& p = pixels[y][x];
      out.emplace_back(float(p.r), float(p.g), float(p.b), float(p.a));
    }
  return out;
}

std::uint16_t half_bits(float value) { return glm::packHalf1x16(value); }

TEST(WindData, PivotPainterTexturesReadBackWithOpenExr) {
  const Tree tree = testing::make_test_tree(4, 3);
  const std::vector<WindElement> elements = wind_elements(tree);
  const fs::path dir = fs::temp_directory_path() / ("treekit_wind_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const WindTextureSpace space : {WindTextureSpace::Gltf, WindTextureSpace::Unreal}) {
    const PivotPainterTextures t = pivot_painter_textures(elements, {.space = space});
    write_exr(t.pivot_parent, dir / "pivot.exr");
    write_exr(t.axis_extent, dir / "axis.exr");
    int w = 0, h = 0, w2 = 0, h2 = 0;
    const std::vector<glm::vec4> pivot = read_exr(dir / "pivot.exr", w, h);
    const std::vector<glm::vec4> axis = read_exr(dir / "axis.exr", w2, h2);
    const glm::ivec2 size = pivot_painter_size(elements.size());
    ASSERT_EQ(glm::ivec2(w, h), size);
    ASSERT_EQ(glm::ivec2(w2, h2), size);
    const float scale = space == WindTextureSpace::Unreal ? 100.0f : 1.0f;
    for (std::size_t i = 0; i < elements.size(); ++i) {
      const WindElement& e = elements[i];
      // Unreal: Z up, left-handed (y negated), centimetres; glTF: Y up, metres.
      const glm::vec3 p = space == WindTextureSpace::Unreal ? scale * glm::vec3(e.pivot.x, -e.pivot.y, e.pivot.z)
                                                            : gltf::to_y_up(e.pivot);
      const glm::vec3 a =
          space == WindTextureSpace::Unreal ? glm::vec3(e.axis.x, -e.axis.y, e.axis.z) : gltf::to_y_up(e.axis);
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(pivot[i][k], p[k], 1e-3f * (std::abs(p[k]) + 1e-3f)) << i;
        EXPECT_NEAR(axis[i][k], a[k], 1e-3f) << i;
      }
      EXPECT_NEAR(axis[i].w, scale * e.length, 1e-3f * scale * e.length) << i;
      const std::uint32_t parent = pivot_painter_index(half_bits(pivot[i].w));
      EXPECT_EQ(parent, e.parent < 0 ? i : static_cast<std::size_t>(e.parent)) << i;
    }
    // Texels past the last element are zero.
    for (std::size_t i = elements.size(); i < pivot.size(); ++i) EXPECT_EQ(pivot[i], glm::vec4(0.0f));
  }
  fs::remove_all(dir);
}

TEST(WindData, TooManyElementsForTheIndexEncodingAreRefused) {
  const std::vector<WindElement> elements(kMaxPivotPainterElements + 1);
  try {
    pivot_painter_textures(elements);
    FAIL() << "not refused";
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string(e.what()).find("at most 30719 elements"), std::string::npos) << e.what();
  }
}

struct WindScene {
  Tree tree = testing::make_test_tree(4, 3);
  MeshScene scene;
  std::vector<std::uint32_t> vertex_branch;
};

WindScene wind_scene(LeafLayout layout) {
  WindScene w;
  TubeOptions o;
  o.tolerance = 0.01f;
  TubeMesh tubes = make_tubes(w.tree, o);
  w.scene.bark = tubes.mesh;
  w.scene.bark_uv_poles = tubes.poles;
  w.scene.wind.elements = wind_elements(w.tree);
  w.scene.wind.bark = tubes.vertex_branch;
  const Mesh prototype = make_blade_leaf();
  std::vector<LeafInstance> instances = leaf_instances(w.tree);
  w.scene.wind.instances = leaf_instance_elements(w.tree, instances);
  w.scene.wind.leaves = merged_leaf_elements(w.scene.wind.instances, prototype.positions.size());
  set_scene_leaves(w.scene, prototype, std::move(instances), layout, MeshFormat::Glb);
  if (w.scene.merged_leaves.empty()) w.scene.wind.leaves.clear();
  if (w.scene.leaf_instances.empty()) w.scene.wind.instances.clear();
  w.vertex_branch = tubes.vertex_branch;
  return w;
}

// The position's bits, for finding the mesh vertex a GLB vertex copies.
std::uint64_t key(glm::vec3 p) {
  std::uint32_t b[3];
  std::memcpy(b, &p, sizeof b);
  return (std::uint64_t(b[0]) * 0x9E3779B97F4A7C15ull) ^ (std::uint64_t(b[1]) << 21) ^ std::uint64_t(b[2]);
}

TEST(WindData, EveryGlbVertexCarriesItsBranchsElement) {
  const WindScene w = wind_scene(LeafLayout::Both);
  const tinygltf::Model model = testing::load_glb(encode_glb(w.scene));
  const std::vector<WindElement>& elements = w.scene.wind.elements;
  const glm::ivec2 size = pivot_painter_size(elements.size());
  // Bark vertices by position (the render split's copies share their source's position).
  std::unordered_multimap<std::uint64_t, std::uint32_t> bark_vertex;
  for (std::uint32_t v = 0; v < w.scene.bark.positions.size(); ++v)
    bark_vertex.emplace(key(gltf::to_y_up(w.scene.bark.positions[v])), v);
  int checked_meshes = 0;
  for (const tinygltf::Mesh& mesh : model.meshes) {
    const tinygltf::Primitive& p = mesh.primitives.at(0);
    if (mesh.name == "leaves" && testing::attribute_accessor(p, "TEXCOORD_1") < 0) continue;  // the instanced prototype
    ++checked_meshes;
    const std::vector<glm::vec3> position =
        testing::accessor_floats<glm::vec3>(model, testing::attribute_accessor(p, "POSITION"));
    const std::vector<glm::vec4> pivot =
        testing::accessor_floats<glm::vec4>(model, testing::attribute_accessor(p, "_PIVOT"));
    const std::vector<glm::vec4> axis =
        testing::accessor_floats<glm::vec4>(model, testing::attribute_accessor(p, "_AXIS"));
    const std::vector<glm::vec4> wind =
        testing::accessor_floats<glm::vec4>(model, testing::attribute_accessor(p, "_WIND"));
    const std::vector<glm::vec2> texel =
        testing::accessor_floats<glm::vec2>(model, testing::attribute_accessor(p, "TEXCOORD_1"));
    ASSERT_EQ(pivot.size(), position.size());
    ASSERT_EQ(texel.size(), position.size());
    for (std::size_t v = 0; v < position.size(); ++v) {
      const int x = static_cast<int>(texel[v].x * float(size.x)), y = static_cast<int>(texel[v].y * float(size.y));
      const std::uint32_t e = static_cast<std::uint32_t>(y * size.x + x);
      ASSERT_LT(e, elements.size());
      ASSERT_EQ(texel[v], pivot_painter_uv(e, size));
      const WindElement& element = elements[e];
      ASSERT_EQ(glm::vec3(pivot[v]), gltf::to_y_up(element.pivot));
      ASSERT_EQ(pivot[v].w, static_cast<float>(element.parent));
      ASSERT_EQ(glm::vec3(axis[v]), gltf::to_y_up(element.axis));
      ASSERT_EQ(axis[v].w, element.length);
      ASSERT_EQ(wind[v], glm::vec4(float(element.level), element.flexibility, element.frequency, element.phase));
      if (mesh.name == "bark") {
        const auto [first, last] = bark_vertex.equal_range(key(position[v]));
        ASSERT_NE(first, last) << "vertex " << v;
        bool own = false;
        for (auto it = first; it != last; ++it) own = own || w.vertex_branch[it->second] == e;
        ASSERT_TRUE(own) << "bark vertex " << v << " names element " << e;
      } else {
        // A leaf vertex lies near its branch: within the leaf's size of the branch's segment.
        const glm::vec3 q = position[v], a = glm::vec3(pivot[v]), d = glm::vec3(axis[v]);
        const float along = std::clamp(glm::dot(q - a, d), 0.0f, axis[v].w);
        ASSERT_LT(glm::length(q - (a + along * d)), 0.5f) << "leaf vertex " << v;
      }
    }
  }
  EXPECT_EQ(checked_meshes, 2);
  // The instances carry the element of their leaf's branch.
  bool instanced = false;
  for (const tinygltf::Node& node : model.nodes) {
    const auto ext = node.extensions.find("EXT_mesh_gpu_instancing");
    if (ext == node.extensions.end()) continue;
    instanced = true;
    const tinygltf::Value& attributes = ext->second.Get("attributes");
    ASSERT_TRUE(attributes.Has("_PIVOT"));
    const std::vector<glm::vec4> pivot =
        testing::accessor_floats<glm::vec4>(model, attributes.Get("_PIVOT").GetNumberAsInt());
    ASSERT_EQ(pivot.size(), w.scene.leaf_instances.size());
    for (std::size_t i = 0; i < pivot.size(); ++i)
      EXPECT_EQ(glm::vec3(pivot[i]), gltf::to_y_up(elements[w.scene.wind.instances[i]].pivot));
  }
  EXPECT_TRUE(instanced);
}

TEST(WindData, WindDataThatDoesNotFitTheSceneIsRefused) {
  WindScene w = wind_scene(LeafLayout::Merged);
  w.scene.wind.bark.pop_back();
  EXPECT_THROW(encode_glb(w.scene), InvalidParameter);
  w = wind_scene(LeafLayout::Merged);
  w.scene.wind.leaves[3] = static_cast<std::uint32_t>(w.scene.wind.elements.size());
  EXPECT_THROW(encode_glb(w.scene), InvalidParameter);
  // Without wind data the GLB has none of the attributes.
  w = wind_scene(LeafLayout::Merged);
  w.scene.wind = {};
  const tinygltf::Model model = testing::load_glb(encode_glb(w.scene));
  for (const tinygltf::Mesh& mesh : model.meshes) {
    EXPECT_EQ(testing::attribute_accessor(mesh.primitives[0], "_PIVOT"), -1);
    EXPECT_EQ(testing::attribute_accessor(mesh.primitives[0], "TEXCOORD_1"), -1);
  }
}

}  // namespace
}  // namespace treekit
