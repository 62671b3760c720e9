// treekit forest end to end: a scattered grove of variants that loads and poses, the same
// bytes for the same seed, and bad input refused in one line with nothing written.

#include <sys/stat.h>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "run_cli.h"
#include "test_trees.h"
#include "treekit/tree/forest.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::line_count;
using testing::run_treekit;
using testing::shell_quote;
using testing::slurp;

class ForestCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_forest_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string arg(const std::string& name) const { return shell_quote(path(name)); }
  std::set<std::string> listing() const {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.insert(e.path().filename().string());
    return names;
  }
  // Non-zero exit, one line on stderr naming `expect`, and the folder as it was.
  void expect_refused(const std::string& args, const std::string& expect) {
    const std::set<std::string> before = listing();
    const auto r = run_treekit("forest " + args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_EQ(line_count(r.err), 1) << args << "\n" << r.err;
    EXPECT_THAT(r.err, HasSubstr(expect)) << args;
    EXPECT_EQ(listing(), before) << args << ": nothing may be written";
  }
  fs::path dir_;
};

TEST_F(ForestCli, ScattersVariantsThatLoadAndPose) {
  const auto r = run_treekit(
      "forest --species black_tupelo:2 --species quaking_aspen --variants 2 --levels 2 "
      "--area 40,30 --density 200 --scale-jitter 0.1 -o " +
      arg("grove.forest.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(line_count(r.out), 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("24 instances of 2 species in 4 tree files (4 grown), 1200 m2, 200 trees/ha"));
  EXPECT_THAT(r.out, HasSubstr("closest pair"));
  for (const char* v : {"black_tupelo_s1", "black_tupelo_s2", "quaking_aspen_s1", "quaking_aspen_s2"})
    EXPECT_TRUE(fs::is_regular_file(dir_ / "grove.forest.trees" / (std::string(v) + ".tree"))) << v;
  const LoadedForest lf = load_forest(dir_ / "grove.forest.json");
  EXPECT_EQ(lf.forest.instances.size(), 24u);
  EXPECT_LE(lf.trees.size(), 4u);
  const std::string breeze = std::string(TREEKIT_REFERENCE_DIR) + "/../forces/breeze.json";
  fs::create_directories(dir_ / "posed");
  const auto pose = run_treekit("pose " + arg("grove.forest.json") + " --forces " + shell_quote(breeze) +
                                " --time 1 -o " + arg("posed/grove.forest.json"));
  ASSERT_EQ(pose.exit_code, 0) << pose.err;
  EXPECT_EQ(read_forest(dir_ / "posed/grove.forest.json").instances.size(), 24u);
}

TEST_F(ForestCli, SameSeedSameBytesAnotherSeedOthers) {
  const auto run = [&](const std::string& folder, int seed) {
    fs::create_directories(dir_ / folder);
    const auto r = run_treekit("forest --species ca_black_oak --variants 2 --levels 2 --area 50,50 --seed " +
                               std::to_string(seed) + " -o " + arg(folder + "/f.forest.json"));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return slurp(dir_ / folder / "f.forest.json") + slurp(dir_ / folder / "f.forest.trees/ca_black_oak_s1.tree") +
           slurp(dir_ / folder / "f.forest.trees/ca_black_oak_s2.tree");
  };
  const std::string a = run("a", 3), b = run("b", 3), c = run("c", 4);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

TEST_F(ForestCli, TreeFilesAreReferencedFromTheForestFolderAndADensityMapIsHonoured) {
  fs::create_directories(dir_ / "trees");
  fs::create_directories(dir_ / "out");
  write_tree(testing::make_test_tree(), dir_ / "trees" / "a.tree");
  // Two columns over x in [0, 100]: the left one black.
  std::ofstream(dir_ / "half.pgm") << "P2\n2 1\n255\n0 255\n";
  // Relative names, as a user types them, from the folder above both.
  const std::string command = "cd " + shell_quote(dir_.string()) + " && " + shell_quote(TREEKIT_CLI) +
                              " forest --tree trees/a.tree --area 0,0,100,50 --density 300 --density-map half.pgm "
                              "-o out/f.forest.json";
  const auto r = testing::run_program("/bin/sh", "-c " + shell_quote(command));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("75 instances of 1 tree file in 1 tree file (0 grown), 5000 m2, 150 trees/ha (150 "
                               "asked, 300 where the map is white)"));
  const Forest f = read_forest(dir_ / "out/f.forest.json");
  ASSERT_EQ(f.instances.size(), 75u);
  for (const ForestInstance& i : f.instances) {
    EXPECT_EQ(i.tree.generic_string(), "../trees/a.tree");
    EXPECT_GE(i.placement.translation.x, 50.0f);
  }
  EXPECT_FALSE(fs::exists(dir_ / "out/f.forest.trees")) << "nothing grown, no variant folder";
  EXPECT_EQ(load_forest(dir_ / "out/f.forest.json").trees.size(), 1u);
}

TEST_F(ForestCli, RefusesBadInputInOneLineWritingNothing) {
  const std::string out = " -o " + arg("f.forest.json");
  const std::string species = "--species quaking_aspen ";
  fs::create_directories(dir_ / "folder.tree");
  ASSERT_EQ(::mkfifo(path("pipe.tree").c_str(), 0600), 0);
  std::ofstream(dir_ / "bad.pgm") << "P2\n2 1\n255\n0 999\n";

  expect_refused("--tree " + arg("missing.tree") + " --area 50,50" + out, "missing.tree: cannot open");
  expect_refused("--tree " + arg("folder.tree") + " --area 50,50" + out, "folder.tree: is a folder");
  expect_refused("--tree " + arg("pipe.tree") + " --area 50,50" + out, "pipe.tree: is a pipe (FIFO)");
  expect_refused("--tree " + arg("f.forest.json") + " --area 50,50" + out, "is the same file as the --tree");
  expect_refused(species + "--area 50,50 -o " + arg("f.json"), "the output must end in .forest.json");
  expect_refused(species + "--area 50,50 -o " + arg("missing/f.forest.json"), "missing/f.forest.trees: cannot create");
  for (const char* d : {"0", "-5"})
    expect_refused(species + "--area 50,50 --density " + std::string(d) + out, "forest: density: ");
  expect_refused(species + "--area 50,50 --density nan" + out, "forest: density: nan is not a finite number");
  expect_refused(species + "--area 50,50 --density 50000" + out, "over 10000 trees/ha (one a square metre)");
  expect_refused(species + "--area 50,50 --density 400 --spacing 8" + out, "cannot stand 8 m apart");
  expect_refused(species + "--area 50,50 --spacing -1" + out, "forest: spacing: -1 m must not be negative");
  expect_refused(species + "--polygon '0,0 10,10'" + out, "forest: polygon: 2 points; a polygon needs at least 3");
  expect_refused(species + "--polygon '0,0 100,100 100,0 0,100'" + out, "forest: polygon: edge 0-1 crosses edge 2-3");
  expect_refused(species + "--polygon '0,0 100,nan 0,100'" + out, "forest: --polygon point 1: 'nan' is not a finite");
  expect_refused(species + "--area nan,50" + out, "forest: --area: 'nan' is not a finite number");
  expect_refused(species + "--area 5,5 --density 100" + out, "forest: area: 25 m² is too small for one tree");
  expect_refused(species + "--area 50,50 --polygon '0,0 1,0 0,1'" + out, "give exactly one of --area");
  expect_refused("--area 50,50" + out, "give at least one --tree FILE or --species NAME");
  expect_refused(species + "--variants 0 --area 50,50" + out, "forest: --variants: 0 is outside [1, 100]");
  expect_refused(species + "--variants 1000 --area 50,50" + out, "forest: --variants: 1000 is outside [1, 100]");
  expect_refused("--species black_tupleo --area 50,50" + out, "unknown species 'black_tupleo'");
  expect_refused("--species black_tupleo --area 50,50" + out, "did you mean black_tupelo?");
  expect_refused("--species quaking_aspen:0 --area 50,50" + out, "the weight must be a positive number");
  expect_refused(species + "--species quaking_aspen:2 --area 50,50" + out, "species quaking_aspen: given twice");
  expect_refused(species + "--area 50,50 --density-map " + arg("bad.pgm") + out, "bad.pgm: pixel 1: over maxval 255");
  expect_refused(species + "--area 50,50 --density-map " + arg("none.pgm") + out, "none.pgm: cannot open");
  expect_refused(species + "--area 50,50 --scale-jitter 2" + out, "forest: scale jitter: 2 is outside [0, 0.9]");
}

TEST_F(ForestCli, AForestOutputThatIsAFolderIsRefusedBeforeAnyGrowth) {
  fs::create_directories(dir_ / "f.forest.json");
  expect_refused("--species quaking_aspen --area 50,50 -o " + arg("f.forest.json"), "f.forest.json: is a folder");
  EXPECT_FALSE(fs::exists(dir_ / "f.forest.trees"));
}

}  // namespace
}  // namespace treekit
