#include "treekit/fillet/surface_refine.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "mesh_shapes.h"

#include "treekit/meshops/mesh_check.h"
#include "treekit/meshops/mesh_repair.h"

namespace treekit {
namespace {

using testing::make_sphere;

TEST(SurfaceRefine, ProjectsOntoTheSurfaceAndSplitsUntilChordsAreClose) {
  TriMesh mesh = to_trimesh(make_sphere(1));  // 32 coarse faces
  const float radius = 1.0f;
  RefineOptions options;
  options.chord_tolerance = 0.002f;
  options.gradient_step = 1e-3f;
  options.max_move = 0.5f;
  // A sphere of radius 1.02: every vertex must move out onto it.
  const auto distance = [&](glm::vec3 p) { return glm::length(p) - 1.02f * radius; };
  const RefineReport report = refine_to_surface(mesh, distance, options);
  EXPECT_GT(report.split_edges, 0u);
  EXPECT_NEAR(report.max_move, 0.02, 1e-3);
  for (auto v : mesh.vertices()) {
    const auto& p = mesh.point(v);
    EXPECT_NEAR(std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]), 1.02f, 1e-4f);
  }
  for (auto e : mesh.edges()) {
    const auto h = mesh.halfedge_handle(e, 0);
    const auto a = mesh.point(mesh.from_vertex_handle(h)), b = mesh.point(mesh.to_vertex_handle(h));
    const glm::vec3 mid(0.5f * (a[0] + b[0]), 0.5f * (a[1] + b[1]), 0.5f * (a[2] + b[2]));
    EXPECT_LE(std::abs(distance(mid)), options.chord_tolerance * 1.01f);
  }
  EXPECT_TRUE(check_mesh(to_mesh(mesh)).passed());
}

TEST(SurfaceRefine, UntanglingRelaxesOnlyWhereTheSurfaceCrossesItself) {
  const Mesh round = make_sphere(3);
  TriMesh mesh = to_trimesh(round);
  const UntangleReport untouched = smooth_where_intersecting(mesh);
  EXPECT_EQ(untouched.smoothed, 0u);
  EXPECT_TRUE(untouched.clean);
  EXPECT_TRUE(untouched.tangled.empty());

  // Push one vertex through the sphere and out of the far side: a spike crossing the surface.
  const TriMesh::VertexHandle poked(0);
  const auto p = mesh.point(poked);
  mesh.set_point(poked, -1.3f * p);
  ASSERT_FALSE(self_intersecting_pairs(to_mesh(mesh)).empty());
  const UntangleReport untangled = smooth_where_intersecting(mesh);
  const std::size_t moved = untangled.smoothed;
  EXPECT_TRUE(untangled.clean);
  EXPECT_TRUE(untangled.tangled.empty());
  EXPECT_TRUE(self_intersecting_pairs(to_mesh(mesh)).empty());
  EXPECT_GT(moved, 0u);
  EXPECT_LT(moved, mesh.n_vertices() / 2);  // local: most of the sphere is untouched
  std::size_t unchanged = 0;
  for (auto v : mesh.vertices()) {
    const auto q = mesh.point(v);
    const auto o = to_trimesh(round).point(v);
    if (q == o) ++unchanged;
  }
  EXPECT_EQ(unchanged, mesh.n_vertices() - moved);
}

// After the first search only the triangles round what moved are searched again: what it
// says of the result must be what a search of the whole surface says, here where the
// relaxing cannot undo the crossing (two spheres through each other).
TEST(SurfaceRefine, UntanglingTellsCleanAsASearchOfTheWholeSurfaceDoes) {
  Mesh two = make_sphere(3);
  const Mesh other = make_sphere(3);
  const auto offset = std::uint32_t(two.positions.size());
  for (const glm::vec3& p : other.positions) two.positions.push_back(p + glm::vec3(1.2f, 0.0f, 0.0f));
  for (const glm::uvec3& t : other.triangles) two.triangles.push_back(t + glm::uvec3(offset));
  TriMesh mesh = to_trimesh(two);
  ASSERT_FALSE(self_intersecting_pairs(to_mesh(mesh)).empty());
  UntangleOptions options;
  options.max_rounds = 2;
  const UntangleReport untangled = smooth_where_intersecting(mesh, options);
  EXPECT_GT(untangled.smoothed, 0u);
  const auto left = self_intersecting_pairs(to_mesh(mesh));
  EXPECT_EQ(untangled.clean, left.empty());
  EXPECT_FALSE(untangled.clean);
  // Where the crossings are left: the centroids of the triangles a whole search finds, all
  // near the plane where the two spheres meet (x = 0.6), not anywhere else.
  const Mesh flat = to_mesh(mesh);
  std::vector<std::array<float, 3>> expected, reported;
  for (const auto& pair : left)
    for (std::uint32_t t : pair) {
      const glm::uvec3& tri = flat.triangles[t];
      const glm::vec3 c = (flat.positions[tri.x] + flat.positions[tri.y] + flat.positions[tri.z]) / 3.0f;
      expected.push_back({c.x, c.y, c.z});
    }
  for (const glm::vec3& c : untangled.tangled) {
    reported.push_back({c.x, c.y, c.z});
    EXPECT_NEAR(c.x, 0.6f, 0.2f);
  }
  std::sort(expected.begin(), expected.end());
  std::sort(reported.begin(), reported.end());
  EXPECT_EQ(reported, expected);
}

}  // namespace
}  // namespace treekit
