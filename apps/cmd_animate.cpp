// treekit animate: bake a frame range of a tree (or a forest) in a force field into a
// compact animation cache of bend vectors.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "commands.h"
#include "frame_range.h"
#include "option_checks.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/tree/animation.h"
#include "treekit/tree/animation_quantize.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/forest.h"

namespace treekit::cli {

void add_animate_command(CLI::App& app) {
  struct Args {
    std::string input, forces, frames, output;
    double fps = 24.0;
    bool no_accumulate = false;
    bool half = false;
    std::optional<double> max_error;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "animate", "Bake a frame range in a force field into an animation cache (.treeanim: bend vectors per branch)");
  cmd->add_option("input", args->input, "Tree (.tree, .tree.json) or forest (.forest.json)")->required();
  cmd->add_option("--forces", args->forces, "Force-field description (JSON, see docs/forces.md)")->required();
  cmd->add_option("--frames", args->frames, "Frame range A-B, inclusive; frame f is at t = f / fps")->required();
  cmd->add_option("--fps", args->fps, "Frames per second")->check(finite_in(0.0, 1e4, true))->capture_default_str();
  cmd->add_flag("--no-accumulate", args->no_accumulate, "Bake for posing without accumulated rotations");
  cmd->add_flag("--half", args->half, "Store bends as 16-bit half floats (6 bytes a branch instead of 12)");
  cmd->add_option("--max-error", args->max_error,
                  "Quantise the bends (a far smaller cache) keeping every posed CV of every frame within this many "
                  "metres of the float cache's pose")
      ->check(finite_in(1e-7, 1e3))
      ->excludes("--half");
  cmd->add_option("-o,--output", args->output, "Animation cache to write (.treeanim)")->required();
  cmd->footer(
      "Examples:\n"
      "  treekit animate tupelo.tree --forces data/forces/breeze.json --frames 0-239 -o tupelo.treeanim\n"
      "  treekit animate grove.forest.json --forces breeze.json --frames 0-95 --fps 30 --half -o grove.treeanim\n"
      "  treekit animate tupelo.tree --forces data/forces/breeze.json --frames 0-239 --max-error 0.001 -o "
      "small.treeanim\n"
      "  treekit pose tupelo.tree --anim tupelo.treeanim --frame 120 -o frame120.tree");
  cmd->callback([args] {
    std::vector<NamedPath> inputs{{"input", args->input}, {"--forces", args->forces}};
    for (NamedPath& member : forest_members(args->input)) inputs.push_back(std::move(member));
    refuse_output_over_input("animate", inputs, {{"-o", args->output}});
    const FrameRange range = parse_frames(args->frames, "animate");
    const ForceField field = read_forces(args->forces);
    ProgressBar bar;
    const LoadedForest forest = load_tree_or_forest(args->input, bar.progress());
    std::vector<TreeSignature> signatures;
    for (const Tree& t : forest.trees) signatures.push_back(tree_signature(t));
    std::vector<AnimatedTree> trees;
    for (std::size_t i = 0; i < forest.forest.instances.size(); ++i) {
      const std::uint32_t k = forest.instance_tree[i];
      const ForestInstance& inst = forest.forest.instances[i];
      trees.push_back({&forest.rigs[k], signatures[k], SampleOptions{inst.placement, inst.seed, false}});
    }
    BakeOptions options;
    options.fps = args->fps;
    options.first_frame = range.first;
    options.last_frame = range.last;
    options.half_floats = args->half;
    options.pose.accumulate = !args->no_accumulate;
    options.progress = bar.progress();
    TreeAnimation animation = bake_animation(trees, field, options);
    std::optional<QuantizeReport> quantised;
    if (args->max_error)
      quantised = quantize_animation(animation, trees,
                                     {.max_error = *args->max_error, .pose = options.pose, .progress = bar.progress()});
    bar.finish();
    write_animation(animation, args->output);

    double cache = 0.0, cvs = 0.0, mesh = 0.0;
    for (std::size_t i = 0; i < trees.size(); ++i) {
      const AnimationFootprint f = animation_footprint(forest.trees[forest.instance_tree[i]], args->half);
      cache += f.cache_bytes;
      cvs += f.baked_cv_bytes;
      mesh += f.baked_mesh_bytes;
    }
    const double n = double(trees.size());
    if (quantised) {
      const double bytes = double(std::filesystem::file_size(args->output)) / double(animation.frame_count) / n;
      std::printf(
          "%s: %u frames of %zu tree(s), quantised: per tree per frame %.0f bytes, against %.0f bytes of float bends "
          "(%.0fx) and about %.0f bytes of baked tube mesh positions (%.0fx); posing error at most %.3g m (mean %.2g "
          "m), within --max-error %.3g m\n",
          args->output.c_str(), animation.frame_count, trees.size(), bytes, cache / n, cache / n / bytes, mesh / n,
          mesh / n / bytes, quantised->max_error, quantised->mean_error, *args->max_error);
      return;
    }
    std::printf(
        "%s: %u frames of %zu tree(s); per tree per frame %.0f bytes of bends, against %.0f bytes of baked CVs "
        "(%.0fx) and about %.0f bytes of baked tube mesh positions (%.0fx)\n",
        args->output.c_str(), animation.frame_count, trees.size(), cache / n, cvs / n, cvs / cache, mesh / n,
        mesh / cache);
  });
}

}  // namespace treekit::cli
