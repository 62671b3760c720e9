// treekit species: the bundled Weber–Penn presets.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "treekit/tree/species_params.h"

namespace treekit::cli {

void add_species_command(CLI::App& app) {
  struct Args {
    bool json = false;
    std::string show;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("species", "List the bundled species presets");
  cmd->add_flag("--json", args->json, "Print the names as a JSON array");
  cmd->add_option("--show", args->show,
                  "Print every parameter treekit grows a preset or a species file (.json, Arbaro .xml) with, as "
                  "JSON (a starting point for --params)");
  cmd->footer(
      "Examples:\n"
      "  treekit species\n"
      "  treekit species --show weeping_willow > willow.json\n"
      "  treekit species --show my_arbaro_species.xml\n");
  cmd->callback([args] {
    if (!args->show.empty()) {
      const std::filesystem::path path(args->show);
      const bool file = path.extension() == ".json" || path.extension() == ".xml" || std::filesystem::exists(path);
      const WeberPennParams p = file ? load_species_params(path) : bundled_species_params(args->show);
      std::fputs(species_params_to_json(p).c_str(), stdout);
      return;
    }
    const std::vector<std::string> names = bundled_species();
    if (args->json) {
      std::printf("%s\n", nlohmann::json(names).dump().c_str());
      return;
    }
    for (const std::string& name : names) std::printf("%s\n", name.c_str());
  });
}

}  // namespace treekit::cli
