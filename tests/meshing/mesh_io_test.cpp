#include "treekit/mesh_io.h"

#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include "../support/test_trees.h"
#include "mesh_shapes.h"
#include "treekit/errors.h"
#include "treekit/file_util.h"
#include "treekit/leaves.h"
#include "treekit/mesh_check.h"
#include "treekit/tubes.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;

class MeshIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_mesh_io_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path path(const std::string& name) const { return dir_ / name; }
  void write_text(const std::string& name, const std::string& text) const {
    std::ofstream(path(name), std::ios::binary) << text;
  }
  std::string error_reading(const std::string& name) const {
    try {
      read_mesh(path(name));
    } catch (const FileError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

TubeMesh test_tubes() {
  TubeOptions o;
  o.tolerance = 0.01f;
  return make_tubes(testing::make_test_tree(3, 2), o);
}

TEST_F(MeshIo, ObjRoundTripKeepsTheWatertightMeshExactly) {
  const TubeMesh tubes = test_tubes();
  write_mesh(path("t.obj"), tubes.mesh);
  const Mesh back = read_mesh(path("t.obj"));
  EXPECT_EQ(back.positions, tubes.mesh.positions);
  EXPECT_EQ(back.triangles, tubes.mesh.triangles);
  EXPECT_EQ(back.normals, tubes.mesh.normals);
  ASSERT_EQ(back.uvs.size(), tubes.mesh.uvs.size());
  EXPECT_TRUE(check_mesh(back).passed());
  EXPECT_TRUE(fs::exists(path("t.mtl")));
}

TEST_F(MeshIo, PlyRoundTripIsExact) {
  const TubeMesh tubes = test_tubes();
  write_mesh(path("t.ply"), tubes.mesh);
  const Mesh back = read_mesh(path("t.ply"));
  EXPECT_EQ(back, tubes.mesh);
}

TEST_F(MeshIo, AsciiPlyAndPolygonsAreRead) {
  write_text("q.ply",
             "ply\nformat ascii 1.0\ncomment a unit square\nelement vertex 4\nproperty float x\nproperty float y\n"
             "property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
             "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  const Mesh m = read_mesh(path("q.ply"));
  ASSERT_EQ(m.positions.size(), 4u);
  ASSERT_EQ(m.triangles.size(), 2u);
  EXPECT_EQ(m.triangles[1], glm::uvec3(0, 2, 3));
}

TEST_F(MeshIo, ObjWithNegativeIndicesAndQuadsIsRead) {
  write_text("q.obj", "# square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf -4/-1 -3/-1 -2/-1 -1/-1\n");
  const Mesh m = read_mesh(path("q.obj"));
  ASSERT_EQ(m.triangles.size(), 2u);
  EXPECT_EQ(m.uvs.size(), 4u);
}

TEST_F(MeshIo, GarbageIsRejectedNamingTheFileAndTheProblem) {
  std::mt19937 rng(7);
  std::string noise(4096, '\0');
  for (char& c : noise) c = static_cast<char>(rng() & 0xff);
  write_text("noise.obj", noise);
  write_text("noise.ply", noise);
  EXPECT_NE(error_reading("noise.obj").find("noise.obj"), std::string::npos);
  EXPECT_NE(error_reading("noise.ply").find("noise.ply:1: not a PLY file"), std::string::npos);

  write_text("range.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
  EXPECT_NE(error_reading("range.obj").find("range.obj:3: vertex index 3 out of range"), std::string::npos);
  write_text("nan.obj", "v 0 nan 0\n");
  EXPECT_NE(error_reading("nan.obj").find("nan.obj:1:"), std::string::npos);
  write_text("word.obj", "v 0 zero 0\n");
  EXPECT_NE(error_reading("word.obj").find("'zero' is not a number"), std::string::npos);

  // A binary PLY cut short, and one claiming more faces than it holds.
  write_mesh(path("good.ply"), test_tubes().mesh);
  std::vector<std::byte> bytes = read_file_bytes(path("good.ply"));
  bytes.resize(bytes.size() - 7);
  write_file_atomically(path("short.ply"), bytes);
  EXPECT_NE(error_reading("short.ply").find("truncated"), std::string::npos);
  write_text("huge.ply",
             "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
             "property float z\nelement face 4000000000\nproperty list uchar int vertex_indices\nend_header\n" +
                 std::string(36, '\0'));
  EXPECT_NE(error_reading("huge.ply").find("more than the file holds"), std::string::npos);
  write_text("index.ply",
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
  EXPECT_NE(error_reading("index.ply").find("uses vertex 7 of 3"), std::string::npos);
  EXPECT_THROW(read_mesh(path("x.stl")), FileError);
  EXPECT_THROW(read_mesh(path("missing.obj")), FileError);
}

TEST_F(MeshIo, SeamSplitGivesContinuousUvs) {
  const TubeMesh tubes = test_tubes();
  const Mesh split = split_uv_seams(tubes.mesh, tubes.poles);
  EXPECT_GT(split.positions.size(), tubes.mesh.positions.size());
  EXPECT_EQ(split.triangles.size(), tubes.mesh.triangles.size());
  for (const glm::uvec3& t : split.triangles) {
    const float a = split.uvs[t[0]].x, b = split.uvs[t[1]].x, c = split.uvs[t[2]].x;
    EXPECT_LE(std::max({a, b, c}) - std::min({a, b, c}), 0.5f);
  }
}

TEST_F(MeshIo, GlbHoldsBarkAndInstancedLeavesInYUp) {
  const Tree tree = testing::make_test_tree(3, 2);
  MeshScene scene;
  TubeOptions o;
  o.tolerance = 0.01f;
  scene.bark = make_tubes(tree, o).mesh;
  scene.leaf_prototype = make_blade_leaf();
  scene.leaf_instances = leaf_instances(tree);
  ASSERT_EQ(scene.leaf_instances.size(), tree.leaves.size());
  write_scene(path("t.glb"), scene);

  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path("t.glb").string())) << err;
  ASSERT_EQ(model.nodes.size(), 2u);
  ASSERT_EQ(model.materials.size(), 2u);
  EXPECT_TRUE(model.materials[1].doubleSided);
  const tinygltf::Node& leaves = model.nodes[1];
  ASSERT_TRUE(leaves.extensions.count("EXT_mesh_gpu_instancing"));
  const int translation = leaves.extensions.at("EXT_mesh_gpu_instancing").Get("attributes").Get("TRANSLATION").GetNumberAsInt();
  EXPECT_EQ(model.accessors[static_cast<std::size_t>(translation)].count, tree.leaves.size());
  // Y-up: the 6 m trunk rises along +y.
  const tinygltf::Accessor& positions = model.accessors[static_cast<std::size_t>(model.meshes[0].primitives[0].attributes.at("POSITION"))];
  EXPECT_GT(positions.maxValues[1], 5.5);
  EXPECT_LT(positions.maxValues[2] - positions.minValues[2], 3.0);
}

TEST_F(MeshIo, WritersLeaveNoPartialFileBehind) {
  EXPECT_THROW(write_mesh(path("no/such/dir/t.ply"), test_tubes().mesh), FileError);
  EXPECT_FALSE(fs::exists(path("no")));
  EXPECT_THROW(write_mesh(path("t.xyz"), test_tubes().mesh), FileError);
}

}  // namespace
}  // namespace treekit
