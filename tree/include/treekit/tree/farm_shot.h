#pragma once
// A shot cut into tasks for a render farm: which treekit command makes each frame, the
// frames, and how many frames a task takes.
//
// A frame is made by the frame command the user would run alone: `pose` and `render` with
// `--time` (frame / fps, written so that it parses back to the same double) and `-o` the
// frame's file; `deform` with `--fps` and `--frames A-B` for a run of frames and `-o` the
// pattern. So a frame from the farm is byte for byte the frame of that command. Tasks are
// idempotent: a frame whose file exists is complete (every output is written atomically)
// and is skipped, so a killed task is finished by running it again.
//
// The shot file (JSON, "treekit-farm" version 1) holds everything a task needs; Slurm job
// arrays and the local runner both run `treekit farm task SHOT INDEX` per task.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "treekit/tree/frame_pattern.h"

namespace treekit {

struct FarmShot {
  std::string treekit;               // the executable the tasks run
  std::string workdir;               // where the frame commands run (relative paths are from here)
  std::vector<std::string> command;  // the frame command without --time/--frames/--fps/-o: "pose IN --forces F"
  std::string output;                // -o with one frame field, e.g. "shot/posed_%04d.tree"
  std::int32_t first_frame = 0;
  std::int32_t last_frame = 0;
  double fps = 24.0;
  std::int32_t chunk = 10;           // frames a task
  std::vector<std::string> job_ids;  // Slurm jobs submitted for the shot, oldest first
};

// The commands a farm distributes.
inline constexpr std::string_view kFarmCommands[] = {"pose", "render", "deform"};

// Throws InvalidParameter naming the field: an unknown command, an output without a frame
// field, frames out of order, a chunk below 1, fps not positive and finite, an option the
// farm sets itself (--time, --frames, --fps, -o) in the command.
void validate_farm_shot(const FarmShot& shot);

std::int32_t farm_task_count(const FarmShot& shot);

struct FrameSpan {
  std::int32_t first = 0, last = 0;  // inclusive
};
// The frames of task `index` (0-based). Precondition: index < farm_task_count(shot).
FrameSpan farm_task_frames(const FarmShot& shot, std::int32_t index);

// The output file of `frame`, relative to workdir unless the pattern is absolute.
std::filesystem::path farm_frame_path(const FarmShot& shot, std::int32_t frame);

// The frames of `span` whose file does not exist (relative to workdir).
std::vector<std::int32_t> missing_frames(const FarmShot& shot, FrameSpan span);

// The tasks with a frame missing, in order.
std::vector<std::int32_t> unfinished_tasks(const FarmShot& shot);

// Consecutive runs of sorted frames.
std::vector<FrameSpan> frame_runs(std::span<const std::int32_t> frames);

// The argument list (without the executable) that makes the frames of `run`: one frame for
// pose and render, any run for deform.
std::vector<std::string> farm_frame_arguments(const FarmShot& shot, FrameSpan run);

// "0-3,5,7-8": sorted numbers as runs, Slurm's --array list (another separator for people:
// "0-3, 5, 7-8").
std::string slurm_array_list(std::span<const std::int32_t> indices, std::string_view separator = ",");

struct SbatchOptions {
  std::string job_name = "treekit";
  std::vector<std::string> extra;  // more #SBATCH lines' options, e.g. "--partition=render"
  std::string log_pattern;         // --output, with %a for the task; empty: Slurm's default
};
// The batch script of a job array whose tasks run `treekit farm task SHOT $SLURM_ARRAY_TASK_ID`.
std::string sbatch_script(const FarmShot& shot, const std::filesystem::path& shot_file,
                          const SbatchOptions& options = {});

// The shot file. farm_shot_from_json throws FileError "<source>: <field>: <problem>".
std::string farm_shot_to_json(const FarmShot& shot);
FarmShot farm_shot_from_json(std::string_view text, std::string_view source = "<memory>");
FarmShot read_farm_shot(const std::filesystem::path& path);
void write_farm_shot(const FarmShot& shot, const std::filesystem::path& path);

// A shell word: quoted unless it is made of safe characters only.
std::string shell_quote(std::string_view word);

}  // namespace treekit
