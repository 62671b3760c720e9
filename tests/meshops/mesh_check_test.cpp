#include "treekit/meshops/mesh_check.h"

#include <algorithm>

#include <atomic>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "mesh_shapes.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using testing::make_grid_cube;

const ComponentReport& only_component(const MeshCheckReport& r) {
  EXPECT_EQ(r.components.size(), 1u);
  return r.components.front();
}

TEST(MeshCheck, ClosedCubePasses) {
  const MeshCheckReport r = check_mesh(make_grid_cube(2));
  const ComponentReport& c = only_component(r);
  EXPECT_TRUE(r.passed());
  EXPECT_TRUE(c.closed && c.edge_manifold && c.vertex_manifold && c.consistently_oriented && c.outward_oriented);
  EXPECT_EQ(c.euler_characteristic, 2);
  EXPECT_EQ(c.genus, 0);
  EXPECT_NEAR(c.volume, 1.0, 1e-6);
  EXPECT_EQ(c.self_intersections, 0u);
  EXPECT_EQ(c.degenerate_triangles, 0u);
  EXPECT_NEAR(r.min_angle_min, 45.0, 1e-3);
  EXPECT_NEAR(r.dihedral_max, 90.0, 1e-3);
}

TEST(MeshCheck, HoleIsReportedAsNotClosed) {
  Mesh m = make_grid_cube(2);
  m.triangles.pop_back();
  const MeshCheckReport r = check_mesh(m);
  const ComponentReport& c = only_component(r);
  EXPECT_FALSE(r.passed());
  EXPECT_FALSE(c.closed);
  EXPECT_EQ(c.boundary_edges, 3u);
  EXPECT_TRUE(c.edge_manifold && c.vertex_manifold && c.consistently_oriented);
  EXPECT_EQ(c.self_intersections, 0u);
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_NE(c.problems[0].find("boundary"), std::string::npos);
}

TEST(MeshCheck, FlippedFaceIsReportedAsInconsistentOrientation) {
  Mesh m = make_grid_cube(2);
  std::swap(m.triangles[5][1], m.triangles[5][2]);
  const MeshCheckReport r = check_mesh(m);
  const ComponentReport& c = only_component(r);
  EXPECT_FALSE(r.passed());
  EXPECT_TRUE(c.closed && c.edge_manifold && c.vertex_manifold);
  EXPECT_FALSE(c.consistently_oriented);
  EXPECT_EQ(c.inconsistent_edges, 3u);
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_NE(c.problems[0].find("orientation"), std::string::npos);
}

TEST(MeshCheck, InsideOutMeshIsReportedAsInward) {
  Mesh m = make_grid_cube(2);
  for (glm::uvec3& t : m.triangles) std::swap(t[1], t[2]);
  const MeshCheckReport r = check_mesh(m);
  const ComponentReport& c = only_component(r);
  EXPECT_TRUE(c.consistently_oriented);
  EXPECT_FALSE(c.outward_oriented);
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_NE(c.problems[0].find("inward"), std::string::npos);
}

TEST(MeshCheck, TwoCubesSharingACornerHaveANonManifoldVertex) {
  Mesh a = make_grid_cube(1);
  const Mesh b = make_grid_cube(1, glm::vec3(1.0f));
  // Append b, welding its corner at (1,1,1) onto a's.
  std::uint32_t a_corner = 0, b_corner = 0;
  for (std::uint32_t v = 0; v < a.positions.size(); ++v)
    if (a.positions[v] == glm::vec3(1.0f)) a_corner = v;
  for (std::uint32_t v = 0; v < b.positions.size(); ++v)
    if (b.positions[v] == glm::vec3(1.0f)) b_corner = v;
  const auto offset = static_cast<std::uint32_t>(a.positions.size());
  a.positions.insert(a.positions.end(), b.positions.begin(), b.positions.end());
  for (glm::uvec3 t : b.triangles) {
    for (int k = 0; k < 3; ++k) t[k] = t[k] == b_corner ? a_corner : t[k] + offset;
    a.triangles.push_back(t);
  }
  const MeshCheckReport r = check_mesh(a);
  const ComponentReport& c = only_component(r);
  EXPECT_FALSE(r.passed());
  EXPECT_EQ(r.isolated_vertices, 1u);  // b's own copy of the corner
  EXPECT_TRUE(c.closed && c.edge_manifold && c.consistently_oriented);
  EXPECT_FALSE(c.vertex_manifold);
  EXPECT_EQ(c.non_manifold_vertices, 1u);
  EXPECT_EQ(c.self_intersections, 0u);
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_NE(c.problems[0].find("non-manifold vertex"), std::string::npos);
}

TEST(MeshCheck, FacesPushedThroughTheOppositeSideIntersect) {
  Mesh m = make_grid_cube(2);
  // The centre of the top face, pushed down through the bottom face.
  for (glm::vec3& p : m.positions)
    if (p == glm::vec3(0.5f, 0.5f, 1.0f)) p = glm::vec3(0.5f, 0.5f, -0.5f);
  const MeshCheckReport r = check_mesh(m);
  const ComponentReport& c = only_component(r);
  EXPECT_FALSE(r.passed());
  EXPECT_TRUE(c.closed && c.edge_manifold && c.vertex_manifold && c.consistently_oriented);
  EXPECT_GT(c.self_intersections, 0u);
  EXPECT_EQ(c.degenerate_triangles, 0u);
  EXPECT_NE(c.problems.back().find("intersecting"), std::string::npos);

  const MeshCheckReport skipped = check_mesh(m, {.check_self_intersections = false});
  EXPECT_FALSE(skipped.self_intersections_checked);
  EXPECT_EQ(skipped.components[0].self_intersections, 0u);

  // The pairs themselves: as many as counted, ordered, each touching the moved vertex's
  // faces or the bottom face it went through, and none in the untouched cube.
  const auto pairs = self_intersecting_pairs(m);
  EXPECT_EQ(pairs.size(), c.self_intersections);
  EXPECT_TRUE(std::is_sorted(pairs.begin(), pairs.end()));
  for (const auto& pair : pairs) {
    EXPECT_LT(pair[0], pair[1]);
    bool spike = false;
    for (std::uint32_t t : pair)
      for (int k = 0; k < 3; ++k) spike |= m.positions[m.triangles[t][k]] == glm::vec3(0.5f, 0.5f, -0.5f);
    EXPECT_TRUE(spike);
  }
  EXPECT_EQ(self_intersecting_pairs(m, 1).size(), 1u);
  EXPECT_TRUE(self_intersecting_pairs(make_grid_cube(2)).empty());
}

// The search is split into slabs along the longest axis for large meshes: every crossing
// pair must be found exactly once, also the ones straddling a slab boundary.
TEST(MeshCheck, IntersectingPairsAreFoundOnceAcrossSlabs) {
  Mesh m;
  const std::uint32_t crossings = 40000;  // 80,000 triangles: several slabs
  for (std::uint32_t i = 0; i < crossings; ++i) {
    const float x = 1.0f * float(i);
    const auto base = static_cast<std::uint32_t>(m.positions.size());
    // A horizontal triangle and a vertical one piercing it.
    m.positions.insert(m.positions.end(), {{x, -1, 0},
                                           {x + 0.9f, -1, 0},
                                           {x + 0.45f, 1, 0},
                                           {x + 0.45f, 0, -1},
                                           {x + 0.45f, 0, 1},
                                           {x + 0.5f, 0.5f, 0.5f}});
    m.triangles.push_back({base, base + 1, base + 2});
    m.triangles.push_back({base + 3, base + 4, base + 5});
  }
  // Two long triangles above them, crossing each other, both in every slab.
  const auto base = static_cast<std::uint32_t>(m.positions.size());
  m.positions.insert(m.positions.end(),
                     {{-1, -1, 5}, {40001, -1, 5}, {20000, 1, 5}, {-1, 0, 4}, {40001, 0, 4}, {20000, 0, 6}});
  m.triangles.push_back({base, base + 1, base + 2});
  m.triangles.push_back({base + 3, base + 4, base + 5});
  const auto pairs = self_intersecting_pairs(m);
  ASSERT_EQ(pairs.size(), crossings + 1);
  for (std::uint32_t i = 0; i <= crossings; ++i) {
    EXPECT_EQ(pairs[i][0], 2 * i);
    EXPECT_EQ(pairs[i][1], 2 * i + 1);
  }
  EXPECT_EQ(self_intersecting_pairs(m, 10).size(), 10u);
}

TEST(MeshCheck, DegenerateTrianglesAreCounted) {
  Mesh m = make_grid_cube(1);
  m.positions.push_back({2, 0, 0});
  m.positions.push_back({3, 0, 0});
  m.positions.push_back({4, 0, 0});
  m.triangles.emplace_back(8, 9, 10);
  const MeshCheckReport r = check_mesh(m);
  ASSERT_EQ(r.components.size(), 2u);
  EXPECT_TRUE(r.components[0].passed());
  EXPECT_EQ(r.components[1].degenerate_triangles, 1u);
  EXPECT_EQ(r.failed_components(), 1u);
}

TEST(MeshCheck, SeparateComponentsAreCheckedOnTheirOwn) {
  // Two overlapping closed cubes: each passes, the overlap between them is not an error.
  Mesh m = make_grid_cube(2);
  append(m, make_grid_cube(2, glm::vec3(0.5f)));
  const MeshCheckReport r = check_mesh(m);
  EXPECT_EQ(r.components.size(), 2u);
  EXPECT_TRUE(r.passed());
  EXPECT_NEAR(r.volume, 2.0, 1e-6);
}

TEST(MeshCheck, JsonCarriesEveryDocumentedKey) {
  Mesh m = make_grid_cube(2);
  m.triangles.pop_back();
  const nlohmann::json j = nlohmann::json::parse(to_json(check_mesh(m)));
  for (const char* key :
       {"passed", "vertices", "triangles", "isolated_vertices", "component_count", "failed_components", "volume",
        "self_intersections_checked", "min_angle", "dihedral", "components"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_FALSE(j["passed"].get<bool>());
  EXPECT_EQ(j["min_angle"]["histogram"].size(), 12u);
  EXPECT_TRUE(j["dihedral"].contains("p99"));
  const nlohmann::json& c = j["components"][0];
  for (const char* key : {"index",
                          "vertices",
                          "edges",
                          "triangles",
                          "boundary_edges",
                          "non_manifold_edges",
                          "non_manifold_vertices",
                          "inconsistent_edges",
                          "self_intersections",
                          "degenerate_triangles",
                          "closed",
                          "edge_manifold",
                          "vertex_manifold",
                          "consistently_oriented",
                          "outward_oriented",
                          "euler_characteristic",
                          "genus",
                          "volume",
                          "passed",
                          "problems"})
    EXPECT_TRUE(c.contains(key)) << key;
  EXPECT_EQ(c["boundary_edges"].get<int>(), 3);
  EXPECT_EQ(c["genus"].get<int>(), -1);
}

TEST(MeshCheck, OutOfRangeIndexIsBadInput) {
  Mesh m = make_grid_cube(1);
  m.triangles.emplace_back(0, 1, 99);
  EXPECT_THROW(check_mesh(m), InvalidParameter);
}

// Regression: a mesh with no triangles passed (there was nothing to fail).
TEST(MeshCheck, AMeshWithNoTrianglesFails) {
  Mesh points;
  points.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const MeshCheckReport report = check_mesh(points);
  EXPECT_FALSE(report.passed());
  EXPECT_NE(to_text(report).find("no triangles"), std::string::npos);
}

// Regression: the self-intersection search could not be interrupted, so a fillet signalled
// while its fit was being proven ran on for minutes.
TEST(MeshCheck, TheSelfIntersectionSearchStopsWhenCancelled) {
  const Mesh sphere = testing::make_sphere(5);
  std::atomic<bool> stop{true};
  Progress progress;
  progress.cancel = &stop;
  EXPECT_THROW((void)self_intersecting_pairs(sphere, SIZE_MAX, &progress), Cancelled);
  EXPECT_THROW((void)check_mesh(sphere, {.progress = &progress}), Cancelled);
  stop = false;
  EXPECT_TRUE(self_intersecting_pairs(sphere, SIZE_MAX, &progress).empty());
}

// Regression: with the self-intersection search off (how the fit checks a refined surface)
// nothing could interrupt the check, 2.5 s on a fine hero surface.
TEST(MeshCheck, TheCombinatorialChecksStopWhenCancelled) {
  const Mesh sphere = testing::make_sphere(5);
  std::atomic<bool> stop{false};
  Progress progress;
  progress.cancel = &stop;
  // Asked to stop once the check has begun, as Ctrl-C during it would.
  progress.report = [&](std::string_view, double) { stop = true; };
  EXPECT_THROW((void)check_mesh(sphere, {.check_self_intersections = false, .progress = &progress}), Cancelled);
}

}  // namespace
}  // namespace treekit
