#include "treekit/tree/weber_penn.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <tbb/task_arena.h>
#include <glm/geometric.hpp>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/species_params.h"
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
    ASSERT_LE(b.cvs.front().radius, at.radius) << what << " branch " << i;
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

}  // namespace treekit
