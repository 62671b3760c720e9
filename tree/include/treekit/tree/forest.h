#pragma once
// A forest: instances of tree files placed in the world, posed together in one force field.
//
// .forest.json (paths relative to the forest file):
//   {"format": "treekit-forest", "version": 1,
//    "instances": [{"tree": "tupelo.tree", "translation": [x, y, z],
//                   "rotation": [w, x, y, z] | "heading_degrees": a,   (optional, about +Z)
//                   "scale": s, "seed": n}, ...]}                     (optional: 1, index)
// Each tree file is read once however many instances use it, and a rig is made per file;
// instances share it, and only their posed CVs are per instance. Trees are posed in their
// own frame (a posed tree is still a tree of its file), with the field sampled at the
// instance's placement.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "treekit/tree/forces.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/pose_rig.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct ForestInstance {
  std::filesystem::path tree;  // as written in the file (relative to the forest file or absolute)
  Placement placement;
  std::uint32_t seed = 0;
};

struct Forest {
  std::vector<ForestInstance> instances;
};

// True for a path ending in ".forest.json".
bool is_forest_path(const std::filesystem::path& path);

Forest forest_from_json(std::string_view text, std::string_view source = "<memory>");
std::string forest_to_json(const Forest& forest);
Forest read_forest(const std::filesystem::path& path);
void write_forest(const Forest& forest, const std::filesystem::path& path);

// A forest with its trees read and rigged.
struct LoadedForest {
  Forest forest;
  std::vector<std::filesystem::path> tree_paths;  // distinct files, resolved
  std::vector<Tree> trees;                        // one per distinct file
  std::vector<PoseRig> rigs;                      // one per distinct file
  std::vector<std::uint32_t> instance_tree;       // per instance: index into trees
};

// Reads the forest file and every tree it names (FileError/InvalidTree name the file).
LoadedForest load_forest(const std::filesystem::path& path, const Progress* progress = nullptr);
// A forest of one tree at the origin, so a single tree goes through the same code.
LoadedForest single_tree_forest(Tree tree, const std::filesystem::path& path);
// A forest file (is_forest_path) or a single tree file, read as a forest.
LoadedForest load_tree_or_forest(const std::filesystem::path& path, const Progress* progress = nullptr);

struct ForestPoseOptions {
  PoseOptions pose;      // colliders are taken from the field
  bool parallel = true;  // over instances (each instance is posed on one thread)
  const Progress* progress = nullptr;
};

// Poses every instance at time t into frames[i] (resized to the instance count; reuse
// the vector between frames to avoid allocation). Deterministic for any thread count.
void pose_forest(const LoadedForest& forest, const ForceField& field, double time, std::vector<PosedFrame>& frames,
                 const ForestPoseOptions& options = {});

// Poses every instance from per-instance bends (e.g. from an animation cache).
void pose_forest_with_bends(const LoadedForest& forest, std::span<const std::span<const glm::vec3>> bends,
                            std::vector<PosedFrame>& frames, const ForestPoseOptions& options = {});

}  // namespace treekit
