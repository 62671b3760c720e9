// treekit convert: between .tree and .tree.json, optionally quantised.

#include <string>

#include "commands.h"
#include "output_guard.h"
#include "treekit/tree/tree_io.h"

namespace treekit::cli {

void add_convert_command(CLI::App& app) {
  struct Args {
    std::string input, output;
    bool quantize = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("convert", "Convert a tree between .tree (binary) and .tree.json (text)");
  cmd->add_option("input", args->input, "Tree file to read (.tree or .tree.json)")->required();
  cmd->add_option("output", args->output, "Tree file to write; the kind follows the extension")->required();
  cmd->add_flag("--quantize", args->quantize, "Store positions and radii as 16-bit integers (binary only)");
  cmd->footer(
      "Examples:\n  treekit convert tupelo.tree tupelo.tree.json\n  treekit convert tupelo.tree.json small.tree "
      "--quantize");
  cmd->callback([args] {
    refuse_output_over_input("convert", {{"input", args->input}}, {{"output", args->output}});
    const Tree tree = read_tree(args->input);
    write_tree(tree, args->output, TreeWriteOptions{.quantize = args->quantize});
  });
}

}  // namespace treekit::cli
