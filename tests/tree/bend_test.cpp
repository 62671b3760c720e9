#include "treekit/tree/bend.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "test_trees.h"

namespace treekit {
namespace {

std::vector<ControlVertex> sample_branch() {
  // Curved, unevenly spaced CVs.
  std::vector<ControlVertex> cvs;
  for (int i = 0; i < 9; ++i) {
    const float s = float(i) / 8.0f;
    cvs.push_back({{0.3f * s * s, 0.05f * std::sin(4.0f * s), 2.0f * s + 0.1f * s * s * s}, 0.05f * (1.0f - s)});
  }
  return cvs;
}

float segment(const std::vector<ControlVertex>& c, std::size_t i) {
  return glm::length(c[i].position - c[i - 1].position);
}

TEST(Bend, ZeroBendKeepsTheBranch) {
  const auto rest = sample_branch();
  const auto bent = bend_branch(rest, glm::vec3(0.0f));
  for (std::size_t i = 0; i < rest.size(); ++i) {
    EXPECT_NEAR(glm::length(bent[i].position - rest[i].position), 0.0f, 1e-6f) << i;
    EXPECT_EQ(bent[i].radius, rest[i].radius);
  }
}

TEST(Bend, FollowsTheNotesFormulaForModerateBends) {
  const auto rest = sample_branch();
  const glm::vec3 b(0.3f, -0.2f, 0.05f);
  const auto bent = bend_branch(rest, b);
  // c'_i = c'_{i-1} + L_i normalize((c_i - c_{i-1}) + L_i b (i/(n-1))^2), written out directly.
  glm::vec3 p = rest[0].position;
  const float n1 = float(rest.size() - 1);
  for (std::size_t i = 1; i < rest.size(); ++i) {
    const glm::vec3 seg = rest[i].position - rest[i - 1].position;
    const float L = glm::length(seg);
    const float w = float(i) / n1;
    p += L * glm::normalize(seg + L * (w * w) * b);
    EXPECT_NEAR(glm::length(bent[i].position - p), 0.0f, 1e-5f) << i;
  }
}

TEST(Bend, KeepsEverySegmentLengthUnderRandomBends) {
  const auto rest = sample_branch();
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::uniform_real_distribution<float> mag(-3.0f, 6.0f);  // 1e-3 .. 1e6
  for (int trial = 0; trial < 200; ++trial) {
    const glm::vec3 b = glm::vec3(u(rng), u(rng), u(rng)) * std::pow(10.0f, mag(rng));
    const auto bent = bend_branch(rest, b);
    for (std::size_t i = 1; i < rest.size(); ++i)
      ASSERT_NEAR(segment(bent, i) / segment(rest, i), 1.0f, 1e-5f) << "trial " << trial << " segment " << i;
  }
}

TEST(Bend, AnyBendStaysFiniteAndUnfolded) {
  const auto rest = sample_branch();
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const glm::vec3 cases[] = {{1e3f, 0, 0}, {0, 0, -1e9f},  {0, 0, -2.0f},     {1e-3f, 0, -1e7f},
                             {inf, 0, 0},  {nan, 1.0f, 0}, {3e38f, 3e38f, 0}, {-0.3f, 0.0f, -1e30f}};
  const BendOptions options;
  for (const glm::vec3& b : cases) {
    const auto bent = bend_branch(rest, b);
    for (std::size_t i = 1; i < rest.size(); ++i) {
      const glm::vec3 d = bent[i].position - bent[i - 1].position;
      ASSERT_TRUE(std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.z));
      const glm::vec3 s = glm::normalize(rest[i].position - rest[i - 1].position);
      // No segment turns past max_turn: the branch never runs back along itself.
      ASSERT_GE(glm::dot(glm::normalize(d), s), std::cos(options.max_turn) - 1e-4f)
          << "bend " << b.x << " " << b.y << " " << b.z << " segment " << i;
    }
  }
}

TEST(Bend, TurnGrowsSmoothlyAndSaturates) {
  const glm::vec3 s(0, 0, 1);
  const BendOptions o;
  float last = 0.0f;
  for (float m = 0.01f; m < 1e5f; m *= 1.3f) {
    const float turn = std::acos(std::clamp(glm::dot(bent_direction(s, {m, 0, 0}, o), s), -1.0f, 1.0f));
    EXPECT_GE(turn, last - 1e-6f) << m;  // monotonic
    EXPECT_LT(turn, o.max_turn + 1e-5f);
    if (turn <= o.exact_turn_limit) {
      EXPECT_NEAR(turn, std::atan(m), 1e-5f);
    }
    last = turn;
  }
  EXPECT_GT(last, o.max_turn - 0.01f);
}

TEST(Bend, ContinuousAcrossTheSaturationKnee) {
  const glm::vec3 s(0, 0, 1);
  const float knee = std::tan(BendOptions{}.exact_turn_limit);
  const glm::vec3 below = bent_direction(s, {knee * (1.0f - 1e-4f), 0, 0});
  const glm::vec3 above = bent_direction(s, {knee * (1.0f + 1e-4f), 0, 0});
  EXPECT_LT(glm::length(above - below), 1e-3f);
}

TEST(Bend, PushAlongTheSegmentDoesNotReverseIt) {
  const glm::vec3 s(0, 0, 1);
  for (float m : {0.5f, 1.0f, 2.0f, 1e6f}) {
    const glm::vec3 d = bent_direction(s, {0, 0, -m});
    EXPECT_NEAR(glm::dot(d, s), 1.0f, 1e-6f) << m;
    // A tiny sideways part turns it continuously, never past max_turn.
    const glm::vec3 e = bent_direction(s, {1e-4f, 0, -m});
    EXPECT_GT(glm::dot(e, s), std::cos(BendOptions{}.max_turn) - 1e-4f) << m;
  }
}

}  // namespace
}  // namespace treekit
