// End-to-end checks of the treekit command line: determinism, lossless conversion, and bad
// input refused with a one-line message, a non-zero exit and no output file.

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "run_cli.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::line_count;
using testing::run_treekit;
using testing::slurp;

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("treekit_cli_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  void write(const std::string& name, const std::string& text) const { std::ofstream(dir_ / name, std::ios::binary) << text; }
  // A bad-input run: non-zero exit, one line on stderr naming `expect`, nothing on disk.
  void expect_refused(const std::string& args, const std::string& expect, const std::string& output) {
    const auto r = run_treekit(args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_EQ(line_count(r.err), 1) << r.err;
    EXPECT_THAT(r.err, HasSubstr(expect)) << args;
    EXPECT_FALSE(fs::exists(path(output))) << output << " must not be created";
    for (const auto& e : fs::directory_iterator(dir_))
      EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << "temporary left: " << e.path();
  }
  fs::path dir_;
};

TEST_F(Cli, GrowTwiceGivesIdenticalBytes) {
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + path("a.tree")).exit_code, 0);
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + path("b.tree")).exit_code, 0);
  EXPECT_EQ(slurp(path("a.tree")), slurp(path("b.tree")));
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 2 -o " + path("c.tree")).exit_code, 0);
  EXPECT_NE(slurp(path("a.tree")), slurp(path("c.tree")));
}

TEST_F(Cli, ConvertToJsonAndBackGivesTheSameBytes) {
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + path("a.tree")).exit_code, 0);
  ASSERT_EQ(run_treekit("convert " + path("a.tree") + " " + path("a.tree.json")).exit_code, 0);
  ASSERT_EQ(run_treekit("convert " + path("a.tree.json") + " " + path("b.tree")).exit_code, 0);
  EXPECT_EQ(slurp(path("a.tree")), slurp(path("b.tree")));
  EXPECT_THAT(slurp(path("a.tree.json")), HasSubstr("\"format\":\"treekit-tree\""));
}

TEST_F(Cli, EveryReferenceSpeciesGrowsAndReportsLevels) {
  for (const char* species : {"black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"}) {
    const std::string xml = std::string(TREEKIT_REFERENCE_DIR) + "/weber-penn/" + species + ".xml";
    const std::string out = path(std::string(species) + ".tree");
    const auto grow = run_treekit("grow --params " + xml + " --seed 3 -o " + out);
    ASSERT_EQ(grow.exit_code, 0) << species << ": " << grow.err;
    const auto info = run_treekit("info --json " + out);
    ASSERT_EQ(info.exit_code, 0) << info.err;
    EXPECT_THAT(info.out, HasSubstr("\"levels\"")) << species;
    EXPECT_THAT(info.out, HasSubstr("\"level\": 2")) << species;
  }
}

TEST_F(Cli, TruncatedTreeIsRefused) {
  ASSERT_EQ(run_treekit("grow --species quaking_aspen --seed 1 -o " + path("a.tree")).exit_code, 0);
  const std::string bytes = slurp(path("a.tree"));
  write("cut.tree", bytes.substr(0, bytes.size() / 2));
  expect_refused("convert " + path("cut.tree") + " " + path("out.tree.json"), "cut.tree: header.payload_size", "out.tree.json");
}

TEST_F(Cli, ForeignFileIsRefused) {
  write("photo.tree", "\x89PNG\r\n\x1a\n0000000000000000000000000000000000000");
  expect_refused("info " + path("photo.tree"), "photo.tree: header: not a treekit .tree file", "none");
}

TEST_F(Cli, JsonWithNaNIsRefused) {
  write("nan.tree.json", R"({"format":"treekit-tree","version":1,"branches":[{"id":0,"cvs":[[0,0,0,NaN],[0,0,1,0]]}]})");
  expect_refused("convert " + path("nan.tree.json") + " " + path("out.tree"), "nan.tree.json: JSON: parse error", "out.tree");
}

TEST_F(Cli, NegativeRadiusIsRefused) {
  write("neg.tree.json", R"({"format":"treekit-tree","version":1,"branches":[{"id":0,"cvs":[[0,0,0,0.1],[0,0,1,-0.2]]}]})");
  expect_refused("convert " + path("neg.tree.json") + " " + path("out.tree"), "neg.tree.json: branches[0].cvs[1].radius: negative",
                 "out.tree");
}

TEST_F(Cli, MissingParentIsRefused) {
  write("orphan.tree.json",
        R"({"format":"treekit-tree","version":1,"branches":[{"id":0,"cvs":[[0,0,0,0.1],[0,0,1,0]]},{"id":1,"parent":5,"parent_u":0.5,"level":1,"cvs":[[0,0,0.5,0.05],[1,0,1,0]]}]})");
  expect_refused("convert " + path("orphan.tree.json") + " " + path("out.tree"), "orphan.tree.json: branch 1: parent: no branch has id 5",
                 "out.tree");
}

TEST_F(Cli, UnknownSpeciesIsRefused) {
  expect_refused("grow --species baobab -o " + path("x.tree"), "unknown species 'baobab'", "x.tree");
}

TEST_F(Cli, OutOfRangeXmlParameterIsRefused) {
  std::string xml = slurp(std::string(TREEKIT_REFERENCE_DIR) + "/weber-penn/black_tupelo.xml");
  const std::string from = "<param name=\"Levels\" value=\"4\"/>";
  ASSERT_NE(xml.find(from), std::string::npos);
  xml.replace(xml.find(from), from.size(), "<param name=\"Levels\" value=\"42\"/>");
  write("bad.xml", xml);
  expect_refused("grow --params " + path("bad.xml") + " -o " + path("x.tree"), "bad.xml: param Levels", "x.tree");
}

TEST_F(Cli, UnwritableOutputIsAClearError) {
  const auto r = run_treekit("grow --species quaking_aspen -o " + path("no/such/folder/x.tree"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("x.tree"));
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
