// The compact OBJ writer: what another importer (tinyobjloader) builds from the file is the
// mesh that was written, however the file shares, pools, merges and rounds.

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <glm/geometric.hpp>

#include <gtest/gtest.h>

#include "../support/test_trees.h"
#include "obj_reference.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/file_util.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;

class ObjCompact : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_obj_compact_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path path(const std::string& name) const { return dir_ / name; }
  fs::path dir_;
};

MeshScene tree_scene() {
  const Tree tree = testing::make_test_tree(3, 2);
  TubeOptions options;
  options.tolerance = 0.01f;
  TubeMesh tubes = make_tubes(tree, options);
  MeshScene scene;
  scene.bark = std::move(tubes.mesh);
  scene.bark_uv_poles = std::move(tubes.poles);
  scene.merged_leaves = merge_leaves(make_blade_leaf(), leaf_instances(tree));
  return scene;
}

std::vector<glm::uvec3> lowest_first(std::vector<glm::uvec3> triangles) {
  for (glm::uvec3& t : triangles)
    while (t[0] > t[1] || t[0] > t[2]) t = glm::uvec3(t[1], t[2], t[0]);
  return triangles;
}

std::vector<glm::uvec3> fanned_positions(const testing::ReferenceObj& obj) {
  std::vector<glm::uvec3> out;
  for (const auto& c : obj.fan_triangles()) out.emplace_back(c[0].v, c[1].v, c[2].v);
  return out;
}

// Bark then leaves, as the file holds them.
Mesh scene_mesh(const MeshScene& scene) {
  Mesh all = scene.bark;
  append(all, scene.merged_leaves);
  return all;
}

std::string file_text(const fs::path& p) { return read_file_text(p); }

std::size_t count_lines(const std::string& text, const std::string& key) {
  std::size_t n = 0;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) n += line.rfind(key + " ", 0) == 0;
  return n;
}

glm::vec3 unit_face_normal(glm::vec3 a, glm::vec3 b, glm::vec3 c) { return glm::normalize(glm::cross(b - a, c - a)); }

TEST_F(ObjCompact, AnotherImporterBuildsTheSameTrianglesUvsAndNormals) {
  const MeshScene scene = tree_scene();
  write_scene(path("t.obj"), scene, {.obj_up = ObjUp::Z});
  const testing::ReferenceObj obj = testing::read_reference_obj(path("t.obj"));
  const Mesh all = scene_mesh(scene);
  ASSERT_EQ(obj.positions, all.positions);
  // Quads and triangles fan back into the written triangles, in order.
  EXPECT_EQ(lowest_first(fanned_positions(obj)), lowest_first(all.triangles));
  // Each blade leaf's rows are quads (9 of its 20 triangles pair up).
  const std::size_t quads = all.triangles.size() - obj.faces.size();
  EXPECT_GE(quads, 9 * scene.merged_leaves.triangles.size() / 20);
  const auto fans = obj.fan_triangles();
  const std::size_t bark_triangles = scene.bark.triangles.size();
  std::size_t leaf_corners_without_normal = 0;
  for (std::size_t t = 0; t < fans.size(); ++t) {
    const auto& c = fans[t];
    const glm::vec3 face = unit_face_normal(obj.positions[c[0].v], obj.positions[c[1].v], obj.positions[c[2].v]);
    for (int k = 0; k < 3; ++k) {
      const int v = c[k].v;
      ASSERT_GE(c[k].vt, 0);
      const glm::vec2 uv = obj.uvs[c[k].vt];
      // A corner's UV is its vertex's, or one turn on across the tube seam (poles aside).
      EXPECT_EQ(uv.y, all.uvs[v].y) << "triangle " << t;
      if (t >= bark_triangles) {
        EXPECT_EQ(uv, all.uvs[v]) << "leaf triangle " << t;
      }
      if (t < bark_triangles) {
        ASSERT_GE(c[k].vn, 0) << "bark corners carry their normals";
        EXPECT_GT(glm::dot(obj.normals[c[k].vn], face), 0.34f) << "triangle " << t;
      } else {
        // A flat leaf leaves its normal to the reader: the face's is the leaf's own.
        leaf_corners_without_normal += c[k].vn < 0;
        EXPECT_GT(glm::dot(face, all.normals[v]), 0.9999f) << "leaf triangle " << t;
      }
    }
  }
  EXPECT_EQ(leaf_corners_without_normal, 3 * scene.merged_leaves.triangles.size());
}

TEST_F(ObjCompact, AbsoluteIndicesDescribeTheSameMesh) {
  const MeshScene scene = tree_scene();
  write_scene(path("relative.obj"), scene);
  write_scene(path("absolute.obj"), scene, {.obj_relative_indices = false});
  const testing::ReferenceObj relative = testing::read_reference_obj(path("relative.obj"));
  const testing::ReferenceObj absolute = testing::read_reference_obj(path("absolute.obj"));
  EXPECT_EQ(relative.positions, absolute.positions);
  EXPECT_EQ(relative.uvs, absolute.uvs);
  EXPECT_EQ(relative.normals, absolute.normals);
  ASSERT_EQ(relative.faces.size(), absolute.faces.size());
  for (std::size_t f = 0; f < relative.faces.size(); ++f) {
    ASSERT_EQ(relative.faces[f].corners.size(), absolute.faces[f].corners.size());
    for (std::size_t k = 0; k < relative.faces[f].corners.size(); ++k) {
      EXPECT_EQ(relative.faces[f].corners[k].v, absolute.faces[f].corners[k].v);
      EXPECT_EQ(relative.faces[f].corners[k].vt, absolute.faces[f].corners[k].vt);
      EXPECT_EQ(relative.faces[f].corners[k].vn, absolute.faces[f].corners[k].vn);
    }
  }
  EXPECT_NE(file_text(path("relative.obj")).find(" -1/"), std::string::npos);
  std::istringstream in(file_text(path("absolute.obj")));
  for (std::string line; std::getline(in, line);)
    if (line.rfind("f ", 0) == 0) {
      EXPECT_EQ(line.find('-'), std::string::npos) << line;
    }
}

TEST_F(ObjCompact, RoundedNumbersStayWithinThePrecisionAndTheTubesStayChecked) {
  const MeshScene scene = tree_scene();
  constexpr float kPrecision = 1e-3f;
  write_scene(path("exact.obj"), scene);
  write_scene(path("rounded.obj"), scene, {.obj_precision = kPrecision});
  const MeshParts parts = read_mesh_parts(path("rounded.obj"));
  ASSERT_EQ(parts.bark.positions.size(), scene.bark.positions.size());
  float worst = 0.0f;
  for (std::size_t v = 0; v < scene.bark.positions.size(); ++v)
    worst = std::max(worst, glm::distance(parts.bark.positions[v], scene.bark.positions[v]));
  EXPECT_LE(worst, kPrecision);
  EXPECT_GT(worst, 0.1f * kPrecision) << "the numbers were rounded";
  EXPECT_TRUE(check_mesh(parts.bark).passed());
  EXPECT_LT(fs::file_size(path("rounded.obj")), fs::file_size(path("exact.obj")) * 4 / 5);
}

// A tube far thinner than the precision: rounding to the precision would crush it, so its
// piece is written with the decimals its thinnest triangle needs.
TEST_F(ObjCompact, AThinTubeKeepsTheDecimalsItsShapeNeeds) {
  Tree tree = testing::make_test_tree(3, 2);
  for (Branch& b : tree.branches)
    if (b.level > 0)
      for (ControlVertex& cv : b.cvs) cv.radius = 2e-4f;
  const TubeMesh tubes = make_tubes(tree);
  constexpr float kPrecision = 5e-3f;  // 3 decimals: rounding moves a point up to 0.87 mm
  write_mesh(path("t.obj"), tubes.mesh, {.obj_precision = kPrecision});
  const Mesh back = read_mesh(path("t.obj"));
  const MeshCheckReport report = check_mesh(back);
  EXPECT_TRUE(report.passed()) << to_json(report);
  float thin_worst = 0.0f, thick_worst = 0.0f;
  for (std::size_t v = 0; v < back.positions.size(); ++v) {
    const float d = glm::distance(back.positions[v], tubes.mesh.positions[v]);
    const bool thin = tree.branches[tubes.vertex_branch[v]].level > 0;
    (thin ? thin_worst : thick_worst) = std::max(thin ? thin_worst : thick_worst, d);
  }
  EXPECT_LT(thin_worst, 2e-5f) << "the thin tubes kept their shape";
  EXPECT_GT(thick_worst, 1e-4f) << "the trunk was rounded to the precision";
}

Mesh two_triangles(glm::vec3 d) {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, d};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

std::vector<std::size_t> corner_counts(const testing::ReferenceObj& obj) {
  std::vector<std::size_t> n;
  for (const auto& f : obj.faces) n.push_back(f.corners.size());
  return n;
}

TEST_F(ObjCompact, OnlyFlatConvexPairsWithMatchingCornersBecomeQuads) {
  struct Case {
    const char* name;
    glm::vec3 fourth;
    std::size_t faces;
  };
  for (const Case& c :
       {Case{"flat square", {0, 1, 0}, 1}, Case{"twisted", {0, 1, 0.2f}, 2},
        Case{"concave at the shared corner", {-1, -0.5f, 0}, 2}, Case{"flat kite", {-0.5f, 1.5f, 0}, 1}}) {
    const Mesh m = two_triangles(c.fourth);
    write_mesh(path("q.obj"), m, {.obj_up = ObjUp::Z});
    const testing::ReferenceObj obj = testing::read_reference_obj(path("q.obj"));
    EXPECT_EQ(obj.faces.size(), c.faces) << c.name;
    EXPECT_EQ(lowest_first(fanned_positions(obj)), lowest_first(m.triangles)) << c.name;
  }
  // A flat square whose second triangle is flat-shaded against tilted vertex normals: the
  // shared corners' normals differ, so the pair stays two faces.
  MeshScene scene;
  scene.bark = two_triangles({0, 1, 0});
  scene.bark.normals.assign(4, glm::normalize(glm::vec3(0.3f, 0.0f, 1.0f)));
  scene.bark_faceted = {0, 1};
  write_scene(path("f.obj"), scene, {.obj_up = ObjUp::Z});
  const testing::ReferenceObj obj = testing::read_reference_obj(path("f.obj"));
  EXPECT_EQ(corner_counts(obj), (std::vector<std::size_t>{3, 3}));
  EXPECT_NE(obj.faces[0].corners[0].vn, obj.faces[1].corners[0].vn);
}

TEST_F(ObjCompact, LeavesShareThePrototypesUvsAndOnlyCurvedLeavesWriteNormals) {
  const Tree tree = testing::make_test_tree();
  const std::vector<LeafInstance> instances = leaf_instances(tree);
  ASSERT_GT(instances.size(), 10u);
  const Mesh blade = make_blade_leaf();
  MeshScene flat;
  flat.merged_leaves = merge_leaves(blade, instances);
  write_scene(path("flat.obj"), flat);
  const std::string text = file_text(path("flat.obj"));
  EXPECT_EQ(count_lines(text, "vt"), blade.uvs.size());
  EXPECT_EQ(count_lines(text, "vn"), 0u);
  // In a file with normals (the bark's), treekit's reader gives the leaves' vertices their
  // faces' normals again.
  flat.bark = make_tubes(tree).mesh;
  write_scene(path("flat.obj"), flat);
  const MeshParts parts = read_mesh_parts(path("flat.obj"));
  ASSERT_EQ(parts.leaves.normals.size(), flat.merged_leaves.normals.size());
  for (std::size_t v = 0; v < parts.leaves.normals.size(); ++v)
    ASSERT_GT(glm::dot(parts.leaves.normals[v], flat.merged_leaves.normals[v]), 0.9999f) << "vertex " << v;
  // A leaf folded along its midrib has normals of its own: each distinct one is written once a leaf.
  Mesh folded = blade;
  for (std::size_t v = 0; v < folded.positions.size(); ++v) {
    folded.positions[v].y = 0.3f * std::abs(folded.positions[v].x);
    const float x = folded.positions[v].x;
    folded.normals[v] = glm::normalize(glm::vec3(x > 0 ? -0.3f : x < 0 ? 0.3f : 0.0f, 1, 0));
  }
  MeshScene curved;
  curved.merged_leaves = merge_leaves(folded, instances);
  write_scene(path("curved.obj"), curved);
  const std::string curved_text = file_text(path("curved.obj"));
  EXPECT_EQ(count_lines(curved_text, "vn"), 3 * instances.size());
  EXPECT_EQ(count_lines(curved_text, "vt"), blade.uvs.size());
}

// Regression: every merged leaf wrote its own texture coordinates and normals, one triangle
// a line, each number in full: 2.7 kB a blade leaf on the black tupelo (142 MB).
TEST_F(ObjCompact, AMergedBladeLeafTakesUnderAKilobyte) {
  const Tree tree = testing::make_test_tree(3, 2);
  const std::vector<LeafInstance> instances = leaf_instances(tree);
  MeshScene leaves;
  leaves.merged_leaves = merge_leaves(make_blade_leaf(), instances);
  write_scene(path("l.obj"), leaves, {.obj_precision = 2e-4f});  // the mesh command's at its default tolerance
  EXPECT_LT(double(fs::file_size(path("l.obj"))) / double(instances.size()), 1000.0);
}

}  // namespace
}  // namespace treekit
