// Leaves in GLB as importers see them: every leaf drawn by an importer without
// EXT_mesh_gpu_instancing, and the instances there for one that asks for them.

#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include "../support/glb_model.h"
#include "../support/test_trees.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

struct Leaves {
  Tree tree = testing::make_test_tree(4, 3);
  Mesh prototype = make_blade_leaf();
  std::vector<LeafInstance> instances = leaf_instances(tree);
};

MeshScene scene_with(const Leaves& l, LeafLayout layout) {
  TubeOptions o;
  o.tolerance = 0.01f;
  MeshScene scene;
  scene.bark = make_tubes(l.tree, o).mesh;
  set_scene_leaves(scene, l.prototype, l.instances, layout, MeshFormat::Glb);
  return scene;
}

tinygltf::Model load(const std::vector<std::byte>& glb) { return testing::load_glb(glb); }

// The leaf triangles an importer that does not know EXT_mesh_gpu_instancing draws: the
// extension stripped (it is not required), each node of the default scene drawn once.
std::size_t leaf_triangles_without_instancing(tinygltf::Model model) {
  EXPECT_TRUE(model.extensionsRequired.empty());
  std::erase(model.extensionsUsed, std::string("EXT_mesh_gpu_instancing"));
  for (tinygltf::Node& n : model.nodes) n.extensions.erase("EXT_mesh_gpu_instancing");
  const int scene = model.defaultScene < 0 ? 0 : model.defaultScene;
  std::size_t triangles = 0;
  for (const int index : model.scenes[static_cast<std::size_t>(scene)].nodes) {
    const tinygltf::Node& node = model.nodes[static_cast<std::size_t>(index)];
    if (node.mesh < 0) continue;
    for (const tinygltf::Primitive& p : model.meshes[static_cast<std::size_t>(node.mesh)].primitives)
      if (model.materials[static_cast<std::size_t>(p.material)].name == "leaves")
        triangles += model.accessors[static_cast<std::size_t>(p.indices)].count / 3;
  }
  return triangles;
}

TEST(GlbLeaves, AnImporterWithoutInstancingDrawsEveryLeafByDefault) {
  const Leaves l;
  ASSERT_GT(l.instances.size(), 10u);
  const std::size_t every_leaf = l.instances.size() * l.prototype.triangles.size();
  EXPECT_EQ(leaf_triangles_without_instancing(load(encode_glb(scene_with(l, LeafLayout::Both)))), every_leaf);
  EXPECT_EQ(leaf_triangles_without_instancing(load(encode_glb(scene_with(l, LeafLayout::Merged)))), every_leaf);
  // Instanced alone is small, and such an importer draws one leaf.
  EXPECT_EQ(leaf_triangles_without_instancing(load(encode_glb(scene_with(l, LeafLayout::Instanced)))),
            l.prototype.triangles.size());
  EXPECT_EQ(leaf_layout_from_name("both"), LeafLayout::Both);
}

TEST(GlbLeaves, TheSecondSceneHoldsTheInstancesOverTheSameBark) {
  const Leaves l;
  const tinygltf::Model model = load(encode_glb(scene_with(l, LeafLayout::Both)));
  ASSERT_EQ(model.scenes.size(), 2u);
  EXPECT_EQ(model.defaultScene, 0);
  EXPECT_EQ(model.scenes[0].name, "leaves merged");
  EXPECT_EQ(model.scenes[1].name, "leaves instanced");
  int bark_mesh[2] = {-1, -1};
  std::size_t instances = 0;
  for (std::size_t k = 0; k < 2; ++k)
    for (const int index : model.scenes[k].nodes) {
      const tinygltf::Node& node = model.nodes[static_cast<std::size_t>(index)];
      if (node.name == "bark") bark_mesh[k] = node.mesh;
      const auto ext = node.extensions.find("EXT_mesh_gpu_instancing");
      EXPECT_EQ(ext != node.extensions.end(), k == 1 && node.name == "leaves") << "scene " << k << " " << node.name;
      if (ext != node.extensions.end())
        instances =
            model.accessors[static_cast<std::size_t>(ext->second.Get("attributes").Get("TRANSLATION").GetNumberAsInt())]
                .count;
    }
  EXPECT_GE(bark_mesh[0], 0);
  EXPECT_EQ(bark_mesh[0], bark_mesh[1]) << "one bark mesh, shown by both scenes";
  EXPECT_EQ(instances, l.instances.size());
}

TEST(GlbLeaves, OtherFormatsAlwaysMerge) {
  const Leaves l;
  MeshScene scene;
  set_scene_leaves(scene, l.prototype, l.instances, LeafLayout::Instanced, MeshFormat::Obj);
  EXPECT_TRUE(scene.leaf_instances.empty());
  EXPECT_EQ(scene.merged_leaves.triangles.size(), l.instances.size() * l.prototype.triangles.size());
  EXPECT_THROW(leaf_layout_from_name("all"), InvalidParameter);
}

}  // namespace
}  // namespace treekit
