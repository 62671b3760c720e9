// `treekit farm` end to end without Slurm: the local runner makes the frames the frame
// command makes alone, tasks skip finished frames, resume runs only what is missing, and
// bad shots are refused with nothing written or submitted. (The Slurm path runs in
// tests/farm/slurm_one_node.sh.)

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "../support/run_cli.h"
#include "../support/test_trees.h"
#include "treekit/tree/farm_shot.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;

struct CommandResult {
  int status = -1;
  std::string out;
};

class FarmCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("treekit_farm_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    write_tree(testing::make_test_tree(3, 2), dir_ / "t.tree");
    std::ofstream(dir_ / "breeze.json") << R"({"wind": {"direction": [1, 0, 0], "speed": 7}})";
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs treekit in the test's folder (farm paths are relative to where it runs); out holds
  // stdout then stderr.
  CommandResult treekit(const std::string& args) const {
    const testing::CliResult r =
        testing::run_program("/usr/bin/env", "-C " + testing::shell_quote(dir_.string()) + " " +
                                                 testing::shell_quote(TREEKIT_CLI) + " " + args);
    return {r.exit_code, r.out + r.err};
  }
  std::string bytes(const std::string& name) const {
    std::ifstream in(dir_ / name, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  bool exists(const std::string& name) const { return fs::exists(dir_ / name); }
  fs::path dir_;
};

const std::string kPose = " pose t.tree --forces breeze.json -o shot/p_%04d.tree";

TEST_F(FarmCli, LocalFramesAreTheFramesPoseMakesAlone) {
  const CommandResult r = treekit("farm submit --frames 0-9 --chunk 4 --local --threads 2" + kPose);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("3 tasks run here (2 at a time)"), std::string::npos) << r.out;
  for (int f = 0; f <= 9; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "shot/p_%04d.tree", f);
    ASSERT_TRUE(exists(name)) << name;
    char time[40];
    std::snprintf(time, sizeof time, "%.17g", double(f) / 24.0);
    const CommandResult alone =
        treekit(std::string("pose t.tree --forces breeze.json --time ") + time + " -o alone.tree");
    ASSERT_EQ(alone.status, 0) << alone.out;
    EXPECT_EQ(bytes(name), bytes("alone.tree")) << "frame " << f;
  }
  // The shot records what a task needs; the batch script runs `farm task`.
  const FarmShot shot = read_farm_shot(dir_ / "shot/p.farm/shot.json");
  EXPECT_EQ(shot.command, (std::vector<std::string>{"pose", "t.tree", "--forces", "breeze.json"}));
  EXPECT_EQ(shot.chunk, 4);
  EXPECT_NE(bytes("shot/p.farm/job.sbatch").find("farm task"), std::string::npos);
  const CommandResult status = treekit("farm status shot/p.farm");
  EXPECT_NE(status.out.find("10 of 10 frames done"), std::string::npos) << status.out;
}

TEST_F(FarmCli, ResumeRunsOnlyTheTasksWithFramesMissing) {
  ASSERT_EQ(treekit("farm submit --frames 0-9 --chunk 4 --local" + kPose).status, 0);
  const auto before = fs::last_write_time(dir_ / "shot/p_0000.tree");
  fs::remove(dir_ / "shot/p_0005.tree");
  const CommandResult status = treekit("farm status shot/p.farm");
  EXPECT_NE(status.out.find("9 of 10 frames done"), std::string::npos) << status.out;
  EXPECT_NE(status.out.find("missing frames 5; tasks to run: 1 "), std::string::npos) << status.out;

  // A second submit of the same shot is refused; --resume runs task 1 alone.
  const CommandResult again = treekit("farm submit --frames 0-9 --chunk 4 --local" + kPose);
  EXPECT_EQ(again.status, 1);
  EXPECT_NE(again.out.find("exists: --resume runs its unfinished tasks"), std::string::npos) << again.out;
  const CommandResult resume = treekit("farm submit --resume --frames 0-9 --chunk 4 --local" + kPose);
  ASSERT_EQ(resume.status, 0) << resume.out;
  EXPECT_NE(resume.out.find("1 task run here"), std::string::npos) << resume.out;
  EXPECT_TRUE(exists("shot/p_0005.tree"));
  EXPECT_EQ(fs::last_write_time(dir_ / "shot/p_0000.tree"), before);  // task 0 was not run again
  EXPECT_NE(bytes("shot/p.farm/logs/task-1.log").find("task 1: frames 4-7, 1 to make"), std::string::npos)
      << bytes("shot/p.farm/logs/task-1.log");
  const CommandResult done = treekit("farm submit --resume --frames 0-9 --chunk 4 --local" + kPose);
  EXPECT_NE(done.out.find("every frame is done"), std::string::npos) << done.out;
  // Resuming with other settings is refused, naming what differs.
  const CommandResult other = treekit("farm submit --resume --frames 0-9 --chunk 5 --local" + kPose);
  EXPECT_EQ(other.status, 1);
  EXPECT_NE(other.out.find("--chunk differs from the shot submitted"), std::string::npos) << other.out;
}

TEST_F(FarmCli, DryRunPrintsTheJobAndWritesNothing) {
  // An #SBATCH option takes one value: the frame command after it is not swallowed.
  const CommandResult r = treekit(
      "farm submit --frames 0-99 --chunk 25 --sbatch-option=--mem=2G --sbatch-option "
      "--partition=render" +
      kPose + " --dry-run");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("#SBATCH --mem=2G\n#SBATCH --partition=render\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("# 4 tasks of 25 frames: pose frames 0-99 to shot/p_%04d.tree"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("#SBATCH --job-name=treekit-pose"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("sbatch --parsable --array=0-3 "), std::string::npos) << r.out;
  EXPECT_FALSE(exists("shot"));
}

// Ctrl-C stops the local runner and the tasks it runs: frames already made stay (they are
// whole), nothing half-written is left, and a resume finishes the shot with the same bytes.
TEST_F(FarmCli, AnInterruptedLocalRunKeepsWholeFramesAndResumes) {
  const std::string render = " render t.tree --forces breeze.json --size 160x120 -o shot/r_%04d.png";
  ASSERT_EQ(treekit("farm submit --frames 0-5 --local --shot full" + render).status, 0);
  fs::rename(dir_ / "shot", dir_ / "complete");

  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    if (::chdir(dir_.c_str()) != 0) ::_exit(126);
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execl(TREEKIT_CLI, TREEKIT_CLI, "farm", "submit", "--frames", "0-5", "--chunk", "2", "--local", "--threads", "1",
            "render", "t.tree", "--forces", "breeze.json", "--size", "160x120", "-o", "shot/r_%04d.png",
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  for (int i = 0; i < 3000 && !exists("shot/r_0000.png"); ++i) ::usleep(2000);
  ASSERT_TRUE(exists("shot/r_0000.png"));
  ::kill(pid, SIGINT);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  ::usleep(200000);  // a task the runner passed the signal to may still be removing its temporary
  int made = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(dir_ / "shot")) {
    const std::string name = e.path().filename().string();
    EXPECT_EQ(name.rfind(".tk-", 0), std::string::npos) << "left behind: " << name;
    if (name.rfind("r_", 0) == 0) {
      ++made;
      EXPECT_EQ(bytes("shot/" + name), bytes("complete/" + name)) << name;
    }
  }
  EXPECT_LT(made, 6) << "the run finished before the signal";
  const CommandResult resume = treekit("farm submit --resume --frames 0-5 --chunk 2 --local --threads 1" + render);
  ASSERT_EQ(resume.status, 0) << resume.out;
  for (int f = 0; f <= 5; ++f) {
    const std::string name = "r_000" + std::to_string(f) + ".png";
    EXPECT_EQ(bytes("shot/" + name), bytes("complete/" + name)) << name;
  }
}

TEST_F(FarmCli, BadShotsAreRefusedNamingTheProblemWithNothingWritten) {
  const auto refused = [&](const std::string& args, const std::string& expected) {
    const CommandResult r = treekit("farm submit " + args);
    EXPECT_EQ(r.status, 1) << args << "\n" << r.out;
    EXPECT_NE(r.out.find(expected), std::string::npos) << args << "\n" << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
    EXPECT_FALSE(exists("shot")) << args;
  };
  refused("--frames 0-9 --local pose t.tree --forces breeze.json -o shot/p.tree", "has no frame field");
  refused("--frames 0-9 --chunk 0 --local" + kPose, "--chunk: 0 frames a task");
  refused("--frames 0-9 --local pose none.tree --forces breeze.json -o shot/p_%04d.tree",
          "pose input: none.tree: no such file; nothing submitted");
  fs::create_directories(dir_ / "folder.tree");
  refused("--frames 0-9 --local pose folder.tree --forces breeze.json -o shot/p_%04d.tree",
          "pose input: folder.tree: is a folder");
  ASSERT_EQ(::mkfifo((dir_ / "fifo.json").c_str(), 0600), 0);
  refused("--frames 0-9 --local pose t.tree --forces fifo.json -o shot/p_%04d.tree",
          "pose --forces: fifo.json: is not a regular file");
  refused("--frames 0-9 --local pose t.tree --forces breeze.json --time 3 -o shot/p_%04d.tree",
          "--time is set by the farm");
  refused("--frames 9-3 --local" + kPose, "last frame 3 is before the first");
  refused("--frames 0-9 --local fillet t.tree -o shot/p_%04d.ply", "must be pose, render or deform");
  const CommandResult task = treekit("farm task nowhere 0");
  EXPECT_EQ(task.status, 1);
  EXPECT_NE(task.out.find("nowhere/shot.json"), std::string::npos) << task.out;
}

}  // namespace
}  // namespace treekit
