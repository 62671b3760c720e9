// The command line never loses a file or writes one an attacker chooses: an output equal to
// an input is refused, planted symlinks are not followed, companion files fail together,
// and an interruption (Ctrl-C, SIGTERM, SIGKILL, a file size limit) leaves nothing behind.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "child_process.h"
#include "run_cli.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using testing::changes;
using testing::Child;
using ::testing::HasSubstr;
using testing::line_count;
using testing::regular_files_under;
using testing::restore;
using testing::run_program;
using testing::run_treekit;
using testing::shell_quote;
using testing::slurp;
using testing::snapshot;
using testing::when;

class SafeOutput : public ::testing::Test {
 protected:
  // Inputs made once: a small tree, its parameters, a wind, an animation, a hero mesh and
  // its skin.
  static void SetUpTestSuite() {
    inputs_ = fs::temp_directory_path() / ("treekit_safe_output_inputs_" + std::to_string(::getpid()));
    fs::remove_all(inputs_);
    fs::create_directories(inputs_);
    auto in = [](const char* name) { return shell_quote((inputs_ / name).string()); };
    std::ofstream(inputs_ / "f.json") << R"({"wind": {"direction": [1, 0, 0], "speed": 6}})";
    const std::string steps[] = {
        "grow --species quaking_aspen --levels 2 --seed 1 -o " + in("t.tree"),
        "animate " + in("t.tree") + " --forces " + in("f.json") + " --frames 0-2 -o " + in("a.treeanim"),
        "fillet " + in("t.tree") + " -o " + in("h.ply") + " --voxels-per-trunk-radius 4 --no-twigs --leaves none",
        "bind " + in("h.ply") + " " + in("t.tree") + " -o " + in("h.skin"),
    };
    for (const std::string& step : steps) ASSERT_EQ(run_treekit(step).exit_code, 0) << step;
    const auto params = run_treekit("species --show quaking_aspen");
    ASSERT_EQ(params.exit_code, 0);
    std::ofstream(inputs_ / "sp.json") << params.out;
  }
  static void TearDownTestSuite() { fs::remove_all(inputs_); }

  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_safe_output_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    for (const char* name : {"t.tree", "sp.json", "f.json", "a.treeanim", "h.ply", "h.skin"})
      fs::copy_file(inputs_ / name, dir_ / name);
  }
  void TearDown() override {
    fs::remove_all(dir_);
    fs::remove(err_file());
  }
  // A background run's stderr, beside the test's folder.
  fs::path err_file() const { return dir_.string() + ".err"; }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string arg(const std::string& name) const { return shell_quote(path(name)); }
  void write(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name, std::ios::binary) << text;
  }
  // A forest of `n` instances of t.tree.
  void write_forest(const std::string& name, int n, const std::string& tree = "t.tree") const {
    std::string json = R"({"format": "treekit-forest", "version": 1, "instances": [)";
    for (int i = 0; i < n; ++i)
      json += std::string(i ? "," : "") + R"({"tree": ")" + tree + R"(", "translation": [)" + std::to_string(i) +
              ", 0, 0], \"seed\": " + std::to_string(i) + "}";
    write(name, json + "]}\n");
  }

  static fs::path inputs_;
  fs::path dir_;
};
fs::path SafeOutput::inputs_;

// For each command, -o (or another output) equal to each of its inputs: refused in one line
// naming the file, before any work, and every file in the folder keeps its bytes.
TEST_F(SafeOutput, AnOutputEqualToAnInputIsRefusedAndTheInputKept) {
  fs::copy_file(dir_ / "t.tree", dir_ / "m.mtl");          // a tree whose name is the OBJ's .mtl
  fs::copy_file(dir_ / "t.tree", dir_ / "fr_0001.ply");    // a tree named like a deform frame
  fs::copy_file(dir_ / "t.tree", dir_ / "spin_0002.png");  // a tree named like a turntable frame
  fs::copy_file(dir_ / "t.tree", dir_ / "p-1.tree");       // the name pose gives instance 1 of p.forest.json
  write("leaf.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  write_forest("g.forest.json", 2);
  write_forest("h.forest.json", 2, "p-1.tree");
  const std::string wind = " --forces " + arg("f.json");
  const std::string hero = " --voxels-per-trunk-radius 4 --no-twigs --leaves none";
  const struct {
    std::string args, input;
  } cases[] = {
      {"grow --params " + arg("sp.json") + " -o " + arg("sp.json"), "sp.json"},
      {"grow --species quaking_aspen --trunk " + arg("t.tree") + " -o " + arg("t.tree"), "t.tree"},
      {"convert " + arg("t.tree") + " " + arg("t.tree"), "t.tree"},
      {"mesh " + arg("t.tree") + " -o " + arg("t.tree"), "t.tree"},
      {"mesh " + arg("m.mtl") + " -o " + arg("m.obj"), "m.mtl"},
      {"mesh " + arg("t.tree") + " --leaf-shape " + arg("leaf.obj") + " -o " + arg("leaf.obj"), "leaf.obj"},
      {"fillet " + arg("t.tree") + " -o " + arg("t.tree") + hero, "t.tree"},
      {"fillet " + arg("t.tree") + " -o " + arg("x.ply") + " --vdb " + arg("t.tree") + hero, "t.tree"},
      {"fillet " + arg("m.mtl") + " -o " + arg("m.obj") + hero, "m.mtl"},
      {"pose " + arg("t.tree") + wind + " --time 1 -o " + arg("t.tree"), "t.tree"},
      {"pose " + arg("t.tree") + wind + " --time 1 -o " + arg("f.json"), "f.json"},
      {"pose " + arg("t.tree") + " --anim " + arg("a.treeanim") + " -o " + arg("a.treeanim"), "a.treeanim"},
      {"pose " + arg("g.forest.json") + wind + " -o " + arg("g.forest.json"), "g.forest.json"},
      {"pose " + arg("h.forest.json") + wind + " -o " + arg("p.forest.json"), "p-1.tree"},
      {"animate " + arg("t.tree") + wind + " --frames 0-2 -o " + arg("f.json"), "f.json"},
      {"animate " + arg("t.tree") + wind + " --frames 0-2 -o " + arg("t.tree"), "t.tree"},
      {"animate " + arg("g.forest.json") + wind + " --frames 0-2 -o " + arg("t.tree"), "t.tree"},
      {"render " + arg("t.tree") + " --size 16x16 -o " + arg("t.tree"), "t.tree"},
      {"render " + arg("t.tree") + wind + " --size 16x16 -o " + arg("f.json"), "f.json"},
      {"render " + arg("spin_0002.png") + " --size 16x16 --turntable 3 -o " + arg("spin_%04d.png"), "spin_0002.png"},
      {"bind " + arg("h.ply") + " " + arg("t.tree") + " -o " + arg("t.tree"), "t.tree"},
      {"bind " + arg("h.ply") + " " + arg("t.tree") + " -o " + arg("h.ply"), "h.ply"},
      {"deform " + arg("h.skin") + " " + arg("t.tree") + wind + " --frames 0-0 -o " + arg("h.skin"), "h.skin"},
      {"deform " + arg("h.skin") + " " + arg("t.tree") + " --anim " + arg("a.treeanim") + " -o " + arg("a.treeanim"),
       "a.treeanim"},
      {"deform " + arg("h.skin") + " " + arg("fr_0001.ply") + wind + " --frames 0-2 -o " + arg("fr_%04d.ply"),
       "fr_0001.ply"},
  };
  const auto before = snapshot(dir_);
  for (const auto& c : cases) {
    const auto r = run_treekit(c.args);
    EXPECT_NE(r.exit_code, 0) << c.args;
    EXPECT_EQ(line_count(r.err), 1) << c.args << "\n" << r.err;
    EXPECT_THAT(r.err, HasSubstr("is the same file as")) << c.args;
    EXPECT_THAT(r.err, HasSubstr(path(c.input))) << c.args;
    EXPECT_EQ(changes(before, snapshot(dir_)), "") << c.args;
    restore(dir_, before);  // the next case starts from the same files
  }
}

// The same file under another spelling: a hard link, a symlink to the input, a folder
// reached through a symlink, and two outputs of one command that are one file.
TEST_F(SafeOutput, TheSameFileUnderAnotherNameIsRefused) {
  fs::create_hard_link(dir_ / "t.tree", dir_ / "hard.tree");
  fs::create_symlink(dir_ / "t.tree", dir_ / "soft.tree");
  fs::create_symlink(dir_, dir_ / "here");
  const auto before = snapshot(dir_);
  for (const std::string& args :
       {"convert " + arg("t.tree") + " " + arg("hard.tree"), "convert " + arg("t.tree") + " " + arg("soft.tree"),
        "convert " + arg("soft.tree") + " " + arg("t.tree"), "convert " + arg("t.tree") + " " + arg("here/t.tree"),
        "convert " + arg("t.tree") + " " + arg("./here/../t.tree"),
        "fillet " + arg("t.tree") + " -o " + arg("x.ply") + " --vdb " + arg("here/x.ply") +
            " --voxels-per-trunk-radius 4 --no-twigs --leaves none"}) {
    const auto r = run_treekit(args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_THAT(r.err, HasSubstr("is the same file as")) << args;
    EXPECT_EQ(line_count(r.err), 1) << r.err;
    EXPECT_EQ(changes(before, snapshot(dir_)), "") << args;
  }
}

// `mesh -o x.obj` also writes x.mtl: one treekit wrote is replaced, anyone else's is refused.
TEST_F(SafeOutput, AnObjDoesNotReplaceAnMtlTreekitDidNotWrite) {
  write("x.mtl", "newmtl mine\nKd 1 0 0\n");
  const auto r = run_treekit("mesh " + arg("t.tree") + " -o " + arg("x.obj"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.err, HasSubstr("x.mtl"));
  EXPECT_EQ(slurp(path("x.mtl")), "newmtl mine\nKd 1 0 0\n");
  EXPECT_FALSE(fs::exists(path("x.obj")));
  fs::remove(path("x.mtl"));
  for (int run = 0; run < 2; ++run) {
    const auto ok = run_treekit("mesh " + arg("t.tree") + " -o " + arg("x.obj"));
    ASSERT_EQ(ok.exit_code, 0) << ok.err;
    EXPECT_THAT(slurp(path("x.mtl")), HasSubstr("# treekit materials"));
  }
}

// The review's case: a .vdb that cannot be written deleted the earlier good hero mesh.
TEST_F(SafeOutput, AFailingVdbKeepsTheEarlierMesh) {
  const std::string hero = " --voxels-per-trunk-radius 4 --no-twigs --leaves none";
  ASSERT_EQ(run_treekit("fillet " + arg("t.tree") + " -o " + arg("hero.ply") + hero).exit_code, 0);
  const std::string good = slurp(path("hero.ply"));
  ASSERT_FALSE(good.empty());
  const auto before = snapshot(dir_);
  const auto r = run_treekit("fillet " + arg("t.tree") + " -o " + arg("hero.ply") + hero + " --fillet 0 --vdb " +
                             arg("missing/x.vdb"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.err, HasSubstr("x.vdb"));
  EXPECT_EQ(changes(before, snapshot(dir_)), "") << "hero.ply changed or a temporary was left";
  // And both together when both can be written.
  const auto both =
      run_treekit("fillet " + arg("t.tree") + " -o " + arg("hero.obj") + hero + " --vdb " + arg("hero.vdb"));
  ASSERT_EQ(both.exit_code, 0) << both.err;
  for (const char* name : {"hero.obj", "hero.mtl", "hero.vdb"}) EXPECT_TRUE(fs::exists(path(name))) << name;
}

// Old writers used "<out>.tmp-<pid>" and deform ".treekit-deform-<pid>": symlinks planted at
// those names for the next pids must be left alone, and so must what they point to.
TEST_F(SafeOutput, SymlinksPlantedAtTheOldPredictableNamesAreNotFollowed) {
  std::ifstream last("/proc/sys/kernel/ns_last_pid");
  long pid = 0;
  if (!(last >> pid)) GTEST_SKIP() << "no /proc/sys/kernel/ns_last_pid to predict the pid from";
  fs::create_directories(dir_ / "victim");
  write("victim/secret.txt", "precious");
  write("victim.tree", "precious");
  fs::create_directories(dir_ / "out");
  for (long p = pid + 1; p <= pid + 1000; ++p) {
    fs::create_symlink(dir_ / "victim.tree", dir_ / "out" / ("grown.tree.tmp-" + std::to_string(p)));
    fs::create_symlink(dir_ / "victim", dir_ / "out" / (".treekit-deform-" + std::to_string(p)));
  }
  const auto planted = snapshot(dir_ / "out");
  const auto grow = run_treekit("grow --species quaking_aspen --levels 2 -o " + arg("out/grown.tree"));
  ASSERT_EQ(grow.exit_code, 0) << grow.err;
  const auto deform = run_treekit("deform " + arg("h.skin") + " " + arg("t.tree") + " --forces " + arg("f.json") +
                                  " --frames 0-1 -o " + arg("out/fr_%04d.ply"));
  ASSERT_EQ(deform.exit_code, 0) << deform.err;
  EXPECT_EQ(slurp(path("victim.tree")), "precious");
  EXPECT_EQ(changes({{"secret.txt", "precious"}}, snapshot(dir_ / "victim")), "");
  auto after = snapshot(dir_ / "out");
  for (const char* made : {"grown.tree", "fr_0000.ply", "fr_0001.ply"}) {
    EXPECT_EQ(after.count(made), 1u) << made;
    after.erase(made);
  }
  EXPECT_EQ(changes(planted, after), "") << "a planted symlink was replaced or a file was added";
}

// "<name>.tmp-<pid>" made a legal 250-byte name too long for the temporary.
TEST_F(SafeOutput, A250ByteOutputNameIsWritten) {
  const std::string name = std::string(245, 'a') + ".tree";
  const auto r = run_treekit("grow --species quaking_aspen --levels 2 -o " + arg(name));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(fs::file_size(path(name)), 0u);
}

// A file size limit makes the write fail with an error, not kill the process with its
// temporary left behind.
TEST_F(SafeOutput, AFileSizeLimitFailsCleanly) {
  const auto before = snapshot(dir_);
  const std::string command = "ulimit -f 8; exec " + shell_quote(TREEKIT_CLI) +
                              " grow --species quaking_aspen --levels 2 -o " + shell_quote(path("big.tree"));
  const auto r = run_program("/bin/sh", "-c " + shell_quote(command));
  EXPECT_EQ(r.exit_code, 1) << "killed by SIGXFSZ? " << r.err;
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("big.tree"));
  EXPECT_EQ(changes(before, snapshot(dir_)), "");
}

// Ctrl-C in the middle of a turntable: "no output was written" is true, no frame is left.
TEST_F(SafeOutput, AnInterruptedTurntableLeavesNoFrame) {
  const auto before = snapshot(dir_);
  Child child({"render", path("t.tree"), "--turntable", "120", "--size", "160x160", "--samples", "2", "-o",
               path("spin_%04d.png")},
              err_file());
  // Three frames done, wherever they are kept.
  ASSERT_TRUE(when(child, [&] { return regular_files_under(dir_) >= before.size() + 3; }))
      << "the turntable ended before it could be interrupted";
  child.signal(SIGINT);
  EXPECT_EQ(child.wait(), 130);
  EXPECT_THAT(child.err(), HasSubstr("interrupted"));
  EXPECT_EQ(changes(before, snapshot(dir_)), "") << "frames or temporaries left";
}

// A stage that does not reach a check (reading a 57 MB OBJ is one call of 1-1.5 s here,
// like OpenVDB's meshing of a fine level set) is ended 0.7 s after the first signal by the
// watchdog, which removes what is staged as a second signal does.
TEST_F(SafeOutput, TheWatchdogEndsAStageThatDoesNotStop) {
  {
    std::string obj;
    constexpr int n = 1000;  // a grid of 1M vertices and 2M triangles
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) obj += "v " + std::to_string(i) + " " + std::to_string(j) + " 0\n";
    for (int i = 0; i + 1 < n; ++i)
      for (int j = 0; j + 1 < n; ++j) {
        const std::string a = std::to_string(i * n + j + 1), b = std::to_string((i + 1) * n + j + 1);
        const std::string a1 = std::to_string(i * n + j + 2), b1 = std::to_string((i + 1) * n + j + 2);
        obj += "f " + a + " " + b + " " + a1 + "\nf " + b + " " + b1 + " " + a1 + "\n";
      }
    write("grid.obj", obj);
  }
  const auto before = snapshot(dir_);
  Child child({"render", path("grid.obj"), "--size", "16x16", "--samples", "1", "-o", path("grid.png")}, err_file());
  ASSERT_TRUE(when(child, [&] { return child.catches(SIGINT); }));
  const auto sent = std::chrono::steady_clock::now();
  child.signal(SIGINT);
  const int status = child.wait();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
  if (child.err().find("did not stop") == std::string::npos && seconds < 0.7)
    GTEST_SKIP() << "the mesh was read in less than 0.7 s: nothing here for the watchdog to stop";
  EXPECT_EQ(status, 128 + SIGINT);
  EXPECT_THAT(child.err(), HasSubstr("the current stage did not stop within 0.7 s, stopped at once"));
  if (!testing::traced()) {
    EXPECT_LT(seconds, 1.0);  // under strace the exit's file calls are slowed
  }
  EXPECT_EQ(changes(before, snapshot(dir_)), "");
}

// SIGTERM is Ctrl-C: a forest pose stops, and neither posed trees nor temporaries remain.
TEST_F(SafeOutput, SigtermOfAForestPoseLeavesNothing) {
  write_forest("big.forest.json", 3000);
  const auto before = snapshot(dir_);
  Child child({"pose", path("big.forest.json"), "--forces", path("f.json"), "--time", "1", "-o", path("p.forest.json")},
              err_file());
  ASSERT_TRUE(when(child, [&] { return regular_files_under(dir_) >= before.size() + 20; }));
  child.signal(SIGTERM);
  EXPECT_EQ(child.wait(), 130);
  EXPECT_EQ(changes(before, snapshot(dir_)), "");
}

// A second signal stops at once, the handler itself removing what is staged, and still
// leaves nothing behind. (Two SIGINTs sent together arrive as one; a SIGINT and a SIGTERM
// are both delivered.)
TEST_F(SafeOutput, ASecondSignalStopsAtOnceAndLeavesNothing) {
  // Under a tracer the two signals and the first one's cleanup race with the tracer's own
  // delays, and which of them ends the run is no longer what this test is about.
  if (testing::traced()) GTEST_SKIP() << "signal timing is not meaningful under a tracer";
  write_forest("big.forest.json", 3000);
  const auto before = snapshot(dir_);
  Child child({"pose", path("big.forest.json"), "--forces", path("f.json"), "--time", "1", "-o", path("p.forest.json")},
              err_file());
  ASSERT_TRUE(when(child, [&] { return regular_files_under(dir_) >= before.size() + 20; }));
  child.signal(SIGINT);
  child.signal(SIGTERM);
  const int status = child.wait();  // 128 + whichever signal was handled second
  EXPECT_TRUE(status == 128 + SIGINT || status == 128 + SIGTERM) << status;
  // On a loaded machine this process may be descheduled between the two signals long enough
  // for the first to end the run on its own (exit 130, "interrupted"); either way nothing
  // may be left behind.
  // Under a tracer the first signal's own cleanup may outlast the watchdog, which then stops
  // the run at once as the second signal would ("stopped at once" either way).
  if (child.err().find("stopped at once") == std::string::npos) {
    EXPECT_THAT(child.err(), HasSubstr("interrupted"));
    EXPECT_EQ(changes(before, snapshot(dir_)), "");
    return;
  }
  // Stopping at once cannot wait for the worker threads still writing into the staging
  // folder: like a SIGKILL it may leave that one hidden folder, never a file of the user's.
  std::vector<std::string> added;
  for (const auto& e : fs::directory_iterator(dir_))
    if (!before.count(e.path().filename().string())) added.push_back(e.path().filename().string());
  ASSERT_LE(added.size(), 1u) << added.size() << " entries left, e.g. " << added.front();
  if (!added.empty()) {
    EXPECT_EQ(added.front().rfind(".tk-", 0), 0u) << added.front();
    EXPECT_TRUE(fs::is_directory(dir_ / added.front())) << added.front();
  }
}

// Regression: a second signal's handler removes the staging folder while worker threads
// still write into it, and a worker's "cannot create a temporary file" reached the user as
// an error with status 1, its exit racing the handler's. A failure once a signal has come is
// the interruption's doing and is reported as the interruption. Here the folder is removed
// while the process is stopped, and the signal is pending when it goes on.
TEST_F(SafeOutput, AStagedFileRemovedAfterTheSignalIsReportedAsTheInterruption) {
  write_forest("big.forest.json", 3000);
  const auto before = snapshot(dir_);
  Child child({"pose", path("big.forest.json"), "--forces", path("f.json"), "--time", "1", "-o", path("p.forest.json")},
              err_file());
  ASSERT_TRUE(when(child, [&] { return regular_files_under(dir_) >= before.size() + 20; }));
  child.signal(SIGSTOP);
  int removed = 0;
  for (const auto& e : fs::directory_iterator(dir_))
    if (e.path().filename().string().rfind(".tk-", 0) == 0 && e.is_directory()) removed += fs::remove_all(e.path()) > 0;
  child.signal(SIGINT);
  child.signal(SIGCONT);
  EXPECT_EQ(child.wait(), 130);
  ASSERT_EQ(removed, 1) << "the forest was posed before it could be stopped";
  EXPECT_THAT(child.err(), HasSubstr("interrupted; no output was written"));
  EXPECT_THAT(child.err(), Not(HasSubstr("error")));
  EXPECT_EQ(changes(before, snapshot(dir_)), "");
}

// SIGKILL cannot be caught: what is left is one hidden staging folder, not thousands of
// temporaries among the user's files.
TEST_F(SafeOutput, SigkillOfAForestPoseLeavesAtMostOneHiddenFolder) {
  write_forest("big.forest.json", 3000);
  const auto before = snapshot(dir_);
  Child child({"pose", path("big.forest.json"), "--forces", path("f.json"), "--time", "1", "-o", path("p.forest.json")},
              err_file());
  ASSERT_TRUE(when(child, [&] { return regular_files_under(dir_) >= before.size() + 50; }));
  child.signal(SIGKILL);
  EXPECT_EQ(child.wait(), 128 + SIGKILL);
  std::vector<std::string> added;
  for (const auto& e : fs::directory_iterator(dir_))
    if (!before.count(e.path().filename().string())) added.push_back(e.path().filename().string());
  ASSERT_LE(added.size(), 1u) << added.size() << " entries left, e.g. " << added.front();
  if (!added.empty()) {
    EXPECT_EQ(added.front().front(), '.') << added.front();
    EXPECT_TRUE(fs::is_directory(dir_ / added.front())) << added.front();
  }
}

}  // namespace
}  // namespace treekit
