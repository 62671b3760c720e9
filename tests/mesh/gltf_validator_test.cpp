// The GLB passes the Khronos glTF validator (npm package gltf-validator) with no errors.
// Runs when node and npm are present; the package is installed into
// tests/gltf_validator/node_modules on first use.

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "../support/test_trees.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/mesh/wind_data.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;

bool found(const std::string& program) { return !program.empty() && program.find("NOTFOUND") == std::string::npos; }

std::string run(const std::string& command, int& status) {
  std::string out;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) {
    status = -1;
    return out;
  }
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) out.append(buf, n);
  const int rc = ::pclose(pipe);
  status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  return out;
}

// The validator's report on `scene` written as GLB; empty (and the test skipped) when the
// validator cannot run here.
std::string validate(const MeshScene& scene, const std::string& name) {
  const std::string node = TREEKIT_NODE, npm = TREEKIT_NPM;
  const fs::path dir = TREEKIT_GLTF_VALIDATOR_DIR;
  if (!found(node)) return {};
  if (!fs::exists(dir / "node_modules" / "gltf-validator")) {
    if (!found(npm)) return {};
    int status = 0;
    const std::string log = run("cd '" + dir.string() + "' && '" + npm + "' install --no-audit --no-fund 2>&1", status);
    if (status != 0) return {};
  }
  const fs::path file = fs::temp_directory_path() / ("treekit_validate_" + name + std::to_string(::getpid()) + ".glb");
  write_scene(file, scene);
  int status = 0;
  const std::string report =
      run("'" + node + "' '" + (dir / "validate.js").string() + "' '" + file.string() + "' 2>&1", status);
  fs::remove(file);
  EXPECT_EQ(status, 0) << report;
  return report;
}

MeshScene scene_with_leaves(const Tree& tree) {
  TubeOptions options;
  options.tolerance = 0.01f;
  MeshScene scene;
  const TubeMesh tubes = make_tubes(tree, options);
  scene.bark = tubes.mesh;
  scene.bark_uv_poles = tubes.poles;
  scene.leaf_prototype = make_blade_leaf();
  scene.leaf_instances = leaf_instances(tree);
  scene.merged_leaves = merge_leaves(make_quad_leaf(), scene.leaf_instances);
  return scene;
}

TEST(GltfValidator, GlbWithInstancedAndMergedLeavesHasNoErrors) {
  const std::string report = validate(scene_with_leaves(testing::make_test_tree(4, 3)), "leaves");
  if (report.empty()) GTEST_SKIP() << "node, npm or gltf-validator not available";
  EXPECT_NE(report.find("\"errors\": 0"), std::string::npos) << report;
}

TEST(GltfValidator, GlbWithShaderWindDataHasNoErrorsOrWarnings) {
  const Tree tree = testing::make_test_tree(4, 3);
  MeshScene scene = scene_with_leaves(tree);
  TubeOptions options;
  options.tolerance = 0.01f;
  scene.wind.elements = wind_elements(tree);
  scene.wind.bark = make_tubes(tree, options).vertex_branch;
  scene.wind.instances = leaf_instance_elements(tree, scene.leaf_instances);
  scene.wind.leaves = merged_leaf_elements(scene.wind.instances, make_quad_leaf().positions.size());
  const std::string report = validate(scene, "wind");
  if (report.empty()) GTEST_SKIP() << "node, npm or gltf-validator not available";
  EXPECT_NE(report.find("\"errors\": 0"), std::string::npos) << report;
  EXPECT_NE(report.find("\"warnings\": 0"), std::string::npos) << report;
  const std::vector<std::byte> glb = encode_glb(scene);
  const std::string bytes(reinterpret_cast<const char*>(glb.data()), glb.size());
  EXPECT_NE(bytes.find("\"_PIVOT\""), std::string::npos) << "the wind attributes were not written";
}

// Bark charts meeting along seams (Mesh::corner_uvs): the GLB splits the vertices there
// and stays valid. Each triangle's corners get its own shift, so every vertex is a seam.
TEST(GltfValidator, GlbWithCornerUvsHasNoErrorsOrWarnings) {
  MeshScene scene = scene_with_leaves(testing::make_test_tree(3, 2));
  Mesh& bark = scene.bark;
  bark.corner_uvs.resize(3 * bark.triangles.size());
  for (std::size_t t = 0; t < bark.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      bark.corner_uvs[3 * t + k] = bark.uvs[bark.triangles[t][k]] + glm::vec2(0.5f * float(t % 3), 0.0f);
  bark.uvs.clear();
  const std::string report = validate(scene, "corners");
  if (report.empty()) GTEST_SKIP() << "node, npm or gltf-validator not available";
  EXPECT_NE(report.find("\"errors\": 0"), std::string::npos) << report;
  EXPECT_NE(report.find("\"warnings\": 0"), std::string::npos) << report;
}

}  // namespace
}  // namespace treekit
