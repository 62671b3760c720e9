// treekit lod end to end: the chain, its atlases and the separate levels appear together,
// the same bytes twice; bad options are one line naming the option, and nothing is written.

#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "run_cli.h"
#include "test_trees.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

using testing::line_count;
using testing::run_treekit;
using testing::slurp;

class LodCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("treekit_lod_cli_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    write_tree(testing::make_test_tree(), dir_ / "t.tree");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::size_t files() const {
    return std::size_t(std::distance(std::filesystem::directory_iterator(dir_), std::filesystem::directory_iterator()));
  }
  std::filesystem::path dir_;
};

TEST_F(LodCli, WritesTheChainTheAtlasesAndEachLevel) {
  const std::string options = " --impostor-tile 32 --impostor-samples 1 --separate";
  const auto r = run_treekit("lod " + path("t.tree") + " -o " + path("t.glb") + options);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"t.glb", "t-atlas-color.png", "t-atlas-normal.png", "t-atlas-depth.png", "t-lod0.glb",
                           "t-lod1.glb", "t-lod2.glb", "t-lod3.glb"})
    EXPECT_TRUE(std::filesystem::exists(path(name))) << name;
  EXPECT_FALSE(std::filesystem::exists(path("t-lod4.glb")));
  EXPECT_EQ(slurp(path("t.glb")).substr(0, 4), "glTF");
  // A header, the table's header and one line per level.
  EXPECT_EQ(line_count(r.out), 6) << r.out;
  EXPECT_NE(r.out.find("impostor"), std::string::npos) << r.out;
  const auto again = run_treekit("lod " + path("t.tree") + " -o " + path("u.glb") + options);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(slurp(path("t.glb")), slurp(path("u.glb")));
  EXPECT_EQ(slurp(path("t-lod2.glb")), slurp(path("u-lod2.glb")));
  EXPECT_EQ(slurp(path("t-atlas-normal.png")), slurp(path("u-atlas-normal.png")));
}

TEST_F(LodCli, BadOptionsAreOneLineNamingTheOptionAndWriteNothing) {
  const std::size_t before = files();
  for (const auto& [bad, name] : {std::pair<std::string, std::string>{"--levels 0", "--levels"},
                                  {"--levels 1", "--levels"},
                                  {"--triangles -5,10", "--triangles"},
                                  {"--triangles 0,10", "--triangles"},
                                  {"--triangles 100", "--triangles"},
                                  {"--impostor-tile 0", "--impostor-tile"},
                                  {"--tolerance -1", "--tolerance"}}) {
    const auto r = run_treekit("lod " + path("t.tree") + " -o " + path("x.glb") + " " + bad);
    EXPECT_NE(r.exit_code, 0) << bad;
    // One line naming the option (CLI11's own refusals add its "Run with --help" line).
    EXPECT_LE(line_count(r.err), 2) << bad << ": " << r.err;
    EXPECT_NE(r.err.substr(0, r.err.find('\n')).find(name), std::string::npos) << bad << ": " << r.err;
  }
  const auto obj = run_treekit("lod " + path("t.tree") + " -o " + path("x.obj"));
  EXPECT_EQ(obj.exit_code, 1);
  EXPECT_EQ(line_count(obj.err), 1) << obj.err;
  EXPECT_NE(obj.err.find("GLB"), std::string::npos) << obj.err;
  const auto missing = run_treekit("lod " + path("absent.tree") + " -o " + path("x.glb"));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(line_count(missing.err), 1) << missing.err;
  EXPECT_EQ(files(), before);
}

}  // namespace
}  // namespace treekit
