// treekit info: what a tree file holds.

#include <cstdio>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/tree_stats.h"

namespace treekit::cli {

void add_info_command(CLI::App& app) {
  struct Args {
    std::string input;
    bool json = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("info", "Summarise a .tree or .tree.json file");
  cmd->add_option("input", args->input, "Tree file")->required();
  cmd->add_flag("--json", args->json, "Print the figures as JSON");
  cmd->footer("Example:\n  treekit info tupelo.tree --json");
  cmd->callback([args] {
    // A .tree written by this treekit carries its figures: no need to decode 10k branches.
    TreeSummary summary;
    if (auto stored = read_tree_summary(args->input)) {
      summary = std::move(*stored);
    } else {
      const Tree tree = read_tree(args->input);
      summary = {tree.style, compute_stats(tree)};
    }
    const TreeStats& s = summary.stats;
    const TreeStyle& style = summary.style;
    const auto file_bytes = std::filesystem::file_size(args->input);
    if (args->json) {
      nlohmann::ordered_json j;
      j["file"] = args->input;
      j["file_bytes"] = file_bytes;
      j["species"] = style.species;
      j["branches"] = s.branches;
      j["cvs"] = s.cvs;
      j["leaves"] = s.leaves;
      j["stems"] = s.stems.size();  // level-0 roots: 1 for a tree on one trunk, more for a clump
      j["height"] = s.height;
      j["trunk_base_radius"] = s.trunk_base_radius;
      j["bounds"] = {{"min", {s.bounds.min.x, s.bounds.min.y, s.bounds.min.z}},
                     {"max", {s.bounds.max.x, s.bounds.max.y, s.bounds.max.z}}};
      j["binary_bytes"] = s.binary_bytes;
      j["quantized_bytes"] = s.quantized_bytes;
      nlohmann::ordered_json levels = nlohmann::ordered_json::array();
      for (std::size_t l = 0; l < s.levels.size(); ++l)
        levels.push_back({{"level", l},
                          {"branches", s.levels[l].branches},
                          {"cvs", s.levels[l].cvs},
                          {"leaves", s.levels[l].leaves},
                          {"total_length", s.levels[l].total_length}});
      j["levels"] = levels;
      nlohmann::ordered_json stems = nlohmann::ordered_json::array();
      for (const StemStats& st : s.stems)
        stems.push_back({{"root", st.root},
                         {"branches", st.branches},
                         {"cvs", st.cvs},
                         {"leaves", st.leaves},
                         {"height", st.height},
                         {"base_radius", st.base_radius},
                         {"base", {st.base.x, st.base.y, st.base.z}}});
      j["per_stem"] = stems;
      std::printf("%s\n", j.dump(2).c_str());
      return;
    }
    // The name and the species come from outside: never raw to the terminal.
    std::printf("%s: %s\n", printable(args->input, 4096).c_str(),
                style.species.empty() ? "(no species)" : printable(style.species).c_str());
    std::printf("  height %.3f m, trunk base radius %.4f m\n", double(s.height), double(s.trunk_base_radius));
    std::printf("  bounds [%.3f %.3f %.3f] .. [%.3f %.3f %.3f] m\n", double(s.bounds.min.x), double(s.bounds.min.y),
                double(s.bounds.min.z), double(s.bounds.max.x), double(s.bounds.max.y), double(s.bounds.max.z));
    std::printf("  %-6s %9s %10s %9s %12s\n", "level", "branches", "cvs", "leaves", "length (m)");
    for (std::size_t l = 0; l < s.levels.size(); ++l)
      std::printf("  %-6zu %9zu %10zu %9zu %12.2f\n", l, s.levels[l].branches, s.levels[l].cvs, s.levels[l].leaves,
                  s.levels[l].total_length);
    std::printf("  total  %9zu %10zu %9zu\n", s.branches, s.cvs, s.leaves);
    // A tree on one trunk prints as it always has; a clump lists its stems.
    if (s.stems.size() > 1) {
      std::printf("  %zu stems:\n", s.stems.size());
      std::printf("  %-6s %9s %10s %9s %10s %10s  %s\n", "root", "branches", "cvs", "leaves", "height (m)",
                  "radius (m)", "base (m)");
      for (const StemStats& st : s.stems)
        std::printf("  %-6u %9zu %10zu %9zu %10.3f %10.4f  [%.3f %.3f %.3f]\n", st.root, st.branches, st.cvs, st.leaves,
                    double(st.height), double(st.base_radius), double(st.base.x), double(st.base.y), double(st.base.z));
    }
    std::printf("  file %ju bytes; as .tree %zu bytes, quantised %zu bytes\n", static_cast<std::uintmax_t>(file_bytes),
                s.binary_bytes, s.quantized_bytes);
  });
}

}  // namespace treekit::cli
