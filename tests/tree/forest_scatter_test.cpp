#include "treekit/tree/forest_scatter.h"

#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "test_trees.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/forest.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/weber_penn.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

ScatterArea rectangle(double x0, double y0, double x1, double y1) {
  ScatterArea a;
  a.min = {x0, y0};
  a.max = {x1, y1};
  return a;
}

std::vector<glm::dvec2> positions(const ScatterResult& r) {
  std::vector<glm::dvec2> p;
  for (const ScatteredTree& t : r.trees) p.push_back(t.position);
  return p;
}

double brute_force_min_distance(const std::vector<glm::dvec2>& p) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j) best = std::min(best, glm::distance(p[i], p[j]));
  return best;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string replace_all(const std::string& s, const std::string& from, const std::string& to) {
  std::string out;
  for (std::size_t pos = 0;;) {
    const std::size_t at = s.find(from, pos);
    if (at == std::string::npos) return out.append(s, pos, std::string::npos);
    out.append(s, pos, at - pos).append(to);
    pos = at + from.size();
  }
}

const std::vector<double> kOne{1.0};

TEST(ForestScatter, EveryPairIsAtLeastTheSpacingApart) {
  ForestScatterOptions o;
  o.density_per_hectare = 600;
  o.min_spacing = 2.5;  // covers 0.29 of the ground: the darts must be refused often
  const ScatterResult r = scatter_trees(rectangle(0, 0, 60, 60), kOne, o);
  ASSERT_EQ(r.trees.size(), 216u);
  const std::vector<glm::dvec2> p = positions(r);
  // Checked as the forest file stores them: in floats.
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      const glm::vec2 a(p[i]), b(p[j]);
      ASSERT_GE(glm::distance(glm::dvec2(a), glm::dvec2(b)), 2.5) << i << ", " << j;
    }
  EXPECT_DOUBLE_EQ(r.min_distance, brute_force_min_distance(p));
  EXPECT_LT(r.min_distance, 2.7);  // blue noise packs pairs near the spacing, not far apart
}

TEST(ForestScatter, AchievedDensityMatchesTheRequestOverALargeArea) {
  ForestScatterOptions o;
  o.density_per_hectare = 250;
  const ScatterResult r = scatter_trees(rectangle(-250, -250, 250, 250), kOne, o);  // 25 ha
  EXPECT_EQ(r.requested, 6250u);
  // Stated tolerance: 1% overall (the count is exact below saturation) and 10% per quarter.
  EXPECT_NEAR(r.achieved_density_per_hectare(), 250.0, 2.5);
  int quarter[4] = {};
  for (const ScatteredTree& t : r.trees) ++quarter[(t.position.x > 0) + 2 * (t.position.y > 0)];
  for (int q : quarter) EXPECT_NEAR(q, 6250 / 4.0, 6250 / 40.0);
  for (const ScatteredTree& t : r.trees) {
    ASSERT_GE(t.position.x, -250);
    ASSERT_LE(t.position.x, 250);
    ASSERT_GE(t.position.y, -250);
    ASSERT_LE(t.position.y, 250);
  }
}

TEST(ForestScatter, ReachesTheCountCloseToSaturation) {
  ForestScatterOptions o;
  o.min_spacing = 4.0;
  o.density_per_hectare = 0.45 * 4.0 / (3.14159265 * 16.0) * 1e4;  // 45% of the ground covered
  const ScatterResult r = scatter_trees(rectangle(0, 0, 200, 200), kOne, o);
  EXPECT_GE(double(r.trees.size()), 0.99 * double(r.requested));
  EXPECT_GE(r.min_distance, 4.0);
}

TEST(ForestScatter, TreesStandInsideAConcavePolygonOnly) {
  ScatterArea l;  // an L: the square [0, 100]^2 without its upper right quarter
  l.polygon = {{0, 0}, {100, 0}, {100, 50}, {50, 50}, {50, 100}, {0, 100}};
  ForestScatterOptions o;
  o.density_per_hectare = 800;
  const ScatterResult r = scatter_trees(l, kOne, o);
  EXPECT_DOUBLE_EQ(r.area_m2, 7500.0);
  EXPECT_EQ(r.trees.size(), 600u);
  int upper_left = 0;
  for (const ScatteredTree& t : r.trees) {
    const glm::dvec2 p = t.position;
    ASSERT_TRUE(p.x >= 0 && p.x <= 100 && p.y >= 0 && p.y <= 100) << p.x << ", " << p.y;
    ASSERT_FALSE(p.x > 50 && p.y > 50) << p.x << ", " << p.y;
    upper_left += p.x < 50 && p.y > 50;
  }
  EXPECT_NEAR(upper_left, 200, 30);  // a third of the L
}

TEST(ForestScatter, ADensityMapEmptiesItsBlackRegionAndScalesTheRest) {
  DensityMap map;  // three columns over x in [0, 300]: none, half, full density
  map.width = 3;
  map.height = 1;
  map.values = {0.0f, 0.5f, 1.0f};
  ForestScatterOptions o;
  o.density_per_hectare = 1000;
  o.density_map = &map;
  const ScatterResult r = scatter_trees(rectangle(0, 0, 300, 100), kOne, o);
  EXPECT_EQ(r.requested, 1500u);  // 1000/ha × 3 ha × the map's mean, 0.5
  int column[3] = {};
  for (const ScatteredTree& t : r.trees) ++column[std::min(2, int(t.position.x / 100.0))];
  EXPECT_EQ(column[0], 0);
  EXPECT_NEAR(double(column[1]) / double(column[2]), 0.5, 0.08);
  EXPECT_EQ(column[1] + column[2], 1500);
}

TEST(ForestScatter, ADensityMapOverAPolygonCountsOnlyWhatTheMapAllowsInside) {
  DensityMap map;  // 2 x 2 over [0, 200]^2, row 0 at the top: only the lower left is white
  map.width = 2;
  map.height = 2;
  map.values = {0.0f, 0.0f, 1.0f, 0.0f};
  ScatterArea triangle;  // covers the whole lower left quarter and half of the two beside it
  triangle.polygon = {{0, 0}, {200, 0}, {0, 200}};
  ForestScatterOptions o;
  o.density_per_hectare = 500;
  o.density_map = &map;
  const ScatterResult r = scatter_trees(triangle, kOne, o);
  EXPECT_NEAR(r.expected, 500.0, 1.0);  // 1 ha of white inside the triangle
  for (const ScatteredTree& t : r.trees) {
    ASSERT_LT(t.position.x, 100.0);  // a pixel owns its left and top edges
    ASSERT_LE(t.position.y, 100.0);
  }
}

TEST(ForestScatter, WeightsHeadingsAndJitter) {
  const std::vector<double> weights{3.0, 1.0};
  ForestScatterOptions o;
  o.density_per_hectare = 400;
  o.scale_jitter = 0.2;
  const ScatterResult r = scatter_trees(rectangle(0, 0, 200, 200), weights, o);
  ASSERT_EQ(r.trees.size(), 1600u);
  int first = 0;
  double heading_sum = 0;
  for (const ScatteredTree& t : r.trees) {
    first += t.source == 0;
    ASSERT_LT(t.source, 2u);
    ASSERT_GE(t.scale, 0.8f);
    ASSERT_LE(t.scale, 1.2f);
    ASSERT_GE(t.heading_degrees, 0.0f);
    ASSERT_LT(t.heading_degrees, 360.0f);
    heading_sum += t.heading_degrees;
  }
  EXPECT_NEAR(first, 1200, 60);
  EXPECT_NEAR(heading_sum / 1600.0, 180.0, 12.0);
  std::set<float> scales;
  for (const ScatteredTree& t : r.trees) scales.insert(t.scale);
  EXPECT_GT(scales.size(), 1000u);
  o.random_heading = false;
  o.scale_jitter = 0.0;
  for (const ScatteredTree& t : scatter_trees(rectangle(0, 0, 200, 200), weights, o).trees) {
    ASSERT_EQ(t.heading_degrees, 0.0f);
    ASSERT_EQ(t.scale, 1.0f);
  }
}

TEST(ForestScatter, SameSeedSamePointsAndAnotherSeedOthers) {
  ForestScatterOptions o;
  o.density_per_hectare = 300;
  const auto a = positions(scatter_trees(rectangle(0, 0, 100, 100), kOne, o));
  const auto b = positions(scatter_trees(rectangle(0, 0, 100, 100), kOne, o));
  EXPECT_EQ(a, b);
  o.seed = 2;
  const auto c = positions(scatter_trees(rectangle(0, 0, 100, 100), kOne, o));
  EXPECT_NE(a, c);
}

TEST(ForestScatter, MinPairDistanceIsExact) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<glm::dvec2> p;
    const int n = 2 + trial * 37;
    for (int i = 0; i < n; ++i) {
      // Clusters, lines and a long thin box: the cases a fixed grid gets wrong.
      if (trial % 3 == 0)
        p.emplace_back(u(rng) * 1000.0, u(rng) * 0.5);
      else if (trial % 3 == 1)
        p.emplace_back(u(rng) < 0.5 ? u(rng) : 500 + u(rng), u(rng) * 80.0);
      else
        p.emplace_back(u(rng) * 30.0, u(rng) * 30.0);
    }
    EXPECT_DOUBLE_EQ(min_pair_distance(p), brute_force_min_distance(p)) << trial;
  }
  EXPECT_TRUE(std::isinf(min_pair_distance(std::vector<glm::dvec2>{{1, 1}})));
}

std::string scatter_error(const ScatterArea& area, const ForestScatterOptions& o,
                          const std::vector<double>& weights = kOne) {
  try {
    scatter_trees(area, weights, o);
  } catch (const InvalidParameter& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(ForestScatter, RefusesBadInputNamingTheField) {
  const ScatterArea square = rectangle(0, 0, 100, 100);
  ForestScatterOptions o;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(scatter_error(rectangle(0, 0, nan, 100), o), HasSubstr("forest: area max x: nan is not a finite number"));
  EXPECT_THAT(scatter_error(rectangle(0, 0, 0, 100), o), HasSubstr("forest: area: max x (0) must be greater"));
  ScatterArea two;
  two.polygon = {{0, 0}, {1, 1}};
  EXPECT_THAT(scatter_error(two, o), HasSubstr("forest: polygon: 2 points; a polygon needs at least 3"));
  ScatterArea bowtie;
  bowtie.polygon = {{0, 0}, {100, 100}, {100, 0}, {0, 100}};
  EXPECT_THAT(scatter_error(bowtie, o), HasSubstr("crosses edge"));
  ScatterArea folded;  // a spike that doubles back along itself
  folded.polygon = {{0, 0}, {100, 0}, {100, 100}, {50, 100}, {50, 150}, {50, 120}};
  EXPECT_THAT(scatter_error(folded, o), HasSubstr("crosses edge"));
  ScatterArea nan_point;
  nan_point.polygon = {{0, 0}, {100, nan}, {0, 100}};
  EXPECT_THAT(scatter_error(nan_point, o), HasSubstr("forest: polygon point 1 y: nan is not a finite number"));

  for (double d : {0.0, -5.0}) {
    o.density_per_hectare = d;
    EXPECT_THAT(scatter_error(square, o), HasSubstr("forest: density: ")) << d;
  }
  o.density_per_hectare = nan;
  EXPECT_THAT(scatter_error(square, o), HasSubstr("forest: density: nan is not a finite number"));
  o.density_per_hectare = 20'000;  // two a square metre
  EXPECT_THAT(scatter_error(square, o), HasSubstr("over 10000 trees/ha"));
  o.min_spacing = 0.5;  // ... which a spacing of half a metre allows
  EXPECT_EQ(scatter_error(square, o), "(accepted)");
  o.min_spacing = 3.0;
  o.density_per_hectare = 1000;
  EXPECT_THAT(scatter_error(square, o), HasSubstr("cannot stand 3 m apart: at most about 707"));
  o.min_spacing = -1.0;
  EXPECT_THAT(scatter_error(square, o), HasSubstr("forest: spacing: -1 m must not be negative"));
  o.min_spacing = nan;
  EXPECT_THAT(scatter_error(square, o), HasSubstr("forest: spacing: nan"));
  o.min_spacing.reset();
  o.density_per_hectare = 100;
  EXPECT_THAT(scatter_error(rectangle(0, 0, 5, 5), o), HasSubstr("forest: area: 25 m² is too small for one tree"));
  o.scale_jitter = 1.5;
  EXPECT_THAT(scatter_error(square, o), HasSubstr("forest: scale jitter: 1.5 is outside [0, 0.9]"));
  o.scale_jitter = 0;
  EXPECT_THAT(scatter_error(square, o, {1.0, 0.0}), HasSubstr("forest: weight 1: 0 must be positive"));
  o.max_instances = 50;
  EXPECT_THAT(scatter_error(square, o), HasSubstr("more than the accepted 50"));
  o.max_instances = 1000;
  DensityMap black;
  black.width = black.height = 1;
  black.values = {0.0f};
  o.density_map = &black;
  EXPECT_THAT(scatter_error(square, o), HasSubstr("forest: density map: is black everywhere"));
}

TEST(DensityMapFile, ReadsAsciiAndBinaryPgm) {
  const DensityMap ascii = density_map_from_pgm("P2\n# a comment\n3 2\n4\n0 1 2\n3 4 4\n", "a.pgm");
  ASSERT_EQ(ascii.width, 3u);
  ASSERT_EQ(ascii.height, 2u);
  EXPECT_EQ(ascii.values, (std::vector<float>{0.0f, 0.25f, 0.5f, 0.75f, 1.0f, 1.0f}));
  std::string wide = "P5 2 1 65535\n";
  wide += std::string("\xff\xff\x80\x00", 4);
  EXPECT_EQ(density_map_from_pgm(wide).values, (std::vector<float>{1.0f, float(32768.0 / 65535.0)}));
  DensityMap m;
  m.width = 2;
  m.height = 2;
  m.values = {0.0f, 1.0f, 0.2f, 0.6f};
  const DensityMap back = density_map_from_pgm(density_map_to_pgm(m));
  ASSERT_EQ(back.values.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_NEAR(back.values[i], m.values[i], 0.5 / 255.0);
}

TEST(DensityMapFile, RefusesBadFilesNamingTheField) {
  const auto error_of = [](std::string_view bytes) {
    try {
      density_map_from_pgm(bytes, "m.pgm");
    } catch (const FileError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_THAT(error_of("P6\n1 1\n255\n..."), HasSubstr("m.pgm: magic: not a PGM greymap"));
  EXPECT_THAT(error_of("P5\n0 1\n255\n"), HasSubstr("m.pgm: width: must be at least 1"));
  EXPECT_THAT(error_of("P5\n99999 1\n255\n"), HasSubstr("m.pgm: width: over the accepted"));
  EXPECT_THAT(error_of("P5\n4 4\n255\nab"), HasSubstr("m.pgm: pixels: 16 pixels need 16 bytes, 2 follow"));
  EXPECT_THAT(error_of("P2\n2 1\n9\n3 12\n"), HasSubstr("m.pgm: pixel 1: over maxval 9"));
  EXPECT_THAT(error_of("P2\n2 1\n9\n3 x\n"), HasSubstr("m.pgm: pixel 1: expected a whole number"));
  EXPECT_THAT(error_of("P5\n1 1\n70000\n"), HasSubstr("m.pgm: maxval: over the accepted 65535"));
}

class ForestBuildFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit-forest-scatter-test-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

ForestBuildOptions small_forest_options() {
  ForestBuildOptions o;
  o.scatter.density_per_hectare = 300;
  o.variants = 3;
  o.levels = 2;  // lighter trees; the variants differ all the same
  return o;
}

TEST_F(ForestBuildFiles, VariantsAreDistinctFilesThatInstancesShare) {
  const fs::path out = dir_ / "grove.forest.json";
  const std::vector<ForestInput> inputs{{{}, "black_tupelo", 1.0}, {{}, "quaking_aspen", 1.0}};
  const ForestBuild b = build_forest(rectangle(0, 0, 60, 60), inputs, out, small_forest_options());
  ASSERT_EQ(b.sources.size(), 6u);
  EXPECT_EQ(b.grown, 6u);
  std::set<std::string> contents;
  for (const char* species : {"black_tupelo", "quaking_aspen"})
    for (int k = 1; k <= 3; ++k) {
      const fs::path file = dir_ / "grove.forest.trees" / (std::string(species) + "_s" + std::to_string(k) + ".tree");
      ASSERT_TRUE(fs::is_regular_file(file)) << file;
      contents.insert(slurp(file));
    }
  EXPECT_EQ(contents.size(), 6u) << "every variant is a tree of its own";
  // Variant k is the tree grow writes with seed k.
  GrowOptions g;
  g.seed = 2;
  g.levels = 2;
  const std::vector<std::byte> grown = encode_tree(grow_tree(bundled_species_params("quaking_aspen"), g));
  EXPECT_EQ(slurp(dir_ / "grove.forest.trees/quaking_aspen_s2.tree"),
            std::string(reinterpret_cast<const char*>(grown.data()), grown.size()));

  const Forest f = read_forest(out);
  ASSERT_EQ(f.instances.size(), 108u);
  std::map<std::string, int> uses;
  for (const ForestInstance& i : f.instances) ++uses[i.tree.generic_string()];
  EXPECT_EQ(uses.size(), 6u);
  for (const auto& [tree, n] : uses) {
    EXPECT_THAT(tree, ::testing::StartsWith("grove.forest.trees/")) << "relative to the forest file";
    EXPECT_GT(n, 5) << tree;
  }
  const LoadedForest lf = load_forest(out);
  EXPECT_EQ(lf.trees.size(), 6u) << "each variant file read once";
}

TEST_F(ForestBuildFiles, TheForestLoadsAndPoses) {
  const fs::path trees = dir_ / "trees";
  fs::create_directories(trees);
  write_tree(testing::make_test_tree(), trees / "a.tree");
  const fs::path out = dir_ / "out" / "plot.forest.json";
  fs::create_directories(out.parent_path());
  const std::vector<ForestInput> inputs{{trees / "a.tree", "", 2.0}, {{}, "quaking_aspen", 1.0}};
  ForestBuildOptions o = small_forest_options();
  o.variants = 1;
  o.scatter.scale_jitter = 0.1;
  const ForestBuild b = build_forest(rectangle(0, 0, 40, 40), inputs, out, o);
  const LoadedForest lf = load_forest(out);
  ASSERT_EQ(lf.forest.instances.size(), b.scatter.trees.size());
  ASSERT_EQ(lf.trees.size(), 2u);
  for (std::size_t i = 0; i < lf.forest.instances.size(); ++i) {
    const Placement& p = lf.forest.instances[i].placement;
    EXPECT_EQ(p.translation.z, 0.0f);
    EXPECT_EQ(double(p.translation.x), b.scatter.trees[i].position.x);
    EXPECT_NEAR(p.scale, 1.0f, 0.1001f);
  }
  const ForceField field = read_forces(fs::path(TREEKIT_REFERENCE_DIR) / ".." / "forces" / "breeze.json");
  std::vector<PosedFrame> frames;
  pose_forest(lf, field, 1.5, frames);
  ASSERT_EQ(frames.size(), lf.forest.instances.size());
  bool moved = false;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Tree& rest = lf.trees[lf.instance_tree[i]];
    ASSERT_EQ(frames[i].bends.size(), rest.branches.size());
    for (const glm::vec3& bend : frames[i].bends) moved = moved || glm::length(bend) > 0.0f;
  }
  EXPECT_TRUE(moved) << "the breeze bends the scattered trees";
}

TEST_F(ForestBuildFiles, TreeFilesAreReferencedRelativeToTheForestFolder) {
  fs::create_directories(dir_ / "trees");
  fs::create_directories(dir_ / "out");
  write_tree(testing::make_test_tree(), dir_ / "trees" / "a.tree");
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_);
  const std::vector<ForestInput> inputs{{"trees/a.tree", "", 1.0}};
  std::vector<ForestSource> s;
  try {
    s = forest_sources(inputs, "out/f.forest.json");
    ForestBuildOptions o;
    o.scatter.density_per_hectare = 100;
    build_forest(rectangle(0, 0, 50, 50), inputs, "out/f.forest.json", o);
  } catch (...) {
    fs::current_path(cwd);
    throw;
  }
  fs::current_path(cwd);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].reference.generic_string(), "../trees/a.tree");
  EXPECT_FALSE(fs::exists(dir_ / "out" / "f.forest.trees")) << "no variant folder without species";
  const LoadedForest lf = load_forest(dir_ / "out" / "f.forest.json");
  ASSERT_EQ(lf.tree_paths.size(), 1u);
  EXPECT_TRUE(fs::equivalent(lf.tree_paths[0], dir_ / "trees" / "a.tree"));
}

TEST_F(ForestBuildFiles, SameSeedSameBytesOnAnyThreadCountAnotherSeedOthers) {
  const std::vector<ForestInput> inputs{{{}, "black_tupelo", 2.0}, {{}, "ca_black_oak", 1.0}};
  const auto build = [&](const std::string& name, std::uint64_t seed, int threads) {
    const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
    ForestBuildOptions o = small_forest_options();
    o.variants = 2;
    o.scatter.seed = seed;
    o.scatter.scale_jitter = 0.15;
    const fs::path out = dir_ / (name + ".forest.json");
    build_forest(rectangle(0, 0, 50, 50), inputs, out, o);
    std::string all = slurp(out);
    for (const char* v : {"black_tupelo_s1", "black_tupelo_s2", "ca_black_oak_s1", "ca_black_oak_s2"})
      all += slurp(dir_ / (name + ".forest.trees") / (std::string(v) + ".tree"));
    return all;
  };
  const std::string a = build("a", 7, 1), b = build("b", 7, 8);
  // The files differ only in the folder name they reference.
  EXPECT_EQ(a, replace_all(b, "b.forest.trees", "a.forest.trees"));
  const std::string c = build("c", 8, 2);
  const std::string c_forest = replace_all(slurp(dir_ / "c.forest.json"), "c.forest.trees", "a.forest.trees");
  EXPECT_NE(slurp(dir_ / "a.forest.json"), c_forest);
  EXPECT_EQ(a.substr(a.size() - 1000), c.substr(c.size() - 1000)) << "the variants do not depend on the seed";
}

TEST_F(ForestBuildFiles, BadInputWritesNothing) {
  const fs::path out = dir_ / "g.forest.json";
  const auto error_of = [&](const std::vector<ForestInput>& inputs, std::uint32_t variants = 1) {
    ForestBuildOptions o;
    o.variants = variants;
    try {
      build_forest(rectangle(0, 0, 100, 100), inputs, out, o);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_THAT(error_of({{{}, "black_tupleo", 1.0}}),
              HasSubstr("unknown species 'black_tupleo' (known: black_tupelo, ca_black_oak, quaking_aspen, "
                        "weeping_willow; did you mean black_tupelo?)"));
  EXPECT_THAT(error_of({{dir_ / "missing.tree", "", 1.0}}), HasSubstr("missing.tree: cannot open"));
  EXPECT_THAT(error_of({{dir_, "", 1.0}}), HasSubstr("is a folder"));
  EXPECT_THAT(error_of({{{}, "quaking_aspen", 1.0}}, 0), HasSubstr("forest: variants: 0 is outside [1, 100]"));
  EXPECT_THAT(error_of({{{}, "quaking_aspen", 1.0}}, 101), HasSubstr("forest: variants: 101 is outside [1, 100]"));
  EXPECT_THAT(error_of({{{}, "quaking_aspen", 1.0}, {{}, "quaking_aspen", 2.0}}), HasSubstr("given twice"));
  EXPECT_THAT(error_of({{{}, "quaking_aspen", -1.0}}), HasSubstr("weight: -1 must be positive"));
  EXPECT_THAT(error_of({}), HasSubstr("give at least one tree file or species"));
  std::ofstream(dir_ / "bad.json") << R"({"params": {"Levels": 42}})";
  EXPECT_THAT(error_of({{dir_ / "bad.json", "", 1.0}}), HasSubstr("bad.json"));
  EXPECT_THAT(error_of({{{}, (dir_ / "bad.json").string(), 1.0}}), HasSubstr("bad.json: param Levels"));
  // The forest file's name is a folder: refused before the variant folder is made.
  fs::create_directories(out);
  EXPECT_THAT(error_of({{{}, "quaking_aspen", 1.0}}), HasSubstr("g.forest.json"));
  fs::remove(out);
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(dir_)) left.push_back(e.path().filename().string());
  EXPECT_EQ(left, std::vector<std::string>{"bad.json"});
}

}  // namespace
}  // namespace treekit
