#include "treekit/tree/forces.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "test_trees.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/interpolation.h"
#include "treekit/tree/value_noise.h"

namespace treekit {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::string& json) {
  try {
    forces_from_json(json, "forces.json");
  } catch (const FileError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(ForcesJson, MinimalBreezeGetsDefaults) {
  const ForceField f = forces_from_json(R"({"wind": {"direction": [2, 0, 0], "speed": 4}})");
  EXPECT_EQ(f.wind.speed, 4.0f);
  EXPECT_EQ(f.wind.direction, glm::vec3(1, 0, 0));
  EXPECT_EQ(f.wind.gust_strength, WindField{}.gust_strength);
  EXPECT_EQ(f.loop_period, 0.0);
  EXPECT_TRUE(f.keyed.empty());
  EXPECT_TRUE(f.colliders.empty());
}

TEST(ForcesJson, ReadsEveryPart) {
  const ForceField f = forces_from_json(R"({
    "format": "treekit-forces", "version": 1, "seed": 7, "loop_period": 12,
    "wind": {"direction": [0, 1, 0], "speed": 6, "gust_strength": 0.5, "sway": 0.2},
    "response": {"level_scale": [1, 1.5, 2], "slenderness_exponent": 2},
    "bend": {"exact_turn_limit_degrees": 30, "max_turn_degrees": 80},
    "keyed": [{"select": {"ids": [3, 4], "sphere": {"center": [0, 0, 3], "radius": 1}},
               "interpolation": "smoothstep",
               "keys": [{"time": 0, "force": [0, 0, 0]}, {"time": 1, "force": [5, 0, 0]}]}],
    "colliders": [{"type": "capsule", "radius": 0.3, "segment": [[0, 0, 0], [0, 0, 1.5]],
                   "path": [{"time": 0, "position": [-3, 0, 0]}, {"time": 4, "position": [3, 0, 0]}]}],
    "collision": {"tolerance": 0.002, "max_iterations": 10}})");
  EXPECT_EQ(f.seed, 7u);
  EXPECT_EQ(f.loop_period, 12.0);
  EXPECT_EQ(f.response.level_scale.size(), 3u);
  EXPECT_NEAR(f.bend.max_turn, 80.0f * 0.017453292f, 1e-6f);
  ASSERT_EQ(f.keyed.size(), 1u);
  EXPECT_EQ(f.keyed[0].interpolation, Interpolation::Smoothstep);
  EXPECT_TRUE(f.keyed[0].select.has_sphere);
  ASSERT_EQ(f.colliders.size(), 1u);
  EXPECT_EQ(f.colliders[0].segment_b, glm::vec3(0, 0, 1.5f));
  EXPECT_EQ(f.collision.max_iterations, 10);
}

// Regression (found by fuzzing): a number too large for a double escaped as a JSON-library
// exception instead of a FileError.
TEST(ForcesJson, NumberTooLargeForADoubleIsAFileError) {
  EXPECT_THAT(error_of(R"({"wind": {"speed": 8e8888}})"), HasSubstr("forces.json: not valid JSON"));
}

TEST(ForcesJson, RefusesBadInputNamingTheField) {
  EXPECT_EQ(error_of(R"({"wind": {"direction": [1, 0, 0], "speed": -3}})"), "forces.json: wind.speed: negative (-3)");
  EXPECT_THAT(error_of(R"({"wind": {"speed": NaN}})"), HasSubstr("forces.json: wind.speed: not a finite number (NaN)"));
  EXPECT_THAT(error_of(R"({"wind": {"direction": [1, Infinity, 0]}})"),
              HasSubstr("wind.direction[1]: not a finite number"));
  EXPECT_THAT(error_of(R"({"tornado": {"speed": 80}})"), HasSubstr("forces.json: tornado: unknown field"));
  EXPECT_THAT(error_of(R"({"wind": {"sped": 3}})"), HasSubstr("wind.sped: unknown field"));
  EXPECT_THAT(error_of(R"({"colliders": [{"type": "cube", "radius": 1, "path": [{"time": 0, "position": [0,0,0]}]}]})"),
              HasSubstr("colliders[0].type: unknown type \"cube\""));
  EXPECT_THAT(error_of(R"({"colliders": [{"type": "sphere", "radius": 1,
                 "path": [{"time": 0, "position": [0,0,0]}, {"time": 0, "position": [1,0,0]}]}]})"),
              HasSubstr("colliders[0].path[1].time: times must increase"));
  EXPECT_THAT(error_of(R"({"keyed": [{"select": {"ids": [1]},
                 "keys": [{"time": 2, "force": [0,0,0]}, {"time": 1, "force": [1,0,0]}]}]})"),
              HasSubstr("keyed[0].keys[1].time: times must increase"));
  EXPECT_THAT(error_of(R"({"wind": {"direction": [0, 0, 0]}})"), HasSubstr("wind.direction: zero vector"));
  EXPECT_THAT(error_of(R"({"bend": {"max_turn_degrees": 120}})"), HasSubstr("bend.max_turn_degrees"));
  EXPECT_THAT(error_of("{\"wind\": "), HasSubstr("forces.json: not valid JSON"));
}

TEST(Forces, NoWindNoBend) {
  const PoseRig rig = make_pose_rig(testing::make_test_tree());
  for (const glm::vec3& b : sample_bends(rig, ForceField{}, 1.5)) EXPECT_EQ(b, glm::vec3(0.0f));
}

// sample_bends visits branches by where their tips are (PoseRig::tip_order), for the
// noise cache; the order must not change a single bend.
TEST(Forces, TheOrderBranchesAreSampledInChangesNoBend) {
  const PoseRig rig = make_pose_rig(testing::make_test_tree(8, 4));
  std::vector<std::uint32_t> sorted = rig.tip_order;
  std::sort(sorted.begin(), sorted.end());
  std::vector<std::uint32_t> every(rig.branches.size());
  std::iota(every.begin(), every.end(), 0u);
  ASSERT_EQ(sorted, every) << "a permutation of the branches";
  ASSERT_NE(rig.tip_order, every) << "the test tree's tips must not already be in storage order";
  ForceField f;
  f.wind = WindField{};
  f.wind.speed = 7.0f;
  f.wind.turbulence_length = 0.4f;  // cells smaller than the tree: the cache must switch often
  PoseRig reversed = rig;
  std::reverse(reversed.tip_order.begin(), reversed.tip_order.end());
  PoseRig storage_order = rig;
  storage_order.tip_order.clear();
  for (double t : {0.0, 0.7, 3.1}) {
    const auto bends = sample_bends(rig, f, t, SampleOptions{{}, 0, false});
    EXPECT_EQ(bends, sample_bends(reversed, f, t, SampleOptions{{}, 0, false})) << t;
    EXPECT_EQ(bends, sample_bends(storage_order, f, t, SampleOptions{{}, 0, false})) << t;
  }
}

TEST(Forces, SteadyWindBendsDownwindAndGrowsWithSpeed) {
  const PoseRig rig = make_pose_rig(testing::make_test_tree());
  ForceField f;
  f.wind = WindField{};
  f.wind.direction = glm::vec3(0, 1, 0);
  f.wind.gust_strength = f.wind.turbulence = f.wind.sway = 0.0f;
  f.wind.speed = 3.0f;
  const auto slow = sample_bends(rig, f, 0.0);
  f.wind.speed = 6.0f;
  const auto fast = sample_bends(rig, f, 0.0);
  for (std::size_t b = 0; b < slow.size(); ++b) {
    EXPECT_NEAR(glm::dot(glm::normalize(slow[b]), f.wind.direction), 1.0f, 1e-5f);
    EXPECT_NEAR(glm::length(fast[b]) / glm::length(slow[b]), 4.0f, 1e-3f);  // drag ∝ v²
  }
  // Slender twigs bend more than the trunk.
  EXPECT_GT(glm::length(slow.back()), 5.0f * glm::length(slow[0]));
}

TEST(Forces, GustFrontsTravelWithTheWind) {
  ForceField f;
  f.wind.speed = 8.0f;
  f.wind.direction = glm::vec3(1, 0, 0);
  f.wind.gust_time = 1e9f;  // frozen pattern: it only travels
  f.wind.turbulence = 0.0f;
  const glm::vec3 x(3.0f, 20.0f, 2.0f);
  for (double t : {0.5, 1.7, 4.0}) {
    const glm::vec3 here = wind_velocity(f, x, t);
    const glm::vec3 later_downwind = wind_velocity(f, x + glm::vec3(8.0f * 2.0f, 0, 0), t + 2.0);
    EXPECT_NEAR(glm::length(here - later_downwind), 0.0f, 1e-3f);
  }
  // Gusts vary in time at a fixed point.
  float spread = 0.0f;
  for (double t = 0.0; t < 10.0; t += 0.5)
    spread = std::max(spread, glm::length(wind_velocity(f, x, t) - wind_velocity(f, x, 0.0)));
  EXPECT_GT(spread, 0.5f);
}

double correlation(const std::vector<float>& a, const std::vector<float>& b) {
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) ma += a[i], mb += b[i];
  ma /= double(a.size());
  mb /= double(b.size());
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

TEST(Forces, NeighbouringTreesAreNotInLockStep) {
  const PoseRig rig = make_pose_rig(testing::make_test_tree());
  ForceField f;
  f.wind.speed = 5.0f;
  SampleOptions a, b;
  b.placement.translation = glm::vec3(0.0f, 12.0f, 0.0f);  // a neighbour across the wind
  b.seed = 1;
  std::vector<float> sa, sb;
  for (double t = 0.0; t < 30.0; t += 0.1) {
    sa.push_back(sample_bends(rig, f, t, a)[1].y);
    sb.push_back(sample_bends(rig, f, t, b)[1].y);
  }
  EXPECT_LT(correlation(sa, sb), 0.8);
}

int crossings(const std::vector<float>& s) {
  double mean = 0;
  for (float v : s) mean += v;
  mean /= double(s.size());
  int n = 0;
  for (std::size_t i = 1; i < s.size(); ++i) n += (s[i - 1] - mean) * (s[i] - mean) < 0;
  return n;
}

TEST(Forces, TwigsFlutterFasterThanTheTrunkSways) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  ForceField f;
  f.wind.speed = 5.0f;
  f.wind.gust_strength = f.wind.turbulence = 0.0f;  // the oscillators alone
  std::vector<float> trunk, twig;
  for (double t = 0.0; t < 20.0; t += 0.01) {
    const auto bends = sample_bends(rig, f, t);
    trunk.push_back(bends[0].y);
    twig.push_back(bends.back().y);
  }
  const float f_trunk = natural_frequency(rig.branches[0], f.response);
  const float f_twig = natural_frequency(rig.branches.back(), f.response);
  EXPECT_GT(f_twig, 2.0f * f_trunk);
  EXPECT_GT(crossings(twig), 2 * crossings(trunk));
}

TEST(Forces, LoopPeriodMakesEverythingPeriodic) {
  const PoseRig rig = make_pose_rig(testing::make_test_tree());
  ForceField f = forces_from_json(R"({"loop_period": 8, "wind": {"direction": [1, 0.5, 0], "speed": 6},
     "keyed": [{"select": {"ids": [2]}, "keys": [{"time": 1, "force": [0, 0, 0]}, {"time": 3, "force": [0, 4, 0]},
                {"time": 6, "force": [0, 0, 0]}]}]})");
  for (double t : {0.3, 2.1, 5.5}) {
    const auto a = sample_bends(rig, f, t), b = sample_bends(rig, f, t + 8.0), c = sample_bends(rig, f, t + 80.0);
    for (std::size_t k = 0; k < a.size(); ++k) {
      EXPECT_LT(glm::length(a[k] - b[k]), 1e-5f * (1.0f + glm::length(a[k])));
      EXPECT_LT(glm::length(a[k] - c[k]), 1e-4f * (1.0f + glm::length(a[k])));
    }
  }
  // No jump where the loop wraps.
  const auto before = sample_bends(rig, f, 8.0 - 1e-3), after = sample_bends(rig, f, 1e-3);
  float scale = 0.0f;
  for (const auto& v : after) scale = std::max(scale, glm::length(v));
  for (std::size_t k = 0; k < before.size(); ++k) EXPECT_LT(glm::length(before[k] - after[k]), 0.02f * scale) << k;
}

TEST(Forces, KeyedForcesActOnTheirSelectionOnly) {
  const Tree tree = testing::make_test_tree();
  const PoseRig rig = make_pose_rig(tree);
  const glm::vec3 tip = tree.branches[5].cvs.back().position;
  const std::string json = R"({"keyed": [{"select": {"ids": [2], "sphere": {"center": [)" + std::to_string(tip.x) +
                           "," + std::to_string(tip.y) + "," + std::to_string(tip.z) +
                           R"(], "radius": 0.01}}, "keys": [{"time": 0, "force": [0, 0, 0]},
                 {"time": 1, "force": [3, 0, 0]}, {"time": 2, "force": [0, 0, 0]}]}]})";
  const ForceField f = forces_from_json(json);
  const auto at_key = sample_bends(rig, f, 1.0);
  for (std::size_t b = 0; b < at_key.size(); ++b) {
    if (b == 2 || b == 5) {
      EXPECT_NEAR(at_key[b].x, 3.0f * point_flexibility(rig.branches[b], f.response), 1e-4f * at_key[b].x) << b;
      EXPECT_EQ(at_key[b].y, 0.0f);
    } else {
      EXPECT_EQ(at_key[b], glm::vec3(0.0f)) << b;
    }
  }
  EXPECT_EQ(sample_bends(rig, f, 2.5)[2], glm::vec3(0.0f));
  EXPECT_GT(sample_bends(rig, f, 0.5)[2].x, 0.0f);
}

TEST(Interpolation, PassesThroughKeysAndHoldsAtTheEnds) {
  const double times[] = {0.0, 0.5, 2.0, 2.2};
  const glm::vec3 values[] = {{0, 0, 0}, {1, 2, 0}, {-1, 0, 3}, {0, 0, 0}};
  for (Interpolation mode : {Interpolation::CatmullRom, Interpolation::Smoothstep}) {
    auto at = [&](double t) {
      return interpolate_keys(
          4, [&](std::size_t i) { return times[i]; }, [&](std::size_t i) { return values[i]; }, t, mode);
    };
    for (int k = 0; k < 4; ++k) EXPECT_LT(glm::length(at(times[k]) - values[k]), 1e-6f);
    EXPECT_EQ(at(-1.0), values[0]);
    EXPECT_EQ(at(5.0), values[3]);
    // Continuous: no jumps between close times.
    for (double t = 0.0; t < 2.2; t += 0.01) EXPECT_LT(glm::length(at(t + 1e-4) - at(t)), 0.01f) << t;
  }
}

TEST(ValueNoise, DeterministicBoundedAndPeriodic) {
  NoiseLattice lat;
  lat.cell = {2.0, 2.0, 2.0, 1.0};
  lat.period = {5, 0, 0, 3};
  lat.seed = 42;
  for (double x = -7.0; x < 7.0; x += 0.37) {
    const std::array<double, 4> p = {x, 0.3 * x, 1.0, 0.11 * x};
    const glm::vec3 v = value_noise(lat, p);
    EXPECT_EQ(v, value_noise(lat, p));
    for (int k = 0; k < 3; ++k) EXPECT_LE(std::abs(v[k]), 1.0f);
    const glm::vec3 w = value_noise(lat, {x + 10.0, 0.3 * x, 1.0, 0.11 * x + 3.0});
    EXPECT_LT(glm::length(v - w), 1e-5f);
  }
}

// The cache of recent cells must not change a value, whatever order the cells come in:
// here points hop between more cells than it holds, back and forth, and repeat.
TEST(ValueNoise, TheCellCacheGivesTheValuesOfNoCache) {
  NoiseLattice lat;
  lat.cell = {3.0, 3.0, 3.0, 1.5};
  lat.period = {7, 0, 0, 0};
  lat.seed = 9;
  NoiseCellCache cache;
  std::size_t distinct_cells = 0;
  std::array<std::int64_t, 4> last{};
  for (int i = 0; i < 2000; ++i) {
    const double hop = double((i * 7919) % 37);  // 37 cells' worth of x, visited out of order
    const std::array<double, 4> p = {1.1 * hop - 20.0, 0.05 * double(i % 11), 2.9 * double(i % 3), 0.002 * i};
    std::array<std::int64_t, 4> cell{};
    for (int a = 0; a < 4; ++a) cell[a] = static_cast<std::int64_t>(std::floor(p[a] / lat.cell[a]));
    distinct_cells += cell != last;
    last = cell;
    ASSERT_EQ(value_noise(lat, p, &cache), value_noise(lat, p)) << "point " << i;
  }
  EXPECT_GT(distinct_cells, 1000u) << "the points must keep changing cell";
}

}  // namespace
}  // namespace treekit
