// treekit render speed: black tupelo (Weber-Penn, seed 1, with leaves), three-quarter view,
// 1024x1024 at the default quality of `treekit render`; and a forest of 200 of them at rest,
// whose instances share one copy (run it alone for its peak memory:
// --benchmark_filter=RestForest); a posed forest of 1,024 trees of three species; and the
// tupelo's level-of-detail chain as `treekit lod` makes it by default, with each level's
// triangles, error (metres) and GLB size as counters (L<i>_triangles, L<i>_error_m,
// L<i>_glb_bytes, and the level's settings; README "Levels of detail").

#include <sys/resource.h>

#include <string>
#include <unordered_map>

#include <benchmark/benchmark.h>
#include <glm/gtc/quaternion.hpp>

#include "treekit/mesh/lod_glb.h"
#include "treekit/render/camera.h"
#include "treekit/render/image.h"
#include "treekit/render/lod.h"
#include "treekit/render/render.h"
#include "treekit/render/render_input.h"
#include "treekit/render/tree_scene.h"
#include "treekit/tree/pose_rig.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

namespace {

using namespace treekit;

const Tree& tupelo() {
  static const Tree tree = grow_tree(bundled_species_params("black_tupelo"), GrowOptions{});
  return tree;
}

// The camera and tube tolerance `treekit render tupelo.tree` picks.
struct Shot {
  Camera camera;
  TreeSceneOptions scene;
  RenderOptions render;
};

Shot default_shot() {
  Shot shot;
  const RenderInput input{RenderInputKind::Tree, "tupelo.tree", single_tree_forest(tupelo(), "tupelo.tree"), {}};
  shot.camera = frame_box(input_bounds(input, nullptr, 0.0), 1.0f, FramingOptions{});
  shot.scene.tubes.tolerance = preview_tube_tolerance(shot.camera, shot.render.height);
  return shot;
}

void BM_TupeloScene(benchmark::State& state) {
  const Shot shot = default_shot();
  for (auto _ : state) {
    RayScene scene(tree_scene(tupelo(), shot.scene));
    benchmark::DoNotOptimize(scene.bounds());
  }
}

void BM_TupeloRender1024(benchmark::State& state) {
  const Shot shot = default_shot();
  const RayScene scene(tree_scene(tupelo(), shot.scene));
  state.counters["triangles"] = double(triangle_count(scene.scene()));
  state.counters["leaves"] = double(instance_count(scene.scene()));
  for (auto _ : state) benchmark::DoNotOptimize(render(scene, shot.camera, shot.render));
  state.counters["Mpixel_samples_per_s"] =
      benchmark::Counter(double(shot.render.width) * shot.render.height * shot.render.samples * 1e-6,
                         benchmark::Counter::kIsIterationInvariantRate);
}

// Tree in memory to PNG bytes: meshing, BVH, ray tracing, encoding.
void BM_TupeloEndToEnd1024(benchmark::State& state) {
  const Shot shot = default_shot();
  for (auto _ : state) {
    const RayScene scene(tree_scene(tupelo(), shot.scene));
    benchmark::DoNotOptimize(encode_png(render(scene, shot.camera, shot.render)));
  }
}

double peak_rss_gib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / (1024.0 * 1024.0);  // ru_maxrss is in KiB
}

// Times the forest's scene, BVH and picture per iteration; counts what the ray tracer holds.
void render_forest(benchmark::State& state, const RenderInput& input, const ForceField* field, double time,
                   const Camera& camera, const InputSceneOptions& options, const RenderOptions& render_options) {
  double drawn = 0.0, stored = 0.0, bytes = 0.0;
  for (auto _ : state) {
    const RayScene scene(input_scene(input, field, time, options));
    drawn = double(triangle_count(scene.scene()));
    stored = double(stored_triangle_count(scene.scene()));
    bytes = ray_tracer_bytes(scene.scene());
    benchmark::DoNotOptimize(render(scene, camera, render_options));
  }
  state.counters["triangles_drawn"] = drawn;
  state.counters["triangles_stored"] = stored;
  state.counters["ray_tracer_gib"] = bytes / double(1u << 30);
  state.counters["peak_rss_gib"] = peak_rss_gib();
}

// 200 black tupelos at rest on a 12 m grid, each turned, to a 1024x1024 picture: meshing
// the shared copy, the BVH of instances, ray tracing. Before the copies were shared this
// forest ran out of memory at 3.7 GiB.
void BM_RestForestOf200Tupelos1024(benchmark::State& state) {
  RenderInput input{RenderInputKind::Forest, "grid.forest.json", {}, {}};
  LoadedForest& forest = input.trees;
  forest.trees = {tupelo()};
  forest.rigs = {make_pose_rig(tupelo())};
  forest.tree_paths = {"tupelo.tree"};
  for (int i = 0; i < 200; ++i) {
    ForestInstance instance;
    instance.tree = "tupelo.tree";
    instance.placement.translation = glm::vec3(12.0f * float(i % 20), 12.0f * float(i / 20), 0.0f);
    instance.placement.rotation = glm::angleAxis(0.7f * float(i), glm::vec3(0, 0, 1));
    forest.forest.instances.push_back(instance);
    forest.instance_tree.push_back(0);
  }
  const RenderOptions render_options;
  const Camera camera = frame_box(input_bounds(input, nullptr, 0.0), 1.0f, FramingOptions{});
  InputSceneOptions options;
  options.tree.tubes.tolerance = preview_tube_tolerance(camera, render_options.height);
  render_forest(state, input, nullptr, 0.0, camera, options, render_options);
}

const Tree& species_tree(const char* name) {
  static std::unordered_map<std::string, Tree> trees;
  auto it = trees.find(name);
  if (it == trees.end()) it = trees.emplace(name, grow_tree(bundled_species_params(name), GrowOptions{})).first;
  return it->second;
}

// 1,024 trees of three species (black tupelo, quaking aspen, California black oak, seed 1)
// on a 7 m grid, each turned, to a 1024x1024 picture framed as `treekit render` frames it,
// at rest (argument 0: each species meshed once and instanced) and posed in a 6 m/s breeze
// (1: every tree posed and meshed at the detail its size on screen needs; in full they
// would need about 116 GiB). Time: posing, meshing, the BVH and ray tracing. Run alone for
// the peak memory: --benchmark_filter=ForestOf1024.
void BM_ForestOf1024Trees3Species1024(benchmark::State& state) {
  const bool posed = state.range(0) != 0;
  RenderInput input{RenderInputKind::Forest, "grid.forest.json", {}, {}};
  LoadedForest& forest = input.trees;
  for (const char* name : {"black_tupelo", "quaking_aspen", "ca_black_oak"}) {
    forest.trees.push_back(species_tree(name));
    forest.rigs.push_back(make_pose_rig(forest.trees.back()));
    forest.tree_paths.push_back(std::string(name) + ".tree");
  }
  for (int i = 0; i < 1024; ++i) {
    ForestInstance instance;
    instance.tree = forest.tree_paths[std::size_t(i % 3)];
    instance.placement.translation = glm::vec3(7.0f * float(i % 32), 7.0f * float(i / 32), 0.0f);
    instance.placement.rotation = glm::angleAxis(0.7f * float(i), glm::vec3(0, 0, 1));
    instance.seed = static_cast<std::uint32_t>(i);
    forest.forest.instances.push_back(instance);
    forest.instance_tree.push_back(static_cast<std::uint32_t>(i % 3));
  }
  ForceField breeze;
  breeze.wind.speed = 6.0f;
  const ForceField* field = posed ? &breeze : nullptr;
  const RenderOptions render_options;
  const Camera camera = frame_box(input_bounds(input, field, 1.5), 1.0f, FramingOptions{});
  InputSceneOptions options;
  options.tree.tubes.tolerance = preview_tube_tolerance(camera, render_options.height);
  options.screen.camera = camera;
  options.screen.image_height = render_options.height;
  render_forest(state, input, field, 1.5, camera, options, render_options);
  InputSceneOptions full = options;
  full.screen.image_height = 0;
  state.counters["full_detail_estimate_gib"] = estimated_ray_tracer_bytes(input, posed, full) / double(1u << 30);
}

// The chain, its GLB and each level's GLB, as `treekit lod tupelo.tree -o t.glb --separate`.
void BM_TupeloLod(benchmark::State& state) {
  LodChain chain;
  std::size_t bytes = 0;
  for (auto _ : state) {
    chain = make_lod_chain(tupelo());
    bytes = encode_lod_glb(chain.scene).size() + encode_png(chain.atlas.color).size() +
            encode_png(chain.atlas.normal).size() + encode_png(chain.atlas.depth).size();
  }
  state.counters["chain_glb_and_atlases_bytes"] = double(bytes);
  for (std::size_t i = 0; i < chain.levels.size(); ++i) {
    std::string level = "L";
    level += std::to_string(i);
    level += '_';
    state.counters[level + "triangles"] = double(chain.levels[i].triangles());
    state.counters[level + "error_m"] = chain.levels[i].error;
    state.counters[level + "tolerance_m"] = chain.levels[i].tolerance;
    state.counters[level + "min_radius_m"] = chain.levels[i].min_radius;
    state.counters[level + "leaf_cell_m"] = chain.levels[i].leaf_cell;
    state.counters[level + "branches"] = double(chain.levels[i].branches);
    state.counters[level + "glb_bytes"] = double(encode_lod_glb(lod_level_scene(chain.scene, i)).size());
  }
}

BENCHMARK(BM_TupeloScene)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_TupeloRender1024)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_TupeloEndToEnd1024)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_TupeloLod)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();
BENCHMARK(BM_RestForestOf200Tupelos1024)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();
BENCHMARK(BM_ForestOf1024Trees3Species1024)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
