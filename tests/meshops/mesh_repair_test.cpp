#include "treekit/meshops/mesh_repair.h"

#include <algorithm>
#include <atomic>
#include <string_view>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "mesh_shapes.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using testing::make_sphere;

// Every triangle with its own three vertices, wound inward: what a raw extractor emits.
Mesh unwelded_inward(const Mesh& in) {
  Mesh out;
  for (const glm::uvec3& t : in.triangles) {
    const auto base = static_cast<std::uint32_t>(out.positions.size());
    out.positions.insert(out.positions.end(), {in.positions[t.x], in.positions[t.y], in.positions[t.z]});
    out.triangles.emplace_back(base, base + 2, base + 1);
  }
  return out;
}

long euler_characteristic(const TriMesh& m) { return long(m.n_vertices()) - long(m.n_edges()) + long(m.n_faces()); }

TEST(MeshRepair, WeldsOrientsAndBuildsAClosedManifold) {
  const Mesh ball = make_sphere(3);
  const RepairResult r = repair_mesh(unwelded_inward(ball));
  EXPECT_EQ(r.mesh.n_vertices(), ball.positions.size());
  EXPECT_EQ(r.mesh.n_faces(), ball.triangles.size());
  EXPECT_EQ(r.report.flipped_components, 1u);
  EXPECT_EQ(r.report.boundary_edges, 0u);
  EXPECT_EQ(r.report.components, 1u);
  EXPECT_EQ(r.report.non_manifold_triangles, 0u);
  EXPECT_EQ(euler_characteristic(r.mesh), 2);
  EXPECT_GT(r.report.signed_volume, 0.0);
  EXPECT_NEAR(r.report.signed_volume, signed_volume(ball), 1e-9);
}

TEST(MeshRepair, RemovesZeroAreaTrianglesWithoutOpeningTheSurface) {
  const Mesh ball = make_sphere(2);
  Mesh m = ball;
  // Split triangle (x, y, z) at the midpoint of its edge (x, y) and close the crack with a
  // flat triangle (x, y, mid): closed and manifold, but one triangle has zero area.
  const glm::uvec3 t = m.triangles[0];
  const auto mid = static_cast<std::uint32_t>(m.positions.size());
  m.positions.push_back(0.5f * (m.positions[t.x] + m.positions[t.y]));
  m.triangles[0] = {t.x, mid, t.z};
  m.triangles.push_back({mid, t.y, t.z});
  m.triangles.push_back({t.x, t.y, mid});

  const RepairResult r = repair_mesh(m);
  EXPECT_GE(r.report.degenerate_removed, 1u);
  EXPECT_EQ(r.report.degenerate_left, 0u);
  EXPECT_EQ(r.report.boundary_edges, 0u);
  EXPECT_EQ(r.mesh.n_faces(), ball.triangles.size());
  EXPECT_EQ(euler_characteristic(r.mesh), 2);
  EXPECT_NEAR(r.report.signed_volume, signed_volume(ball), 1e-6);
}

TEST(MeshRepair, CountsComponents) {
  Mesh two = make_sphere(1);
  Mesh shifted = make_sphere(1);
  for (glm::vec3& p : shifted.positions) p += glm::vec3(5, 0, 0);
  append(two, shifted);
  const RepairResult r = repair_mesh(two);
  EXPECT_EQ(r.report.components, 2u);
  EXPECT_EQ(r.report.flipped_components, 0u);
}

TEST(MeshRepair, KeepsTheLargestComponentWhenAsked) {
  Mesh two = make_sphere(3);
  Mesh speck = make_sphere(0);
  for (glm::vec3& p : speck.positions) p = 0.01f * p + glm::vec3(5, 0, 0);
  append(two, speck);
  RepairOptions options;
  options.keep_largest_component = true;
  const RepairResult r = repair_mesh(two, options);
  EXPECT_EQ(r.report.components, 1u);
  EXPECT_EQ(r.report.dropped_components, 1u);
  EXPECT_EQ(r.report.dropped_triangles, speck.triangles.size());
  EXPECT_EQ(r.mesh.n_faces(), make_sphere(3).triangles.size());
}

TEST(MeshRepair, RoundTripsThroughToMesh) {
  const Mesh ball = make_sphere(2);
  const RepairResult r = repair_mesh(ball);
  const Mesh back = to_mesh(r.mesh);
  EXPECT_EQ(back.positions, ball.positions);
  EXPECT_EQ(back.triangles, ball.triangles);
}

// The clean stage of a fine hero surface takes over a second: it reports its progress, the
// report changes nothing it makes, and Ctrl-C stops it.
TEST(MeshRepair, ReportsCleanProgressAndStopsWhenCancelled) {
  const Mesh raw = unwelded_inward(make_sphere(4));
  std::atomic<bool> stop{false};
  std::vector<double> fractions;
  Progress progress;
  progress.cancel = &stop;
  progress.report = [&](std::string_view stage, double fraction) {
    EXPECT_EQ(stage, "clean");
    fractions.push_back(fraction);
  };
  RepairOptions options;
  options.keep_largest_component = true;
  options.progress = &progress;
  const Mesh watched = to_mesh(repair_mesh(raw, options).mesh);
  options.progress = nullptr;
  const Mesh plain = to_mesh(repair_mesh(raw, options).mesh);
  EXPECT_EQ(watched.positions, plain.positions);
  EXPECT_EQ(watched.triangles, plain.triangles);
  ASSERT_GE(fractions.size(), 3u);
  EXPECT_TRUE(std::is_sorted(fractions.begin(), fractions.end()));
  EXPECT_GT(fractions.front(), 0.0);
  EXPECT_LT(fractions.back(), 1.0);

  // Asked to stop at its first report (welding done): it stops before the next one.
  std::size_t reports = 0;
  progress.report = [&](std::string_view, double) {
    ++reports;
    stop = true;
  };
  options.progress = &progress;
  EXPECT_THROW(repair_mesh(raw, options), Cancelled);
  EXPECT_EQ(reports, 1u);
}

}  // namespace
}  // namespace treekit
