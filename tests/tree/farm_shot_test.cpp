#include "treekit/tree/farm_shot.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

FarmShot pose_shot() {
  FarmShot shot;
  shot.treekit = "/opt/treekit/bin/treekit";
  shot.workdir = "/tmp/shot work";
  shot.command = {"pose", "tupelo.tree", "--forces", "breeze.json"};
  shot.output = "out/posed_%04d.tree";
  shot.first_frame = 3;
  shot.last_frame = 24;
  shot.fps = 24.0;
  shot.chunk = 8;
  return shot;
}

std::string refusal(const FarmShot& shot) {
  try {
    validate_farm_shot(shot);
  } catch (const InvalidParameter& e) {
    return e.what();
  }
  return "accepted";
}

TEST(FarmShot, TasksCoverEveryFrameOnceInOrder) {
  const FarmShot shot = pose_shot();
  ASSERT_EQ(farm_task_count(shot), 3);  // 22 frames, 8 a task
  std::int32_t next = shot.first_frame;
  for (std::int32_t i = 0; i < farm_task_count(shot); ++i) {
    const FrameSpan span = farm_task_frames(shot, i);
    EXPECT_EQ(span.first, next);
    EXPECT_LE(span.last - span.first + 1, shot.chunk);
    next = span.last + 1;
  }
  EXPECT_EQ(next, shot.last_frame + 1);
  FarmShot one = shot;
  one.chunk = 1000;
  EXPECT_EQ(farm_task_count(one), 1);
}

TEST(FarmShot, ATaskMakesOneFramePerPoseOrRenderAndARunPerDeform) {
  const FarmShot shot = pose_shot();
  const std::vector<std::string> args = farm_frame_arguments(shot, {5, 5});
  ASSERT_EQ(args.size(), shot.command.size() + 4);
  EXPECT_EQ(args[args.size() - 4], "--time");
  // Frame 5 at 24 fps: the shortest text that parses back to exactly 5.0 / 24.
  EXPECT_EQ(std::strtod(args[args.size() - 3].c_str(), nullptr), 5.0 / 24.0);
  EXPECT_EQ(args[args.size() - 3], "0.20833333333333334");
  EXPECT_EQ(args.back(), "out/posed_0005.tree");
  EXPECT_EQ(farm_frame_arguments(shot, {48, 48})[args.size() - 3], "2");
  EXPECT_THROW(farm_frame_arguments(shot, {5, 6}), InvalidParameter);

  FarmShot deform = shot;
  deform.command = {"deform", "t.skin", "t.tree", "--forces", "b.json"};
  deform.output = "mesh/f_%04d.ply";
  deform.fps = 30.0;
  const std::vector<std::string> d = farm_frame_arguments(deform, {9, 12});
  EXPECT_EQ(std::vector<std::string>(d.end() - 6, d.end()),
            (std::vector<std::string>{"--fps", "30", "--frames", "9-12", "-o", "mesh/f_%04d.ply"}));
}

TEST(FarmShot, MissingFramesAreThoseWithoutAFile) {
  const fs::path dir = fs::temp_directory_path() / ("treekit_farm_" + std::to_string(::getpid()));
  fs::create_directories(dir / "out");
  FarmShot shot = pose_shot();
  shot.workdir = dir.string();
  for (int f : {3, 4, 5, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18})
    std::ofstream(dir / "out" / farm_frame_path(shot, f).filename()) << "x";
  fs::create_directories(dir / "out" / "posed_0006.tree");  // a folder is not a frame
  EXPECT_EQ(missing_frames(shot, farm_task_frames(shot, 0)), (std::vector<std::int32_t>{6, 7, 8}));
  EXPECT_EQ(missing_frames(shot, farm_task_frames(shot, 1)), (std::vector<std::int32_t>{}));
  EXPECT_EQ(unfinished_tasks(shot), (std::vector<std::int32_t>{0, 2}));
  fs::remove_all(dir);
}

TEST(FarmShot, RunsAndArrayListsJoinConsecutiveNumbers) {
  const std::vector<std::int32_t> frames{0, 1, 2, 3, 5, 7, 8};
  const std::vector<FrameSpan> runs = frame_runs(frames);
  ASSERT_EQ(runs.size(), 3u);
  EXPECT_EQ(runs[1].first, 5);
  EXPECT_EQ(runs[1].last, 5);
  EXPECT_EQ(slurm_array_list(frames), "0-3,5,7-8");
  EXPECT_EQ(slurm_array_list(std::vector<std::int32_t>{4}), "4");
}

TEST(FarmShot, TheBatchScriptRunsTheTaskOfItsArrayIndex) {
  const FarmShot shot = pose_shot();
  SbatchOptions options;
  options.extra = {"--partition=render", "--mem=4G"};
  options.log_pattern = "/logs/task-%a.log";
  const std::string script = sbatch_script(shot, "/shots/a b/shot.json", options);
  EXPECT_EQ(script.rfind("#!/bin/sh\n", 0), 0u);
  EXPECT_THAT(script, HasSubstr("#SBATCH --chdir='/tmp/shot work'\n"));
  EXPECT_THAT(script, HasSubstr("#SBATCH --partition=render\n#SBATCH --mem=4G\n"));
  EXPECT_THAT(script, HasSubstr("#SBATCH --output=/logs/task-%a.log\n"));
  EXPECT_THAT(script,
              HasSubstr("exec /opt/treekit/bin/treekit farm task '/shots/a b/shot.json' \"$SLURM_ARRAY_TASK_ID\"\n"));
  EXPECT_EQ(shell_quote("it's"), "'it'\\''s'");
}

TEST(FarmShot, TheShotFileRoundTripsAndRefusesWhatIsNotAShot) {
  FarmShot shot = pose_shot();
  shot.job_ids = {"17", "23"};
  const FarmShot back = farm_shot_from_json(farm_shot_to_json(shot), "shot.json");
  EXPECT_EQ(back.command, shot.command);
  EXPECT_EQ(back.output, shot.output);
  EXPECT_EQ(back.workdir, shot.workdir);
  EXPECT_EQ(back.first_frame, shot.first_frame);
  EXPECT_EQ(back.last_frame, shot.last_frame);
  EXPECT_EQ(back.fps, shot.fps);
  EXPECT_EQ(back.chunk, shot.chunk);
  EXPECT_EQ(back.job_ids, shot.job_ids);

  const auto error = [](const std::string& text) {
    try {
      farm_shot_from_json(text, "shot.json");
    } catch (const FileError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_THAT(error("{\"format\": \"treekit-forest\"}"), HasSubstr("shot.json: format: not a treekit farm shot"));
  EXPECT_THAT(error("[1"), HasSubstr("shot.json: not valid JSON"));
  std::string text = farm_shot_to_json(shot);
  EXPECT_THAT(error(text.replace(text.find("\"chunk\": 8"), 10, "\"chunk\": 0")),
              HasSubstr("shot.json: chunk: 0 is outside [1, "));
  text = farm_shot_to_json(shot);
  EXPECT_THAT(error(text.replace(text.find("\"fps\""), 5, "\"fpz\"")), HasSubstr("shot.json: fpz: unknown field"));
}

TEST(FarmShot, ShotsThatCannotBeCutIntoFramesAreRefused) {
  FarmShot shot = pose_shot();
  EXPECT_EQ(refusal(shot), "accepted");
  shot.output = "out/posed.tree";
  EXPECT_THAT(refusal(shot), HasSubstr("-o: out/posed.tree has no frame field"));
  shot = pose_shot();
  shot.chunk = 0;
  EXPECT_THAT(refusal(shot), HasSubstr("--chunk: 0 frames a task"));
  shot = pose_shot();
  shot.command.push_back("--time=3");
  EXPECT_THAT(refusal(shot), HasSubstr("--time is set by the farm"));
  shot = pose_shot();
  shot.command[0] = "fillet";
  EXPECT_THAT(refusal(shot), HasSubstr("must be pose, render or deform"));
  shot = pose_shot();
  shot.fps = 0.0;
  EXPECT_THAT(refusal(shot), HasSubstr("--fps: 0 is not a positive frame rate"));
  shot = pose_shot();
  shot.last_frame = 1;
  EXPECT_THAT(refusal(shot), HasSubstr("--frames: 3-1"));
  shot = pose_shot();
  shot.command = {"deform", "a.skin", "a.tree"};
  shot.output = "sway_%04d.glb";
  EXPECT_THAT(refusal(shot), HasSubstr("a GLB holds a whole animation"));
}

}  // namespace
}  // namespace treekit
