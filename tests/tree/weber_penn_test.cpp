#include "treekit/tree/weber_penn.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numbers>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <tbb/task_arena.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/prune.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/validate.h"

namespace treekit {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

float degrees_between(glm::vec3 a, glm::vec3 b) {
  return std::acos(std::clamp(glm::dot(glm::normalize(a), glm::normalize(b)), -1.0f, 1.0f)) * 180.0f / kPi;
}

std::vector<std::filesystem::path> reference_xml_files() {
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(std::string(TREEKIT_REFERENCE_DIR) + "/weber-penn"))
    if (e.path().extension() == ".xml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

// The generator's structural promises, checked independently of validate().
void expect_well_formed(const Tree& tree, const std::string& what) {
  ASSERT_NO_THROW(validate(tree, what)) << what;
  std::vector<BranchCurve> curves;
  curves.reserve(tree.branches.size());
  for (std::size_t i = 0; i < tree.branches.size(); ++i) {
    const Branch& b = tree.branches[i];
    ASSERT_EQ(b.id, i) << what;
    for (std::size_t k = 0; k + 1 < b.cvs.size(); ++k)
      ASSERT_GT(b.cvs[k].radius, 0.0f) << what << " branch " << i << " cv " << k;
    ASSERT_GE(b.cvs.back().radius, 0.0f);
    curves.push_back(make_curve(b.cvs));
    if (b.parent == kNoParent) continue;
    ASSERT_LT(b.parent, std::int32_t(i)) << what << ": parent after child";
    const Branch& parent = tree.branches[std::size_t(b.parent)];
    const CurvePoint at = evaluate(curves[std::size_t(b.parent)], b.parent_u);
    const float scale = 1.0f + glm::length(at.position);
    ASSERT_LE(glm::length(b.cvs.front().position - at.position), 1e-5f * scale) << what << " branch " << i;
    // Growth caps a child by its parent's radius straight between the CVs there (the
    // meshes' radius is a C1 cubic through the same CVs, and may differ by rounding).
    const BranchCurve& pc = curves[std::size_t(b.parent)];
    const std::size_t seg = segment_at(pc, b.parent_u);
    const float s = (b.parent_u - pc.knots[seg]) / (pc.knots[seg + 1] - pc.knots[seg]);
    const float linear = pc.radii[seg] + std::clamp(s, 0.0f, 1.0f) * (pc.radii[seg + 1] - pc.radii[seg]);
    ASSERT_LE(b.cvs.front().radius, linear) << what << " branch " << i;
    ASSERT_LE(b.cvs.front().radius, at.radius * (1.0f + 1e-3f)) << what << " branch " << i;
    if (b.continues_parent) {
      ASSERT_EQ(b.parent_u, 1.0f);
      ASSERT_EQ(b.level, parent.level);
    } else {
      ASSERT_EQ(b.level, parent.level + 1);
    }
  }
}

std::map<int, int> count_per_level(const Tree& tree, bool count_continuations = false) {
  std::map<int, int> counts;
  for (const Branch& b : tree.branches)
    if (count_continuations || !b.continues_parent) ++counts[b.level];
  return counts;
}

TEST(WeberPenn, EveryReferenceXmlGrowsValidTrees) {
  const auto files = reference_xml_files();
  ASSERT_EQ(files.size(), 4u);
  for (const auto& file : files) {
    const WeberPennParams p = load_species_params(file);
    const Tree tree = grow_tree(p, {.seed = 3});
    expect_well_formed(tree, file.filename().string());
    EXPECT_EQ(count_per_level(tree).size(), std::size_t(p.levels)) << file;
    EXPECT_FALSE(tree.leaves.empty()) << file;
  }
}

TEST(WeberPenn, EveryBundledPresetGrowsValidTrees) {
  for (const std::string& name : bundled_species()) {
    const WeberPennParams p = bundled_species_params(name);
    for (std::uint64_t seed : {1u, 2u}) {
      const Tree tree = grow_tree(p, {.seed = seed});
      expect_well_formed(tree, name);
      EXPECT_EQ(tree.style.species, name);
      EXPECT_FALSE(tree.leaves.empty()) << name;
      for (const Leaf& leaf : tree.leaves) ASSERT_EQ(tree.branches[leaf.branch].level, p.levels - 1) << name;
    }
  }
}

TEST(WeberPenn, SameSeedSameTreeDifferentSeedDifferentTree) {
  const WeberPennParams p = bundled_species_params("ca_black_oak");
  const Tree a = grow_tree(p, {.seed = 11});
  const Tree b = grow_tree(p, {.seed = 11});
  const Tree c = grow_tree(p, {.seed = 12});
  EXPECT_TRUE(a == b);
  EXPECT_FALSE(a == c);
}

TEST(WeberPenn, ThreadCountDoesNotChangeTheTree) {
  const WeberPennParams p = bundled_species_params("black_tupelo");
  const Tree parallel = grow_tree(p, {.seed = 21});
  Tree serial;
  tbb::task_arena(1).execute([&] { serial = grow_tree(p, {.seed = 21}); });
  EXPECT_TRUE(parallel == serial);
}

TEST(WeberPenn, ZScaleStretchesTheTreeVertically) {
  WeberPennParams p = bundled_species_params("quaking_aspen");
  const Tree plain = grow_tree(p, {.seed = 4, .levels = 2});
  p.z_scale = 2.0f;
  const Tree tall = grow_tree(p, {.seed = 4, .levels = 2});
  expect_well_formed(tall, "z-scaled");
  ASSERT_EQ(tall.branches.size(), plain.branches.size());
  EXPECT_NEAR(bounds(tall).max.z, 2.0f * bounds(plain).max.z, 0.02f * bounds(plain).max.z);
  EXPECT_NEAR(bounds(tall).max.x, bounds(plain).max.x, 0.02f * bounds(plain).max.x);
}

// Parameters with no randomness in the trunk, so expected counts follow from the formulas.
WeberPennParams counting_params() {
  WeberPennParams p = bundled_species_params("black_tupelo");
  p.scale_v = 0.0f;
  p.level[0].length_v = 0.0f;
  p.level[1].length_v = 0.0f;
  return p;
}

TEST(WeberPenn, LevelOneAndTwoCountsMatchThePaperInExpectation) {
  const WeberPennParams p = counting_params();
  const int seeds = 20;
  double level1 = 0.0, level2 = 0.0, expected2 = 0.0;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Tree tree = grow_tree(p, {.seed = std::uint64_t(seed), .levels = 3, .leaves = false});
    const float trunk_length = arc_length(make_curve(tree.branches[0].cvs));
    for (const Branch& b : tree.branches) {
      if (b.level == 1) {
        level1 += 1.0;
        // Paper: stems = 2Branches · (0.2 + 0.8 · (L_child / L_parent) / L_child,max).
        const float length = arc_length(make_curve(b.cvs));
        expected2 += p.level[2].branches * (0.2 + 0.8 * (length / trunk_length) / p.level[1].length);
      }
      if (b.level == 2) level2 += 1.0;
    }
  }
  // Paper: the trunk has 1Branches children.
  EXPECT_NEAR(level1 / seeds, p.level[1].branches, 0.05 * p.level[1].branches);
  EXPECT_NEAR(level2 / seeds, expected2 / seeds, 0.05 * expected2 / seeds);
}

TEST(WeberPenn, LevelOneLengthsFollowTheShapeRatio) {
  WeberPennParams p = counting_params();
  p.shape = 0;  // conical: 0.2 + 0.8 r
  p.level[0].curve_v = 0.0f;
  p.level[1].curve_v = 0.0f;
  const Tree tree = grow_tree(p, {.seed = 5, .levels = 2, .leaves = false});
  const float l0 = p.scale * p.level[0].length;
  const float base = p.base_size * p.scale;
  int checked = 0;
  for (const Branch& b : tree.branches) {
    if (b.level != 1) continue;
    const float offset = b.parent_u * l0;
    const float ratio = (l0 - offset) / (l0 - base);
    const float expected = l0 * p.level[1].length * (0.2f + 0.8f * ratio);
    EXPECT_NEAR(arc_length(make_curve(b.cvs)), expected, 0.01f * expected);
    ++checked;
  }
  EXPECT_GT(checked, 30);
}

TEST(WeberPenn, BaseSplitsMakeClonesAndShareTheChildren) {
  WeberPennParams p = bundled_species_params("ca_black_oak");
  p.level[0].seg_splits = 0.0f;
  double level1 = 0.0;
  const int seeds = 20;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Tree tree = grow_tree(p, {.seed = std::uint64_t(seed), .levels = 2, .leaves = false});
    int clones = 0;
    for (const Branch& b : tree.branches) {
      if (b.level == 0 && b.continues_parent) {
        EXPECT_EQ(b.parent, 0);
        ++clones;
      }
      if (b.level == 1 && !b.continues_parent) level1 += 1.0;
    }
    EXPECT_EQ(clones, p.base_splits + 1);  // the original and its clones continue the first segment
  }
  // Children are distributed along the whole split stem, not multiplied by the clones.
  EXPECT_NEAR(level1 / seeds, p.level[1].branches, 0.08 * p.level[1].branches);
}

TEST(WeberPenn, OneSegSplitPerSegmentMakesABinaryTree) {
  WeberPennParams p = bundled_species_params("quaking_aspen");
  p.base_splits = 0;
  p.level[0].seg_splits = 1.0f;
  p.level[0].curve_res = 4;
  p.level[0].split_angle = 20.0f;
  const Tree tree = grow_tree(p, {.seed = 2, .levels = 1, .leaves = false});
  expect_well_formed(tree, "binary");
  EXPECT_EQ(tree.branches.size(), 1u + 2u + 4u + 8u);
  std::size_t tips = 0;
  for (const Branch& b : tree.branches) {
    bool has_child = false;
    for (const Branch& c : tree.branches) has_child = has_child || c.parent == std::int32_t(b.id);
    tips += has_child ? 0 : 1;
  }
  EXPECT_EQ(tips, 8u);
}

TEST(WeberPenn, FractionalSegSplitsAccumulate) {
  WeberPennParams p = bundled_species_params("quaking_aspen");
  p.level[0].seg_splits = 0.25f;
  p.level[0].curve_res = 9;  // 8 segment ends where a split may happen
  p.level[0].split_angle = 10.0f;
  double splits = 0.0;
  const int seeds = 40;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Tree tree = grow_tree(p, {.seed = std::uint64_t(seed), .levels = 1, .leaves = false});
    int pieces_before_first_split = 0;
    for (const Branch& b : tree.branches) pieces_before_first_split += b.continues_parent && b.parent == 0;
    splits += pieces_before_first_split > 0 ? 1.0 : 0.0;
  }
  // With 0.25 clones a segment and the error carried along, every trunk splits within 8 segments.
  EXPECT_EQ(splits, seeds);
}

TEST(WeberPenn, PrunedTreeFitsTheEnvelope) {
  WeberPennParams p = bundled_species_params("weeping_willow");
  p.scale_v = 0.0f;
  p.prune_ratio = 1.0f;
  const Tree pruned = grow_tree(p, {.seed = 4, .levels = 3, .leaves = false});
  const Tree unpruned = grow_tree(p, {.seed = 4, .levels = 3, .leaves = false, .prune = false});
  expect_well_formed(pruned, "pruned willow");
  const glm::vec3 base = pruned.branches[0].cvs.front().position;
  auto envelope_ratio = [&](float ratio) {  // ShapeRatio(8, ratio), written out from the paper
    if (ratio < 0.0f || ratio > 1.0f) return 0.0f;
    if (ratio < 1.0f - p.prune_width_peak) return std::pow(ratio / (1.0f - p.prune_width_peak), p.prune_power_high);
    return std::pow((1.0f - ratio) / p.prune_width_peak, p.prune_power_low);
  };
  auto inside = [&](glm::vec3 q, float slack) {
    const glm::vec3 d = q - base;
    const float ratio = (p.scale - d.z) / (p.scale * (1.0f - p.base_size));
    return std::hypot(d.x, d.y) <= p.prune_width * p.scale * envelope_ratio(ratio) + slack;
  };
  auto count_outside = [&](const Tree& tree) {
    int outside = 0;
    for (const Branch& b : tree.branches) {
      if (b.level == 0) continue;  // the trunk is not pruned
      // A branch's first CV lies on its parent (a continuation's on its own parent piece).
      for (std::size_t i = b.continues_parent ? 0 : 1; i < b.cvs.size(); ++i)
        outside += inside(b.cvs[i].position, 1e-4f * p.scale) ? 0 : 1;
    }
    return outside;
  };
  EXPECT_EQ(count_outside(pruned), 0);
  EXPECT_GT(count_outside(unpruned), 0);  // the test would notice pruning doing nothing
}

TEST(WeberPenn, PruneRatioBlendsTheLength) {
  WeberPennParams p = bundled_species_params("weeping_willow");
  auto total_length = [&](float ratio) {
    p.prune_ratio = ratio;
    const Tree tree = grow_tree(p, {.seed = 9, .levels = 2, .leaves = false});
    double total = 0.0;
    for (const Branch& b : tree.branches)
      if (b.level == 1) total += make_curve(b.cvs).polyline_length;
    return total;
  };
  const double none = total_length(0.0f), half = total_length(0.5f), full = total_length(1.0f);
  EXPECT_LT(full, half);
  EXPECT_LT(half, none);
}

TEST(WeberPenn, HandModelledTrunkIsKept) {
  Branch trunk;
  for (int i = 0; i <= 6; ++i) {
    const float t = float(i) / 6.0f;
    trunk.cvs.push_back({{0.8f * std::sin(2.0f * t), 0.3f * t, 9.0f * t}, 0.35f * (1.0f - t) + 0.02f});
  }
  trunk.cvs.back().radius = 0.0f;
  WeberPennParams p = bundled_species_params("quaking_aspen");
  p.prune_ratio = 1.0f;
  const Tree tree = grow_tree(p, {.seed = 2, .trunk = &trunk});
  expect_well_formed(tree, "hand-modelled trunk");
  ASSERT_FALSE(tree.branches.empty());
  EXPECT_EQ(tree.branches[0].cvs, trunk.cvs);
  EXPECT_EQ(tree.branches[0].parent, kNoParent);
  EXPECT_GT(count_per_level(tree)[1], 10);
  EXPECT_EQ(std::count_if(tree.branches.begin(), tree.branches.end(), [](const Branch& b) { return b.level == 0; }), 1);

  Branch one_cv;
  one_cv.cvs.push_back({{0, 0, 0}, 1.0f});
  EXPECT_THROW(grow_tree(p, {.trunk = &one_cv}), InvalidParameter);
}

TEST(WeberPenn, LevelThreeParametersServeLevelFour) {
  WeberPennParams p = bundled_species_params("black_tupelo");
  p.level[1].branches = 4;
  p.level[2].branches = 4;
  p.level[3].branches = 3;
  p.level[3].curve_res = 2;
  p.level[3].curve = 0.0f;
  p.level[3].curve_v = 0.0f;
  p.level[3].down_angle = 30.0f;
  p.level[3].down_angle_v = 0.0f;
  p.level[2].curve_v = 0.0f;
  const Tree tree = grow_tree(p, {.seed = 6, .levels = 5, .leaves = false});
  expect_well_formed(tree, "five levels");
  std::vector<BranchCurve> curves;
  for (const Branch& b : tree.branches) curves.push_back(make_curve(b.cvs));
  int level4 = 0;
  for (const Branch& b : tree.branches) {
    if (b.level < 3) continue;
    EXPECT_EQ(b.cvs.size(), 3u);  // 3CurveRes segments at levels 3 and 4
    if (b.level != 4) continue;
    ++level4;
    const glm::vec3 parent_tangent = evaluate(curves[std::size_t(b.parent)], b.parent_u).tangent;
    EXPECT_NEAR(degrees_between(b.cvs[1].position - b.cvs[0].position, parent_tangent), 30.0f, 0.1f);
  }
  EXPECT_GT(level4, 0);
}

TEST(WeberPenn, NegativeDownAngleVVariesAlongTheParent) {
  WeberPennParams p = counting_params();  // 1DownAngle 60, 1DownAngleV -40
  p.level[0].curve_v = 0.0f;              // a straight vertical trunk
  p.level[1].curve_v = 0.0f;
  const Tree tree = grow_tree(p, {.seed = 1, .levels = 2, .leaves = false});
  const float l0 = p.scale, base = p.base_size * p.scale;
  int checked = 0;
  for (const Branch& b : tree.branches) {
    if (b.level != 1) continue;
    const float ratio = (l0 - b.parent_u * l0) / (l0 - base);
    const float expected = p.level[1].down_angle + p.level[1].down_angle_v * (1.0f - 2.0f * (0.2f + 0.8f * ratio));
    EXPECT_NEAR(degrees_between(b.cvs[1].position - b.cvs[0].position, {0, 0, 1}), expected, 0.5f);
    ++checked;
  }
  EXPECT_GT(checked, 30);
}

TEST(WeberPenn, NegativeRotateAlternatesSides) {
  WeberPennParams p = counting_params();
  p.level[0].curve_v = 0.0f;
  p.level[1].curve_v = 0.0f;
  p.level[1].rotate = -120.0f;  // ±(180 − 120) = ±60° from the trunk's frame normal
  p.level[1].rotate_v = 0.0f;
  const Tree tree = grow_tree(p, {.seed = 1, .levels = 2, .leaves = false});
  std::vector<float> azimuths;
  for (const Branch& b : tree.branches)
    if (b.level == 1) {
      const glm::vec3 d = b.cvs[1].position - b.cvs[0].position;
      azimuths.push_back(std::atan2(d.y, d.x) * 180.0f / kPi);
    }
  ASSERT_GT(azimuths.size(), 10u);
  for (std::size_t i = 1; i < azimuths.size(); ++i) {
    const float diff = std::fmod(std::abs(azimuths[i] - azimuths[i - 1]) + 360.0f, 360.0f);
    EXPECT_NEAR(std::min(diff, 360.0f - diff), 120.0f, 0.1f);
    const float skip = i >= 2 ? std::fmod(std::abs(azimuths[i] - azimuths[i - 2]), 360.0f) : 0.0f;
    EXPECT_NEAR(std::min(skip, 360.0f - skip), 0.0f, 0.1f);
  }
}

TEST(WeberPenn, NegativeCurveVMakesAHelix) {
  WeberPennParams p = bundled_species_params("quaking_aspen");
  p.level[0].curve_v = -30.0f;
  p.level[0].curve_res = 16;
  p.flare = 0.0f;
  const Tree tree = grow_tree(p, {.seed = 3, .levels = 1, .leaves = false});
  const Branch& trunk = tree.branches[0];
  ASSERT_EQ(trunk.cvs.size(), 17u);
  glm::vec3 horizontal_sum(0.0f);
  for (std::size_t i = 1; i < trunk.cvs.size(); ++i) {
    const glm::vec3 d = trunk.cvs[i].position - trunk.cvs[i - 1].position;
    EXPECT_NEAR(degrees_between(d, {0, 0, 1}), 30.0f, 0.01f);
    horizontal_sum += glm::vec3(d.x, d.y, 0.0f);
  }
  // It winds around its axis instead of leaning: the horizontal steps (nearly) cancel.
  EXPECT_LT(glm::length(horizontal_sum), 0.25f * p.scale * std::sin(30.0f * kPi / 180.0f));
}

TEST(WeberPenn, TaperAndFlareFollowThePaper) {
  WeberPennParams p = bundled_species_params("quaking_aspen");
  p.scale_v = 0.0f;
  p.trunk_scale_v = 0.0f;
  p.level[0].length_v = 0.0f;
  const float r0 = p.scale * p.level[0].length * p.ratio * p.trunk_scale;
  p.flare = 1.0f;
  p.level[0].taper = 0.0f;  // cylinder
  Tree tree = grow_tree(p, {.levels = 1, .leaves = false});
  const auto& cvs = tree.branches[0].cvs;
  EXPECT_NEAR(cvs.front().radius, r0 * (1.0f + 1.0f * 99.0f / 100.0f), 1e-5f);  // flare at z = 0
  EXPECT_NEAR(cvs.back().radius, r0, 1e-6f);
  EXPECT_GT(cvs.size(), std::size_t(p.level[0].curve_res) + 5);  // extra CVs resolve the flare

  p.flare = 0.0f;
  p.level[0].taper = 1.0f;  // cone to a point
  tree = grow_tree(p, {.levels = 1, .leaves = false});
  EXPECT_NEAR(tree.branches[0].cvs.front().radius, r0, 1e-6f);
  EXPECT_EQ(tree.branches[0].cvs.back().radius, 0.0f);

  p.level[0].taper = 2.5f;  // periodic spheres: many CVs, radii between 0.5 r0 and r0
  tree = grow_tree(p, {.levels = 1, .leaves = false});
  const auto& beads = tree.branches[0].cvs;
  EXPECT_GT(beads.size(), 40u);
  float smallest = r0;
  for (std::size_t i = 0; i + 1 < beads.size(); ++i) smallest = std::min(smallest, beads[i].radius);
  EXPECT_NEAR(smallest, 0.5f * r0, 0.05f * r0);
  EXPECT_EQ(tree.branches[0].lobes, p.lobes);
  EXPECT_EQ(tree.branches[0].lobe_depth, p.lobe_depth);
}

TEST(WeberPenn, ChildRadiusFollowsRatioPower) {
  WeberPennParams p = counting_params();
  const Tree tree = grow_tree(p, {.seed = 8, .levels = 2, .leaves = false});
  const Branch& trunk = tree.branches[0];
  const float r0 = p.scale * p.ratio * p.trunk_scale;
  const BranchCurve trunk_curve = make_curve(trunk.cvs);
  for (const Branch& b : tree.branches) {
    if (b.level != 1) continue;
    const float length = arc_length(make_curve(b.cvs));
    const float formula = r0 * std::pow(length / p.scale, p.ratio_power);
    const float cap = evaluate(trunk_curve, b.parent_u).radius;
    EXPECT_NEAR(b.cvs.front().radius, std::min(formula, cap), 0.02f * formula);
  }
}

TEST(WeberPenn, LeavesFollowTheirParameters) {
  WeberPennParams p = counting_params();
  p.leaf.down_angle = 50.0f;
  p.leaf.down_angle_v = 0.0f;
  p.leaf.quality = 1.0f;
  p.leaf.scale_v = 0.0f;
  const Tree tree = grow_tree(p, {.seed = 2, .levels = 3});
  ASSERT_FALSE(tree.leaves.empty());
  double expected = 0.0;
  for (const Branch& b : tree.branches)
    if (b.level == 2) expected += p.leaves * (0.5 + 0.5 * b.parent_u);  // ShapeRatio(4, offset / L_parent)
  EXPECT_NEAR(double(tree.leaves.size()), expected, 0.06 * expected);
  for (const Leaf& leaf : tree.leaves) {
    const glm::vec3 blade = leaf.orientation * glm::vec3(0, 0, 1);  // in the branch frame
    ASSERT_NEAR(degrees_between(blade, {0, 0, 1}), 50.0f, 0.01f);
    ASSERT_FLOAT_EQ(leaf.scale, p.leaf_scale);
  }
  EXPECT_EQ(tree.style.leaf_aspect, p.leaf_scale_x);

  p.leaf.scale_v = 0.5f;
  p.leaf.scale_length_power = 1.0f;
  const Tree varied = grow_tree(p, {.seed = 2, .levels = 3});
  float lo = 1e9f, hi = 0.0f;
  for (const Leaf& leaf : varied.leaves) {
    lo = std::min(lo, leaf.scale);
    hi = std::max(hi, leaf.scale);
    ASSERT_LE(leaf.scale, 1.5f * p.leaf_scale);
  }
  EXPECT_LT(lo, 0.6f * p.leaf_scale);
  EXPECT_GT(hi, 1.2f * p.leaf_scale);

  const Tree bare = grow_tree(p, {.seed = 2, .levels = 3, .leaves = false});
  EXPECT_TRUE(bare.leaves.empty());
}

TEST(WeberPenn, RejectsBadOptions) {
  const WeberPennParams p = bundled_species_params("black_tupelo");
  EXPECT_THROW(grow_tree(p, {.levels = 0}), InvalidParameter);
  EXPECT_THROW(grow_tree(p, {.levels = 10}), InvalidParameter);
  WeberPennParams bad = p;
  bad.level[1].curve_res = 0;
  EXPECT_THROW(grow_tree(bad), InvalidParameter);
  GrowOptions small;
  small.max_branches = 500;
  EXPECT_THROW(grow_tree(p, small), InvalidParameter);
  small.levels = 2;  // 1 trunk + 50 branches fit
  EXPECT_NO_THROW(grow_tree(p, small));
}

TEST(WeberPenn, CancellationStopsGrowing) {
  std::atomic<bool> cancel{true};
  Progress progress;
  progress.cancel = &cancel;
  GrowOptions options;
  options.progress = &progress;
  EXPECT_THROW(grow_tree(bundled_species_params("black_tupelo"), options), Cancelled);
}

}  // namespace
// Regression: Arbaro's tupelo with 1Branches 1e5 grew for minutes (quadratic appending)
// and was refused only once five million branches had been grown; the trunk's children are
// counted before anything is grown below them.
TEST(WeberPenn, ATreeThatCannotFitIsRefusedOnceItsTrunkChildrenAreCounted) {
  WeberPennParams params = bundled_species_params("black_tupelo");
  params.level[1].branches = 100000;
  try {
    (void)grow_tree(params, {.seed = 1});
    FAIL() << "grown";
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string(e.what()).find("the trunk's 100000 branches"), std::string::npos) << e.what();
  }
}

namespace {

// ---- Arbaro's extensions ----------------------------------------------------------------------

WeberPennParams arbaro(const std::string& params) {
  return species_params_from_arbaro_xml("<arbaro><species name='test'>" + params + "</species></arbaro>", "test.xml");
}

std::string param(const std::string& name, double value) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", value);
  return "<param name='" + name + "' value='" + buf + "'/>";
}

// A clump of grass-like stems, each with a short node at its top that carries a head of
// spikelets with leaves in fans at their tips.
std::string clump_params(int stems) {
  return param("Levels", 3) + param("Scale", 0.5) + param("BaseSize", 0.8) + param("Shape", 3) + param("Ratio", 0.006) +
         param("RatioPower", 0.5) + param("Flare", 0) + param("Leaves", -3) + param("LeafDistrib", 3) +
         param("LeafScale", 0.004) + param("0Branches", stems) + param("0BranchDist", 0.04) + param("0DownAngle", 8) +
         param("0DownAngleV", 25) + param("0Rotate", 137) + param("0RotateV", 40) + param("0CurveRes", 6) +
         param("0Curve", -4) + param("0CurveV", 20) + param("1Branches", 1) + param("1Length", 0.003) +
         param("1CurveRes", 1) + param("1DownAngle", 15) + param("2Branches", 24) + param("2Length", 15) +
         param("2LengthV", 5) + param("2CurveRes", 4) + param("2DownAngle", 35) + param("2DownAngleV", 20) +
         param("2SegSplits", 0.3) + param("2SplitAngle", 8) + param("3Rotate", 60) + param("3DownAngle", 20);
}

TEST(WeberPenn, AClumpGrowsOneStemForEachLevelZeroBranch) {
  const WeberPennParams p = arbaro(clump_params(19));
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    const Tree tree = grow_tree(p, {.seed = seed});
    expect_well_formed(tree, "clump");
    std::vector<std::size_t> roots;
    for (std::size_t i = 0; i < tree.branches.size(); ++i)
      if (tree.branches[i].parent == kNoParent) roots.push_back(i);
    ASSERT_EQ(roots.size(), 19u) << "seed " << seed;
    std::vector<int> children(tree.branches.size(), 0);
    for (const Branch& b : tree.branches)
      if (b.parent != kNoParent && !b.continues_parent) ++children[std::size_t(b.parent)];
    std::vector<float> leans;
    for (const std::size_t r : roots) {
      const Branch& stem = tree.branches[r];
      EXPECT_EQ(stem.level, 0);
      const glm::vec3 base = stem.cvs.front().position;
      EXPECT_EQ(base.z, 0.0f);
      EXPECT_LE(std::hypot(base.x, base.y), 0.04f + 1e-6f) << "0BranchDist";
      const float lean = degrees_between(stem.cvs[1].position - base, glm::vec3(0, 0, 1));
      EXPECT_LE(lean, 8.0f + 25.0f + 0.01f) << "0DownAngle ± 0DownAngleV";
      leans.push_back(lean);
      EXPECT_EQ(children[r], 1) << "each stem carries its 1Branches node";
    }
    EXPECT_GT(*std::max_element(leans.begin(), leans.end()) - *std::min_element(leans.begin(), leans.end()), 5.0f);
    const std::map<int, int> counts = count_per_level(tree);
    EXPECT_EQ(counts.at(0), 19);
    EXPECT_EQ(counts.at(1), 19);
    EXPECT_GT(counts.at(2), 19 * 10);
    ASSERT_FALSE(tree.leaves.empty());
    for (const Leaf& leaf : tree.leaves) EXPECT_EQ(tree.branches[leaf.branch].level, 2);
  }
  // Deterministic whatever the threads.
  Tree serial;
  tbb::task_arena(1).execute([&] { serial = grow_tree(p, {.seed = 5}); });
  EXPECT_TRUE(serial == grow_tree(p, {.seed = 5}));
  // One stem is the plain tree: no lean, no offset.
  const Tree one = grow_tree(arbaro(param("0Branches", 1) + param("Levels", 1)), {.seed = 5});
  ASSERT_EQ(one.branches.size(), 1u);
  EXPECT_EQ(one.branches[0].cvs.front().position, glm::vec3(0.0f));
  EXPECT_EQ(one.branches[0].cvs[1].position.x, 0.0f);
}

TEST(WeberPenn, AHandModelledTrunkCannotStandForSeveralStems) {
  Branch trunk;
  trunk.cvs = {{{0, 0, 0}, 0.1f}, {{0, 0, 2}, 0.05f}};
  try {
    grow_tree(arbaro(clump_params(4)), {.trunk = &trunk});
    FAIL() << "no exception";
  } catch (const InvalidParameter& e) {
    EXPECT_STREQ(e.what(), "grow: a hand-modelled trunk stands for the one stem, but 0Branches asks for 4 stems");
  }
}

// The offsets along the trunk where its children start, from their parent_u.
std::vector<float> trunk_child_offsets(const Tree& tree) {
  const BranchCurve trunk = make_curve(tree.branches[0].cvs);
  std::vector<float> offsets;
  for (const Branch& b : tree.branches)
    if (b.parent == 0 && !b.continues_parent) offsets.push_back(arc_length(trunk, 0.0f, b.parent_u));
  std::sort(offsets.begin(), offsets.end());
  return offsets;
}

TEST(WeberPenn, ABranchDistBelowOneGathersASegmentsChildrenTowardItsBase) {
  const std::string base = param("Levels", 2) + param("BaseSize", 0) + param("Flare", 0) + param("Scale", 10) +
                           param("0CurveRes", 5) + param("1Branches", 40) + param("1Length", 0.3);
  const float segment = 10.0f / 5.0f;
  for (const std::uint64_t seed : {1u, 2u}) {
    const std::vector<float> spread =
        trunk_child_offsets(grow_tree(arbaro(base + param("1BranchDist", 1)), {.seed = seed}));
    const std::vector<float> whorls =
        trunk_child_offsets(grow_tree(arbaro(base + param("1BranchDist", 0)), {.seed = seed}));
    const std::vector<float> half =
        trunk_child_offsets(grow_tree(arbaro(base + param("1BranchDist", 0.5)), {.seed = seed}));
    ASSERT_EQ(spread.size(), 40u);
    ASSERT_EQ(whorls.size(), 40u);
    // 0: every child at the base of its segment, so five whorls.
    for (const float o : whorls) EXPECT_NEAR(o, segment * std::round(o / segment), 1e-3f) << "seed " << seed;
    std::vector<float> distinct = whorls;
    distinct.erase(std::unique(distinct.begin(), distinct.end(), [](float a, float b) { return b - a < 1e-3f; }),
                   distinct.end());
    EXPECT_LE(distinct.size(), 5u);
    // 1: spread over the whole segment; 0.5: within its first half.
    float farthest_spread = 0.0f;
    for (const float o : spread) farthest_spread = std::max(farthest_spread, std::fmod(o, segment));
    EXPECT_GT(farthest_spread, 0.75f * segment);
    for (const float o : half) EXPECT_LE(std::fmod(o + 1e-4f, segment), 0.5f * segment + 1e-3f);
  }
}

float polyline_length(const Branch& b) {
  float length = 0.0f;
  for (std::size_t i = 1; i < b.cvs.size(); ++i) length += glm::length(b.cvs[i].position - b.cvs[i - 1].position);
  return length;
}

TEST(WeberPenn, CountsPerLevelFollowTheDistributionFormulas) {
  // Straight stems, no splits and no length variation, so every stem's length and offset
  // can be read back and each formula evaluated for it.
  const std::string params = param("Levels", 3) + param("Shape", 2) + param("BaseSize", 0.2) + param("Flare", 0) +
                             param("Scale", 12) + param("Ratio", 0.02) + param("Leaves", 9) + param("LeafDistrib", 4) +
                             param("LeafQuality", 0.8) + param("0CurveRes", 8) + param("1Branches", 30) +
                             param("1Length", 0.4) + param("1CurveRes", 6) + param("1DownAngle", 50) +
                             param("2Branches", 7) + param("2Length", 0.5) + param("2CurveRes", 3);
  for (const SpeciesSemantics semantics : {SpeciesSemantics::Arbaro, SpeciesSemantics::WeberPenn}) {
    WeberPennParams p = arbaro(params);
    p.semantics = semantics;
    double expected_children = 0.0, variance = 0.0, truncated_low = 0.0, truncated_high = 0.0;
    double expected_leaves = 0.0, leaf_variance = 0.0;
    int grown_children = 0, grown_leaves = 0;
    for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u, 6u}) {
      const Tree tree = grow_tree(p, {.seed = seed});
      const std::map<int, int> counts = count_per_level(tree);
      EXPECT_EQ(counts.at(1), 30) << "the trunk carries 1Branches";
      const float trunk_length = polyline_length(tree.branches[0]);
      std::vector<BranchCurve> curves;
      for (const Branch& b : tree.branches) curves.push_back(make_curve(b.cvs));
      for (const Branch& b : tree.branches) {
        if (b.level == 1) {
          // Level 1 stems: 2Branches · (0.2 + 0.8 · (L / L_parent) / 1Length) children.
          const double x = 7.0 * (0.2 + 0.8 * (polyline_length(b) / trunk_length) / 0.4);
          expected_children += x;
          variance += (x - std::floor(x)) * (1.0 - (x - std::floor(x)));
          truncated_low += std::floor(x - 1e-3);
          truncated_high += std::floor(x + 1e-3);
        } else if (b.level == 2) {
          // Leaves: Leaves · ShapeRatio(LeafDistrib 4, offset / L_parent) · LeafQuality.
          const Branch& parent = tree.branches[std::size_t(b.parent)];
          const double ratio = arc_length(curves[std::size_t(b.parent)], 0.0f, b.parent_u) / polyline_length(parent);
          const double x = 9.0 * (0.5 + 0.5 * ratio) * 0.8;
          expected_leaves += x;
          leaf_variance += (x - std::floor(x)) * (1.0 - (x - std::floor(x)));
        }
      }
      grown_children += counts.at(2);
      grown_leaves += int(tree.leaves.size());
    }
    const char* name = species_semantics_name(semantics);
    if (semantics == SpeciesSemantics::Arbaro) {
      // Arbaro's integer count: the floor of the formula, stem by stem.
      EXPECT_GE(grown_children, truncated_low) << name;
      EXPECT_LE(grown_children, truncated_high) << name;
    } else {
      EXPECT_NEAR(grown_children, expected_children, 4.0 * std::sqrt(variance) + 1.0) << name;
    }
    EXPECT_NEAR(grown_leaves, expected_leaves, 4.0 * std::sqrt(leaf_variance) + 1.0) << name;
  }
}

// World frame of each leaf: columns x (across the blade), y (its face), z (along it).
std::vector<glm::mat3> leaf_frames(const Tree& tree) {
  std::vector<BranchCurve> curves;
  for (const Branch& b : tree.branches) curves.push_back(make_curve(b.cvs));
  const std::vector<glm::vec3> initial = branch_initial_normals(tree, curves);
  std::vector<glm::mat3> out;
  for (const Leaf& leaf : tree.leaves) {
    const float u = leaf.u;
    const CurveFrame f = rotation_minimising_frames(curves[leaf.branch], std::span(&u, 1), initial[leaf.branch])[0];
    out.push_back(glm::mat3(f.normal, f.binormal, f.tangent) * glm::mat3_cast(leaf.orientation));
  }
  return out;
}

TEST(WeberPenn, AFanPutsItsLeavesAtEveryTipInOnePlane) {
  const std::string params = param("Levels", 2) + param("Leaves", -5) + param("LeafDistrib", 3) + param("LeafBend", 0) +
                             param("1Branches", 12) + param("1SegSplits", 0.4) + param("1SplitAngle", 20) +
                             param("1CurveRes", 5) + param("2Rotate", 80) + param("2RotateV", 0) +
                             param("2DownAngle", 0) + param("2DownAngleV", 0);
  const Tree tree = grow_tree(arbaro(params), {.seed = 3});
  std::vector<int> continued(tree.branches.size(), 0), leaves(tree.branches.size(), 0);
  for (const Branch& b : tree.branches)
    if (b.continues_parent) ++continued[std::size_t(b.parent)];
  for (const Leaf& leaf : tree.leaves) {
    ++leaves[leaf.branch];
    EXPECT_EQ(leaf.u, 1.0f);
    // Fanned about the branch frame's y axis: the blade stays in the x-z plane, at 0, ±16
    // and ±32 degrees (80 degrees shared by 5).
    const glm::vec3 along = glm::mat3_cast(leaf.orientation)[2];
    EXPECT_NEAR(along.y, 0.0f, 1e-5f);
    const float angle = std::atan2(along.x, along.z) * 180.0f / kPi;
    EXPECT_NEAR(std::abs(angle), 16.0f * std::round(std::abs(angle) / 16.0f), 1e-3f);
    EXPECT_LE(std::abs(angle), 32.0f + 1e-3f);
  }
  int tips = 0, splits = 0;
  for (std::size_t i = 0; i < tree.branches.size(); ++i) {
    if (tree.branches[i].level != 1) continue;
    if (continued[i] == 0) {
      ++tips;
      EXPECT_EQ(leaves[i], 5) << "every tip, clones too, carries round(|Leaves|) leaves";
    } else {
      ++splits;
      EXPECT_EQ(leaves[i], 0);
    }
  }
  EXPECT_GT(splits, 0);
  EXPECT_EQ(int(tree.leaves.size()), 5 * tips);
}

TEST(WeberPenn, LeafBendTurnsLeavesOutwardAndTowardTheLight) {
  const std::string params = param("Levels", 3) + param("Leaves", 12) + param("1Branches", 20) + param("2Branches", 8) +
                             param("1DownAngle", 70) + param("2DownAngle", 50) + param("3DownAngle", 60) +
                             param("3Rotate", 137);
  const auto mean_up_and_out = [&](float bend) {
    WeberPennParams p = arbaro(params);
    p.leaf.bend = bend;
    const Tree tree = grow_tree(p, {.seed = 4});
    const std::vector<glm::mat3> frames = leaf_frames(tree);
    std::vector<BranchCurve> curves;
    for (const Branch& b : tree.branches) curves.push_back(make_curve(b.cvs));
    double up = 0.0, out = 0.0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const glm::vec3 face = frames[k][1];
      const glm::vec3 at = evaluate_position(curves[tree.leaves[k].branch], tree.leaves[k].u);
      const glm::vec2 radial = glm::normalize(glm::vec2(at.x, at.y));
      up += face.z;
      out += face.x * radial.x + face.y * radial.y;
    }
    return std::pair(up / double(frames.size()), out / double(frames.size()));
  };
  const auto [up0, out0] = mean_up_and_out(0.0f);
  const auto [up_half, out_half] = mean_up_and_out(0.5f);
  const auto [up1, out1] = mean_up_and_out(1.0f);
  EXPECT_LT(std::abs(up0), 0.15);  // stems alone leave the faces every way
  EXPECT_GT(up_half, up0 + 0.1);
  EXPECT_GT(up1, up_half);
  EXPECT_GT(out_half, out0 + 0.1);
  // Arbaro's second turn, about the blade's width, lifts the face further and takes back
  // some of the first turn's outward heading: at 1 the faces point up, not out.
  EXPECT_GT(up1, 0.4);
  EXPECT_LT(std::abs(out1), out_half);
}

TEST(WeberPenn, LeafStemLenAndSmoothTravelWithTheTree) {
  WeberPennParams p =
      arbaro(param("Levels", 3) + param("Leaves", 4) + param("LeafStemLen", -0.4) + param("Smooth", 0.5));
  Tree tree = grow_tree(p, {.seed = 1, .levels = 2});
  EXPECT_EQ(tree.style.leaf_stalk, -0.4f);
  // Arbaro smooths levels up to int(Levels · Smooth) = 1: levels 0 and 1 of the 3.
  EXPECT_EQ(grow_tree(p, {.seed = 1}).style.smooth_levels, 2);
  p.smooth = 0.2f;
  EXPECT_EQ(grow_tree(p, {.seed = 1}).style.smooth_levels, 0);
  p.smooth = 0.7f;  // int(2.1) = 2: every level of three
  EXPECT_EQ(grow_tree(p, {.seed = 1}).style.smooth_levels, 255);
  EXPECT_EQ(grow_tree(bundled_species_params("quaking_aspen"), {.seed = 1}).style.smooth_levels, 255);
  EXPECT_EQ(grow_tree(bundled_species_params("quaking_aspen"), {.seed = 1}).style.leaf_stalk, 0.0f);
}

TEST(WeberPenn, ArbaroSemanticsMakeConicalAPoint) {
  WeberPennParams p;
  EXPECT_FLOAT_EQ(shape_ratio(0, 0.25f, p), 0.4f);  // the paper: 0.2 + 0.8 r
  p.semantics = SpeciesSemantics::Arbaro;
  EXPECT_FLOAT_EQ(shape_ratio(0, 0.25f, p), 0.25f);
  EXPECT_FLOAT_EQ(shape_ratio(4, 0.25f, p), 0.625f);  // the other shapes are the same
}

std::uint64_t fnv1a(std::span<const std::byte> bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const std::byte b : bytes) h = (h ^ std::uint64_t(b)) * 0x100000001b3ull;
  return h;
}

TEST(WeberPenn, ThePresetsGrowTheBytesTheyGrewBeforeArbarosExtensions) {
  // Regression: the bundled species keep the paper's semantics and defaults, so adding
  // Arbaro's parameters left every byte of their trees as it was (hashes of seed 1).
  const std::pair<const char*, std::uint64_t> expected[] = {{"black_tupelo", 0x099f6e656c4936a3ull},
                                                            {"ca_black_oak", 0xdb3d78f087c3b4f6ull},
                                                            {"quaking_aspen", 0xd1963549633c429bull},
                                                            {"weeping_willow", 0x2e82b8636d8f6cabull}};
  for (const auto& [name, hash] : expected)
    EXPECT_EQ(fnv1a(encode_tree(grow_tree(bundled_species_params(name), {.seed = 1}))), hash) << name;
}

}  // namespace
}  // namespace treekit
