#include "app.h"

#include <array>
#include <cstdio>
#include <exception>
#include <iostream>
#include <sstream>
#include <string>
#include <string_view>

#include "commands.h"
#include "terminal.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

namespace treekit::cli {
namespace {

// The commands `treekit` runs itself, and whether each builds large arrays (trees, meshes,
// poses) and so gains from malloc in huge pages (main.cpp); info reads a .tree's summary.
struct LightCommand {
  std::string_view name;
  bool allocates;
};
constexpr std::array<LightCommand, 10> kLightCommands{{{"grow", true},
                                                       {"info", false},
                                                       {"convert", true},
                                                       {"species", false},
                                                       {"pose", true},
                                                       {"animate", true},
                                                       {"mesh", true},
                                                       {"forest", true},
                                                       {"farm", false},
                                                       {"view", false}}};

const LightCommand* light_command(std::string_view name) {
  for (const LightCommand& c : kLightCommands)
    if (c.name == name) return &c;
  return nullptr;
}

}  // namespace

void configure_root(CLI::App& app) {
  app.description(
      "treekit: model, mesh and animate trees as hierarchies of curves.\n"
      "Run 'treekit <command> --help' for each command's options and examples.");
  app.name("treekit");
  app.require_subcommand(1);
  app.set_version_flag("--version", "treekit 0.1.0");
  app.footer(
      "Examples:\n"
      "  treekit species\n"
      "  treekit grow --species black_tupelo --seed 7 -o tupelo.tree\n"
      "  treekit info tupelo.tree --json\n"
      "  treekit convert tupelo.tree tupelo.tree.json\n"
      "  treekit mesh tupelo.tree -o tupelo.glb\n"
      "  treekit fillet tupelo.tree -o tupelo_hero.ply --no-twigs --leaves none\n"
      "  treekit check tupelo_hero.ply --json\n"
      "  treekit forest --species black_tupelo --species quaking_aspen --variants 3 --area 60,40 -o grove.forest.json\n"
      "  treekit pose tupelo.tree --forces data/forces/breeze.json --time 2.5 -o posed.tree\n"
      "  treekit bind tupelo_hero.ply tupelo.tree -o tupelo.skin\n"
      "  treekit deform tupelo.skin tupelo.tree --forces data/forces/breeze.json --frames 0-47 -o sway.glb\n"
      "  treekit render tupelo.tree -o tupelo.png\n"
      "  treekit lod tupelo.tree -o tupelo-lod.glb\n"
      "  treekit view tupelo.glb -o tupelo.html");
}

void add_light_commands(CLI::App& app, TubeSearch mesh_verify) {
  add_grow_command(app);
  add_info_command(app);
  add_convert_command(app);
  add_species_command(app);
  add_pose_command(app);
  add_animate_command(app);
  add_mesh_command(app, std::move(mesh_verify));
  add_forest_command(app);
  add_farm_command(app);
  add_view_command(app);
}

bool runs_in_light_executable(int argc, char** argv) {
  if (argc < 2 || !light_command(argv[1])) return false;
  // The exact search of mesh --verify needs CGAL (CLI11 also takes --verify=VALUE).
  if (std::string_view(argv[1]) == "mesh")
    for (int i = 2; i < argc; ++i)
      if (std::string_view(argv[i]).rfind("--verify", 0) == 0) return false;
  return true;
}

bool allocates_large_arrays(std::string_view command) {
  const LightCommand* c = light_command(command);
  return c && c->allocates;
}

namespace {
int report_interruption() {
  std::fprintf(stderr, "treekit: interrupted; no output was written\n");
  interruption_reported();
  return 130;
}

// After a signal no output is committed any more (set_output_cancel_flag), and a failure
// is most often the interruption's own doing: a worker finding its staged file removed.
// It is reported as the interruption it is.
int report_failure(const std::string& message) {
  if (interrupt_flag().load() && !committing_outputs()) return report_interruption();
  // Messages carry file names and text read from files: never raw to the terminal.
  std::fprintf(stderr, "treekit: error: %s\n", printable(message, 2000).c_str());
  return 1;
}

int parse_and_run(CLI::App& app, int argc, char** argv) {
  // CLI11 answers --help before it notices an unknown subcommand, so "treekit grwo --help"
  // would print the root help and succeed; the first word must name a command.
  if (argc > 1 && argv[1][0] != '-') {
    const std::string_view first = argv[1];
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
      known = known || sub->check_name(std::string(first));
    if (!known) {
      std::fprintf(stderr, "treekit: error: unknown command '%s' (run 'treekit --help' for the list)\n",
                   printable(first).c_str());
      return 2;
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);  // --help, --version
    // CLI11 echoes what was typed (an unknown option, a value it cannot convert or does not
    // accept): never raw to the terminal.
    std::ostringstream message;
    const int code = app.exit(e, std::cout, message);
    std::istringstream lines(message.str());
    for (std::string line; std::getline(lines, line);) std::fprintf(stderr, "%s\n", printable(line, 2000).c_str());
    return code;
  } catch (const HandOver&) {
    return kHandOver;
  } catch (const Cancelled&) {
    return report_interruption();
  } catch (const std::bad_alloc&) {
    return report_failure("out of memory");
  } catch (const std::exception& e) {  // Error and the rest
    return report_failure(e.what());
  }
  return 0;
}
}  // namespace

int run(CLI::App& app, int argc, char** argv) {
  install_signal_handlers();
  return exit_status(parse_and_run(app, argc, argv));
}

}  // namespace treekit::cli
