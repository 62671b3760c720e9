// Ctrl-C at any point of a long command: fillet, a turntable render, animate, deform, a
// forest pose and a forest scatter growing variants are each signalled at seeded
// pseudo-random times across their run. A signal that lands while the command runs ends it
// with status 130 within a second, with nothing added to the output folder and the earlier
// output kept byte for byte; one that lands after the last check lets it finish, and then
// the output is the complete one.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <signal.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "child_process.h"
#include "run_cli.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using testing::changes;
using testing::Child;
using ::testing::HasSubstr;
using testing::restore;
using testing::run_treekit;
using testing::shell_quote;
using testing::snapshot;
using testing::when;

constexpr int kSignals = 6;         // per command
constexpr double kExitBound = 1.0;  // seconds from kill() to the process reaped
constexpr int kTimedRuns = 2;       // uninterrupted runs that set the signal window
constexpr double kWindow = 0.8;     // signals fall in [0, kWindow x the shortest run)
const std::string kEarlier = "an earlier output, to be kept\n";

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

class Interrupt : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (testing::traced()) return;  // every test skips
    inputs_ = fs::temp_directory_path() / ("treekit_interrupt_inputs_" + std::to_string(::getpid()));
    fs::remove_all(inputs_);
    fs::create_directories(inputs_);
    std::ofstream(inputs_ / "f.json") << R"({"wind": {"direction": [1, 0, 0], "speed": 6}})";
  }
  static void TearDownTestSuite() {
    if (!inputs_.empty()) fs::remove_all(inputs_);
    made_.clear();
  }

  // An input, made on first use so that each test pays only for its own (CTest runs every
  // test in a process of its own): black tupelo (9,928 branches), its hero mesh, skin and a
  // 600-frame animation (71 MB), and a forest of 8000 small aspens.
  static std::string in(const std::string& name) {
    const fs::path path = inputs_ / name;
    if (name == "f.json" || !made_.insert(name).second) return path.string();
    std::string step;
    if (name == "bt.tree") step = "grow --species black_tupelo --seed 1 -o " + shell_quote(path.string());
    if (name == "t.tree") step = "grow --species quaking_aspen --levels 2 --seed 1 -o " + shell_quote(path.string());
    if (name == "hero.ply")
      step = "fillet " + shell_quote(in("bt.tree")) + " -o " + shell_quote(path.string()) + " --no-twigs --leaves none";
    if (name == "hero.skin")
      step = "bind " + shell_quote(in("hero.ply")) + " " + shell_quote(in("bt.tree")) + " -o " +
             shell_quote(path.string());
    if (name == "a.treeanim")
      step = "animate " + shell_quote(in("bt.tree")) + " --forces " + shell_quote(in("f.json")) +
             " --frames 0-599 -o " + shell_quote(path.string());
    if (name == "grove.forest.json") {
      (void)in("t.tree");
      std::string forest = R"({"format": "treekit-forest", "version": 1, "instances": [)";
      for (int i = 0; i < 8000; ++i)
        forest += std::string(i ? "," : "") + R"({"tree": "t.tree", "translation": [)" + std::to_string(i % 64) + ", " +
                  std::to_string(i / 64) + R"(, 0], "seed": )" + std::to_string(i) + "}";
      std::ofstream(path) << forest << "]}\n";
      return path.string();
    }
    EXPECT_FALSE(step.empty()) << name;
    const auto r = run_treekit(step);
    EXPECT_EQ(r.exit_code, 0) << step << "\n" << r.err;
    return path.string();
  }

  void SetUp() override {
    if (testing::traced())
      GTEST_SKIP() << "under a tracer (reads_inside.sh) the times are strace's; CTest runs these untraced, alone";
    out_ = fs::temp_directory_path() / ("treekit_interrupt_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(out_);
    fs::create_directories(out_);
  }
  void TearDown() override {
    if (out_.empty()) return;
    fs::remove_all(out_);
    fs::remove(err_file());
  }
  fs::path err_file() const { return out_.string() + ".err"; }
  std::string out(const std::string& name) const { return (out_ / name).string(); }

  // Runs `args` kTimedRuns times to the end, then kSignals times with a SIGINT at a delay
  // drawn from [0, kWindow x its shortest run) after its handlers are installed (runs vary by
  // a few tenths on a loaded machine), with `earlier` (a file name in the output folder) holding kEarlier
  // before every run.
  void interrupt_at_random_points(const std::string& command, const std::vector<std::string>& args,
                                  const std::string& earlier, std::uint32_t seed) {
    std::ofstream(out_ / earlier, std::ios::binary) << kEarlier;
    const auto before = snapshot(out_);

    // The whole run, timed from the moment a signal would be handled: twice, keeping the
    // shorter, since the first run after making the inputs can be much slower (cold caches,
    // the machine still busy with the test before). A window drawn from a slow run put half
    // the signals of one CI run after the end.
    double run_seconds = 0.0;
    for (int timed = 0; timed < kTimedRuns; ++timed) {
      Child child(args, err_file());
      ASSERT_TRUE(when(child, [&] { return child.catches(SIGINT); })) << command << " ended at once: " << child.err();
      const auto start = Clock::now();
      ASSERT_EQ(child.wait(), 0) << command << ": " << child.err();
      const double seconds = seconds_since(start);
      run_seconds = timed == 0 ? seconds : std::min(run_seconds, seconds);
      if (timed + 1 < kTimedRuns) restore(out_, before);
    }
    const auto finished = snapshot(out_);
    ASSERT_NE(changes(before, finished).find("changed:" + earlier), std::string::npos)
        << command << " did not replace its earlier output";
    restore(out_, before);

    std::mt19937 random(seed);
    int mid_run = 0, stopped = 0, by_watchdog = 0, finished_anyway = 0;
    double worst = 0.0;
    for (int i = 0; i < kSignals; ++i) {
      const double delay = std::uniform_real_distribution<double>(0.0, kWindow * run_seconds)(random);
      const std::string what = command + ", SIGINT " + std::to_string(delay) + " s in";
      Child child(args, err_file());
      ASSERT_TRUE(when(child, [&] { return child.catches(SIGINT); })) << what << ": " << child.err();
      const auto start = Clock::now();
      std::this_thread::sleep_until(start + std::chrono::duration<double>(delay));
      const bool running = child.running();
      const auto sent = Clock::now();
      if (running) child.signal(SIGINT);
      const int status = child.wait();
      const double latency = seconds_since(sent);
      const std::string err = child.err();
      if (!running) {
        // It ran faster than the timed runs: later signals are drawn from before its end.
        run_seconds = std::min(run_seconds, delay);
        EXPECT_EQ(status, 0) << what << ": " << err;
        EXPECT_EQ(changes(finished, snapshot(out_)), "") << what << ": not the complete output";
      } else {
        ++mid_run;
        worst = std::max(worst, latency);
        EXPECT_LT(latency, kExitBound) << what << ": exited " << latency << " s after the signal";
        if (status == 130) {
          ++stopped;
          by_watchdog += err.find("did not stop within") != std::string::npos;
          EXPECT_THAT(err, HasSubstr("interrupted")) << what;
          EXPECT_EQ(changes(before, snapshot(out_)), "") << what << ": a file was added or the earlier output changed";
        } else {
          // Signalled after its last check: the work was done, and the output is whole.
          ++finished_anyway;
          EXPECT_EQ(status, 0) << what << ": " << err;
          EXPECT_EQ(changes(finished, snapshot(out_)), "") << what << ": not the complete output";
        }
      }
      restore(out_, before);
    }
    std::printf(
        "[ interrupt ] %s: run %.2f s; %d signals, %d mid-run: %d stopped (%d normal, %d watchdog), %d "
        "finished anyway; worst signal-to-exit %.3f s\n",
        command.c_str(), run_seconds, kSignals, mid_run, stopped, stopped - by_watchdog, by_watchdog, finished_anyway,
        worst);
    std::fflush(stdout);
    EXPECT_GT(mid_run, kSignals / 2) << command << ": most signals should land while it runs";
  }

  static fs::path inputs_;
  static std::set<std::string> made_;
  fs::path out_;
};
fs::path Interrupt::inputs_;
std::set<std::string> Interrupt::made_;

TEST_F(Interrupt, Fillet) {
  interrupt_at_random_points(
      "fillet", {"fillet", in("bt.tree"), "-o", out("hero.ply"), "--no-twigs", "--leaves", "none"}, "hero.ply", 1);
}

TEST_F(Interrupt, RenderTurntable) {
  interrupt_at_random_points(
      "render --turntable",
      {"render", in("bt.tree"), "--turntable", "8", "--size", "240x240", "--samples", "2", "-o", out("spin_%04d.png")},
      "spin_0000.png", 2);
}

TEST_F(Interrupt, Animate) {
  interrupt_at_random_points(
      "animate", {"animate", in("bt.tree"), "--forces", in("f.json"), "--frames", "0-599", "-o", out("a.treeanim")},
      "a.treeanim", 3);
}

TEST_F(Interrupt, Deform) {
  interrupt_at_random_points(
      "deform",
      {"deform", in("hero.skin"), in("bt.tree"), "--anim", in("a.treeanim"), "--frames", "0-23", "-o", out("sway.glb")},
      "sway.glb", 4);
}

TEST_F(Interrupt, ForestPose) {
  interrupt_at_random_points(
      "pose (forest)",
      {"pose", in("grove.forest.json"), "--forces", in("f.json"), "--time", "1", "-o", out("p.forest.json")},
      "p.forest.json", 5);
}

// The variants are staged with the forest file: a stopped run leaves no variant folder.
TEST_F(Interrupt, ForestVariants) {
  interrupt_at_random_points(
      "forest",
      {"forest", "--species", "black_tupelo", "--variants", "12", "--area", "100,100", "-o", out("w.forest.json")},
      "w.forest.json", 6);
}

}  // namespace
}  // namespace treekit
