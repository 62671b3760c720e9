// The pages of `treekit view` in a real browser: viewer/test/browser_test.mjs drives Debian's
// headless Chromium (puppeteer-core, WebGL on SwiftShader) over the page of a skinned,
// animated GLB (bind + deform) and of a chain of levels (lod). Skipped, saying why, when
// Chromium, node, viewer/node_modules or the viewer's script is missing (scripts/bootstrap.sh
// installs them). TREEKIT_CHROMIUM names another browser binary.

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "run_cli.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using testing::run_program;
using testing::run_treekit;
using testing::shell_quote;

bool found(const std::string& program) { return !program.empty() && program.find("NOTFOUND") == std::string::npos; }

// TREEKIT_CHROMIUM, else chromium or chromium-browser on PATH; empty when it is not an
// executable or there is none.
std::string chromium() {
  if (const char* chosen = std::getenv("TREEKIT_CHROMIUM"); chosen && *chosen)
    return ::access(chosen, X_OK) == 0 ? std::string(chosen) : std::string();
  const char* path = std::getenv("PATH");
  std::stringstream folders(path ? path : "/usr/bin");
  for (std::string folder; std::getline(folders, folder, ':');)
    for (const char* name : {"chromium", "chromium-browser"}) {
      const fs::path candidate = fs::path(folder) / name;
      if (::access(candidate.c_str(), X_OK) == 0) return candidate.string();
    }
  return {};
}

// Why the browser test cannot run here, or "".
std::string missing() {
  const fs::path viewer = TREEKIT_VIEWER_DIR;
  if (chromium().empty())
    return "no Chromium (chromium on PATH, or TREEKIT_CHROMIUM): scripts/bootstrap.sh installs Debian's chromium";
  if (!found(TREEKIT_NODE)) return "no node when treekit was configured";
  if (!fs::exists(viewer / "node_modules" / "puppeteer-core" / "package.json"))
    return "no viewer/node_modules/puppeteer-core: run scripts/bootstrap.sh (npm ci in viewer/)";
  if (!TREEKIT_VIEWER_BUNDLED) return "treekit was built without the viewer's script (configure again after npm ci)";
  return {};
}

class ViewBrowser : public ::testing::Test {
 protected:
  void SetUp() override {
    if (const std::string why = missing(); !why.empty()) GTEST_SKIP() << "browser test skipped: " << why;
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = fs::temp_directory_path() / ("treekit_view_browser_" + std::to_string(::getpid()) + "_" + name);
    fs::create_directories(dir_);
    // The screenshots stay in the build folder, to look at.
    shots_ = fs::path(TREEKIT_VIEW_SCREENSHOTS) / name;
    fs::remove_all(shots_);
    // A small aspen: 51 branches, a thousand leaves.
    ASSERT_TRUE(treekit("grow --species quaking_aspen --seed 3 --levels 2 -o " + arg("a.tree")));
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  std::string arg(const std::string& name) const { return shell_quote((dir_ / name).string()); }
  bool treekit(const std::string& args) const {
    const auto r = run_treekit(args);
    EXPECT_EQ(r.exit_code, 0) << args << "\n" << r.err;
    return r.exit_code == 0;
  }
  // The browser test's report, one line a check; fails the test when it fails.
  void browse(const std::string& pages) const {
    const std::string script = (fs::path(TREEKIT_VIEWER_DIR) / "test" / "browser_test.mjs").string();
    const auto r = run_program(TREEKIT_NODE, shell_quote(script) + " --chromium " + shell_quote(chromium()) +
                                                 " --out " + shell_quote(shots_.string()) + " " + pages);
    std::printf("%s", r.out.c_str());
    EXPECT_EQ(r.exit_code, 0) << r.out << r.err << "screenshots in " << shots_.string();
  }
  fs::path dir_;
  fs::path shots_;
};

// A skinned GLB (the bark bound to the curves, 2 s of an 8 m/s wind): the page loads with no
// console error and requests nothing, draws the tree, and ?t=0 and ?t=1 differ where it moved.
TEST_F(ViewBrowser, AnimatedSkinnedTreeLoadsDrawsAndMoves) {
  ASSERT_TRUE(treekit("mesh " + arg("a.tree") + " -o " + arg("a.ply") + " --tolerance 0.01"));
  ASSERT_TRUE(treekit("bind " + arg("a.ply") + " " + arg("a.tree") + " -o " + arg("a.skin")));
  std::ofstream(dir_ / "wind.json") << R"({"wind": {"direction": [1, 0, 0], "speed": 8}})";
  ASSERT_TRUE(treekit("deform " + arg("a.skin") + " " + arg("a.tree") + " --forces " + arg("wind.json") +
                      " --frames 0-47 -o " + arg("sway.glb")));
  ASSERT_TRUE(treekit("view " + arg("sway.glb") + " -o " + arg("sway.html")));
  browse("--anim " + arg("sway.html"));
}

// A chain of levels (treekit lod: one scene a level): buttons, keys and ?scene= switch them,
// and the overlay's triangle count and the picture follow.
TEST_F(ViewBrowser, LevelsOfDetailSwitchTheTriangleCountAndThePicture) {
  ASSERT_TRUE(treekit("lod " + arg("a.tree") + " -o " + arg("lod.glb") + " --impostor-tile 32 --impostor-samples 1"));
  ASSERT_TRUE(treekit("view " + arg("lod.glb") + " -o " + arg("lod.html")));
  browse("--lod " + arg("lod.html"));
}

}  // namespace
}  // namespace treekit
