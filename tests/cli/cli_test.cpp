// End-to-end checks of the treekit command line: determinism, lossless conversion, and bad
// input refused with a one-line message, a non-zero exit and no output file.

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "run_cli.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::line_count;
using ::testing::Not;
using testing::run_program;
using testing::run_treekit;
using testing::shell_quote;
using testing::slurp;

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_cli_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  // The path as one shell word, for the command line.
  std::string arg(const std::string& name) const { return shell_quote(path(name)); }
  void write(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name, std::ios::binary) << text;
  }
  // A bad-input run: non-zero exit, one line on stderr naming `expect`, nothing on disk.
  void expect_refused(const std::string& args, const std::string& expect, const std::string& output) {
    const auto r = run_treekit(args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_EQ(line_count(r.err), 1) << r.err;
    EXPECT_THAT(r.err, HasSubstr(expect)) << args;
    EXPECT_FALSE(fs::exists(path(output))) << output << " must not be created";
    for (const auto& e : fs::directory_iterator(dir_))
      EXPECT_NE(e.path().filename().string().front(), '.') << "temporary left: " << e.path();
  }
  fs::path dir_;
};

TEST_F(Cli, GrowTwiceGivesIdenticalBytes) {
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + arg("a.tree")).exit_code, 0);
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + arg("b.tree")).exit_code, 0);
  EXPECT_EQ(slurp(path("a.tree")), slurp(path("b.tree")));
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 2 -o " + arg("c.tree")).exit_code, 0);
  EXPECT_NE(slurp(path("a.tree")), slurp(path("c.tree")));
}

TEST_F(Cli, ConvertToJsonAndBackGivesTheSameBytes) {
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + arg("a.tree")).exit_code, 0);
  ASSERT_EQ(run_treekit("convert " + arg("a.tree") + " " + arg("a.tree.json")).exit_code, 0);
  ASSERT_EQ(run_treekit("convert " + arg("a.tree.json") + " " + arg("b.tree")).exit_code, 0);
  EXPECT_EQ(slurp(path("a.tree")), slurp(path("b.tree")));
  EXPECT_THAT(slurp(path("a.tree.json")), HasSubstr("\"format\":\"treekit-tree\""));
}

TEST_F(Cli, EveryReferenceSpeciesGrowsAndReportsLevels) {
  for (const char* species : {"black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"}) {
    const std::string xml = std::string(TREEKIT_REFERENCE_DIR) + "/weber-penn/" + species + ".xml";
    const std::string out = path(std::string(species) + ".tree");
    const auto grow = run_treekit("grow --params " + shell_quote(xml) + " --seed 3 -o " + shell_quote(out));
    ASSERT_EQ(grow.exit_code, 0) << species << ": " << grow.err;
    const auto info = run_treekit("info --json " + shell_quote(out));
    ASSERT_EQ(info.exit_code, 0) << info.err;
    EXPECT_THAT(info.out, HasSubstr("\"levels\"")) << species;
    EXPECT_THAT(info.out, HasSubstr("\"level\": 2")) << species;
  }
}

TEST_F(Cli, TruncatedTreeIsRefused) {
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + arg("a.tree")).exit_code, 0);
  const std::string bytes = slurp(path("a.tree"));
  write("cut.tree", bytes.substr(0, bytes.size() / 2));
  expect_refused("convert " + arg("cut.tree") + " " + arg("out.tree.json"), "cut.tree: header.payload_size",
                 "out.tree.json");
}

TEST_F(Cli, ForeignFileIsRefused) {
  write("photo.tree", "\x89PNG\r\n\x1a\n0000000000000000000000000000000000000");
  expect_refused("info " + arg("photo.tree"), "photo.tree: header: not a treekit .tree file", "none");
}

TEST_F(Cli, JsonWithNaNIsRefused) {
  write("nan.tree.json",
        R"({"format":"treekit-tree","version":1,"branches":[{"id":0,"cvs":[[0,0,0,NaN],[0,0,1,0]]}]})");
  expect_refused("convert " + arg("nan.tree.json") + " " + arg("out.tree"), "nan.tree.json: JSON: parse error",
                 "out.tree");
}

TEST_F(Cli, NegativeRadiusIsRefused) {
  write("neg.tree.json",
        R"({"format":"treekit-tree","version":1,"branches":[{"id":0,"cvs":[[0,0,0,0.1],[0,0,1,-0.2]]}]})");
  expect_refused("convert " + arg("neg.tree.json") + " " + arg("out.tree"),
                 "neg.tree.json: branches[0].cvs[1].radius: negative", "out.tree");
}

TEST_F(Cli, MissingParentIsRefused) {
  write(
      "orphan.tree.json",
      R"({"format":"treekit-tree","version":1,"branches":[{"id":0,"cvs":[[0,0,0,0.1],[0,0,1,0]]},{"id":1,"parent":5,"parent_u":0.5,"level":1,"cvs":[[0,0,0.5,0.05],[1,0,1,0]]}]})");
  expect_refused("convert " + arg("orphan.tree.json") + " " + arg("out.tree"),
                 "orphan.tree.json: branch 1: parent: no branch has id 5", "out.tree");
}

TEST_F(Cli, UnknownSpeciesIsRefused) {
  expect_refused("grow --species baobab -o " + arg("x.tree"), "unknown species 'baobab'", "x.tree");
}

TEST_F(Cli, OutOfRangeXmlParameterIsRefused) {
  std::string xml = slurp(std::string(TREEKIT_REFERENCE_DIR) + "/weber-penn/black_tupelo.xml");
  const std::string from = "<param name=\"Levels\" value=\"4\"/>";
  ASSERT_NE(xml.find(from), std::string::npos);
  xml.replace(xml.find(from), from.size(), "<param name=\"Levels\" value=\"42\"/>");
  write("bad.xml", xml);
  expect_refused("grow --params " + arg("bad.xml") + " -o " + arg("x.tree"), "bad.xml: param Levels", "x.tree");
}

TEST_F(Cli, AMisspeltArbaroParameterIsRefusedNamingTheClosestValidName) {
  write("typo.xml",
        "<arbaro><species name='t'><param name='Levels' value='2'/>"
        "<param name='1BranchDst' value='0'/></species></arbaro>");
  expect_refused("grow --params " + arg("typo.xml") + " -o " + arg("x.tree"),
                 "typo.xml: param 1BranchDst: unknown parameter name (did you mean 1BranchDist?)", "x.tree");
  // --lenient: one warning naming it, and the tree.
  const auto r = run_treekit("grow --lenient --params " + arg("typo.xml") + " -o " + arg("x.tree"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("warning: "));
  EXPECT_THAT(r.err, HasSubstr("param 1BranchDst: unknown parameter name (did you mean 1BranchDist?); skipped"));
  EXPECT_TRUE(std::filesystem::exists(path("x.tree")));
}

TEST_F(Cli, SpeciesShowPrintsEveryValueAFileGrowsWith) {
  write("few.xml",
        "<arbaro><species name='few'><param name='Levels' value='2'/>"
        "<param name='0Branches' value='3'/></species></arbaro>");
  const auto shown = run_treekit("species --show " + arg("few.xml"));
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  for (const char* field : {"\"semantics\": \"arbaro\"", "\"0Branches\": 3", "\"Ratio\": 0.05", "\"LeafBend\": 0.3",
                            "\"LeafStemLen\": 0.5", "\"Smooth\": 0.5", "\"2BranchDist\": 1"})
    EXPECT_THAT(shown.out, HasSubstr(field));
  write("few.json", shown.out);
  ASSERT_EQ(run_treekit("grow --params " + arg("few.xml") + " -o " + arg("a.tree")).exit_code, 0);
  const auto again = run_treekit("grow --params " + arg("few.json") + " -o " + arg("b.tree"));
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_THAT(again.out, HasSubstr("3 stems"));
  EXPECT_EQ(slurp(path("a.tree")), slurp(path("b.tree")));
}

TEST_F(Cli, UnwritableOutputIsAClearError) {
  const auto r = run_treekit("grow --species quaking_aspen -o " + arg("no/such/folder/x.tree"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("x.tree"));
}

// A checkout, inputs and outputs in folders whose names hold spaces: the command line is
// run through a link to it in such a folder, and every file of the pipeline has a space.
TEST_F(Cli, PathsWithSpacesWorkThroughThePipeline) {
  fs::create_directories(dir_ / "my tools" / "bin dir");
  fs::create_directories(dir_ / "in put");
  fs::create_directories(dir_ / "out put" / "frames dir");
  const std::string tk = path("my tools/bin dir/treekit");
  fs::create_symlink(TREEKIT_CLI, tk);
  fs::copy_file(std::string(TREEKIT_REFERENCE_DIR) + "/weber-penn/quaking_aspen.xml", path("in put/aspen params.xml"));
  write("in put/light wind.json", R"({"wind": {"direction": [1, 0, 0], "speed": 6}})");
  const std::string voxels = " --voxels-per-trunk-radius 6";
  const struct {
    std::string args, made;
  } steps[] = {
      {"grow --params " + arg("in put/aspen params.xml") + " --levels 2 --seed 4 -o " + arg("out put/my aspen.tree"),
       "out put/my aspen.tree"},
      {"convert " + arg("out put/my aspen.tree") + " " + arg("out put/my aspen.tree.json"),
       "out put/my aspen.tree.json"},
      {"mesh " + arg("out put/my aspen.tree.json") + " -o " + arg("out put/aspen tubes.glb") + " --tolerance 0.02",
       "out put/aspen tubes.glb"},
      {"fillet " + arg("out put/my aspen.tree") + " -o " + arg("out put/aspen hero.ply") + voxels +
           " --no-twigs --leaves none",
       "out put/aspen hero.ply"},
      {"bind " + arg("out put/aspen hero.ply") + " " + arg("out put/my aspen.tree") + " -o " +
           arg("out put/aspen hero.skin") + " --hero" + voxels,
       "out put/aspen hero.skin"},
      {"deform " + arg("out put/aspen hero.skin") + " " + arg("out put/my aspen.tree") + " --forces " +
           arg("in put/light wind.json") + " --frames 0-1 -o " + arg("out put/frames dir/aspen frame %04d.ply"),
       "out put/frames dir/aspen frame 0001.ply"},
  };
  for (const auto& step : steps) {
    const auto r = run_program(tk, step.args);
    ASSERT_EQ(r.exit_code, 0) << step.args << "\n" << r.err;
    ASSERT_TRUE(fs::exists(path(step.made))) << step.made << " not written by " << step.args;
    EXPECT_GT(fs::file_size(path(step.made)), 0u) << step.made;
  }
  EXPECT_TRUE(fs::exists(path("out put/frames dir/aspen frame 0000.ply")));
  // The tree read from the spaced parameter file is the reference species, grown as asked.
  const auto info = run_program(tk, "info --json " + arg("out put/my aspen.tree"));
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_THAT(info.out, HasSubstr("\"level\": 1"));
  EXPECT_THAT(info.out, Not(HasSubstr("\"level\": 2")));
}

// A quantised cache: far smaller, posed frames within the stated error of the float cache's.
TEST_F(Cli, AQuantisedAnimationStaysWithinItsMaxErrorAndSaysSo) {
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + arg("a.tree")).exit_code, 0);
  write("breeze.json", R"({"wind": {"direction": [1, 0.3, 0], "speed": 5, "turbulence": 0.25}})");
  const std::string bake = "animate " + arg("a.tree") + " --forces " + arg("breeze.json") + " --frames 0-23 -o ";
  ASSERT_EQ(run_treekit(bake + arg("f.treeanim")).exit_code, 0);
  const auto q = run_treekit(bake + arg("q.treeanim") + " --max-error 0.002");
  ASSERT_EQ(q.exit_code, 0) << q.err;
  EXPECT_THAT(q.out, HasSubstr("quantised"));
  EXPECT_THAT(q.out, HasSubstr("within --max-error 0.002 m"));
  EXPECT_LT(fs::file_size(path("q.treeanim")) * 3, fs::file_size(path("f.treeanim")));
  ASSERT_EQ(run_treekit("pose " + arg("a.tree") + " --anim " + arg("f.treeanim") + " --frame 17 -o " + arg("f.tree"))
                .exit_code,
            0);
  ASSERT_EQ(run_treekit("pose " + arg("a.tree") + " --anim " + arg("q.treeanim") + " --frame 17 -o " + arg("q.tree"))
                .exit_code,
            0);
  const Tree exact = read_tree(path("f.tree")), quantised = read_tree(path("q.tree"));
  ASSERT_EQ(exact.branches.size(), quantised.branches.size());
  float worst = 0.0f;
  for (std::size_t b = 0; b < exact.branches.size(); ++b)
    for (std::size_t i = 0; i < exact.branches[b].cvs.size(); ++i)
      worst = std::max(worst, glm::distance(exact.branches[b].cvs[i].position, quantised.branches[b].cvs[i].position));
  EXPECT_LE(worst, 0.002f);
  EXPECT_GT(worst, 0.0f);
  for (const auto& [options, out] :
       {std::pair{" --max-error 0.002 --half", "h.treeanim"}, std::pair{" --max-error -1", "n.treeanim"}}) {
    const auto r = run_treekit(bake + arg(out) + options);
    EXPECT_NE(r.exit_code, 0) << options;
    EXPECT_THAT(r.err, HasSubstr("--max-error")) << options;
    EXPECT_FALSE(fs::exists(path(out)));
  }
}

TEST_F(Cli, HelpListsTheCommandsWithExamples) {
  const auto r = run_treekit("--help");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* cmd : {"grow", "info", "convert", "species"}) EXPECT_THAT(r.out, HasSubstr(cmd));
  EXPECT_THAT(r.out, HasSubstr("Examples:"));
  const auto species = run_treekit("species");
  EXPECT_EQ(species.exit_code, 0);
  EXPECT_THAT(species.out, HasSubstr("black_tupelo"));
}

}  // namespace
}  // namespace treekit
