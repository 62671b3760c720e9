// treekit render speed: black tupelo (Weber-Penn, seed 1, with leaves), three-quarter view,
// 1024x1024 at the default quality of `treekit render`.

#include <benchmark/benchmark.h>

#include "treekit/render/camera.h"
#include "treekit/render/render.h"
#include "treekit/render/render_input.h"
#include "treekit/render/tree_scene.h"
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

BENCHMARK(BM_TupeloScene)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_TupeloRender1024)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_TupeloEndToEnd1024)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
