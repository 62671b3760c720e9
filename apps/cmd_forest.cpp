// treekit forest: scatter tree files and species variants over an area into a .forest.json.

#include <charconv>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "option_checks.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/forest_scatter.h"

namespace treekit::cli {
namespace {

// One number of a comma list; the option's name goes into the message.
double parse_number(std::string_view text, const std::string& field) {
  while (!text.empty() && text.front() == ' ') text.remove_prefix(1);
  while (!text.empty() && text.back() == ' ') text.remove_suffix(1);
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || text.empty())
    throw InvalidParameter("forest: " + field + ": '" + printable(text, 40) + "' is not a number");
  if (!std::isfinite(v))
    throw InvalidParameter("forest: " + field + ": '" + printable(text, 40) + "' is not a finite number");
  return v;
}

std::vector<double> parse_list(const std::string& text, const std::string& field) {
  std::vector<double> values;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = text.find(',', start);
    values.push_back(parse_number(std::string_view(text).substr(start, comma - start), field));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return values;
}

// "W,H" (centred on the origin) or "X0,Y0,X1,Y1".
ScatterArea parse_area(const std::string& text) {
  const std::vector<double> v = parse_list(text, "--area");
  ScatterArea area;
  if (v.size() == 2) {
    area.min = {-v[0] / 2, -v[1] / 2};
    area.max = {v[0] / 2, v[1] / 2};
  } else if (v.size() == 4) {
    area.min = {v[0], v[1]};
    area.max = {v[2], v[3]};
  } else {
    throw InvalidParameter("forest: --area: expected W,H or X0,Y0,X1,Y1 (metres), got " + std::to_string(v.size()) +
                           " numbers");
  }
  return area;
}

// "x,y x,y x,y ..." (spaces or semicolons between points).
std::vector<glm::dvec2> parse_polygon(const std::string& text) {
  std::vector<glm::dvec2> points;
  std::string token;
  const auto flush = [&] {
    if (token.empty()) return;
    const std::string field = "--polygon point " + std::to_string(points.size());
    const std::vector<double> v = parse_list(token, field);
    if (v.size() != 2)
      throw InvalidParameter("forest: " + field + ": expected x,y, got '" + printable(token, 40) + "'");
    points.emplace_back(v[0], v[1]);
    token.clear();
  };
  for (char c : text) {
    if (c == ' ' || c == ';' || c == '\t' || c == '\n')
      flush();
    else
      token += c;
  }
  flush();
  return points;
}

// "NAME" or "NAME:WEIGHT": the weight is what follows the last colon when it reads as a
// number, so a file name with a colon in it still works without a weight.
ForestInput parse_input(const std::string& text, bool tree, const std::string& option) {
  ForestInput in;
  std::string name = text;
  const std::size_t colon = text.rfind(':');
  if (colon != std::string::npos && colon + 1 < text.size()) {
    const std::string_view w = std::string_view(text).substr(colon + 1);
    double v = 0.0;
    const auto [end, ec] = std::from_chars(w.data(), w.data() + w.size(), v);
    if (ec == std::errc() && end == w.data() + w.size()) {
      if (!std::isfinite(v) || !(v > 0))
        throw InvalidParameter("forest: " + option + " " + printable(text, 80) +
                               ": the weight must be a positive number");
      in.weight = v;
      name = text.substr(0, colon);
    }
  }
  if (name.empty()) throw InvalidParameter("forest: " + option + ": empty name");
  if (tree)
    in.tree = name;
  else
    in.species = name;
  return in;
}

}  // namespace

void add_forest_command(CLI::App& app) {
  struct Args {
    std::vector<std::string> trees;
    std::vector<std::string> species;
    std::string area;
    std::string polygon;
    double density = 100.0;
    std::optional<double> spacing;
    std::uint64_t seed = 1;
    std::string density_map;
    double scale_jitter = 0.0;
    std::int64_t variants = 1;
    int levels = -1;
    bool no_leaves = false;
    std::string output;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("forest", "Scatter trees and species variants over an area into a .forest.json");
  cmd->add_option("--tree", args->trees, "A tree file to place, FILE[:WEIGHT] (repeatable; referenced, not copied)");
  cmd->add_option("--species", args->species,
                  "A species to grow, NAME[:WEIGHT]: a bundled preset or a .json/.xml parameter file (repeatable)");
  cmd->add_option("--variants", args->variants,
                  "Trees grown per species, seeds 1..N, written beside the output in NAME.forest.trees/")
      ->capture_default_str();
  cmd->add_option("--area", args->area, "Rectangle W,H (centred on the origin) or X0,Y0,X1,Y1, metres");
  cmd->add_option("--polygon", args->polygon, "Polygon \"x,y x,y x,y ...\" (metres), instead of --area");
  cmd->add_option("--density", args->density, "Trees per hectare (10,000 m2) where the density map is white")
      ->capture_default_str();
  cmd->add_option("--spacing", args->spacing,
                  "Minimum distance between trunks, metres (default: 0.67 / sqrt(trees per m2); 0: none)");
  cmd->add_option("--density-map", args->density_map,
                  "PGM greymap (P2/P5) over the area's bounding box, row 0 at max y: black none, white full density");
  cmd->add_option("--scale-jitter", args->scale_jitter, "Instance scale uniform in [1-J, 1+J], J in [0, 0.9]")
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "Random seed (same seed, same bytes)")
      ->check(unsigned_in(UINT64_MAX))  // "-1" would wrap to 2^64 - 1
      ->capture_default_str();
  cmd->add_option("--levels", args->levels, "Recursion levels of the grown variants (default: the species')");
  cmd->add_flag("--no-leaves", args->no_leaves, "Grow the variants without leaves");
  cmd->add_option("-o,--output", args->output, "Output .forest.json")->required();
  cmd->footer(
      "Examples:\n"
      "  treekit forest --species black_tupelo --area 60,40 --density 150 -o grove.forest.json\n"
      "  treekit forest --species quaking_aspen:3 --species ca_black_oak --variants 4 --area 100,100 -o "
      "mix.forest.json\n"
      "  treekit forest --tree tupelo.tree:2 --tree aspen.tree --polygon \"0,0 80,0 60,50 0,40\" -o plot.forest.json\n"
      "  treekit forest --species black_tupelo --area 0,0,100,100 --density-map clearing.pgm -o edge.forest.json\n");
  cmd->callback([args] {
    std::vector<ForestInput> inputs;
    for (const std::string& t : args->trees) inputs.push_back(parse_input(t, true, "--tree"));
    for (const std::string& s : args->species) inputs.push_back(parse_input(s, false, "--species"));
    if (inputs.empty()) throw InvalidParameter("forest: give at least one --tree FILE or --species NAME");
    if (args->area.empty() == args->polygon.empty())
      throw InvalidParameter("forest: give exactly one of --area W,H and --polygon \"x,y x,y x,y ...\"");
    if (args->variants < 1 || args->variants > kMaxForestVariants)
      throw InvalidParameter("forest: --variants: " + std::to_string(args->variants) + " is outside [1, " +
                             std::to_string(kMaxForestVariants) + "]");
    if (args->levels != -1 && (args->levels < 1 || args->levels > 9))
      throw InvalidParameter("forest: --levels: " + std::to_string(args->levels) + " is outside [1, 9]");
    ScatterArea area;
    if (!args->area.empty())
      area = parse_area(args->area);
    else
      area.polygon = parse_polygon(args->polygon);
    const auto variants = static_cast<std::uint32_t>(args->variants);

    // Outputs: the forest and every variant file; inputs: tree files, species files, the map.
    const std::vector<ForestSource> sources = forest_sources(inputs, args->output, variants);
    std::vector<NamedPath> in{{"--density-map", args->density_map}}, out{{"-o", args->output}};
    for (const ForestInput& i : inputs) {
      if (!i.tree.empty()) in.push_back({"--tree", i.tree});
      if (!i.species.empty() && i.species.find_last_of("./") != std::string::npos)
        in.push_back({"--species", i.species});
    }
    for (const ForestSource& s : sources)
      if (s.seed) out.push_back({"variant", s.file});
    refuse_output_over_input("forest", in, out);

    std::unique_ptr<DensityMap> map;
    if (!args->density_map.empty()) map = std::make_unique<DensityMap>(read_density_map(args->density_map));

    ProgressBar bar;
    ForestBuildOptions options;
    options.scatter.density_per_hectare = args->density;
    options.scatter.min_spacing = args->spacing;
    options.scatter.seed = args->seed;
    options.scatter.scale_jitter = args->scale_jitter;
    options.scatter.density_map = map.get();
    options.variants = variants;
    options.levels = args->levels;
    options.leaves = !args->no_leaves;
    options.progress = bar.progress();
    const ForestBuild build = build_forest(area, inputs, args->output, options);
    bar.finish();

    const ScatterResult& s = build.scatter;
    if (s.trees.size() < s.requested)
      std::fprintf(stderr,
                   "treekit forest: warning: %zu of the %zu trees asked for fit %.3g m apart (a smaller --spacing "
                   "fits more)\n",
                   s.trees.size(), s.requested, s.min_spacing);
    std::string kinds;
    if (!args->species.empty()) kinds = std::to_string(args->species.size()) + " species";
    if (!args->trees.empty())
      kinds += (kinds.empty() ? "" : " and ") + std::to_string(args->trees.size()) +
               (args->trees.size() == 1 ? " tree file" : " tree files");
    char closest[48] = "no pair";
    if (std::isfinite(s.min_distance)) std::snprintf(closest, sizeof closest, "closest pair %.3f m", s.min_distance);
    char asked[96];
    std::snprintf(asked, sizeof asked, "%.4g asked", s.expected / s.area_m2 * 1e4);
    if (map)
      std::snprintf(asked, sizeof asked, "%.4g asked, %.4g where the map is white", s.expected / s.area_m2 * 1e4,
                    args->density);
    std::printf(
        "%s: %zu instances of %s in %zu tree file%s (%zu grown), %.6g m2, %.4g trees/ha (%s), %s (spacing %.3g m)\n",
        printable(args->output).c_str(), s.trees.size(), kinds.c_str(), build.sources.size(),
        build.sources.size() == 1 ? "" : "s", build.grown, s.area_m2, s.achieved_density_per_hectare(), asked, closest,
        s.min_spacing);
  });
}

}  // namespace treekit::cli
