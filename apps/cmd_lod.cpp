// treekit lod: a chain of levels of detail (tubes, coarser and pruned tubes with leaf cards,
// an impostor) in one GLB with MSFT_lod, the impostor's atlases as PNG, and optionally one
// GLB per level.

#include <charconv>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "option_checks.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/mesh/lod_glb.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/render/image.h"
#include "treekit/render/lod.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree_io.h"

namespace treekit::cli {
namespace {

struct Args {
  std::string input;
  std::string output;
  int levels = LodOptions{}.levels;
  std::string triangles;
  float tolerance = LodOptions{}.tolerance;
  int views = LodOptions{}.impostor_views;
  int tile = LodOptions{}.impostor_tile;
  int samples = LodOptions{}.impostor_samples;
  int screen_height = LodOptions{}.screen_height;
  bool separate = false;
};

std::vector<std::size_t> parse_budgets(const std::string& text) {
  std::vector<std::size_t> budgets;
  if (text.empty()) return budgets;
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t comma = std::min(text.find(',', at), text.size());
    const std::string item = text.substr(at, comma - at);
    std::size_t v = 0;
    const auto [stop, ec] = std::from_chars(item.data(), item.data() + item.size(), v);
    if (item.empty() || ec != std::errc() || stop != item.data() + item.size() || v == 0)
      throw InvalidParameter("--triangles '" + printable(text, 80) +
                             "': expected positive whole numbers separated by commas, e.g. 200000,50000");
    budgets.push_back(v);
    at = comma + 1;
  }
  return budgets;
}

// OUT.glb -> OUT-<suffix>
std::filesystem::path beside(const std::filesystem::path& output, const std::string& suffix) {
  return output.parent_path() / (output.stem().string() + "-" + suffix);
}

const char* kind_name(LodKind kind) {
  switch (kind) {
    case LodKind::Tubes:
      return "tubes";
    case LodKind::Reduced:
      return "reduced";
    case LodKind::Impostor:
      return "impostor";
  }
  return "";
}

void run(const Args& a) {
  const std::filesystem::path output = a.output;
  if (mesh_format(output) != MeshFormat::Glb)
    throw InvalidParameter("-o " + output.string() + ": lod writes GLB (a .glb name)");
  LodOptions options;
  options.levels = a.levels;
  options.triangle_budgets = parse_budgets(a.triangles);
  options.tolerance = a.tolerance;
  options.impostor_views = a.views;
  options.impostor_tile = a.tile;
  options.impostor_samples = a.samples;
  options.screen_height = a.screen_height;

  const std::vector<std::filesystem::path> atlases{
      beside(output, "atlas-color.png"), beside(output, "atlas-normal.png"), beside(output, "atlas-depth.png")};
  std::vector<NamedPath> outputs{{"-o", output}};
  for (const std::filesystem::path& p : atlases) outputs.push_back({"atlas", p});
  if (a.separate)
    for (int i = 0; i < a.levels; ++i)
      outputs.push_back({"--separate", beside(output, "lod" + std::to_string(i) + ".glb")});
  refuse_output_over_input("lod", {{"input", a.input}}, outputs);

  ProgressBar bar;
  const Tree tree = read_tree(a.input);
  options.progress = bar.progress();
  const LodChain chain = make_lod_chain(tree, options);
  std::vector<std::byte> glb = encode_lod_glb(chain.scene);
  std::vector<std::size_t> sizes{glb.size()};
  {
    OutputGroup group;  // every file or none
    write_file_atomically(output, glb);
    write_png(chain.atlas.color, atlases[0]);
    write_png(chain.atlas.normal, atlases[1]);
    write_png(chain.atlas.depth, atlases[2]);
    if (a.separate)
      for (std::size_t i = 0; i < chain.scene.levels.size(); ++i) {
        glb = encode_lod_glb(lod_level_scene(chain.scene, i));
        sizes.push_back(glb.size());
        write_file_atomically(outputs[4 + i].path, glb);
      }
    group.commit();
  }
  bar.finish();
  std::printf("%s: %zu levels, %zu bytes; atlas %dx%d (%d views of %d px) in %s\n", output.string().c_str(),
              chain.levels.size(), sizes[0], chain.atlas.color.width, chain.atlas.color.height, a.views, a.tile,
              atlases[0].string().c_str());
  std::printf(
      "level  kind      triangles      bark    leaves cards tolerance_m min_radius_m leaf_cell_m  error_m coverage%s\n",
      a.separate ? "  file_bytes" : "");
  for (std::size_t i = 0; i < chain.levels.size(); ++i) {
    const LodLevelReport& r = chain.levels[i];
    std::printf("%-6zu %-9s %9zu %9zu %9zu %5zu %11.4f %12.4f %11.4f %8.4f %8.4f", i, kind_name(r.kind), r.triangles(),
                r.bark_triangles, r.leaf_triangles, r.card_triangles, double(r.tolerance), double(r.min_radius),
                double(r.leaf_cell), r.error, double(chain.scene.levels[i].screen_coverage));
    if (a.separate) std::printf("  %zu", sizes[i + 1]);
    std::printf("\n");
  }
}

}  // namespace

void add_lod_command(CLI::App& app) {
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("lod", "Levels of detail and an impostor of a tree, in one GLB with MSFT_lod");
  cmd->add_option("input", args->input, "A .tree or .tree.json")->required();
  cmd->add_option("-o,--output", args->output, "Output GLB; the atlases are written beside it (OUT-atlas-*.png)")
      ->required();
  cmd->add_option("--levels", args->levels, "Levels: LOD 0, reduced levels, the impostor (at least 2)")
      ->check(integer_in(2, 64))
      ->capture_default_str();
  cmd->add_option("--triangles", args->triangles,
                  "Triangle budget of each reduced level, comma-separated (default: half the previous level)");
  cmd->add_option("--tolerance", args->tolerance, "LOD 0's tube tolerance in metres")
      ->check(finite_in(1e-4, 1.0))
      ->capture_default_str();
  cmd->add_option("--impostor-views", args->views, "Impostor views round the vertical axis")
      ->check(integer_in(2, 64))
      ->capture_default_str();
  cmd->add_option("--impostor-tile", args->tile, "Pixels a side of each impostor view")
      ->check(integer_in(8, 4096))
      ->capture_default_str();
  cmd->add_option("--impostor-samples", args->samples, "Camera rays a pixel of the impostor")
      ->check(integer_in(1, 4096))
      ->capture_default_str();
  cmd->add_option("--screen-height", args->screen_height,
                  "Screen height in pixels for the MSFT_screencoverage hints (a level gives way when the next "
                  "one's error is under a pixel)")
      ->check(integer_in(1, 1000000))
      ->capture_default_str();
  cmd->add_flag("--separate", args->separate, "Also write each level alone, as OUT-lod0.glb, OUT-lod1.glb, ...");
  cmd->footer(
      "Examples:\n"
      "  treekit lod tupelo.tree -o tupelo-lod.glb\n"
      "  treekit lod tupelo.tree -o tupelo-lod.glb --levels 5 --triangles 400000,100000,20000 --separate");
  cmd->callback([args] { run(*args); });
}

}  // namespace treekit::cli
