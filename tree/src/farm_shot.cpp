#include "treekit/tree/farm_shot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <system_error>

#include <nlohmann/json.hpp>

#include "json_fields.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

bool is_farm_command(std::string_view name) {
  return std::find(std::begin(kFarmCommands), std::end(kFarmCommands), name) != std::end(kFarmCommands);
}

// "--time 1" and "--time=1" alike.
bool names_option(std::string_view word, std::string_view option) {
  return word == option ||
         (word.size() > option.size() && word.substr(0, option.size()) == option && word[option.size()] == '=');
}

// Frame f at fps as the shortest decimal that parses back to the same double.
std::string time_text(std::int32_t frame, double fps) {
  const double t = double(frame) / fps;
  char buf[40];
  for (int digits = 6; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, t);
    if (std::strtod(buf, nullptr) == t) break;
  }
  return buf;
}

std::string number_text(double v) {
  char buf[40];
  for (int digits = 6; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

}  // namespace

void validate_farm_shot(const FarmShot& shot) {
  if (shot.command.empty() || !is_farm_command(shot.command.front()))
    throw InvalidParameter("farm: the frame command must be pose, render or deform (got \"" +
                           (shot.command.empty() ? std::string() : printable(shot.command.front(), 40)) + "\")");
  for (const std::string& word : shot.command)
    for (const char* option : {"--time", "--frames", "--fps", "-o", "--output"})
      if (names_option(word, option))
        throw InvalidParameter("farm: " + std::string(option) +
                               " is set by the farm for each task; leave it out of the " + shot.command.front() +
                               " command (give --frames, --fps and -o to farm submit)");
  const FramePattern pattern = parse_frame_pattern(shot.output);
  if (!pattern.has_field)
    throw InvalidParameter("farm: -o: " + printable(shot.output, 80) +
                           " has no frame field: each frame needs its own file (e.g. shot/frame_%04d." +
                           (shot.command.front() == "render" ? "png"
                            : shot.command.front() == "pose" ? "tree"
                                                             : "ply") +
                           ")");
  if (shot.first_frame < 0 || shot.last_frame < shot.first_frame)
    throw InvalidParameter("farm: --frames: " + std::to_string(shot.first_frame) + "-" +
                           std::to_string(shot.last_frame) + " is not a range of frames from 0 up");
  if (shot.chunk < 1)
    throw InvalidParameter("farm: --chunk: " + std::to_string(shot.chunk) + " frames a task; a task takes at least 1");
  if (!(shot.fps > 0.0) || !std::isfinite(shot.fps))
    throw InvalidParameter("farm: --fps: " + number_text(shot.fps) + " is not a positive frame rate");
  if (shot.command.front() == "deform" && fs::path(shot.output).extension() == ".glb")
    throw InvalidParameter("farm: -o: " + printable(shot.output, 80) +
                           ": a GLB holds a whole animation, not one frame; deform to .ply or .obj frames");
}

std::int32_t farm_task_count(const FarmShot& shot) {
  const std::int64_t frames = std::int64_t(shot.last_frame) - shot.first_frame + 1;
  return static_cast<std::int32_t>((frames + shot.chunk - 1) / shot.chunk);
}

FrameSpan farm_task_frames(const FarmShot& shot, std::int32_t index) {
  const std::int64_t first = std::int64_t(shot.first_frame) + std::int64_t(index) * shot.chunk;
  return {static_cast<std::int32_t>(first),
          static_cast<std::int32_t>(std::min<std::int64_t>(shot.last_frame, first + shot.chunk - 1))};
}

fs::path farm_frame_path(const FarmShot& shot, std::int32_t frame) {
  return parse_frame_pattern(shot.output).name(frame);
}

std::vector<std::int32_t> missing_frames(const FarmShot& shot, FrameSpan span) {
  const FramePattern pattern = parse_frame_pattern(shot.output);
  const fs::path workdir = shot.workdir;
  std::vector<std::int32_t> out;
  for (std::int32_t f = span.first; f <= span.last; ++f) {
    std::error_code ec;
    if (!fs::is_regular_file(workdir / pattern.name(f), ec)) out.push_back(f);
    if (f == INT32_MAX) break;
  }
  return out;
}

std::vector<std::int32_t> unfinished_tasks(const FarmShot& shot) {
  std::vector<std::int32_t> out;
  for (std::int32_t i = 0; i < farm_task_count(shot); ++i)
    if (!missing_frames(shot, farm_task_frames(shot, i)).empty()) out.push_back(i);
  return out;
}

std::vector<FrameSpan> frame_runs(std::span<const std::int32_t> frames) {
  std::vector<FrameSpan> runs;
  for (const std::int32_t f : frames) {
    if (!runs.empty() && std::int64_t(runs.back().last) + 1 == f)
      runs.back().last = f;
    else
      runs.push_back({f, f});
  }
  return runs;
}

std::vector<std::string> farm_frame_arguments(const FarmShot& shot, FrameSpan run) {
  std::vector<std::string> args = shot.command;
  if (shot.command.front() == "deform") {
    args.insert(args.end(), {"--fps", number_text(shot.fps), "--frames",
                             std::to_string(run.first) + "-" + std::to_string(run.last), "-o", shot.output});
  } else {
    if (run.first != run.last) throw InvalidParameter("farm: " + shot.command.front() + " makes one frame a run");
    args.insert(args.end(),
                {"--time", time_text(run.first, shot.fps), "-o", farm_frame_path(shot, run.first).string()});
  }
  return args;
}

std::string slurm_array_list(std::span<const std::int32_t> indices, std::string_view separator) {
  std::string out;
  for (const FrameSpan& run : frame_runs(indices)) {
    if (!out.empty()) out += separator;
    out += std::to_string(run.first);
    if (run.last != run.first) out += '-' + std::to_string(run.last);
  }
  return out;
}

std::string shell_quote(std::string_view word) {
  const bool safe = !word.empty() && std::all_of(word.begin(), word.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           std::string_view("@%+=:,./_-").find(c) != std::string_view::npos;
  });
  if (safe) return std::string(word);
  std::string out = "'";
  for (const char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string sbatch_script(const FarmShot& shot, const fs::path& shot_file, const SbatchOptions& options) {
  std::string s = "#!/bin/sh\n";
  s += "# " + std::to_string(farm_task_count(shot)) + " tasks of " + std::to_string(shot.chunk) +
       " frames: " + shot.command.front() + " frames " + std::to_string(shot.first_frame) + "-" +
       std::to_string(shot.last_frame) + " to " + shot.output + "\n";
  s += "#SBATCH --job-name=" + shell_quote(options.job_name) + "\n";
  s += "#SBATCH --chdir=" + shell_quote(shot.workdir) + "\n";
  if (!options.log_pattern.empty()) s += "#SBATCH --output=" + shell_quote(options.log_pattern) + "\n";
  for (const std::string& extra : options.extra) s += "#SBATCH " + extra + "\n";
  s += "exec " + shell_quote(shot.treekit) + " farm task " + shell_quote(shot_file.string()) +
       " \"$SLURM_ARRAY_TASK_ID\"\n";
  return s;
}

std::string farm_shot_to_json(const FarmShot& shot) {
  Json j;
  j["format"] = "treekit-farm";
  j["version"] = 1;
  j["treekit"] = shot.treekit;
  j["workdir"] = shot.workdir;
  j["command"] = shot.command;
  j["output"] = shot.output;
  j["frames"] = {shot.first_frame, shot.last_frame};
  j["fps"] = shot.fps;
  j["chunk"] = shot.chunk;
  j["jobs"] = shot.job_ids;
  return j.dump(2) + "\n";
}

FarmShot farm_shot_from_json(std::string_view text, std::string_view source) {
  using detail::json_fail;
  Json j;
  try {
    j = Json::parse(text);
  } catch (const Json::parse_error& e) {
    throw FileError(std::string(source) + ": not valid JSON (" + e.what() + ")");
  }
  detail::json_check_keys(
      j, source, "",
      {"format", "version", "treekit", "workdir", "command", "output", "frames", "fps", "chunk", "jobs"});
  if (!j.contains("format") || j["format"] != "treekit-farm")
    json_fail(source, "format", "not a treekit farm shot (expected \"treekit-farm\")");
  if (detail::json_integer<int>(j.value("version", Json(0)), source, "version", 1, 1000) != 1)
    json_fail(source, "version", "version " + j["version"].dump() + " is newer than this treekit reads (1)");
  const auto string_of = [&](const char* key) {
    if (!j.contains(key) || !j[key].is_string()) json_fail(source, key, "expected a string");
    return j[key].get<std::string>();
  };
  FarmShot shot;
  shot.treekit = string_of("treekit");
  shot.workdir = string_of("workdir");
  shot.output = string_of("output");
  const auto strings_of = [&](const char* key, bool required) {
    std::vector<std::string> out;
    if (!j.contains(key)) {
      if (required) json_fail(source, key, "missing");
      return out;
    }
    if (!j[key].is_array()) json_fail(source, key, "expected an array of strings");
    for (std::size_t i = 0; i < j[key].size(); ++i) {
      if (!j[key][i].is_string())
        json_fail(source, std::string(key) + "[" + std::to_string(i) + "]", "expected a string");
      out.push_back(j[key][i].get<std::string>());
    }
    return out;
  };
  shot.command = strings_of("command", true);
  shot.job_ids = strings_of("jobs", false);
  if (!j.contains("frames") || !j["frames"].is_array() || j["frames"].size() != 2)
    json_fail(source, "frames", "expected [first, last]");
  shot.first_frame = detail::json_integer<std::int32_t>(j["frames"][0], source, "frames[0]", 0, INT32_MAX - 1);
  shot.last_frame = detail::json_integer<std::int32_t>(j["frames"][1], source, "frames[1]", 0, INT32_MAX - 1);
  shot.fps = detail::json_number(j.value("fps", Json()), source, "fps");
  shot.chunk = detail::json_integer<std::int32_t>(j.value("chunk", Json()), source, "chunk", 1, INT32_MAX);
  try {
    validate_farm_shot(shot);
  } catch (const InvalidParameter& e) {
    throw FileError(std::string(source) + ": " + e.what());
  }
  return shot;
}

FarmShot read_farm_shot(const fs::path& path) {
  ReadFileOptions options;
  options.max_bytes = kMaxSettingsFileBytes;
  return farm_shot_from_json(read_file_text(path, options), path.string());
}

void write_farm_shot(const FarmShot& shot, const fs::path& path) {
  write_file_atomically(path, farm_shot_to_json(shot));
}

}  // namespace treekit
