#include "treekit/mesh/tube_structure.h"

#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "mesh_shapes.h"
#include "test_trees.h"
#include "treekit/mesh/mesh.h"

namespace treekit {
namespace {

TubeMesh test_tubes() { return make_tubes(testing::make_test_tree()); }

// One piece made of `mesh`, for the shapes a tube never is.
TubeMesh one_piece(const Mesh& mesh) {
  TubeMesh t;
  t.mesh = mesh;
  TubePiece& p = t.pieces.emplace_back();
  p.branches = {0};
  p.vertex_count = static_cast<std::uint32_t>(mesh.positions.size());
  p.triangle_count = static_cast<std::uint32_t>(mesh.triangles.size());
  return t;
}

std::string problem(const TubeMesh& tubes) {
  const TubeStructureResult r = check_tube_structure(tubes);
  return r.passed ? "passed" : r.problem;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(TubeStructure, PassesTheTubesOfATree) {
  const TubeMesh tubes = test_tubes();
  ASSERT_GE(tubes.pieces.size(), 2u);
  EXPECT_EQ(problem(tubes), "passed");
  EXPECT_EQ(problem(one_piece(testing::make_sphere(2))), "passed");
}

// What a bug in the tube builder could leave, each refused (the mesh command writes nothing
// then) and named in the piece where it is.
TEST(TubeStructure, RefusesAnOpenPiece) {
  TubeMesh tubes = test_tubes();
  TubePiece& last = tubes.pieces.back();
  tubes.mesh.triangles.erase(tubes.mesh.triangles.begin() + last.first_triangle + last.triangle_count / 2);
  --last.triangle_count;
  const TubeStructureResult r = check_tube_structure(tubes);
  ASSERT_FALSE(r.passed);
  EXPECT_EQ(r.piece, tubes.pieces.size() - 1);
  EXPECT_TRUE(contains(r.problem, "boundary edge")) << r.problem;
}

TEST(TubeStructure, RefusesAFlippedTriangle) {
  TubeMesh tubes = test_tubes();
  glm::uvec3& t = tubes.mesh.triangles[tubes.pieces[1].first_triangle + 5];
  std::swap(t[1], t[2]);
  const TubeStructureResult r = check_tube_structure(tubes);
  ASSERT_FALSE(r.passed);
  EXPECT_EQ(r.piece, 1u);
  EXPECT_TRUE(contains(r.problem, "twice in one direction")) << r.problem;
}

TEST(TubeStructure, RefusesAPieceTurnedInsideOut) {
  TubeMesh tubes = test_tubes();
  const TubePiece& p = tubes.pieces[0];
  for (std::uint32_t t = p.first_triangle; t < p.first_triangle + p.triangle_count; ++t)
    std::swap(tubes.mesh.triangles[t][1], tubes.mesh.triangles[t][2]);
  EXPECT_TRUE(contains(problem(tubes), "oriented inward")) << problem(tubes);
}

TEST(TubeStructure, RefusesAZeroAreaTriangleAndARepeatedVertex) {
  TubeMesh tubes = test_tubes();
  const glm::uvec3 t = tubes.mesh.triangles[3];
  tubes.mesh.positions[t[2]] = tubes.mesh.positions[t[0]];  // exactly on the first corner
  EXPECT_TRUE(contains(problem(tubes), "zero area")) << problem(tubes);
  TubeMesh repeated = test_tubes();
  repeated.mesh.triangles[3][2] = repeated.mesh.triangles[3][0];
  EXPECT_TRUE(contains(problem(repeated), "repeats a vertex")) << problem(repeated);
}

TEST(TubeStructure, RefusesATriangleThatReachesIntoAnotherPiece) {
  TubeMesh tubes = test_tubes();
  tubes.mesh.triangles[tubes.pieces[1].first_triangle][0] = tubes.pieces[0].first_vertex;
  const TubeStructureResult r = check_tube_structure(tubes);
  ASSERT_FALSE(r.passed);
  EXPECT_EQ(r.piece, 1u);
  EXPECT_TRUE(contains(r.problem, "another piece")) << r.problem;
}

TEST(TubeStructure, RefusesANonFiniteCorner) {
  TubeMesh tubes = test_tubes();
  tubes.mesh.positions[tubes.mesh.triangles[7][1]].y = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(contains(problem(tubes), "non-finite")) << problem(tubes);
}

// Closed and oriented everywhere, yet not one sphere: two spheres touching at a vertex, two
// apart, and a torus.
TEST(TubeStructure, RefusesWhatIsNotOneSphere) {
  Mesh a = testing::make_sphere(1), b = testing::make_sphere(1);
  Mesh apart = a;
  for (glm::vec3& p : b.positions) p.x += 5.0f;
  append(apart, b);
  EXPECT_TRUE(contains(problem(one_piece(apart)), "not connected")) << problem(one_piece(apart));

  // The second sphere's vertex 0 replaced by the first's: one vertex with two fans.
  Mesh touching = testing::make_sphere(1);
  Mesh second = testing::make_sphere(1);
  const glm::vec3 shift = touching.positions[0] - (-second.positions[0]);
  for (glm::vec3& p : second.positions) p = -p + shift;          // point-mirrored: vertex 0 lands on vertex 0
  for (glm::uvec3& t : second.triangles) std::swap(t[1], t[2]);  // mirrored, so outward again
  const auto base = static_cast<std::uint32_t>(touching.positions.size());
  for (std::size_t v = 1; v < second.positions.size(); ++v) touching.positions.push_back(second.positions[v]);
  for (glm::uvec3 t : second.triangles) {
    for (int k = 0; k < 3; ++k) t[k] = t[k] == 0 ? 0 : t[k] - 1 + base;
    touching.triangles.push_back(t);
  }
  EXPECT_TRUE(contains(problem(one_piece(touching)), "non-manifold vertex")) << problem(one_piece(touching));

  // A torus of 8 x 6 quads.
  Mesh torus;
  const int n = 8, m = 6;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) {
      const float u = 6.2831853f * float(i) / n, v = 6.2831853f * float(j) / m;
      torus.positions.emplace_back((2.0f + std::cos(v)) * std::cos(u), (2.0f + std::cos(v)) * std::sin(u), std::sin(v));
    }
  const auto at = [&](int i, int j) { return static_cast<std::uint32_t>(((i + n) % n) * m + (j + m) % m); };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) {
      torus.triangles.emplace_back(at(i, j), at(i + 1, j), at(i + 1, j + 1));
      torus.triangles.emplace_back(at(i, j), at(i + 1, j + 1), at(i, j + 1));
    }
  EXPECT_TRUE(contains(problem(one_piece(torus)), "genus 1")) << problem(one_piece(torus));
}

}  // namespace
}  // namespace treekit
