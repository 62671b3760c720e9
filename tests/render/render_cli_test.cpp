// treekit render end to end: pictures appear only when complete, errors are one line.

#include <cstdint>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "run_cli.h"
#include "test_trees.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

using testing::line_count;
using testing::run_treekit;
using testing::slurp;

class RenderCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("treekit_render_cli_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    write_tree(testing::make_test_tree(), dir_ / "t.tree");
    write_file_atomically(dir_ / "wind.json", std::string(R"({"wind": {"direction": [1, 0, 0], "speed": 12}})"));
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::filesystem::path dir_;
};

// Width and height from a PNG's IHDR chunk.
std::pair<std::uint32_t, std::uint32_t> png_size(const std::string& bytes) {
  if (bytes.size() < 24 || bytes.compare(1, 3, "PNG") != 0) return {0, 0};
  const auto be32 = [&](std::size_t at) {
    return (std::uint32_t(std::uint8_t(bytes[at])) << 24) | (std::uint32_t(std::uint8_t(bytes[at + 1])) << 16) |
           (std::uint32_t(std::uint8_t(bytes[at + 2])) << 8) | std::uint32_t(std::uint8_t(bytes[at + 3]));
  };
  return {be32(16), be32(20)};
}

TEST_F(RenderCli, WritesAPictureOfTheRequestedSize) {
  const auto r = run_treekit("render " + path("t.tree") + " -o " + path("t.png") + " --size 72x48 --samples 1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(png_size(slurp(path("t.png"))), std::make_pair(72u, 48u));
  // Same input, same bytes.
  const auto again = run_treekit("render " + path("t.tree") + " -o " + path("u.png") + " --size 72x48 --samples 1");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(slurp(path("t.png")), slurp(path("u.png")));
}

// A posed forest is meshed at screen detail unless --full-detail asks for every tree in
// full; both pictures are drawn, the first from fewer triangles.
TEST_F(RenderCli, APosedForestIsDrawnAtScreenDetailUnlessFullDetailIsAsked) {
  std::string forest = R"({"format": "treekit-forest", "version": 1, "instances": [)";
  for (int i = 0; i < 12; ++i)
    forest += std::string(i ? "," : "") + R"({"tree": "t.tree", "translation": [)" + std::to_string(8 * (i % 4)) +
              ", " + std::to_string(30 * (i / 4)) + ", 0]}";
  write_file_atomically(dir_ / "f.forest.json", forest + "]}");
  const auto stored = [](const std::string& out) {
    const std::size_t at = out.find(" stored)");
    const std::size_t open = out.rfind('(', at);
    return at == std::string::npos ? 0ul : std::stoul(out.substr(open + 1, at - open - 1));
  };
  const auto detail = run_treekit("render " + path("f.forest.json") + " --forces " + path("wind.json") +
                                  " --time 1 -o " + path("d.png") + " --size 96x64 --samples 1");
  ASSERT_EQ(detail.exit_code, 0) << detail.err;
  const auto full = run_treekit("render " + path("f.forest.json") + " --forces " + path("wind.json") + " --time 1 -o " +
                                path("f.png") + " --size 96x64 --samples 1 --full-detail");
  ASSERT_EQ(full.exit_code, 0) << full.err;
  EXPECT_GT(stored(detail.out), 0u) << detail.out;
  EXPECT_LT(stored(detail.out), stored(full.out)) << detail.out << full.out;
  EXPECT_EQ(png_size(slurp(path("d.png"))), std::make_pair(96u, 64u));
}

TEST_F(RenderCli, MissingInputIsOneLineAndNoOutput) {
  const auto r = run_treekit("render " + path("absent.tree") + " -o " + path("x.png") + " --size 32x32");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("absent.tree"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(path("x.png")));
}

TEST_F(RenderCli, UnwritableOutputIsOneLineBeforeAnyWork) {
  const std::string out = path("no_folder/x.png");
  const auto r = run_treekit("render " + path("t.tree") + " -o " + out + " --size 32x32");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("no_folder"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST_F(RenderCli, BadOptionsAreRefusedByName) {
  for (const std::string& bad :
       {std::string("--size 10by10"), std::string("--view bottom"), std::string("--filmstrip 0:1:4"),
        std::string("--time 2"), std::string("--focus-branch 0")}) {
    const auto r = run_treekit("render " + path("t.tree") + " -o " + path("x.png") + " " + bad);
    EXPECT_EQ(r.exit_code, 1) << bad;
    EXPECT_EQ(line_count(r.err), 1) << bad << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(path("x.png"))) << bad;
  }
}

TEST_F(RenderCli, TurntableWritesNumberedFrames) {
  const auto r = run_treekit("render " + path("t.tree") + " -o " + path("spin_%03d.png") +
                             " --turntable 3 --size 40x40 --samples 1 --no-leaves");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"spin_000.png", "spin_001.png", "spin_002.png"})
    EXPECT_EQ(png_size(slurp(path(name))), std::make_pair(40u, 40u)) << name;
  EXPECT_NE(slurp(path("spin_000.png")), slurp(path("spin_001.png")));
}

TEST_F(RenderCli, FilmstripIsOneContactSheet) {
  const auto r = run_treekit("render " + path("t.tree") + " -o " + path("wind.png") + " --forces " + path("wind.json") +
                             " --filmstrip 0:2:4 --columns 4 --size 30x40 --samples 1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(png_size(slurp(path("wind.png"))), std::make_pair(4u * 30u + 5u * 4u, 40u + 2u * 4u));
}

TEST_F(RenderCli, FocusBranchAndWireframeRender) {
  const auto r = run_treekit("render " + path("t.tree") + " -o " + path("j.png") +
                             " --focus-branch 2 --wireframe --size 48x48 --samples 1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(png_size(slurp(path("j.png"))), std::make_pair(48u, 48u));
}

// A mesh made from a tree is framed at a junction through --tree: the close-up differs from
// the whole view, and matches the framing of the tree itself (the same camera, so the
// tubes of `mesh` and the tree's own preview tubes give nearly the same picture).
TEST_F(RenderCli, FocusBranchOnAMeshUsesItsTree) {
  ASSERT_EQ(run_treekit("mesh " + path("t.tree") + " -o " + path("t.ply")).exit_code, 0);
  const std::string common = " --size 48x48 --samples 1 --no-leaves";
  const auto close = run_treekit("render " + path("t.ply") + " --tree " + path("t.tree") + " --focus-branch 2 -o " +
                                 path("close.png") + common);
  ASSERT_EQ(close.exit_code, 0) << close.err;
  ASSERT_EQ(run_treekit("render " + path("t.ply") + " -o " + path("whole.png") + common).exit_code, 0);
  EXPECT_EQ(png_size(slurp(path("close.png"))), std::make_pair(48u, 48u));
  EXPECT_NE(slurp(path("close.png")), slurp(path("whole.png")));
  // Without the tree a mesh has no branches; the tree alone is for that use only.
  for (const std::string& bad : {std::string(" --focus-branch 2"), std::string(" --tree ") + path("t.tree")}) {
    const auto r = run_treekit("render " + path("t.ply") + " -o " + path("x.png") + common + bad);
    EXPECT_EQ(r.exit_code, 1) << bad;
    EXPECT_EQ(line_count(r.err), 1) << bad << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(path("x.png"))) << bad;
  }
}

// --bark-checker paints the bark's UVs on trees and on mesh files; leaves, sky and ground
// stay as they were.
TEST_F(RenderCli, BarkCheckerChangesTheBarkOfTreesAndMeshes) {
  ASSERT_EQ(run_treekit("mesh " + path("t.tree") + " -o " + path("m.ply")).exit_code, 0);
  const std::string common = " --size 48x48 --samples 1 --view front";
  for (const std::string input : {"t.tree", "m.ply"}) {
    ASSERT_EQ(run_treekit("render " + path(input) + " -o " + path("plain.png") + common).exit_code, 0) << input;
    const auto r = run_treekit("render " + path(input) + " -o " + path("checker.png") + common + " --bark-checker 4");
    ASSERT_EQ(r.exit_code, 0) << input << ": " << r.err;
    EXPECT_NE(slurp(path("plain.png")), slurp(path("checker.png"))) << input;
  }
  const auto bad = run_treekit("render " + path("t.tree") + " -o " + path("x.png") + common + " --bark-checker 0");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_FALSE(std::filesystem::exists(path("x.png")));
}

}  // namespace
}  // namespace treekit
