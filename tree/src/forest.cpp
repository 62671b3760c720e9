#include "treekit/tree/forest.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

#include "json_fields.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

using Json = nlohmann::json;

using detail::json_fail;

double number(const Json& v, std::string_view source, const std::string& field) {
  return detail::json_number(v, source, field);
}

std::string format(double d) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", d);
  return buf;
}

// A placement stays where a float, the renderer's ray tracer and the tree's own coordinates
// (validate.h: 1e5 m) stay exact enough to be useful.
constexpr double kMaxTranslation = 1.0e5;
constexpr double kMinScale = 1.0e-3, kMaxScale = 1.0e3;
constexpr double kMaxHeadingDegrees = 1.0e6;

double bounded(const Json& v, std::string_view source, const std::string& field, double limit, const char* unit) {
  const double d = number(v, source, field);
  if (std::abs(d) > limit)
    json_fail(source, field, format(d) + unit + " is beyond the accepted +-" + format(limit) + unit);
  return d;
}

}  // namespace

bool is_forest_path(const std::filesystem::path& path) {
  const std::string name = path.filename().string();
  constexpr std::string_view suffix = ".forest.json";
  return name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

Forest forest_from_json(std::string_view text, std::string_view source) {
  Json root;
  try {
    root = Json::parse(text);
  } catch (const Json::exception& e) {  // parse errors, and numbers no double holds (1e999)
    // The parser's message quotes what it last read, which may be any bytes of any length.
    throw FileError(std::string(source) + ": not valid JSON: " + printable(e.what(), 160));
  }
  if (!root.is_object()) json_fail(source, "(top level)", "expected an object");
  for (auto it = root.begin(); it != root.end(); ++it)
    if (it.key() != "format" && it.key() != "version" && it.key() != "instances")
      json_fail(source, it.key(), "unknown field (expected format, version, instances)");
  if (!root.contains("format") || root["format"] != "treekit-forest")
    json_fail(source, "format", "expected \"treekit-forest\"");
  if (root.contains("version") && number(root["version"], source, "version") != 1.0)
    json_fail(source, "version", "unsupported (this build reads version 1)");
  if (!root.contains("instances") || !root["instances"].is_array()) json_fail(source, "instances", "expected an array");
  Forest forest;
  const Json& a = root["instances"];
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string f = "instances[" + std::to_string(i) + "]";
    const Json& j = a[i];
    if (!j.is_object()) json_fail(source, f, "expected an object");
    for (auto it = j.begin(); it != j.end(); ++it) {
      static constexpr std::string_view known[] = {"tree",  "translation", "rotation", "heading_degrees",
                                                   "scale", "seed"};
      if (std::find(std::begin(known), std::end(known), it.key()) == std::end(known))
        json_fail(source, f + "." + it.key(),
                  "unknown field (expected tree, translation, rotation, heading_degrees, scale, seed)");
    }
    ForestInstance inst;
    if (!j.contains("tree") || !j["tree"].is_string()) json_fail(source, f + ".tree", "expected a file name");
    inst.tree = j["tree"].get<std::string>();
    if (j.contains("translation")) {
      const Json& t = j["translation"];
      if (!t.is_array() || t.size() != 3) json_fail(source, f + ".translation", "expected [x, y, z]");
      for (int k = 0; k < 3; ++k)
        inst.placement.translation[k] = static_cast<float>(
            bounded(t[k], source, f + ".translation[" + std::to_string(k) + "]", kMaxTranslation, " m"));
    }
    if (j.contains("rotation") && j.contains("heading_degrees"))
      json_fail(source, f + ".heading_degrees", "give either rotation or heading_degrees");
    if (j.contains("rotation")) {
      const Json& q = j["rotation"];
      if (!q.is_array() || q.size() != 4) json_fail(source, f + ".rotation", "expected a quaternion [w, x, y, z]");
      // Normalised in double: components too large for a float (1e300) still give a rotation.
      glm::dquat r(number(q[0], source, f + ".rotation[0]"), number(q[1], source, f + ".rotation[1]"),
                   number(q[2], source, f + ".rotation[2]"), number(q[3], source, f + ".rotation[3]"));
      const double big = std::max({std::abs(r.w), std::abs(r.x), std::abs(r.y), std::abs(r.z)});
      if (!(big > 0.0)) json_fail(source, f + ".rotation", "zero quaternion");
      r = r / big;
      const double len = glm::length(r);
      if (!(len > 1e-6)) json_fail(source, f + ".rotation", "zero quaternion");
      inst.placement.rotation = glm::quat(r / len);
    }
    if (j.contains("heading_degrees")) {
      const double deg = bounded(j["heading_degrees"], source, f + ".heading_degrees", kMaxHeadingDegrees, " degrees");
      inst.placement.rotation = glm::angleAxis(static_cast<float>(deg * 0.017453292519943295), glm::vec3(0, 0, 1));
    }
    if (j.contains("scale")) {
      const double s = number(j["scale"], source, f + ".scale");
      if (!(s > 0.0)) json_fail(source, f + ".scale", "must be positive");
      if (s < kMinScale || s > kMaxScale)
        json_fail(source, f + ".scale",
                  format(s) + " is outside the accepted [" + format(kMinScale) + ", " + format(kMaxScale) + "]");
      inst.placement.scale = static_cast<float>(s);
    }
    inst.seed = static_cast<std::uint32_t>(i);
    if (j.contains("seed")) {
      const double s = number(j["seed"], source, f + ".seed");
      if (s < 0 || s != std::floor(s) || s > 4294967295.0)
        json_fail(source, f + ".seed", "expected a non-negative integer");
      inst.seed = static_cast<std::uint32_t>(s);
    }
    forest.instances.push_back(std::move(inst));
  }
  return forest;
}

std::string forest_to_json(const Forest& forest) {
  Json root;
  root["format"] = "treekit-forest";
  root["version"] = 1;
  Json instances = Json::array();
  for (const ForestInstance& inst : forest.instances) {
    Json j;
    j["tree"] = inst.tree.generic_string();
    const Placement& p = inst.placement;
    j["translation"] = {p.translation.x, p.translation.y, p.translation.z};
    j["rotation"] = {p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z};
    j["scale"] = p.scale;
    j["seed"] = inst.seed;
    instances.push_back(std::move(j));
  }
  root["instances"] = std::move(instances);
  return root.dump(2) + "\n";
}

Forest read_forest(const std::filesystem::path& path) {
  ReadFileOptions options;
  options.max_bytes = kMaxSettingsFileBytes;
  return forest_from_json(read_file_text(path, options), path.string());
}

void write_forest(const Forest& forest, const std::filesystem::path& path) {
  write_file_atomically(path, forest_to_json(forest));
}

LoadedForest load_forest(const std::filesystem::path& path, const Progress* progress) {
  LoadedForest lf;
  lf.forest = read_forest(path);
  const std::filesystem::path base = path.parent_path();
  std::map<std::filesystem::path, std::uint32_t> index;
  for (const ForestInstance& inst : lf.forest.instances) {
    const std::filesystem::path resolved = (inst.tree.is_absolute() ? inst.tree : base / inst.tree).lexically_normal();
    auto [it, inserted] = index.emplace(resolved, static_cast<std::uint32_t>(lf.tree_paths.size()));
    if (inserted) lf.tree_paths.push_back(resolved);
    lf.instance_tree.push_back(it->second);
  }
  lf.trees.resize(lf.tree_paths.size());
  lf.rigs.resize(lf.tree_paths.size());
  for (std::size_t k = 0; k < lf.tree_paths.size(); ++k) {
    throw_if_cancelled(progress);
    report_progress(progress, "read trees", double(k) / double(lf.tree_paths.size()));
    lf.trees[k] = read_tree(lf.tree_paths[k]);
    lf.rigs[k] = make_pose_rig(lf.trees[k]);
  }
  return lf;
}

LoadedForest single_tree_forest(Tree tree, const std::filesystem::path& path) {
  LoadedForest lf;
  lf.forest.instances.push_back({path, Placement{}, 0});
  lf.tree_paths.push_back(path);
  lf.rigs.push_back(make_pose_rig(tree));
  lf.trees.push_back(std::move(tree));
  lf.instance_tree.push_back(0);
  return lf;
}

LoadedForest load_tree_or_forest(const std::filesystem::path& path, const Progress* progress) {
  if (is_forest_path(path)) return load_forest(path, progress);
  return single_tree_forest(read_tree(path), path);
}

void pose_forest(const LoadedForest& forest, const ForceField& field, double time, std::vector<PosedFrame>& frames,
                 const ForestPoseOptions& options) {
  const std::size_t n = forest.forest.instances.size();
  frames.resize(n);
  auto one = [&](std::size_t i) {
    throw_if_cancelled(options.progress);
    const ForestInstance& inst = forest.forest.instances[i];
    const PoseRig& rig = forest.rigs[forest.instance_tree[i]];
    SampleOptions sample{inst.placement, inst.seed, !options.parallel};
    PosedFrame& f = frames[i];
    f.bends.resize(rig.branches.size());
    // Sample into a scratch vector: pose_with_bends writes the refined bends into f.bends.
    thread_local std::vector<glm::vec3> bends;
    bends.resize(rig.branches.size());
    sample_bends(rig, field, time, bends, sample);
    const std::vector<Collider> colliders = colliders_at(field, time, inst.placement);
    PoseOptions po = options.pose;
    po.colliders = colliders;
    po.collision = field.collision;
    po.bend = field.bend;
    po.parallel = !options.parallel;
    pose_with_bends(rig, bends, f, po);
  };
  if (options.parallel)
    tbb::parallel_for(std::size_t{0}, n, one);
  else
    for (std::size_t i = 0; i < n; ++i) one(i);
}

void pose_forest_with_bends(const LoadedForest& forest, std::span<const std::span<const glm::vec3>> bends,
                            std::vector<PosedFrame>& frames, const ForestPoseOptions& options) {
  const std::size_t n = forest.forest.instances.size();
  frames.resize(n);
  auto one = [&](std::size_t i) {
    throw_if_cancelled(options.progress);
    PoseOptions po = options.pose;
    po.colliders = {};
    po.parallel = !options.parallel;
    pose_with_bends(forest.rigs[forest.instance_tree[i]], bends[i], frames[i], po);
  };
  if (options.parallel)
    tbb::parallel_for(std::size_t{0}, n, one);
  else
    for (std::size_t i = 0; i < n; ++i) one(i);
}

}  // namespace treekit
