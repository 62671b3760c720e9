// Bark UVs: tubes unrolled as their own UVs unroll them, one texel density over a whole-tree
// hero away from its seams, a child's bark continuing its parent's, the flat base mapped
// in its plane, and a turned and moved tree textured the same.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include <glm/gtc/quaternion.hpp>

#include "skin_fixtures.h"
#include "treekit/fillet/whole_tree_hero.h"
#include "treekit/mesh/tubes.h"
#include "treekit/skin/bark_uvs.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

namespace treekit {
namespace {

using testing::make_curve_cvs;
using testing::make_test_tree;

float triangle_area(glm::vec3 a, glm::vec3 b, glm::vec3 c) { return 0.5f * glm::length(glm::cross(b - a, c - a)); }

float uv_area(const std::vector<glm::vec2>& uvs, std::size_t t) {
  const glm::vec2 a = uvs[3 * t + 1] - uvs[3 * t], c = uvs[3 * t + 2] - uvs[3 * t];
  return 0.5f * std::abs(a.x * c.y - a.y * c.x);
}

BindOptions tube_holders(const TubeMesh& tubes) {
  BindOptions bind;
  bind.may_hold = [&tubes](std::uint32_t v, std::uint32_t b) { return tubes.vertex_branch[v] == b; };
  return bind;
}

// Tubes carry their own unrolling (angle / 2π, arc length along the chain): the bark charts
// must give the same, scaled to the texture, with v shifted per chain by where the chain
// leaves its parent.
TEST(BarkUvs, TubesAreUnrolledAsTheirOwnUvsUnrollThem) {
  const Tree tree = make_test_tree(4, 2);
  TubeOptions tube_options;
  tube_options.tolerance = 0.002f;
  tube_options.tip_cap = TipCap::Flat;
  const TubeMesh tubes = make_tubes(tree, tube_options);
  BarkUvOptions options;
  options.texture_size = 0.25f;
  options.bind = tube_holders(tubes);
  const BarkUvResult uvs = bark_uvs(tubes.mesh, tree, options);
  ASSERT_EQ(uvs.corner_uvs.size(), 3 * tubes.mesh.triangles.size());
  EXPECT_EQ(uvs.report.projected_corners, 0u);

  std::vector<BranchCurve> curves;
  for (const Branch& b : tree.branches) curves.push_back(make_curve(b.cvs));
  std::vector<char> pole(tubes.mesh.positions.size(), 0);
  for (std::uint32_t v : tubes.poles) pole[v] = 1;
  // Per branch: the shift of v between the two (one value along the whole chain).
  std::vector<float> shift(tree.branches.size(), NAN);
  std::size_t compared = 0;
  for (std::size_t t = 0; t < tubes.mesh.triangles.size(); ++t) {
    const glm::uvec3 tri = tubes.mesh.triangles[t];
    if (pole[tri[0]] || pole[tri[1]] || pole[tri[2]]) continue;  // caps: mapped their own way
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = tri[k];
      const std::uint32_t b = tubes.vertex_branch[v];
      const float u = tubes.vertex_u[v];
      if (u <= 0.0f || u >= 1.0f) continue;  // a ring at a joint or a cap rim
      const float radius = evaluate(curves[b], u).radius;
      const float around = uvs.corner_uvs[3 * t + k].x * options.texture_size / radius;  // angle, radians
      const float tube_angle = tubes.mesh.uvs[v].x * 2.0f * std::numbers::pi_v<float>;
      float d = std::remainder(around - tube_angle, 2.0f * std::numbers::pi_v<float>);
      EXPECT_NEAR(d, 0.0f, 2e-3f) << "triangle " << t << " corner " << k;
      const float s = uvs.corner_uvs[3 * t + k].y * options.texture_size - tubes.mesh.uvs[v].y;
      if (std::isnan(shift[b])) shift[b] = s;
      EXPECT_NEAR(s, shift[b], 2e-4f) << "branch " << b;
      ++compared;
    }
  }
  EXPECT_GT(compared, tubes.mesh.triangles.size());
  // The trunk's chain starts at v = 0; each child's bark starts where it leaves its parent,
  // further up the parent's bark than zero.
  EXPECT_NEAR(shift[0], 0.0f, 2e-4f);
  for (std::size_t b = 1; b < tree.branches.size(); ++b)
    if (!std::isnan(shift[b])) {
      EXPECT_GT(shift[b], 0.1f) << "branch " << b;
    }
}

// On a straight cylinder every triangle of the side is mapped at the texture's scale, and the
// flat base cap in its own plane at the same scale: nothing is stretched.
TEST(BarkUvs, ACylinderAndItsFlatBaseAreMappedAtTheTexturesScale) {
  Tree tree;
  Branch trunk;
  trunk.cvs = make_curve_cvs(glm::vec3(0.0f), glm::vec3(0, 0, 1), 2.0f, 5, 0.2f, 0.2f);
  tree.branches.push_back(trunk);
  TubeOptions tube_options;
  tube_options.tolerance = 0.001f;
  tube_options.tip_cap = TipCap::Flat;
  const TubeMesh tubes = make_tubes(tree, tube_options);
  BarkUvOptions options;
  options.texture_size = 0.4f;
  const BarkUvResult uvs = bark_uvs(tubes.mesh, tree, options);
  EXPECT_GT(uvs.report.base_triangles, 8u);
  std::size_t side = 0;
  for (std::size_t t = 0; t < tubes.mesh.triangles.size(); ++t) {
    const glm::uvec3 tri = tubes.mesh.triangles[t];
    const glm::vec3 a = tubes.mesh.positions[tri[0]], b = tubes.mesh.positions[tri[1]],
                    c = tubes.mesh.positions[tri[2]];
    const float density = std::sqrt(uv_area(uvs.corner_uvs, t) / triangle_area(a, b, c)) * options.texture_size;
    const bool base_cap = a.z < 1e-4f && b.z < 1e-4f && c.z < 1e-4f;
    const bool tip_cap = a.z > 2.0f - 1e-4f && b.z > 2.0f - 1e-4f && c.z > 2.0f - 1e-4f;
    if (tip_cap) continue;  // a disc unrolled from its rim: a pole, by design
    // Chords of the tube are a little inside the circle: within 1%.
    EXPECT_NEAR(density, 1.0f, 0.01f) << (base_cap ? "base" : "side") << " triangle " << t;
    side += !base_cap;
  }
  EXPECT_GT(side, 100u);
  EXPECT_NEAR(uvs.report.density_median, 1.0f, 0.01f);
}

// The whole-tree hero of a grown tree, fillets and all: one texel density over the surface
// away from its seams, and corners agree wherever a vertex is not on a seam.
TEST(BarkUvs, AWholeTreeHeroIsTexturedAtOneScaleAwayFromItsSeams) {
  GrowOptions grow;
  grow.seed = 3;
  grow.leaves = false;
  const Tree tree = grow_tree(bundled_species_params("black_tupelo"), grow);
  WholeTreeHeroOptions hero_options;
  hero_options.min_radius_fraction = 0.08f;
  hero_options.twigs = false;
  const HeroMesh hero = make_whole_tree_hero(tree, hero_options);
  ASSERT_GT(hero.summary.junctions, 3u);
  const Mesh& mesh = hero.hero;
  BarkUvOptions options;
  options.bind.may_hold = holders_may_hold(tree, hero_vertex_holders(tree, hero), mesh.positions.size());
  const BarkUvResult uvs = bark_uvs(mesh, tree, options);
  EXPECT_GT(uvs.report.charts, hero.summary.junctions);
  EXPECT_GT(uvs.report.base_triangles, 0u);

  // Seam vertices by this test's own count, and the triangles touching none.
  std::vector<glm::vec2> first(mesh.positions.size());
  std::vector<char> state(mesh.positions.size(), 0);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = mesh.triangles[t][k];
      if (state[v] == 0)
        first[v] = uvs.corner_uvs[3 * t + k], state[v] = 1;
      else if (glm::length(first[v] - uvs.corner_uvs[3 * t + k]) > 1e-6f)
        state[v] = 2;
    }
  EXPECT_EQ(std::size_t(std::count(state.begin(), state.end(), 2)), uvs.report.seam_vertices);
  std::vector<std::pair<float, float>> density_area;
  double seam_area = 0.0, total_area = 0.0;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const glm::uvec3 tri = mesh.triangles[t];
    const float area = triangle_area(mesh.positions[tri[0]], mesh.positions[tri[1]], mesh.positions[tri[2]]);
    total_area += area;
    if (state[tri[0]] == 2 || state[tri[1]] == 2 || state[tri[2]] == 2) {
      seam_area += area;
      continue;
    }
    density_area.emplace_back(std::sqrt(uv_area(uvs.corner_uvs, t) / area) * options.texture_size, area);
  }
  // Seams are lines: the triangles along them are a small share of the bark.
  EXPECT_LT(seam_area / total_area, 0.15);
  std::sort(density_area.begin(), density_area.end());
  double half = 0.0, away = 0.0;
  for (const auto& [d, a] : density_area) away += a;
  float median = 0.0f;
  for (const auto& [d, a] : density_area)
    if ((half += a) >= 0.5 * away) {
      median = d;
      break;
    }
  EXPECT_NEAR(median, 1.0f, 0.1f);
  double within = 0.0;
  for (const auto& [d, a] : density_area)
    if (d >= 0.5f * median && d <= 2.0f * median) within += a;
  EXPECT_GT(within / away, 0.99) << "share of the area within 2x of the median density away from seams";
  EXPECT_GT(uvs.report.area_within_2x, 0.97f);
}

// Frames follow the tree, so a turned and moved tree with its turned and moved mesh gets
// the same texture coordinates, but for the side of a chart's seam (angle 0) that a vertex
// on the seam falls on, which rounding decides (there the two differ by one turn round the
// branch), and for the poles.
TEST(BarkUvs, ATurnedAndMovedTreeGetsTheSameUvs) {
  const Tree tree = make_test_tree(4, 2);
  TubeOptions tube_options;
  tube_options.tolerance = 0.004f;
  const TubeMesh tubes = make_tubes(tree, tube_options);
  const glm::quat turn = glm::angleAxis(0.9f, glm::normalize(glm::vec3(0.3f, -0.5f, 1.0f)));
  const glm::vec3 move(3.0f, -2.0f, 0.5f);
  const Tree moved = testing::rigidly_moved(tree, turn, move);
  Mesh moved_mesh = tubes.mesh;
  for (glm::vec3& p : moved_mesh.positions) p = turn * p + move;
  BarkUvOptions options;
  options.bind = tube_holders(tubes);
  const BarkUvResult a = bark_uvs(tubes.mesh, tree, options);
  const BarkUvResult b = bark_uvs(moved_mesh, moved, options);
  ASSERT_EQ(a.corner_uvs.size(), b.corner_uvs.size());
  std::vector<BranchCurve> curves;
  for (const Branch& branch : tree.branches) curves.push_back(make_curve(branch.cvs));
  std::vector<char> pole(tubes.mesh.positions.size(), 0);
  for (std::uint32_t v : tubes.poles) pole[v] = 1;
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.corner_uvs.size(); ++i) {
    const std::uint32_t v = tubes.mesh.triangles[i / 3][i % 3];
    if (pole[v]) {  // a cap's centre or apex has no angle: it takes its triangle's mean
      ++same;
      continue;
    }
    const float turn_uv = 2.0f * std::numbers::pi_v<float> *
                          evaluate(curves[tubes.vertex_branch[v]], tubes.vertex_u[v]).radius / options.texture_size;
    const glm::vec2 d = a.corner_uvs[i] - b.corner_uvs[i];
    EXPECT_NEAR(d.y, 0.0f, 1e-3f) << "corner " << i;
    EXPECT_NEAR(std::remainder(d.x, turn_uv), 0.0f, 1e-3f) << "corner " << i;
    same += glm::length(d) < 1e-3f;
  }
  EXPECT_GT(double(same), 0.99 * double(a.corner_uvs.size()));
}

TEST(BarkUvs, ATextureSizeThatIsNotPositiveIsRefused) {
  const Tree tree = make_test_tree(2, 0);
  const TubeMesh tubes = make_tubes(tree);
  for (float size : {0.0f, -1.0f, NAN, INFINITY}) {
    BarkUvOptions options;
    options.texture_size = size;
    EXPECT_THROW(bark_uvs(tubes.mesh, tree, options), InvalidParameter) << size;
  }
}

}  // namespace
}  // namespace treekit
