// treekit grow: a Weber–Penn tree from a bundled species or a parameter file.

#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "option_checks.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/weber_penn.h"

namespace treekit::cli {
namespace {

Branch read_single_branch(const std::string& path) {
  const Tree tree = read_tree(path);
  if (tree.branches.size() != 1)
    throw FileError(path + ": branches: a trunk file must hold exactly one branch, this one has " +
                    std::to_string(tree.branches.size()));
  return tree.branches.front();
}

}  // namespace

void add_grow_command(CLI::App& app) {
  struct Args {
    std::string species;
    std::string params;
    std::string trunk;
    std::uint64_t seed = 1;
    int levels = -1;
    bool no_leaves = false;
    bool no_prune = false;
    bool quantize = false;
    bool lenient = false;
    std::string output;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("grow", "Grow a Weber-Penn tree (branches as curves, leaves as instances)");
  auto* species = cmd->add_option("--species", args->species, "Bundled species preset (see 'treekit species')");
  auto* params = cmd->add_option("--params", args->params, "Species parameters: .json or Arbaro .xml file");
  species->excludes(params);
  params->excludes(species);
  cmd->add_option("--trunk", args->trunk,
                  "Hand-modelled trunk: a .tree/.tree.json with one branch; its curve and radii replace the "
                  "generated trunk");
  cmd->add_option("--seed", args->seed, "Random seed (same seed, same tree)")
      ->check(unsigned_in(UINT64_MAX))
      ->capture_default_str();
  cmd->add_option("--levels", args->levels, "Recursion levels 1..9 (default: the species' Levels)")
      ->check(integer_in(1, 9));
  cmd->add_flag("--no-leaves", args->no_leaves, "Grow no leaves");
  cmd->add_flag("--no-prune", args->no_prune, "Ignore PruneRatio (no pruning to the envelope)");
  cmd->add_flag("--quantize", args->quantize, "Store CVs as 16-bit integers in a .tree file");
  cmd->add_flag("--lenient", args->lenient,
                "Skip unknown parameter names in --params with a warning (default: refuse the file)");
  cmd->add_option("-o,--output", args->output, "Output: .tree (binary) or .tree.json")->required();
  cmd->footer(
      "Examples:\n"
      "  treekit grow --species black_tupelo --seed 7 -o tupelo.tree\n"
      "  treekit grow --params data/reference/weber-penn/weeping_willow.xml -o willow.tree.json\n"
      "  treekit grow --species quaking_aspen --trunk my_trunk.tree.json --levels 2 --no-leaves -o aspen.tree\n");
  cmd->callback([args] {
    if (args->species.empty() == args->params.empty())
      throw InvalidParameter("grow: give exactly one of --species NAME or --params FILE");
    refuse_output_over_input("grow", {{"--params", args->params}, {"--trunk", args->trunk}}, {{"-o", args->output}});
    SpeciesReadOptions read;
    read.lenient = args->lenient;
    read.warn = [](const std::string& message) {
      std::fprintf(stderr, "treekit grow: warning: %s\n", message.c_str());
    };
    const WeberPennParams p =
        args->species.empty() ? load_species_params(args->params, read) : bundled_species_params(args->species);
    std::unique_ptr<Branch> trunk;
    if (!args->trunk.empty()) trunk = std::make_unique<Branch>(read_single_branch(args->trunk));

    ProgressBar bar;
    GrowOptions options;
    options.seed = args->seed;
    options.levels = args->levels;
    options.trunk = trunk.get();
    options.leaves = !args->no_leaves;
    options.prune = !args->no_prune;
    options.progress = bar.progress();
    const Tree tree = grow_tree(p, options);
    bar.finish();
    TreeWriteOptions write;
    write.quantize = args->quantize;
    write_tree(tree, args->output, write);
    std::size_t stems = 0;
    for (const Branch& b : tree.branches) stems += b.parent == kNoParent ? 1 : 0;
    std::printf("%s: %s%zu branches, %zu leaves\n", args->output.c_str(),
                stems > 1 ? (std::to_string(stems) + " stems, ").c_str() : "", tree.branches.size(),
                tree.leaves.size());
  });
}

}  // namespace treekit::cli
