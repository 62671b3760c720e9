#include "treekit/mesh/mesh_io.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>

#include <glm/geometric.hpp>

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include "../support/test_trees.h"
#include "mesh_shapes.h"
#include "obj_reference.h"
#include "treekit/mesh/gltf_builder.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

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

// A triangle turned to start at its lowest index: the same face, however a file's polygon
// starts (an OBJ quad's fan gives its two triangles back starting at a shared corner).
glm::uvec3 lowest_first(glm::uvec3 t) {
  while (t[0] > t[1] || t[0] > t[2]) t = glm::uvec3(t[1], t[2], t[0]);
  return t;
}
std::vector<glm::uvec3> lowest_first(std::vector<glm::uvec3> triangles) {
  for (glm::uvec3& t : triangles) t = lowest_first(t);
  return triangles;
}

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
  EXPECT_EQ(lowest_first(back.triangles), lowest_first(tubes.mesh.triangles));
  // Normals come back exactly wherever the vertex normal serves every face around it; the
  // other corners are written with normals of their own (ObjGivesApexCornersTheirOwnNormals).
  ASSERT_EQ(back.normals.size(), tubes.mesh.normals.size());
  std::vector<char> serves(tubes.mesh.positions.size(), 1);
  for (const glm::uvec3& t : tubes.mesh.triangles) {
    const glm::vec3 f = glm::normalize(glm::cross(tubes.mesh.positions[t[1]] - tubes.mesh.positions[t[0]],
                                                  tubes.mesh.positions[t[2]] - tubes.mesh.positions[t[0]]));
    for (int k = 0; k < 3; ++k)
      if (glm::dot(glm::normalize(tubes.mesh.normals[t[k]]), f) < 0.5f) serves[t[k]] = 0;
  }
  std::size_t exact = 0;
  for (std::size_t v = 0; v < back.normals.size(); ++v)
    if (serves[v]) {
      EXPECT_EQ(back.normals[v], tubes.mesh.normals[v]) << "vertex " << v;
      ++exact;
    }
  EXPECT_GT(exact, back.normals.size() / 3);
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
  EXPECT_NE(error_reading("noise.ply").find("noise.ply: not a PLY file"), std::string::npos);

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

// Unit face normal of triangle t.
glm::vec3 face_normal(const Mesh& m, std::size_t t) {
  const glm::uvec3 f = m.triangles[t];
  return glm::normalize(glm::cross(m.positions[f[1]] - m.positions[f[0]], m.positions[f[2]] - m.positions[f[0]]));
}

// Tubes with cone tips: radius 0 at the end of every twig, so each tip is a single apex.
TubeMesh tubes_with_apices() {
  Tree tree = testing::make_test_tree(3, 2);
  for (Branch& b : tree.branches)
    if (b.parent >= 0) b.cvs.back().radius = 0.0f;
  TubeOptions o;
  o.tolerance = 0.01f;
  return make_tubes(tree, o);
}

TEST_F(MeshIo, RenderSplitGivesContinuousUvsAndDropsNoVertexInUse) {
  const TubeMesh tubes = test_tubes();
  const RenderMesh split = split_for_render(tubes.mesh, tubes.poles);
  EXPECT_GT(split.mesh.positions.size(), tubes.mesh.positions.size());
  EXPECT_EQ(split.mesh.triangles.size(), tubes.mesh.triangles.size());
  ASSERT_EQ(split.source.size(), split.mesh.positions.size());
  for (std::size_t v = 0; v < split.source.size(); ++v)
    EXPECT_EQ(split.mesh.positions[v], tubes.mesh.positions[split.source[v]]);
  for (const glm::uvec3& t : split.mesh.triangles) {
    const float a = split.mesh.uvs[t[0]].x, b = split.mesh.uvs[t[1]].x, c = split.mesh.uvs[t[2]].x;
    EXPECT_LE(std::max({a, b, c}) - std::min({a, b, c}), 0.5f);
  }
}

// Regression: every pole (cap centre, apex) was copied per triangle and the original kept,
// two unreferenced vertices per branch in tubes.glb.
TEST_F(MeshIo, RenderSplitLeavesNoUnreferencedVertex) {
  const TubeMesh tubes = test_tubes();
  ASSERT_FALSE(tubes.poles.empty());
  const RenderMesh split = split_for_render(tubes.mesh, tubes.poles);
  std::vector<char> used(split.mesh.positions.size(), 0);
  for (const glm::uvec3& t : split.mesh.triangles)
    for (int k = 0; k < 3; ++k) used[t[k]] = 1;
  EXPECT_EQ(std::count(used.begin(), used.end(), 0), 0);
}

// The most a corner's normal may lean from its face (70 degrees): a three-sided tube's vertex
// normals lean 60 degrees and stay smooth; an apex's lean about 90.
constexpr float kServesItsFace = 0.342f;

// Regression: a tip cone's apex kept its normal along the branch axis, perpendicular to
// every face around it (black slivers in renderers).
TEST_F(MeshIo, RenderSplitGivesEveryCornerANormalThatServesItsFace) {
  const TubeMesh tubes = tubes_with_apices();
  std::size_t bad_before = 0;
  for (std::size_t t = 0; t < tubes.mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      bad_before += glm::dot(glm::normalize(tubes.mesh.normals[tubes.mesh.triangles[t][k]]),
                             face_normal(tubes.mesh, t)) < kServesItsFace;
  ASSERT_GT(bad_before, 0u) << "the fixture must have apices whose vertex normal cannot serve their faces";
  const RenderMesh split = split_for_render(tubes.mesh, tubes.poles);
  for (std::size_t t = 0; t < split.mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const glm::vec3 n = split.mesh.normals[split.mesh.triangles[t][k]];
      ASSERT_NEAR(glm::length(n), 1.0f, 1e-3f) << "triangle " << t;
      EXPECT_GE(glm::dot(n, face_normal(split.mesh, t)), kServesItsFace) << "triangle " << t;
    }
}

// Regression: at a 60-degree limit, rounding split about half the vertices of three-sided
// twig tubes (their normals lean exactly 60 degrees from their faces): the black tupelo's
// GLB had 387k bark vertices for 162k. A straight three-sided tube splits only where its UVs
// and flat caps ask.
TEST_F(MeshIo, RenderSplitKeepsThreeSidedTubesSmooth) {
  Tree tree;
  Branch& b = tree.branches.emplace_back();
  b.cvs = {{{0, 0, 0}, 0.05f}, {{0, 0, 0.5f}, 0.03f}, {{0, 0.05f, 1}, 0.005f}};  // tapering: normals lean past 60
  TubeOptions o;
  o.max_sides = 3;
  o.tip_cap = TipCap::Flat;
  Mesh tube = make_tubes(tree, o).mesh;
  tube.uvs.clear();  // normals alone
  const RenderMesh split = split_for_render(tube);
  // Only the two flat caps' rims get face normals: a copy per rim vertex and cap triangle
  // (the two triangles' normals differ in their last bits), none along the sides.
  EXPECT_LE(split.mesh.positions.size(), tube.positions.size() + 2 * 3 * 2) << "of " << tube.positions.size();
}

// OBJ keeps positions shared (watertight) and gives apex corners their own normals.
TEST_F(MeshIo, ObjGivesApexCornersTheirOwnNormals) {
  const TubeMesh tubes = tubes_with_apices();
  MeshWriteOptions z_up;
  z_up.obj_up = ObjUp::Z;
  write_mesh(path("t.obj"), tubes.mesh, z_up);
  // As another importer reads it: every corner's normal serves its face.
  const testing::ReferenceObj obj = testing::read_reference_obj(path("t.obj"));
  std::size_t faces = 0, bad = 0;
  for (const auto& c : obj.fan_triangles()) {
    const glm::vec3 f = glm::normalize(
        glm::cross(obj.positions[c[1].v] - obj.positions[c[0].v], obj.positions[c[2].v] - obj.positions[c[0].v]));
    for (int k = 0; k < 3; ++k) bad += glm::dot(glm::normalize(obj.normals[c[k].vn]), f) < kServesItsFace;
    ++faces;
  }
  const std::vector<glm::vec3>& v = obj.positions;
  EXPECT_EQ(faces, tubes.mesh.triangles.size());
  EXPECT_EQ(v.size(), tubes.mesh.positions.size());
  EXPECT_EQ(bad, 0u);
  EXPECT_TRUE(check_mesh(read_mesh(path("t.obj"))).passed());
}

// Regression: OBJ was written Z up, so importers that follow the format's Y-up convention
// laid the tree on its side.
TEST_F(MeshIo, ObjIsWrittenYUpByDefaultAndReadBackInTreekitAxes) {
  const TubeMesh tubes = test_tubes();
  write_mesh(path("t.obj"), tubes.mesh);
  std::ifstream in(path("t.obj"));
  std::string first;
  std::getline(in, first);
  EXPECT_NE(first.find("Y up"), std::string::npos) << first;
  float max_y = -1e9f, max_z = -1e9f;
  for (std::string line; std::getline(in, line);) {
    std::istringstream ls(line);
    std::string key;
    float x, y, z;
    if (ls >> key && key == "v" && ls >> x >> y >> z) max_y = std::max(max_y, y), max_z = std::max(max_z, z);
  }
  EXPECT_GT(max_y, 5.5f);  // the 6 m trunk rises along +y
  EXPECT_LT(max_z, 3.0f);
  EXPECT_EQ(read_mesh(path("t.obj")).positions, tubes.mesh.positions);
  // --up z keeps treekit's axes and says so; read back as it is.
  MeshWriteOptions z_up;
  z_up.obj_up = ObjUp::Z;
  write_mesh(path("z.obj"), tubes.mesh, z_up);
  EXPECT_EQ(read_mesh(path("z.obj")).positions, tubes.mesh.positions);
}

TEST_F(MeshIo, ForeignObjIsReadAsYUp) {
  write_text("y.obj", "v 0 0 0\nv 1 0 0\nv 0 2 0\nf 1 2 3\n");
  const Mesh m = read_mesh(path("y.obj"));
  EXPECT_EQ(m.positions[2], glm::vec3(0, 0, 2));  // up in the file is +z in treekit
  EXPECT_EQ(read_mesh(path("y.obj"), {.obj_up = ObjUp::Z}).positions[2], glm::vec3(0, 2, 0));
}

TEST_F(MeshIo, ObjLeavesAreReadApartAndCountedAsCards) {
  const Tree tree = testing::make_test_tree(3, 2);
  MeshScene scene;
  scene.bark = test_tubes().mesh;
  scene.leaf_prototype = make_quad_leaf();
  scene.leaf_instances = leaf_instances(tree);
  ASSERT_FALSE(scene.leaf_instances.empty());
  write_scene(path("t.obj"), scene);
  // Everything together fails: leaf cards are open.
  EXPECT_FALSE(check_mesh(read_mesh(path("t.obj")), {.check_self_intersections = false}).passed());
  const MeshParts parts = read_mesh_parts(path("t.obj"));
  EXPECT_EQ(parts.bark.positions, scene.bark.positions);
  EXPECT_EQ(lowest_first(parts.bark.triangles), lowest_first(scene.bark.triangles));
  EXPECT_EQ(parts.leaves.triangles.size(), 2 * scene.leaf_instances.size());
  const MeshCheckReport report = check_mesh_parts(parts);
  EXPECT_TRUE(report.passed());
  EXPECT_EQ(report.leaf_cards, scene.leaf_instances.size());
  EXPECT_NE(to_json(report).find("\"cards\": " + std::to_string(scene.leaf_instances.size())), std::string::npos);
}

TEST_F(MeshIo, ObjGroupsAndMaterialsNamedLeavesMarkLeaves) {
  write_text("g.obj",
             "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 5 5 5\nv 6 5 5\nv 5 6 5\n"
             "g trunk\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\ng Leaf\nf 5 6 7\n"
             "g trunk\nusemtl leaves\nf 5 7 6\n");
  const MeshParts parts = read_mesh_parts(path("g.obj"), {.obj_up = ObjUp::Z});
  EXPECT_EQ(parts.bark.triangles.size(), 4u);
  EXPECT_EQ(parts.bark.positions.size(), 4u);
  EXPECT_EQ(parts.leaves.triangles.size(), 2u);
  EXPECT_EQ(parts.leaves.positions.size(), 3u);
}

// Regression: PLY merged leaf cards into the bark, and `treekit check` then failed the file.
// PLY holds the leaves after the bark, their faces marked `leaf`: read apart, each part is
// what was written (instances expanded after the merged leaves), and the bark keeps its
// holders; every triangle together is what another reader sees.
TEST_F(MeshIo, PlyKeepsLeavesApartAfterTheBark) {
  const Tree tree = testing::make_test_tree(3, 2);
  const TubeMesh tubes = test_tubes();
  MeshScene scene;
  scene.bark = tubes.mesh;
  for (const std::uint32_t b : tubes.vertex_branch)
    scene.bark_holders.branch.push_back(static_cast<std::int32_t>(tree.branches[b].id));
  const std::vector<LeafInstance> instances = leaf_instances(tree);
  scene.merged_leaves = merge_leaves(make_quad_leaf(), instances);
  scene.leaf_prototype = make_blade_leaf();
  scene.leaf_instances = instances;
  write_scene(path("t.ply"), scene);
  const MeshParts parts = read_mesh_parts(path("t.ply"));
  EXPECT_EQ(parts.bark, tubes.mesh);
  EXPECT_EQ(parts.bark_holders.branch, scene.bark_holders.branch);
  Mesh leaves = scene.merged_leaves;
  append(leaves, merge_leaves(scene.leaf_prototype, instances));
  EXPECT_EQ(parts.leaves.positions, leaves.positions);
  EXPECT_EQ(parts.leaves.triangles, leaves.triangles);
  EXPECT_EQ(read_mesh(path("t.ply")).triangles.size(), tubes.mesh.triangles.size() + leaves.triangles.size());
  EXPECT_NE(read_file_text(path("t.ply")).find("property uchar leaf\n"), std::string::npos);
  // Without leaves the file has no such property, and reads as bark alone.
  scene.merged_leaves = {};
  scene.leaf_instances.clear();
  write_scene(path("bare.ply"), scene);
  EXPECT_EQ(read_file_text(path("bare.ply")).find("property uchar leaf"), std::string::npos);
  EXPECT_TRUE(read_mesh_parts(path("bare.ply")).leaves.empty());
}

// Regression: PLY stored one UV per vertex, so the tube seam showed; each face now carries
// its corner UVs, continuous across the seam, and the vertices stay shared.
TEST_F(MeshIo, PlyCarriesContinuousCornerUvs) {
  const TubeMesh tubes = test_tubes();
  MeshScene scene;
  scene.bark = tubes.mesh;
  scene.bark_uv_poles = tubes.poles;
  write_scene(path("t.ply"), scene);
  EXPECT_EQ(read_mesh(path("t.ply")), tubes.mesh);
  const std::string bytes = read_file_text(path("t.ply"));
  ASSERT_NE(bytes.find("property list uchar float texcoord\n"), std::string::npos);
  std::size_t at = bytes.find("end_header\n") + 11 + tubes.mesh.positions.size() * 32;
  std::size_t seam_faces = 0;
  for (const glm::uvec3& t : tubes.mesh.triangles) {
    ASSERT_EQ(bytes[at], 3);
    at += 13;
    ASSERT_EQ(bytes[at], 6);
    float uv[6];
    std::memcpy(uv, bytes.data() + at + 1, sizeof uv);
    at += 25;
    EXPECT_LE(std::max({uv[0], uv[2], uv[4]}) - std::min({uv[0], uv[2], uv[4]}), 0.5f);
    const float a = tubes.mesh.uvs[t[0]].x, b = tubes.mesh.uvs[t[1]].x, c = tubes.mesh.uvs[t[2]].x;
    seam_faces += std::max({a, b, c}) - std::min({a, b, c}) > 0.5f;
  }
  EXPECT_EQ(at, bytes.size());
  EXPECT_GT(seam_faces, 0u) << "the vertex UVs must jump at the seam for this test to mean anything";
}

TEST_F(MeshIo, PlyKeepsTheVertexHolders) {
  const TubeMesh tubes = test_tubes();
  MeshScene scene;
  scene.bark = tubes.mesh;
  for (std::size_t v = 0; v < tubes.mesh.positions.size(); ++v)
    scene.bark_holders.branch.push_back(v % 7 == 0 ? VertexHolders::kHeroSurface
                                                   : std::int32_t(tubes.vertex_branch[v]));
  scene.bark_holders.hero_branches = {0, 3, 4};
  write_scene(path("h.ply"), scene);
  const MeshParts parts = read_mesh_parts(path("h.ply"));
  EXPECT_EQ(parts.bark, tubes.mesh);
  EXPECT_EQ(parts.bark_holders, scene.bark_holders);
  EXPECT_EQ(read_mesh(path("h.ply")), tubes.mesh);  // other readers skip them
  scene.bark_holders.branch.pop_back();
  EXPECT_THROW(write_scene(path("bad.ply"), scene), InvalidParameter);
}

// A little-endian PLY header for x y z float vertices, then `more` header lines, then `body`.
std::string binary_ply(int vertices, const std::string& more, const std::string& body) {
  return "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(vertices) +
         "\nproperty float x\nproperty float y\nproperty float z\n" + more + "end_header\n" + body;
}

template <typename T>
std::string raw(std::initializer_list<T> values) {
  std::string out;
  for (T v : values) out.append(reinterpret_cast<const char*>(&v), sizeof(T));
  return out;
}

// Regression (fuzz_ply): a float face index of NaN passed the range check and was cast to
// an unsigned index (undefined behaviour; the triangle pointed anywhere); a fractional one
// was truncated.
TEST_F(MeshIo, PlyFaceIndexThatIsNoIntegerIsRefused) {
  const std::string verts = raw<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
  const std::string face = "element face 1\nproperty list uchar float vertex_indices\n";
  write_text("nan.ply", binary_ply(3, face, verts + raw<std::uint8_t>({3}) + raw<float>({0, 1, NAN})));
  EXPECT_NE(error_reading("nan.ply").find("face 0 uses vertex nan of 3"), std::string::npos)
      << error_reading("nan.ply");
  write_text("half.ply", binary_ply(3, face, verts + raw<std::uint8_t>({3}) + raw<float>({0, 1, 1.5f})));
  EXPECT_NE(error_reading("half.ply").find("face 0 uses vertex 1.5 of 3"), std::string::npos);
  const std::string float_count = "element face 1\nproperty list float int vertex_indices\n";
  write_text("count.ply", binary_ply(3, float_count, verts + raw<float>({NAN}) + raw<std::int32_t>({0, 1, 2})));
  EXPECT_NE(error_reading("count.ply").find("face 0 has nan vertices"), std::string::npos);
  write_text("good.ply", binary_ply(3, face, verts + raw<std::uint8_t>({3}) + raw<float>({0, 1, 2})));
  EXPECT_EQ(read_mesh(path("good.ply")).triangles, std::vector<glm::uvec3>{glm::uvec3(0, 1, 2)});
}

// Regression (fuzz_ply): an element without properties takes no bytes, so its count escaped
// the size check, and skipping 2^64 - 1 empty items never ended.
TEST_F(MeshIo, PlyElementWithoutPropertiesIsSkippedWhateverItsCount) {
  const std::string verts = raw<float>({0, 0, 0, 1, 0, 0, 0, 1, 0});
  write_text("empty.ply", binary_ply(3, "element nothing 18446744073709551615\n", verts));
  EXPECT_EQ(read_mesh(path("empty.ply")).positions.size(), 3u);
  write_text("hero.ply", binary_ply(3, "element hero_branch 18446744073709551615\n", verts));
  EXPECT_EQ(read_mesh_parts(path("hero.ply")).bark.positions.size(), 3u);
}

// Regression (fuzz_ply): a second vertex element replaced the positions but not the holders
// of the first, so read_mesh_parts returned a `branch` per vertex of the wrong mesh.
TEST_F(MeshIo, PlySecondVertexElementIsRefused) {
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nproperty int branch\nelement vertex 2\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n";
  std::string body;
  for (int v = 0; v < 3; ++v) body += raw<float>({float(v), 0, 0}) + raw<std::int32_t>({0});
  body += raw<float>({0, 0, 0, 1, 1, 1});
  write_text("two.ply", header + body);
  EXPECT_NE(error_reading("two.ply").find("more than one vertex element"), std::string::npos);
  EXPECT_THROW(read_mesh_parts(path("two.ply")), FileError);
}

// Regression (fuzz_ply): "end_header" found on the last header line with no newline after
// it sent the header loop back to the start of the file, forever.
TEST_F(MeshIo, PlyHeaderEndingWithoutANewlineIsRefused) {
  write_text("open.ply", "ply\nformat ascii 1.0\ncomment tred_end_header 0 -0.577;35");
  EXPECT_NE(error_reading("open.ply").find("open.ply: PLY header has no end_header"), std::string::npos)
      << error_reading("open.ply");
  write_text("bare.ply", "ply\nformat ascii 1.0\nend_header");
  EXPECT_THROW(read_mesh(path("bare.ply")), FileError);
}

// Regression: "end_header" inside a comment or obj_info line ended the header there, so the
// element lines after it were never read ("no vertex element"). Only a line that is exactly
// end_header ends it, with or without a \r before the newline.
TEST_F(MeshIo, PlyHeaderEndsOnlyAtAnEndHeaderLine) {
  const std::string face = "element face 1\nproperty list uchar int vertex_indices\n";
  const std::string body =
      raw<float>({0, 0, 0, 1, 0, 0, 0, 1, 0}) + raw<std::uint8_t>({3}) + raw<std::int32_t>({0, 1, 2});
  for (const std::string more : {"comment end_header\n", "obj_info end_header by hand\n", "comment end_header\r\n"}) {
    write_text("c.ply", "ply\nformat binary_little_endian 1.0\n" + more +
                            "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n" + face +
                            "end_header\n" + body);
    EXPECT_EQ(read_mesh(path("c.ply")).triangles, std::vector<glm::uvec3>{glm::uvec3(0, 1, 2)}) << more;
  }
  write_text("crlf.ply",
             "ply\r\nformat ascii 1.0\r\ncomment end_header\r\nelement vertex 3\r\nproperty float x\r\n"
             "property float y\r\nproperty float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\n"
             "end_header\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n");
  EXPECT_EQ(read_mesh(path("crlf.ply")).triangles, std::vector<glm::uvec3>{glm::uvec3(0, 1, 2)});
  // A header whose only "end_header" is inside a comment has no end.
  write_text("none.ply", "ply\nformat ascii 1.0\ncomment end_header is below\nelement vertex 0\n");
  EXPECT_NE(error_reading("none.ply").find("no end_header"), std::string::npos) << error_reading("none.ply");
}

// Regression: the hero and deformed PLY headers said "tube mesh".
TEST_F(MeshIo, HeaderSaysWhatTheFileHolds) {
  MeshWriteOptions o;
  o.description = "hero mesh";
  write_mesh(path("h.ply"), test_tubes().mesh, o);
  write_mesh(path("h.obj"), test_tubes().mesh, o);
  EXPECT_NE(read_file_text(path("h.ply")).find("comment treekit hero mesh, Z up, metres\n"), std::string::npos);
  EXPECT_EQ(read_file_text(path("h.obj")).rfind("# treekit hero mesh, Y up, metres\n", 0), 0u);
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
  // One naming across formats: OBJ's materials are "bark" and "leaves" too.
  EXPECT_EQ(model.materials[0].name, "bark");
  EXPECT_EQ(model.materials[1].name, "leaves");
  // Every bark vertex is used by a triangle.
  {
    const tinygltf::Primitive& bark = model.meshes[0].primitives[0];
    const tinygltf::Accessor& idx = model.accessors[static_cast<std::size_t>(bark.indices)];
    const tinygltf::BufferView& view = model.bufferViews[static_cast<std::size_t>(idx.bufferView)];
    const std::size_t vertex_count = model.accessors[static_cast<std::size_t>(bark.attributes.at("POSITION"))].count;
    std::vector<char> used(vertex_count, 0);
    ASSERT_EQ(idx.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
    const auto* data =
        reinterpret_cast<const std::uint32_t*>(model.buffers[0].data.data() + view.byteOffset + idx.byteOffset);
    for (std::size_t i = 0; i < idx.count; ++i) used[data[i]] = 1;
    EXPECT_EQ(std::count(used.begin(), used.end(), 0), 0) << "unreferenced vertices in the GLB";
  }
  const tinygltf::Node& leaves = model.nodes[1];
  ASSERT_TRUE(leaves.extensions.count("EXT_mesh_gpu_instancing"));
  const int translation =
      leaves.extensions.at("EXT_mesh_gpu_instancing").Get("attributes").Get("TRANSLATION").GetNumberAsInt();
  EXPECT_EQ(model.accessors[static_cast<std::size_t>(translation)].count, tree.leaves.size());
  // Y-up: the 6 m trunk rises along +y.
  const tinygltf::Accessor& positions =
      model.accessors[static_cast<std::size_t>(model.meshes[0].primitives[0].attributes.at("POSITION"))];
  EXPECT_GT(positions.maxValues[1], 5.5);
  EXPECT_LT(positions.maxValues[2] - positions.minValues[2], 3.0);
}

// The GLB is written straight from the scene's arrays; tinygltf's own model and writer of
// the same scene is the reference: the same model, view by view and byte by byte.
TEST_F(MeshIo, StreamedGlbHoldsTheModelTinygltfWrites) {
  const Tree tree = testing::make_test_tree(3, 2);
  TubeOptions o;
  o.tolerance = 0.01f;
  const TubeMesh tubes = make_tubes(tree, o);
  MeshScene scene;
  scene.bark = tubes.mesh;
  scene.bark_uv_poles = tubes.poles;
  scene.leaf_prototype = make_blade_leaf();
  scene.leaf_instances = leaf_instances(tree);
  scene.merged_leaves = merge_leaves(make_quad_leaf(), scene.leaf_instances);
  ASSERT_FALSE(scene.leaf_instances.empty());
  write_scene(path("streamed.glb"), scene);
  const std::vector<std::byte> reference = gltf::encode_glb_with_tinygltf(scene);
  EXPECT_EQ(read_file_bytes(path("streamed.glb")), encode_glb(scene));

  tinygltf::TinyGLTF loader;
  tinygltf::Model got, want;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&got, &err, &warn, path("streamed.glb").string())) << err;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&want, &err, &warn, reinterpret_cast<const unsigned char*>(reference.data()),
                                          static_cast<unsigned>(reference.size())))
      << err;
  EXPECT_EQ(got.asset.version, "2.0");
  EXPECT_EQ(got.extensionsUsed, want.extensionsUsed);
  EXPECT_TRUE(got.extensionsRequired.empty());
  // Merged and instanced leaves: the default scene shows the merged, a second the instances.
  ASSERT_EQ(got.scenes.size(), 2u);
  ASSERT_EQ(want.scenes.size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(got.scenes[k].nodes, want.scenes[k].nodes);
    EXPECT_EQ(got.scenes[k].name, want.scenes[k].name);
  }
  ASSERT_EQ(got.nodes.size(), want.nodes.size());
  for (std::size_t i = 0; i < got.nodes.size(); ++i) {
    EXPECT_EQ(got.nodes[i].name, want.nodes[i].name);
    EXPECT_EQ(got.nodes[i].mesh, want.nodes[i].mesh);
    EXPECT_EQ(got.nodes[i].extensions.size(), want.nodes[i].extensions.size());
    for (const auto& [name, value] : want.nodes[i].extensions)
      for (const char* key : {"TRANSLATION", "ROTATION", "SCALE"})
        EXPECT_EQ(got.nodes[i].extensions.at(name).Get("attributes").Get(key).GetNumberAsInt(),
                  value.Get("attributes").Get(key).GetNumberAsInt());
  }
  ASSERT_EQ(got.meshes.size(), want.meshes.size());
  for (std::size_t i = 0; i < got.meshes.size(); ++i) {
    EXPECT_EQ(got.meshes[i].name, want.meshes[i].name);
    ASSERT_EQ(got.meshes[i].primitives.size(), 1u);
    const tinygltf::Primitive &g = got.meshes[i].primitives[0], &w = want.meshes[i].primitives[0];
    EXPECT_EQ(g.attributes, w.attributes);
    EXPECT_EQ(g.indices, w.indices);
    EXPECT_EQ(g.material, w.material);
    EXPECT_EQ(g.mode, w.mode);
  }
  ASSERT_EQ(got.materials.size(), want.materials.size());
  for (std::size_t i = 0; i < got.materials.size(); ++i) {
    EXPECT_EQ(got.materials[i].name, want.materials[i].name);
    EXPECT_EQ(got.materials[i].doubleSided, want.materials[i].doubleSided);
    EXPECT_EQ(got.materials[i].pbrMetallicRoughness.baseColorFactor,
              want.materials[i].pbrMetallicRoughness.baseColorFactor);
    EXPECT_EQ(got.materials[i].pbrMetallicRoughness.metallicFactor,
              want.materials[i].pbrMetallicRoughness.metallicFactor);
    EXPECT_EQ(got.materials[i].pbrMetallicRoughness.roughnessFactor,
              want.materials[i].pbrMetallicRoughness.roughnessFactor);
  }
  ASSERT_EQ(got.accessors.size(), want.accessors.size());
  for (std::size_t i = 0; i < got.accessors.size(); ++i) {
    const tinygltf::Accessor &g = got.accessors[i], &w = want.accessors[i];
    EXPECT_EQ(g.bufferView, w.bufferView) << "accessor " << i;
    EXPECT_EQ(g.byteOffset, w.byteOffset) << "accessor " << i;
    EXPECT_EQ(g.componentType, w.componentType) << "accessor " << i;
    EXPECT_EQ(g.count, w.count) << "accessor " << i;
    EXPECT_EQ(g.type, w.type) << "accessor " << i;
    EXPECT_EQ(g.minValues, w.minValues) << "accessor " << i;
    EXPECT_EQ(g.maxValues, w.maxValues) << "accessor " << i;
  }
  ASSERT_EQ(got.bufferViews.size(), want.bufferViews.size());
  for (std::size_t i = 0; i < got.bufferViews.size(); ++i) {
    EXPECT_EQ(got.bufferViews[i].byteOffset, want.bufferViews[i].byteOffset) << "view " << i;
    EXPECT_EQ(got.bufferViews[i].byteLength, want.bufferViews[i].byteLength) << "view " << i;
    EXPECT_EQ(got.bufferViews[i].target, want.bufferViews[i].target) << "view " << i;
  }
  ASSERT_EQ(got.buffers.size(), 1u);
  EXPECT_TRUE(got.buffers[0].data == want.buffers[0].data) << "the binary chunks differ";
}

TEST_F(MeshIo, WritersLeaveNoPartialFileBehind) {
  EXPECT_THROW(write_mesh(path("no/such/dir/t.ply"), test_tubes().mesh), FileError);
  EXPECT_FALSE(fs::exists(path("no")));
  EXPECT_THROW(write_mesh(path("t.xyz"), test_tubes().mesh), FileError);
}

// Arbaro's Smooth: the levels it does not smooth are written flat-shaded.
TEST_F(MeshIo, FacetedTrianglesAreFlatShadedAndTheRestKeepTheirNormals) {
  Tree tree = testing::make_test_tree(3, 2);
  tree.style.smooth_levels = 1;  // the trunk smooth, its branches faceted
  const TubeMesh tubes = make_tubes(tree, {});
  const std::vector<char> faceted = faceted_triangles(tree, tubes);
  ASSERT_EQ(faceted.size(), tubes.mesh.triangles.size());
  std::size_t flat = 0;
  for (std::size_t t = 0; t < faceted.size(); ++t) {
    EXPECT_EQ(faceted[t] != 0, tree.branches[tubes.triangle_branch[t]].level >= 1);
    flat += faceted[t];
  }
  ASSERT_GT(flat, 0u);
  ASSERT_LT(flat, faceted.size());
  const RenderMesh smooth = split_for_render(tubes.mesh, tubes.poles);
  const RenderMesh split = split_for_render(tubes.mesh, tubes.poles, faceted);
  std::size_t smooth_corners_kept = 0, smooth_corners = 0;
  for (std::size_t t = 0; t < split.mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const glm::vec3 n = split.mesh.normals[split.mesh.triangles[t][k]];
      if (faceted[t]) {
        EXPECT_LT(glm::distance(n, face_normal(split.mesh, t)), 1e-5f) << "triangle " << t;
      } else {
        ++smooth_corners;
        smooth_corners_kept += n == smooth.mesh.normals[smooth.mesh.triangles[t][k]];
      }
    }
  EXPECT_EQ(smooth_corners_kept, smooth_corners);
  // Flat shading needs a vertex per face corner on the faceted tubes.
  EXPECT_GT(split.mesh.positions.size(), smooth.mesh.positions.size() + flat);
  // The same in OBJ: each faceted corner's vn is its face's normal.
  MeshScene scene;
  scene.bark = tubes.mesh;
  scene.bark_uv_poles = tubes.poles;
  scene.bark_faceted = faceted;
  const auto path = dir_ / "faceted.obj";
  MeshWriteOptions o;
  o.obj_up = ObjUp::Z;
  write_scene(path, scene, o);
  const testing::ReferenceObj obj = testing::read_reference_obj(path);
  std::size_t face = 0, checked = 0;
  for (const auto& c : obj.fan_triangles()) {
    for (int k = 0; k < 3; ++k)
      if (faceted[face]) {
        EXPECT_LT(glm::distance(obj.normals[c[k].vn], face_normal(tubes.mesh, face)), 1e-4f) << "face " << face;
        ++checked;
      }
    ++face;
  }
  EXPECT_EQ(face, tubes.mesh.triangles.size());
  EXPECT_EQ(checked, 3 * flat);
}

// ---------------------------------------------------------------- corner UVs

// Two triangles sharing the edge 0-2 of a unit square, each mapped in a chart of its own:
// the shared vertices' UVs differ between the faces (in u and v), as at a seam between
// bark charts, and no vertex UVs (corner UVs are the texture coordinates).
Mesh two_charts() {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.normals.assign(4, glm::vec3(0, 0, 1));
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  m.corner_uvs = {{0.0f, 0.0f}, {0.5f, 0.0f}, {0.5f, 0.5f}, {0.6f, 0.1f}, {0.9f, 0.6f}, {0.6f, 0.6f}};
  return m;
}

TEST_F(MeshIo, CornerUvsRoundTripThroughObjAndPlyWithTheVerticesShared) {
  const Mesh m = two_charts();
  for (const char* name : {"c.obj", "c.ply"}) {
    SCOPED_TRACE(name);
    write_mesh(path(name), m);
    const Mesh back = read_mesh(path(name));
    EXPECT_EQ(back.positions, m.positions) << "no vertex split at the seam";
    EXPECT_EQ(back.triangles, m.triangles);
    EXPECT_EQ(back.corner_uvs, m.corner_uvs);
    ASSERT_EQ(back.uvs.size(), m.positions.size()) << "vertex UVs too, for readers of those only";
  }
  // PLY's s t are each vertex's first corner's; a mesh with vertex UVs of its own keeps them.
  EXPECT_EQ(read_mesh(path("c.ply")).uvs,
            (std::vector<glm::vec2>{m.corner_uvs[0], m.corner_uvs[1], m.corner_uvs[2], m.corner_uvs[5]}));
  Mesh both = m;
  both.uvs = {{0.1f, 0.2f}, {0.3f, 0.4f}, {0.5f, 0.6f}, {0.7f, 0.8f}};
  write_mesh(path("both.ply"), both);
  EXPECT_EQ(read_mesh(path("both.ply")), both);
  // OBJ rounded to 4 decimals, and read back again through read_mesh_parts.
  MeshWriteOptions compact;
  compact.obj_precision = 1e-3f;
  write_mesh(path("r.obj"), m, compact);
  const Mesh rounded = read_mesh_parts(path("r.obj")).bark;
  ASSERT_EQ(rounded.corner_uvs.size(), m.corner_uvs.size());
  for (std::size_t c = 0; c < m.corner_uvs.size(); ++c)
    EXPECT_LT(glm::distance(rounded.corner_uvs[c], m.corner_uvs[c]), 1e-4f) << "corner " << c;
  // Left out with the UVs.
  MeshWriteOptions no_uvs;
  no_uvs.uvs = false;
  for (const char* name : {"n.obj", "n.ply"}) {
    write_mesh(path(name), m, no_uvs);
    const Mesh back = read_mesh(path(name));
    EXPECT_TRUE(back.uvs.empty() && back.corner_uvs.empty()) << name;
  }
}

// The tube writers give seam and pole corners UVs of their own; those follow from the
// vertex UVs, so a tube file reads back as it always has: vertex UVs, no corner UVs.
TEST_F(MeshIo, TubeFilesReadBackWithVertexUvsAlone) {
  const TubeMesh tubes = test_tubes();
  MeshScene scene;
  scene.bark = tubes.mesh;
  scene.bark_uv_poles = tubes.poles;
  for (const float precision : {0.0f, 1e-3f}) {
    MeshWriteOptions o;
    o.obj_precision = precision;
    write_scene(path("t.obj"), scene, o);
    const Mesh back = read_mesh(path("t.obj"));
    ASSERT_EQ(back.uvs.size(), tubes.mesh.uvs.size());
    EXPECT_TRUE(back.corner_uvs.empty()) << "precision " << precision;
  }
  write_scene(path("t.ply"), scene);
  EXPECT_TRUE(read_mesh(path("t.ply")).corner_uvs.empty());
  // The seam made the OBJ give corners UVs of their own, else this proves nothing.
  const testing::ReferenceObj obj = testing::read_reference_obj(path("t.obj"));
  std::set<std::pair<int, int>> vertex_uv;
  for (const auto& c : obj.fan_triangles())
    for (int k = 0; k < 3; ++k) vertex_uv.emplace(c[k].v, c[k].vt);
  EXPECT_GT(vertex_uv.size(), tubes.mesh.positions.size());
}

TEST_F(MeshIo, PlyTexcoordListsAreReadAsCornerUvsAlongTheFan) {
  write_text("q.ply",
             "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 2\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\n"
             "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 8 0 0 1 0 1 1 0 1\n3 0 2 3 0\n");
  const Mesh m = read_mesh(path("q.ply"));
  ASSERT_EQ(m.triangles, (std::vector<glm::uvec3>{{0, 1, 2}, {0, 2, 3}, {0, 2, 3}}));
  EXPECT_TRUE(m.uvs.empty());
  // The quad's fan, then a face without texcoord values: its vertices' UVs (none: zero).
  EXPECT_EQ(m.corner_uvs, (std::vector<glm::vec2>{{0, 0}, {1, 0}, {1, 1}, {0, 0}, {1, 1}, {0, 1}, {}, {}, {}}));
  write_text("bad.ply",
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\n"
             "end_header\n0 0 0\n1 0 0\n1 1 0\n3 0 1 2 4 0 0 1 0\n");
  EXPECT_NE(error_reading("bad.ply").find("texcoord"), std::string::npos) << error_reading("bad.ply");
}

// A fan round vertex 0 whose corners take two UVs (0, 0 twice and 0.5, 0.5), vertex 2 one
// (its two corners agree) and vertex 3 two.
Mesh corner_uv_fan() {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {-1, 1, 0}};
  m.normals.assign(5, glm::vec3(0, 0, 1));
  m.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}};
  m.corner_uvs = {{0.0f, 0.0f}, {0.1f, 0.0f}, {0.1f, 0.1f}, {0.0f, 0.0f}, {0.1f, 0.1f},
                  {0.0f, 0.1f}, {0.5f, 0.5f}, {0.5f, 0.6f}, {0.4f, 0.6f}};
  return m;
}

TEST_F(MeshIo, RenderSplitGivesEachDistinctCornerUvItsOwnVertex) {
  const Mesh m = corner_uv_fan();
  const RenderMesh split = split_for_render(m);
  EXPECT_TRUE(split.mesh.corner_uvs.empty());
  ASSERT_EQ(split.mesh.positions.size(), 7u);  // vertices 0 and 3 once more each
  ASSERT_EQ(split.mesh.uvs.size(), 7u);
  EXPECT_EQ(std::count(split.source.begin(), split.source.end(), 0u), 2);
  EXPECT_EQ(std::count(split.source.begin(), split.source.end(), 2u), 1);
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = split.mesh.triangles[t][k];
      EXPECT_EQ(split.mesh.uvs[v], m.corner_uvs[3 * t + k]) << "triangle " << t << " corner " << k;
      EXPECT_EQ(split.source[v], m.triangles[t][k]);
      EXPECT_EQ(split.mesh.positions[v], m.positions[m.triangles[t][k]]);
    }
}

TEST_F(MeshIo, GlbSplitsVerticesWhereCornerUvsDiffer) {
  MeshScene scene;
  scene.bark = corner_uv_fan();
  const std::vector<std::byte> bytes = encode_glb(scene);
  const std::vector<std::byte> reference = gltf::encode_glb_with_tinygltf(scene);
  tinygltf::TinyGLTF loader;
  tinygltf::Model got, want;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&got, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                          static_cast<unsigned>(bytes.size())))
      << err;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&want, &err, &warn, reinterpret_cast<const unsigned char*>(reference.data()),
                                          static_cast<unsigned>(reference.size())))
      << err;
  EXPECT_TRUE(got.buffers.at(0).data == want.buffers.at(0).data) << "the streamed and the tinygltf GLB differ";
  const tinygltf::Primitive& bark = got.meshes.at(0).primitives.at(0);
  ASSERT_TRUE(bark.attributes.count("TEXCOORD_0"));
  const auto data = [&](int accessor) {
    const tinygltf::Accessor& a = got.accessors[static_cast<std::size_t>(accessor)];
    const tinygltf::BufferView& v = got.bufferViews[static_cast<std::size_t>(a.bufferView)];
    return got.buffers[0].data.data() + v.byteOffset + a.byteOffset;
  };
  EXPECT_EQ(got.accessors[static_cast<std::size_t>(bark.attributes.at("TEXCOORD_0"))].count, 7u);
  const auto* uv = reinterpret_cast<const glm::vec2*>(data(bark.attributes.at("TEXCOORD_0")));
  const auto* index = reinterpret_cast<const std::uint32_t*>(data(bark.indices));
  for (std::size_t c = 0; c < scene.bark.corner_uvs.size(); ++c) {
    const glm::vec2 want_uv = scene.bark.corner_uvs[c];
    EXPECT_EQ(uv[index[c]], glm::vec2(want_uv.x, 1.0f - want_uv.y)) << "corner " << c;  // glTF's v runs down
  }
}

TEST_F(MeshIo, CornerUvsThatAreNotThreeATriangleAreABug) {
  Mesh m = two_charts();
  m.corner_uvs.pop_back();
  for (const char* name : {"x.obj", "x.ply", "x.glb"})
    EXPECT_THROW(write_mesh(path(name), m), std::logic_error) << name;
  EXPECT_THROW(split_for_render(m), std::logic_error);
  EXPECT_FALSE(fs::exists(path("x.obj")) || fs::exists(path("x.ply")) || fs::exists(path("x.glb")));
}

// Appending keeps corner UVs when both meshes have UVs: the side with vertex UVs only gives
// its corners those, a whole turn added across the u = 0 seam as the writers do.
TEST_F(MeshIo, AppendKeepsCornerUvsTurningVertexUvsIntoCorners) {
  Mesh tube = two_charts();
  tube.corner_uvs.clear();
  tube.uvs = {{0.9f, 0.0f}, {0.1f, 0.0f}, {0.1f, 0.5f}, {0.9f, 0.5f}};
  Mesh joined = tube;
  append(joined, two_charts());
  EXPECT_EQ(joined.positions.size(), 8u);
  EXPECT_TRUE(joined.uvs.empty()) << "the hero has no vertex UVs";
  const float turned = 0.1f + 1.0f;
  std::vector<glm::vec2> want = {{0.9f, 0.0f}, {turned, 0.0f}, {turned, 0.5f},
                                 {0.9f, 0.0f}, {turned, 0.5f}, {0.9f, 0.5f}};
  const Mesh hero_side = two_charts();
  want.insert(want.end(), hero_side.corner_uvs.begin(), hero_side.corner_uvs.end());
  EXPECT_EQ(joined.corner_uvs, want);
  // Without UVs on one side there are none.
  Mesh bare = two_charts();
  bare.corner_uvs.clear();
  Mesh hero = two_charts();
  append(hero, bare);
  EXPECT_TRUE(hero.corner_uvs.empty());
  Mesh empty;
  append(empty, two_charts());
  EXPECT_EQ(empty.corner_uvs, two_charts().corner_uvs);
}

}  // namespace
}  // namespace treekit
