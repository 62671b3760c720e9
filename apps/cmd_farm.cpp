// treekit farm: a shot's frames cut into tasks, submitted as a Slurm job array or run here,
// each task idempotent; status and resume from what is on disk (farm_shot.h).

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "commands.h"
#include "frame_range.h"
#include "terminal.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/farm_shot.h"
#include "treekit/tree/file_util.h"

namespace treekit::cli {
namespace {

namespace fs = std::filesystem;

// The files of a shot folder.
fs::path shot_file(const fs::path& folder) { return folder / "shot.json"; }
fs::path script_file(const fs::path& folder) { return folder / "job.sbatch"; }
fs::path log_folder(const fs::path& folder) { return folder / "logs"; }
fs::path task_log(const fs::path& folder, std::int32_t task) {
  return log_folder(folder) / ("task-" + std::to_string(task) + ".log");
}

// A shot folder given as the folder or its shot.json.
fs::path shot_folder_of(const std::string& path) {
  const fs::path p(path);
  return p.filename() == "shot.json" ? p.parent_path() : p;
}

// The folder `farm submit` uses when --shot is not given: beside the frames, named after them
// ("shot/posed_%04d.tree": "shot/posed.farm").
fs::path default_shot_folder(const std::string& output) {
  const FramePattern pattern = parse_frame_pattern(output);
  std::string stem = fs::path(pattern.before).filename().string();
  while (!stem.empty() && (stem.back() == '_' || stem.back() == '.' || stem.back() == '-')) stem.pop_back();
  if (stem.empty()) stem = "frames";
  return fs::path(pattern.before).parent_path() / (stem + ".farm");
}

fs::path own_executable() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error("farm: cannot find treekit's own executable (/proc/self/exe: " + ec.message() + ")");
  return exe;
}

std::optional<fs::path> find_program(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  dirs += ":/usr/sbin:/sbin";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const std::size_t colon = std::min(dirs.find(':', start), dirs.size());
    const fs::path candidate = fs::path(dirs.substr(start, colon - start)) / name;
    if (!candidate.empty() && ::access(candidate.c_str(), X_OK) == 0) return candidate;
    start = colon + 1;
  }
  return std::nullopt;
}

// A child process: the program with arguments, in `workdir`, stdout and stderr to `log`
// (appended) when given.
pid_t spawn(const fs::path& program, const std::vector<std::string>& args, const fs::path& workdir,
            const fs::path& log = {}) {
  std::vector<std::string> argv_strings{program.string()};
  argv_strings.insert(argv_strings.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& s : argv_strings) argv.push_back(s.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw Error("farm: cannot start " + program.string() + ": fork failed");
  if (pid == 0) {
    if (!workdir.empty() && ::chdir(workdir.c_str()) != 0) ::_exit(126);
    if (!log.empty()) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0666);
      if (fd < 0) ::_exit(126);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    ::execv(program.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

std::string describe_status(int status) {
  if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return "signal " + std::to_string(WTERMSIG(status));
  return "status " + std::to_string(status);
}

// Waits for every child; on Ctrl-C or SIGTERM passes the signal on once, waits for them to
// stop (each removes its own temporaries), and throws Cancelled. `done(i, status)` is told
// of each child as it ends.
template <class Done>
void wait_all(std::vector<pid_t>& children, Done done) {
  bool forwarded = false;
  std::size_t left = std::count_if(children.begin(), children.end(), [](pid_t p) { return p > 0; });
  while (left > 0) {
    if (interrupt_flag().load() && !forwarded) {
      for (const pid_t p : children)
        if (p > 0) ::kill(p, SIGTERM);
      forwarded = true;
    }
    bool any = false;
    for (std::size_t i = 0; i < children.size(); ++i) {
      if (children[i] <= 0) continue;
      int status = 0;
      if (::waitpid(children[i], &status, WNOHANG) == children[i]) {
        children[i] = 0;
        --left;
        any = true;
        done(i, status);
      }
    }
    if (!any) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (forwarded) throw Cancelled();
}

// --- farm task -------------------------------------------------------------------------

void run_task(const std::string& shot_path, std::int32_t index) {
  const fs::path folder = shot_folder_of(shot_path);
  const FarmShot shot = read_farm_shot(shot_file(folder));
  const std::int32_t tasks = farm_task_count(shot);
  if (index < 0 || index >= tasks)
    throw InvalidParameter("farm task: " + shot_file(folder).string() + ": task " + std::to_string(index) +
                           " is not one of its " + std::to_string(tasks) + " (0-" + std::to_string(tasks - 1) + ")");
  const FrameSpan span = farm_task_frames(shot, index);
  const std::vector<std::int32_t> missing = missing_frames(shot, span);
  std::printf("task %d: frames %d-%d, %zu to make\n", index, span.first, span.last, missing.size());
  std::fflush(stdout);
  for (const FrameSpan& run : frame_runs(missing)) {
    // pose and render make one frame a command, deform a run.
    std::vector<FrameSpan> commands;
    if (shot.command.front() == "deform")
      commands.push_back(run);
    else
      for (std::int32_t f = run.first; f <= run.last; ++f) commands.push_back({f, f});
    for (const FrameSpan& c : commands) {
      if (interrupt_flag().load()) throw Cancelled();
      std::vector<pid_t> child{spawn(shot.treekit, farm_frame_arguments(shot, c), shot.workdir)};
      int result = 0;
      wait_all(child, [&](std::size_t, int status) { result = status; });
      if (!WIFEXITED(result) || WEXITSTATUS(result) != 0)
        throw Error("farm task " + std::to_string(index) + ": frame" + (c.first == c.last ? " " : "s ") +
                    std::to_string(c.first) + (c.first == c.last ? "" : "-" + std::to_string(c.last)) + ": " +
                    shot.command.front() + " ended with " + describe_status(result));
    }
  }
  std::printf("task %d: done\n", index);
}

// --- farm status ----------------------------------------------------------------------------

void print_status(const std::string& shot_path) {
  const fs::path folder = shot_folder_of(shot_path);
  const FarmShot shot = read_farm_shot(shot_file(folder));
  const std::vector<std::int32_t> missing = missing_frames(shot, {shot.first_frame, shot.last_frame});
  const std::int64_t total = std::int64_t(shot.last_frame) - shot.first_frame + 1;
  const std::vector<std::int32_t> tasks = unfinished_tasks(shot);
  std::printf("%s: %lld of %lld frames done (%s frames %d-%d, %d tasks of %d)\n", shot.output.c_str(),
              static_cast<long long>(total - std::int64_t(missing.size())), static_cast<long long>(total),
              shot.command.front().c_str(), shot.first_frame, shot.last_frame, farm_task_count(shot), shot.chunk);
  if (!missing.empty())
    std::printf("missing frames %s; tasks to run: %s (farm submit --resume --shot %s)\n",
                slurm_array_list(missing, ", ").c_str(), slurm_array_list(tasks).c_str(), folder.string().c_str());
}

// --- farm submit ----------------------------------------------------------------------------

struct SubmitArgs {
  std::string frames;
  double fps = 24.0;
  std::int32_t chunk = 10;
  std::string output;
  std::string shot;
  bool dry_run = false;
  bool local = false;
  int threads = 0;
  bool resume = false;
  std::vector<std::string> sbatch_options;
  std::vector<std::string> command;
};

// A whole number for a farm option found in the frame command.
std::int32_t parse_count(const std::string& text, const std::string& option) {
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || v < INT32_MIN || v > INT32_MAX)
    throw InvalidParameter("farm: " + option + ": '" + printable(text, 40) + "' is not a whole number");
  return static_cast<std::int32_t>(v);
}

// Takes the farm's own options out of the frame command, where a user naturally writes some
// of them (-o, --frames, --fps) or adds them last (--dry-run): none of them is an option of
// pose, render or deform.
void take_farm_options(SubmitArgs& args) {
  std::vector<std::string> kept;
  const std::size_t n = args.command.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::string& w = args.command[i];
    const std::size_t eq = w.find('=');
    const std::string name = w.rfind("--", 0) == 0 && eq != std::string::npos ? w.substr(0, eq) : w;
    const auto value = [&]() -> std::string {
      if (eq != std::string::npos && name != w) return w.substr(eq + 1);
      if (i + 1 >= n) throw InvalidParameter("farm: " + name + " needs a value");
      return args.command[++i];
    };
    const auto once = [&](std::string& into) {
      if (!into.empty()) throw InvalidParameter("farm: " + name + " is given twice");
      into = value();
    };
    if (name == "-o" || name == "--output") {
      once(args.output);
    } else if (name == "--frames") {
      once(args.frames);
    } else if (name == "--shot") {
      once(args.shot);
    } else if (name == "--fps") {
      const std::string text = value();
      char* end = nullptr;
      args.fps = std::strtod(text.c_str(), &end);
      if (text.empty() || *end != '\0')
        throw InvalidParameter("farm: --fps: '" + printable(text, 40) + "' is not a number");
    } else if (name == "--chunk") {
      args.chunk = parse_count(value(), name);
    } else if (name == "--threads") {
      args.threads = parse_count(value(), name);
    } else if (name == "--sbatch-option") {
      args.sbatch_options.push_back(value());
    } else if (w == "--dry-run") {
      args.dry_run = true;
    } else if (w == "--local") {
      args.local = true;
    } else if (w == "--resume") {
      args.resume = true;
    } else {
      kept.push_back(w);
    }
  }
  args.command = std::move(kept);
}

// The inputs a frame command reads: its positional files and --forces/--anim.
std::vector<std::pair<std::string, std::string>> command_inputs(const std::vector<std::string>& command) {
  std::vector<std::pair<std::string, std::string>> inputs;
  const std::size_t positional = command.front() == "deform" ? 2 : 1;
  std::size_t seen = 0;
  for (std::size_t i = 1; i < command.size(); ++i) {
    const std::string& w = command[i];
    if (w == "--forces" || w == "--anim" || w == "--tree" || w == "--leaf-shape") {
      if (i + 1 < command.size() && (w != "--leaf-shape" || (command[i + 1] != "quad" && command[i + 1] != "blade")))
        inputs.emplace_back(w, command[i + 1]);
      ++i;
    } else if (w.rfind("--", 0) == 0 || w.rfind("-", 0) == 0) {
      // An option of the frame command; its value, if any, follows and is not a file we know.
      if (w.find('=') == std::string::npos && i + 1 < command.size() && command[i + 1].rfind("-", 0) != 0 &&
          w != "--no-leaves" && w != "--full-detail" && w != "--no-ground" && w != "--transparent" && w != "--ortho" &&
          w != "--wireframe" && w != "--no-accumulate" && w != "--instanced-leaves")
        ++i;
    } else if (seen < positional) {
      inputs.emplace_back(command.front() == "deform" && seen == 0 ? "skin" : "input", w);
      ++seen;
    }
  }
  return inputs;
}

void refuse_missing_inputs(const FarmShot& shot) {
  for (const auto& [role, path] : command_inputs(shot.command)) {
    const fs::path p = fs::path(shot.workdir) / path;
    std::error_code ec;
    const fs::file_status st = fs::status(p, ec);
    if (ec || !fs::exists(st))
      throw InvalidParameter("farm: " + shot.command.front() + " " + role + ": " + printable(path, 200) +
                             ": no such file; nothing submitted");
    if (!fs::is_regular_file(st))
      throw InvalidParameter("farm: " + shot.command.front() + " " + role + ": " + printable(path, 200) +
                             (fs::is_directory(st) ? ": is a folder" : ": is not a regular file") +
                             "; nothing submitted");
  }
}

// Runs the tasks here, `threads` at a time, each as `treekit farm task` (the same process a
// Slurm task runs), its output appended to its log.
void run_local(const FarmShot& shot, const fs::path& folder, const std::vector<std::int32_t>& tasks, int threads) {
  ProgressBar bar;
  std::vector<pid_t> running;
  std::vector<std::int32_t> running_task;
  std::size_t next = 0, finished = 0;
  std::vector<std::string> failures;
  const std::size_t width = static_cast<std::size_t>(std::max(1, threads));
  while (finished < tasks.size()) {
    while (next < tasks.size() && running.size() < width && !interrupt_flag().load()) {
      running.push_back(spawn(shot.treekit, {"farm", "task", folder.string(), std::to_string(tasks[next])}, {},
                              task_log(folder, tasks[next])));
      running_task.push_back(tasks[next]);
      ++next;
    }
    // Wait for the first of the running tasks to end.
    bool ended = false;
    while (!ended) {
      if (interrupt_flag().load()) {
        wait_all(running, [](std::size_t, int) {});  // passes the signal on, throws Cancelled
      }
      for (std::size_t i = 0; i < running.size() && !ended; ++i) {
        int status = 0;
        if (::waitpid(running[i], &status, WNOHANG) == running[i]) {
          if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
            failures.push_back("task " + std::to_string(running_task[i]) + " (" + describe_status(status) + ", see " +
                               task_log(folder, running_task[i]).string() + ")");
          running.erase(running.begin() + static_cast<std::ptrdiff_t>(i));
          running_task.erase(running_task.begin() + static_cast<std::ptrdiff_t>(i));
          ended = true;
        }
      }
      if (!ended) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ++finished;
    report_progress(bar.progress(), "tasks", double(finished) / double(tasks.size()));
  }
  bar.finish();
  if (!failures.empty()) {
    std::string list;
    for (const std::string& f : failures) list += (list.empty() ? "" : "; ") + f;
    throw Error("farm: " + std::to_string(failures.size()) + " of " + std::to_string(tasks.size()) +
                " tasks failed: " + list);
  }
}

// Submits the tasks as one Slurm job array; returns the job id.
std::string submit_slurm(const fs::path& folder, const std::vector<std::int32_t>& tasks) {
  const std::optional<fs::path> sbatch = find_program("sbatch");
  if (!sbatch)
    throw InvalidParameter(
        "farm: sbatch not found: install Slurm's client (Debian: slurm-client) or run the tasks "
        "here with --local; nothing submitted");
  const fs::path out = folder / ".sbatch-output";
  std::error_code stale;
  fs::remove(out, stale);  // the output of an sbatch that was interrupted
  std::vector<pid_t> child{
      spawn(*sbatch, {"--parsable", "--array=" + slurm_array_list(tasks), script_file(folder).string()}, {}, out)};
  int result = 0;
  wait_all(child, [&](std::size_t, int status) { result = status; });
  std::string text;
  try {
    ReadFileOptions options;
    options.max_bytes = 1 << 20;
    text = read_file_text(out, options);
  } catch (const FileError&) {
  }
  std::error_code ec;
  fs::remove(out, ec);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  if (!WIFEXITED(result) || WEXITSTATUS(result) != 0)
    throw Error("farm: sbatch refused the job (" + describe_status(result) + "): " + printable(text, 400));
  // --parsable prints "jobid" or "jobid;cluster" on the last line.
  const std::size_t line = text.rfind('\n');
  const std::string last = line == std::string::npos ? text : text.substr(line + 1);
  return last.substr(0, last.find(';'));
}

void run_submit(SubmitArgs args) {
  take_farm_options(args);
  if (args.command.empty())
    throw InvalidParameter("farm submit: name the frame command: pose, render or deform with its inputs");
  if (args.output.empty())
    throw InvalidParameter("farm submit: -o PATTERN (with a frame field, e.g. %04d) is required");
  if (args.frames.empty()) throw InvalidParameter("farm submit: --frames A-B is required");
  const FrameRange range = parse_frames(args.frames, "farm submit");
  FarmShot shot;
  shot.treekit = own_executable().string();
  shot.workdir = fs::current_path().string();
  shot.command = args.command;
  shot.output = args.output;
  shot.first_frame = range.first;
  shot.last_frame = range.last;
  shot.fps = args.fps;
  shot.chunk = args.chunk;
  validate_farm_shot(shot);
  refuse_missing_inputs(shot);
  const fs::path folder = fs::absolute(args.shot.empty() ? default_shot_folder(shot.output) : fs::path(args.shot));

  std::vector<std::int32_t> tasks;
  if (fs::exists(shot_file(folder))) {
    if (!args.resume)
      throw InvalidParameter("farm submit: " + shot_file(folder).string() +
                             " exists: --resume runs its unfinished tasks, or give another --shot");
    const FarmShot before = read_farm_shot(shot_file(folder));
    const auto differs = [&](const char* field, bool d) {
      if (d)
        throw InvalidParameter("farm submit --resume: " + shot_file(folder).string() + ": " + field +
                               " differs from the shot submitted; give another --shot for a new shot");
    };
    differs("the frame command", before.command != shot.command);
    differs("-o", before.output != shot.output);
    differs("--frames", before.first_frame != shot.first_frame || before.last_frame != shot.last_frame);
    differs("--fps", before.fps != shot.fps);
    differs("--chunk", before.chunk != shot.chunk);
    differs("the working folder", before.workdir != shot.workdir);
    shot.job_ids = before.job_ids;
    tasks = unfinished_tasks(shot);
    if (tasks.empty()) {
      std::printf("%s: every frame is done; nothing to run\n", shot.output.c_str());
      return;
    }
  } else {
    if (args.resume) throw InvalidParameter("farm submit --resume: " + shot_file(folder).string() + ": no such shot");
    for (std::int32_t i = 0; i < farm_task_count(shot); ++i) tasks.push_back(i);
  }

  SbatchOptions sbatch;
  sbatch.job_name = "treekit-" + shot.command.front();
  sbatch.extra = args.sbatch_options;
  sbatch.log_pattern = (log_folder(folder) / "task-%a.log").string();
  const std::string script = sbatch_script(shot, folder, sbatch);
  if (args.dry_run) {
    std::printf("%s", script.c_str());
    std::printf("# would write %s and %s, then run: sbatch --parsable --array=%s %s\n",
                shot_file(folder).string().c_str(), script_file(folder).string().c_str(),
                slurm_array_list(tasks).c_str(), script_file(folder).string().c_str());
    return;
  }
  fs::create_directories(log_folder(folder));
  const fs::path frames_folder = fs::path(shot.workdir) / farm_frame_path(shot, shot.first_frame).parent_path();
  fs::create_directories(frames_folder);
  write_farm_shot(shot, shot_file(folder));
  write_file_atomically(script_file(folder), script);
  if (args.local) {
    const int threads =
        args.threads > 0 ? args.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    run_local(shot, folder, tasks, threads);
    std::printf("%s: %zu task%s run here (%d at a time); %s\n", shot.output.c_str(), tasks.size(),
                tasks.size() == 1 ? "" : "s", threads, shot_file(folder).string().c_str());
    return;
  }
  const std::string job = submit_slurm(folder, tasks);
  shot.job_ids.push_back(job);
  write_farm_shot(shot, shot_file(folder));
  std::printf("%s: Slurm job %s, %zu task%s (%s) of %d frames; status: treekit farm status %s\n", shot.output.c_str(),
              job.c_str(), tasks.size(), tasks.size() == 1 ? "" : "s", slurm_array_list(tasks).c_str(), shot.chunk,
              folder.string().c_str());
}

}  // namespace

void add_farm_command(CLI::App& app) {
  CLI::App* farm = app.add_subcommand(
      "farm", "Cut a shot's frames into tasks for a Slurm job array (or run them here), see what is done, resume");
  farm->require_subcommand(1);

  auto args = std::make_shared<SubmitArgs>();
  CLI::App* submit = farm->add_subcommand(
      "submit", "Write the shot and submit its tasks: COMMAND is pose, render or deform with its inputs and options");
  submit->prefix_command();
  submit->add_option("--frames", args->frames, "Frames A-B, inclusive (also taken from the command)");
  submit->add_option("--fps", args->fps, "Frames per second: frame f is at time f / fps")->capture_default_str();
  submit->add_option("--chunk", args->chunk, "Frames a task")->capture_default_str();
  submit->add_option("-o,--output", args->output,
                     "Frame files, with one frame field (shot/frame_%04d.png; also taken from the command)");
  submit->add_option("--shot", args->shot,
                     "Shot folder (shot.json, job.sbatch, logs/); default: beside the frames, e.g. shot/frame.farm");
  submit->add_flag("--dry-run", args->dry_run,
                   "Print the batch script and the sbatch command; write and submit nothing");
  submit->add_flag("--local", args->local, "Run the tasks on this machine instead of Slurm");
  submit->add_option("--threads", args->threads, "With --local: tasks at a time (default: one per core)");
  submit->add_flag("--resume", args->resume, "Submit only the tasks of an existing shot that have frames missing");
  submit
      ->add_option("--sbatch-option", args->sbatch_options,
                   "An #SBATCH option for the job, e.g. --sbatch-option=--partition=render (repeatable)")
      ->allow_extra_args(false);  // one value an occurrence: what follows is the frame command
  submit->footer(
      "Examples:\n"
      "  treekit farm submit --frames 0-239 --chunk 24 pose tupelo.tree --forces breeze.json -o shot/tupelo_%04d.tree\n"
      "  treekit farm submit --frames 0-47 --local render tupelo.tree --forces breeze.json --size 640x480 -o "
      "shot/frame_%04d.png\n"
      "  treekit farm submit --frames 0-47 --dry-run deform tupelo.skin tupelo.tree --forces breeze.json -o "
      "shot/mesh_%04d.ply\n"
      "  treekit farm submit --resume --frames 0-239 --chunk 24 pose tupelo.tree --forces breeze.json -o "
      "shot/tupelo_%04d.tree");
  submit->callback([submit, args] {
    SubmitArgs a = *args;
    a.command = submit->remaining();
    if (!a.command.empty() && a.command.front() == "--") a.command.erase(a.command.begin());
    run_submit(std::move(a));
  });

  auto status_path = std::make_shared<std::string>();
  CLI::App* status = farm->add_subcommand("status", "Frames done and missing, and the tasks left to run");
  status->add_option("shot", *status_path, "Shot folder (or its shot.json)")->required();
  status->callback([status_path] { print_status(*status_path); });

  struct TaskArgs {
    std::string shot;
    std::int32_t index = 0;
  };
  auto task = std::make_shared<TaskArgs>();
  CLI::App* task_cmd = farm->add_subcommand("task", "Make the missing frames of one task (what each Slurm task runs)");
  task_cmd->add_option("shot", task->shot, "Shot folder (or its shot.json)")->required();
  task_cmd->add_option("index", task->index, "Task index, 0-based ($SLURM_ARRAY_TASK_ID)")->required();
  task_cmd->callback([task] { run_task(task->shot, task->index); });
}

}  // namespace treekit::cli
