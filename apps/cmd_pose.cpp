// treekit pose: one posed frame of a tree or a forest, from a force field at a time or from
// an animation cache at a frame. A posed tree is a tree: same format, same ids.

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "commands.h"
#include "option_checks.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/tree/animation.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/forest.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/tree_io.h"

namespace treekit::cli {
namespace {

// "<dir>/<stem>-<index>.tree" beside a forest output "<dir>/<stem>.forest.json".
std::filesystem::path instance_tree_path(const std::filesystem::path& forest_out, std::size_t index) {
  std::string stem = forest_out.filename().string();
  stem.resize(stem.size() - std::string_view(".forest.json").size());
  return forest_out.parent_path() / (stem + "-" + std::to_string(index) + ".tree");
}

// Refuse an output (the tree or forest file, or a posed tree beside it) that is an input.
void refuse_overwriting_inputs(const std::string& input, std::vector<NamedPath> inputs, const std::string& output) {
  std::vector<NamedPath> members = forest_members(input);
  std::vector<NamedPath> outputs{{"-o", output}};
  for (std::size_t i = 0; i < members.size(); ++i)
    outputs.push_back({"posed tree of -o", instance_tree_path(output, i)});
  inputs.push_back({"input", input});
  for (NamedPath& member : members) inputs.push_back(std::move(member));
  refuse_output_over_input("pose", inputs, outputs);
}

}  // namespace

void add_pose_command(CLI::App& app) {
  struct Args {
    std::string input, forces, anim, output;
    double time = 0.0;
    int frame = 0;
    bool no_accumulate = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "pose", "Pose a tree (or a forest) in a force field at a time, or at a frame of an animation cache");
  cmd->add_option("input", args->input, "Tree (.tree, .tree.json) or forest (.forest.json) to pose")->required();
  auto* forces = cmd->add_option("--forces", args->forces, "Force-field description (JSON, see docs/forces.md)");
  auto* time =
      cmd->add_option("--time", args->time, "Time in seconds")->check(finite_in(-1e9, 1e9))->capture_default_str();
  auto* anim = cmd->add_option("--anim", args->anim, "Animation cache (.treeanim) made by 'treekit animate'");
  auto* frame = cmd->add_option("--frame", args->frame, "Frame of the animation cache");
  auto* no_acc = cmd->add_flag("--no-accumulate", args->no_accumulate,
                               "Do not accumulate rotations: children move with their attachment point only");
  forces->excludes(anim);
  anim->excludes(forces);
  time->excludes(anim);
  frame->needs(anim);
  no_acc->excludes(anim);
  cmd->add_option("-o,--output", args->output,
                  "Posed tree (.tree or .tree.json); for a forest, a .forest.json whose posed trees are "
                  "written beside it as <name>-<instance>.tree")
      ->required();
  cmd->footer(
      "Examples:\n"
      "  treekit pose tupelo.tree --forces data/forces/breeze.json --time 2.5 -o posed.tree\n"
      "  treekit pose tupelo.tree --forces breeze.json --time 2.5 --no-accumulate -o loose.tree.json\n"
      "  treekit pose tupelo.tree --anim tupelo.treeanim --frame 48 -o frame48.tree\n"
      "  treekit pose grove.forest.json --forces breeze.json --time 1 -o posed/grove.forest.json");
  cmd->callback([args] {
    if (args->forces.empty() == args->anim.empty())
      throw InvalidParameter("pose: give either --forces FILE (with --time) or --anim FILE (with --frame)");
    const bool forest_in = is_forest_path(args->input);
    if (forest_in != is_forest_path(args->output))
      throw InvalidParameter(forest_in ? "pose: a forest is posed into a forest: the output must end in .forest.json"
                                       : "pose: a tree is posed into a tree: the output must not be a .forest.json");
    if (!std::isfinite(args->time)) throw InvalidParameter("pose: --time: not a finite number");
    refuse_overwriting_inputs(args->input, {{"--forces", args->forces}, {"--anim", args->anim}}, args->output);

    ProgressBar bar;
    const LoadedForest forest = load_tree_or_forest(args->input, bar.progress());
    std::vector<PosedFrame> frames;
    ForestPoseOptions options;
    options.progress = bar.progress();
    if (!args->anim.empty()) {
      const TreeAnimation animation = read_animation(args->anim, bar.progress());
      const std::size_t n = forest.forest.instances.size();
      if (animation.trees.size() != n)
        throw FileError(args->anim + ": animates " + std::to_string(animation.trees.size()) + " trees, " + args->input +
                        " has " + std::to_string(n));
      std::vector<std::span<const glm::vec3>> bends(n);
      for (std::size_t i = 0; i < n; ++i) {
        check_animation_matches(animation, i, forest.trees[forest.instance_tree[i]], args->anim);
        bends[i] = animation.frame_bends(args->frame, i);
      }
      options.pose.accumulate = animation.accumulate;
      pose_forest_with_bends(forest, bends, frames, options);
    } else {
      const ForceField field = read_forces(args->forces);
      options.pose.accumulate = !args->no_accumulate;
      pose_forest(forest, field, args->time, frames, options);
    }
    bar.finish();

    if (!forest_in) {
      write_tree(posed_tree(forest.trees[0], forest.rigs[0], frames[0]), args->output);
      return;
    }
    // Every posed tree is staged in one hidden folder beside the forest file; all appear
    // together with it. An interruption leaves none of them behind (a SIGKILL leaves only
    // the hidden folder, not thousands of temporaries among the user's files).
    Forest out = forest.forest;
    OutputGroup files;
    for (std::size_t i = 0; i < frames.size(); ++i) {
      throw_if_cancelled(bar.progress());
      const std::filesystem::path path = instance_tree_path(args->output, i);
      const std::uint32_t t = forest.instance_tree[i];
      write_tree(posed_tree(forest.trees[t], forest.rigs[t], frames[i]), path);
      out.instances[i].tree = path.filename();
    }
    write_forest(out, args->output);
    files.commit();
    std::printf("%s: %zu posed trees\n", args->output.c_str(), frames.size());
  });
}

}  // namespace treekit::cli
