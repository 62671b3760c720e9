// What a user waits for: each `treekit` command timed as a whole process (spawned, waited
// for), start-up included, on black tupelo (seed 13). Run with --benchmark_format=json; the
// in-process figures of the same work are in the other benchmarks.
//
// Arbaro, for comparison: set TREEKIT_ARBARO_JAR to a jar of Arbaro's command line (built
// from its public source with javac; its main class net.sourceforge.arbaro.arbaro) and the
// same parameter file is grown and written to OBJ by both, in the same run.

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <benchmark/benchmark.h>

extern char** environ;

namespace {

namespace fs = std::filesystem;

const fs::path& work_dir() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("treekit_cli_bench_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

std::string in_work(const std::string& name) { return (work_dir() / name).string(); }

// Runs `program` (treekit by default) with `args`, output to /dev/null; false when it fails.
bool run(const std::vector<std::string>& args, const char* program = TREEKIT_CLI) {
  std::vector<std::string> words{program};
  words.insert(words.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& w : words) argv.push_back(w.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return false;
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

const std::string& tupelo() {
  static const std::string path = [] {
    const std::string p = in_work("tupelo.tree");
    run({"grow", "--species", "black_tupelo", "--seed", "13", "-o", p});
    return p;
  }();
  return path;
}

// TREE: the tupelo's .tree; XML: Arbaro's parameter file of the black tupelo; OUTname: a
// file of the work folder.
std::vector<std::string> expand(std::vector<std::string> args) {
  for (std::string& a : args)
    if (a == "TREE")
      a = tupelo();
    else if (a == "XML")
      a = TREEKIT_DATA "/reference/weber-penn/black_tupelo.xml";
    else if (a.rfind("OUT", 0) == 0)
      a = in_work(a.substr(3));
  return args;
}

void command(benchmark::State& state, std::vector<std::string> args) {
  args = expand(std::move(args));
  for (auto _ : state)
    if (!run(args)) {
      state.SkipWithError("the command failed");
      break;
    }
}

// Commands one after the other in each iteration, as a script runs them.
void commands(benchmark::State& state, std::vector<std::vector<std::string>> lines) {
  for (auto& line : lines) line = expand(std::move(line));
  for (auto _ : state)
    for (const auto& line : lines)
      if (!run(line)) {
        state.SkipWithError("a command failed");
        return;
      }
}

// Arbaro 1.9.9 growing the same parameter file (seed 13) and writing OBJ.
void arbaro_to_obj(benchmark::State& state) {
  const char* jar = std::getenv("TREEKIT_ARBARO_JAR");
  if (!jar || !*jar) {
    state.SkipWithError("TREEKIT_ARBARO_JAR is not set");
    return;
  }
  const std::vector<std::string> args =
      expand({"-jar", jar, "-q", "-s", "13", "-f", "OBJ", "-o", "OUTarbaro.obj", "XML"});
  for (auto _ : state)
    if (!run(args, "java")) {
      state.SkipWithError("java -jar TREEKIT_ARBARO_JAR failed");
      break;
    }
}

BENCHMARK_CAPTURE(command, species, {"species"});

// The same command from the executable that loads every library, for the start-up cost.
void species_with_every_library(benchmark::State& state) {
  for (auto _ : state)
    if (!run({"species"}, TREEKIT_CLI_FULL)) {
      state.SkipWithError("the command failed");
      break;
    }
}
BENCHMARK(species_with_every_library);
BENCHMARK_CAPTURE(command, info, {"info", "TREE"});
BENCHMARK_CAPTURE(command, grow, {"grow", "--species", "black_tupelo", "--seed", "13", "-o", "OUTgrown.tree"});
BENCHMARK_CAPTURE(command, convert_to_json, {"convert", "TREE", "OUTtupelo.tree.json"});
BENCHMARK_CAPTURE(command, mesh_ply_no_leaves, {"mesh", "TREE", "--leaves", "none", "-o", "OUTtupelo.ply"});
BENCHMARK_CAPTURE(command, mesh_glb_instanced_leaves, {"mesh", "TREE", "-o", "OUTtupelo.glb", "--leaves", "instanced"});
BENCHMARK_CAPTURE(command, mesh_glb_default_leaves, {"mesh", "TREE", "-o", "OUTboth.glb"});
BENCHMARK_CAPTURE(command, mesh_glb_verify,
                  {"mesh", "TREE", "-o", "OUTverified.glb", "--verify", "--leaves", "instanced"});
BENCHMARK_CAPTURE(command, mesh_obj, {"mesh", "TREE", "-o", "OUTtupelo.obj"});
// Against Arbaro: its own parameter file, grown and meshed.
BENCHMARK_CAPTURE(commands, grow_xml_and_mesh_glb,
                  {{"grow", "--params", "XML", "--seed", "13", "-o", "OUTxml.tree"},
                   {"mesh", "OUTxml.tree", "-o", "OUTxml.glb"}});
BENCHMARK_CAPTURE(commands, grow_xml_and_mesh_obj,
                  {{"grow", "--params", "XML", "--seed", "13", "-o", "OUTxml.tree"},
                   {"mesh", "OUTxml.tree", "-o", "OUTxml.obj"}});
BENCHMARK(arbaro_to_obj)->Iterations(3)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(command, check_tubes_ply, {"check", "OUTtupelo.ply"});
BENCHMARK_CAPTURE(command, animate_breeze_48_frames,
                  {"animate", "TREE", "--forces", TREEKIT_DATA "/forces/breeze.json", "--frames", "0-47", "-o",
                   "OUTtupelo.treeanim"});
// The heavy commands, in the order a shot uses them (each reads what the one before wrote).
BENCHMARK_CAPTURE(command, fillet_hero_default,
                  {"fillet", "TREE", "-o", "OUThero.ply", "--no-twigs", "--leaves", "none"})
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(command, check_hero_ply, {"check", "OUThero.ply"})->Iterations(2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(command, bind_hero, {"bind", "OUThero.ply", "TREE", "-o", "OUThero.skin"})
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(command, deform_hero_4_frames,
                  {"deform", "OUThero.skin", "TREE", "--forces", TREEKIT_DATA "/forces/breeze.json", "--frames", "0-3",
                   "-o", "OUThero_%04d.ply"})
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(command, render_512, {"render", "TREE", "-o", "OUTtupelo.png", "--size", "512x512"})
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(command, pose_breeze,
                  {"pose", "TREE", "--forces", TREEKIT_DATA "/forces/breeze.json", "--time", "1", "-o",
                   "OUTposed.tree"});

}  // namespace

BENCHMARK_MAIN();
