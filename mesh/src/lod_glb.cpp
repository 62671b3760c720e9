// The level-of-detail GLB through tinygltf's model (gltf_builder.h): levels are few and the
// writer runs once per chain, so the streamed writer's economy is not needed here.

#include "treekit/mesh/lod_glb.h"

#include <tiny_gltf.h>

#include "treekit/mesh/gltf_builder.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using gltf::to_y_up;

constexpr int kClampToEdge = 33071, kLinear = 9729, kLinearMipmapLinear = 9987;

Mesh to_y_up_mesh(Mesh m) {
  for (glm::vec3& p : m.positions) p = to_y_up(p);
  for (glm::vec3& n : m.normals) n = to_y_up(n);
  return m;
}

// UVs only where a texture reads them (the validator reports them unused otherwise).
tinygltf::Primitive primitive(gltf::Builder& b, const Mesh& m, int material, bool uvs) {
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.material = material;
  prim.attributes["POSITION"] = b.vec3(m.positions, TINYGLTF_TARGET_ARRAY_BUFFER, true);
  if (!m.normals.empty())
    prim.attributes["NORMAL"] = b.vec3(gltf::unit_normals(m.normals), TINYGLTF_TARGET_ARRAY_BUFFER, false);
  if (uvs && !m.uvs.empty()) prim.attributes["TEXCOORD_0"] = b.uvs(m.uvs);
  prim.indices = b.indices(m.triangles);
  return prim;
}

int png_texture(gltf::Builder& b, const std::vector<std::byte>& png, const std::string& name, int sampler) {
  tinygltf::Image image;
  image.name = name;
  image.mimeType = "image/png";
  image.bufferView = b.view(png.data(), png.size(), 0);
  b.model().images.push_back(image);
  tinygltf::Texture texture;
  texture.name = name;
  texture.source = static_cast<int>(b.model().images.size() - 1);
  texture.sampler = sampler;
  b.model().textures.push_back(texture);
  return static_cast<int>(b.model().textures.size() - 1);
}

}  // namespace

LodScene lod_level_scene(const LodScene& scene, std::size_t index) {
  if (index >= scene.levels.size())
    throw InvalidParameter("level " + std::to_string(index) + " of a chain of " + std::to_string(scene.levels.size()));
  LodScene one;
  one.levels.push_back(scene.levels[index]);
  one.bark_color = scene.bark_color;
  one.leaf_color = scene.leaf_color;
  if (!one.levels[0].cards.empty()) {
    one.atlas_color_png = scene.atlas_color_png;
    one.atlas_normal_png = scene.atlas_normal_png;
  }
  return one;
}

std::vector<std::byte> encode_lod_glb(const LodScene& scene) {
  if (scene.levels.empty()) throw InvalidParameter("lod: a chain needs at least one level");
  bool bark = false, leaves = false, cards = false;
  for (const LodLevelMesh& level : scene.levels) {
    bark = bark || !level.bark.empty();
    leaves = leaves || !level.leaves.empty();
    cards = cards || !level.cards.empty();
  }
  if (cards && scene.atlas_color_png.empty()) throw InvalidParameter("lod: impostor cards need a colour atlas");

  gltf::Builder b;
  // Only what some level uses: the validator reports unused materials and textures.
  const int bark_material = bark ? b.material("bark", scene.bark_color, 0.9, false) : -1;
  const int leaf_material = leaves ? b.material("leaves", scene.leaf_color, 0.7, true) : -1;
  int card_material = -1;
  if (cards) {
    tinygltf::Sampler sampler;
    sampler.magFilter = kLinear;
    sampler.minFilter = kLinearMipmapLinear;
    sampler.wrapS = sampler.wrapT = kClampToEdge;  // tiles sit side by side: no wrap into the next
    b.model().samplers.push_back(sampler);
    card_material = b.material("impostor", glm::vec3(1.0f), 0.8, true);
    tinygltf::Material& m = b.model().materials.back();
    m.alphaMode = "MASK";
    m.alphaCutoff = 0.5;
    m.pbrMetallicRoughness.baseColorTexture.index = png_texture(b, scene.atlas_color_png, "impostor colour", 0);
    if (!scene.atlas_normal_png.empty())
      m.normalTexture.index = png_texture(b, scene.atlas_normal_png, "impostor normals", 0);
  }

  std::vector<int> nodes;
  for (const LodLevelMesh& level : scene.levels) {
    tinygltf::Mesh mesh;
    mesh.name = level.name;
    if (!level.bark.empty())
      mesh.primitives.push_back(
          primitive(b, to_y_up_mesh(split_for_render(level.bark, level.bark_uv_poles, level.bark_faceted).mesh),
                    bark_material, false));
    if (!level.leaves.empty())
      mesh.primitives.push_back(primitive(b, to_y_up_mesh(level.leaves), leaf_material, false));
    if (!level.cards.empty()) {
      tinygltf::Primitive prim = primitive(b, to_y_up_mesh(level.cards), card_material, true);
      if (!scene.atlas_normal_png.empty()) {
        std::vector<glm::vec4> tangents(level.cards.positions.size(), glm::vec4(1, 0, 0, 1));
        for (std::size_t i = 0; i < tangents.size() && i < level.card_tangents.size(); ++i) {
          const glm::vec4 t = level.card_tangents[i];
          tangents[i] = glm::vec4(to_y_up(glm::vec3(t)), t.w);
        }
        prim.attributes["TANGENT"] =
            b.data(tangents, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
      }
      mesh.primitives.push_back(prim);
    }
    if (mesh.primitives.empty()) throw InvalidParameter("lod: " + level.name + " has no geometry");
    b.model().meshes.push_back(mesh);
    tinygltf::Node node;
    node.name = level.name;
    node.mesh = static_cast<int>(b.model().meshes.size() - 1);
    nodes.push_back(b.node(node));
  }

  tinygltf::Model& model = b.model();
  model.scenes[0].name = scene.levels[0].name;
  model.scenes[0].nodes.push_back(nodes[0]);
  if (nodes.size() > 1) {
    tinygltf::Value::Array ids, coverage;
    for (std::size_t i = 1; i < nodes.size(); ++i) {
      ids.emplace_back(nodes[i]);
      tinygltf::Scene alone;
      alone.name = scene.levels[i].name;
      alone.nodes.push_back(nodes[i]);
      model.scenes.push_back(alone);
    }
    for (const LodLevelMesh& level : scene.levels) coverage.emplace_back(double(level.screen_coverage));
    tinygltf::Node& first = model.nodes[static_cast<std::size_t>(nodes[0])];
    first.extensions["MSFT_lod"] = tinygltf::Value(tinygltf::Value::Object{{"ids", tinygltf::Value(ids)}});
    first.extras = tinygltf::Value(tinygltf::Value::Object{{"MSFT_screencoverage", tinygltf::Value(coverage)}});
    b.use_extension("MSFT_lod");
  }
  return b.encode_glb("level-of-detail chain");
}

}  // namespace treekit
