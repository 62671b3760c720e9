#include "treekit/meshops/decimate.h"

#include <cmath>
#include <map>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

namespace treekit {
namespace {

// A UV-free ellipsoid from a subdivided octahedron: curved everywhere, so any collapse has
// a real error.
Mesh ellipsoid(int levels) {
  Mesh m;
  m.positions = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    std::vector<glm::uvec3> next;
    auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      const auto key = std::minmax(a, b);
      if (auto it = mid.find(key); it != mid.end()) return it->second;
      m.positions.push_back(glm::normalize(m.positions[a] + m.positions[b]));
      return mid[key] = static_cast<std::uint32_t>(m.positions.size() - 1);
    };
    for (const glm::uvec3& t : m.triangles) {
      const std::uint32_t ab = midpoint(t.x, t.y), bc = midpoint(t.y, t.z), ca = midpoint(t.z, t.x);
      next.insert(next.end(), {{t.x, ab, ca}, {ab, t.y, bc}, {ca, bc, t.z}, {ab, bc, ca}});
    }
    m.triangles = std::move(next);
  }
  for (glm::vec3& p : m.positions) p *= glm::vec3(2.0f, 1.0f, 0.5f);
  return m;
}

long euler_characteristic(const TriMesh& m) { return long(m.n_vertices()) - long(m.n_edges()) + long(m.n_faces()); }

TEST(Decimate, ReachesTheFaceTargetAndMeasuresItsError) {
  const Mesh original = ellipsoid(5);  // 8192 triangles
  TriMesh mesh = repair_mesh(original).mesh;
  DecimateOptions options;
  options.target_faces = original.triangles.size() / 10;
  const DecimateReport r = decimate(mesh, options);
  EXPECT_EQ(r.faces_before, original.triangles.size());
  EXPECT_LE(r.faces_after, options.target_faces + 2);
  EXPECT_GT(r.faces_after, options.target_faces / 2);
  EXPECT_EQ(euler_characteristic(mesh), 2);
  const SurfaceDistance d = surface_distance(original, to_mesh(mesh));
  EXPECT_NEAR(r.max_error, d.max, 1e-9);
  EXPECT_GT(r.max_error, 0.0);
}

TEST(Decimate, KeepsTheMeasuredErrorWithinTheBound) {
  const Mesh original = ellipsoid(5);
  for (double bound : {0.002, 0.01}) {
    TriMesh mesh = repair_mesh(original).mesh;
    DecimateOptions options;
    options.max_error = bound;
    const DecimateReport r = decimate(mesh, options);
    EXPECT_LE(r.max_error, bound) << bound;
    EXPECT_LT(r.faces_after, r.faces_before) << bound;
    EXPECT_LE(surface_distance(original, to_mesh(mesh)).max, bound);
  }
}

TEST(Decimate, NothingAskedNothingDone) {
  const Mesh original = ellipsoid(3);
  TriMesh mesh = repair_mesh(original).mesh;
  const DecimateReport r = decimate(mesh);
  EXPECT_EQ(r.faces_after, original.triangles.size());
  EXPECT_EQ(mesh.n_faces(), original.triangles.size());
}

TEST(Decimate, DistancesToSurface) {
  const Mesh ball = ellipsoid(4);
  const std::vector<double> d = distances_to_surface(ball, {{0, 0, 0}, {4, 0, 0}});
  EXPECT_NEAR(d[0], 0.5, 0.01);
  EXPECT_NEAR(d[1], 2.0, 1e-6);
}

}  // namespace
}  // namespace treekit
