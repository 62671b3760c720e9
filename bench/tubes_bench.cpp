// Tube meshing speed (triangles per second), the checks (the linear structural proof beside
// check_mesh), the GLB encoders (streamed beside tinygltf), and `treekit mesh` of black
// tupelo with leaves to GLB (tree read, tubes, proof, leaf instances, GLB written), and the
// bytes of its OBJ with merged leaves. Run
// with --benchmark_format=json.

#include <unistd.h>
#include <filesystem>
#include <string>

#include <benchmark/benchmark.h>

#include "treekit/mesh/gltf_builder.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tube_structure.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/meshops/tube_check.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/weber_penn.h"

namespace {

namespace fs = std::filesystem;

const treekit::Tree& tupelo() {
  static const treekit::Tree tree = treekit::grow_tree(treekit::bundled_species_params("black_tupelo"), {.seed = 7});
  return tree;
}

void BM_Tubes(benchmark::State& state, const std::string& species) {
  const treekit::Tree tree =
      species == "black_tupelo" ? tupelo() : treekit::grow_tree(treekit::bundled_species_params(species), {.seed = 7});
  treekit::TubeOptions options;
  options.tolerance = static_cast<float>(state.range(0)) * 1e-3f;
  std::size_t triangles = 0;
  for (auto _ : state) {
    const treekit::TubeMesh tubes = treekit::make_tubes(tree, options);
    triangles = tubes.mesh.triangles.size();
    benchmark::DoNotOptimize(tubes.mesh.positions.data());
  }
  state.counters["triangles"] = static_cast<double>(triangles);
  state.counters["triangles_per_second"] =
      benchmark::Counter(static_cast<double>(triangles), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Check(benchmark::State& state) {
  const treekit::TubeMesh tubes = treekit::make_tubes(tupelo());
  treekit::MeshCheckOptions options;
  options.check_self_intersections = state.range(0) != 0;
  for (auto _ : state) {
    const treekit::MeshCheckReport report = treekit::check_mesh(tubes.mesh, options);
    benchmark::DoNotOptimize(report.components.data());
  }
  state.counters["triangles_per_second"] = benchmark::Counter(static_cast<double>(tubes.mesh.triangles.size()),
                                                              benchmark::Counter::kIsIterationInvariantRate);
}

// What `treekit mesh` proves of the tupelo's tubes before it writes them, linear in the mesh
// (the structure of every piece), beside check_mesh's whole report without the search.
void BM_TubeStructure(benchmark::State& state) {
  const treekit::TubeMesh tubes = treekit::make_tubes(tupelo());
  std::size_t may_touch = 0;
  for (const treekit::TubePiece& p : tubes.pieces) may_touch += p.may_touch_itself ? 1 : 0;
  for (auto _ : state) {
    const treekit::TubeStructureResult r = treekit::check_tube_structure(tubes);
    if (!r.passed) state.SkipWithError("the tubes failed their proof");
  }
  state.counters["pieces"] = static_cast<double>(tubes.pieces.size());
  state.counters["pieces_that_may_touch_themselves"] = static_cast<double>(may_touch);
  state.counters["triangles_per_second"] = benchmark::Counter(static_cast<double>(tubes.mesh.triangles.size()),
                                                              benchmark::Counter::kIsIterationInvariantRate);
}

// The tupelo's scene (tubes, instanced leaves) encoded as GLB bytes: streamed from the arrays
// (argument 0) and through tinygltf's model and writer (argument 1), the same model.
void BM_EncodeGlb(benchmark::State& state) {
  const treekit::Tree& tree = tupelo();
  const treekit::TubeMesh tubes = treekit::make_tubes(tree);
  treekit::MeshScene scene;
  scene.bark = tubes.mesh;
  scene.bark_uv_poles = tubes.poles;
  scene.leaf_prototype = treekit::make_leaf_prototype(treekit::LeafShape::Blade, {.aspect = tree.style.leaf_aspect});
  scene.leaf_instances = treekit::leaf_instances(tree);
  std::size_t bytes = 0;
  for (auto _ : state) {
    const std::vector<std::byte> glb =
        state.range(0) == 0 ? treekit::encode_glb(scene) : treekit::gltf::encode_glb_with_tinygltf(scene);
    bytes = glb.size();
    benchmark::DoNotOptimize(glb.data());
  }
  state.counters["glb_bytes"] = static_cast<double>(bytes);
  state.counters["bytes_per_second"] =
      benchmark::Counter(static_cast<double>(bytes), benchmark::Counter::kIsIterationInvariantRate);
}

// What `treekit mesh tupelo.tree -o tupelo.glb` does, from the file on disk to the file on
// disk: the structural proof, then the exact search of the pieces that may touch themselves
// (of every piece with --verify, argument 1).
void BM_MeshTupeloToGlb(benchmark::State& state) {
  const fs::path dir = fs::temp_directory_path() / ("treekit_tubes_bench_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  treekit::write_tree(tupelo(), dir / "tupelo.tree");
  std::size_t bytes = 0;
  for (auto _ : state) {
    const treekit::Tree tree = treekit::read_tree(dir / "tupelo.tree");
    treekit::TubeMesh tubes = treekit::make_tubes(tree);
    const treekit::TubeCheckResult proof =
        treekit::check_tubes(tree, tubes, {.search_every_piece = state.range(0) != 0});
    if (!proof.passed) state.SkipWithError("tube mesh failed its check");
    treekit::MeshScene scene;
    scene.bark = std::move(tubes.mesh);
    scene.bark_uv_poles = std::move(tubes.poles);
    scene.leaf_prototype = treekit::make_leaf_prototype(treekit::LeafShape::Blade, {.aspect = tree.style.leaf_aspect});
    scene.leaf_instances = treekit::leaf_instances(tree);
    treekit::write_scene(dir / "tupelo.glb", scene);
    bytes = fs::file_size(dir / "tupelo.glb");
  }
  state.counters["glb_bytes"] = static_cast<double>(bytes);
  state.counters["leaves"] = static_cast<double>(tupelo().leaves.size());
  fs::remove_all(dir);
}

// `treekit mesh tupelo.tree -o tupelo.obj --leaves merged`'s writing: the file's bytes by
// leaf prototype (argument leaf_rows: 6, the default blade of 17 vertices, or 3, a blade of
// 8 vertices as Arbaro's default disc leaf), content (with_attributes: normals and UVs, or
// positions and faces only, as Arbaro writes) and precision (rounded: the mesh command's
// default, a tenth of its 2 mm tolerance; 0: every number exact).
void BM_WriteTupeloObj(benchmark::State& state) {
  const fs::path dir = fs::temp_directory_path() / ("treekit_tubes_bench_obj_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const treekit::Tree& tree = tupelo();
  treekit::TubeMesh tubes = treekit::make_tubes(tree);
  treekit::MeshScene scene;
  scene.bark = std::move(tubes.mesh);
  scene.bark_uv_poles = std::move(tubes.poles);
  const treekit::Mesh leaf =
      treekit::make_blade_leaf({.aspect = tree.style.leaf_aspect, .blade_segments = static_cast<int>(state.range(0))});
  scene.merged_leaves = treekit::merge_leaves(leaf, treekit::leaf_instances(tree));
  treekit::MeshWriteOptions options;
  options.normals = options.uvs = state.range(1) != 0;
  options.obj_precision = state.range(2) != 0 ? 2e-4f : 0.0f;
  std::size_t bytes = 0;
  for (auto _ : state) {
    treekit::write_scene(dir / "tupelo.obj", scene, options);
    bytes = fs::file_size(dir / "tupelo.obj");
  }
  state.counters["obj_bytes"] = static_cast<double>(bytes);
  state.counters["vertices"] = static_cast<double>(scene.bark.positions.size() + scene.merged_leaves.positions.size());
  state.counters["triangles"] = static_cast<double>(scene.bark.triangles.size() + scene.merged_leaves.triangles.size());
  state.counters["leaf_vertices"] = static_cast<double>(leaf.positions.size());
  fs::remove_all(dir);
}

BENCHMARK_CAPTURE(BM_Tubes, black_tupelo, std::string("black_tupelo"))
    ->Arg(2)
    ->Arg(5)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Tubes, weeping_willow, std::string("weeping_willow"))
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Check)->ArgName("intersections")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_TubeStructure)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_EncodeGlb)->ArgName("tinygltf")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MeshTupeloToGlb)->ArgName("verify_all")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_WriteTupeloObj)
    ->ArgNames({"leaf_rows", "with_attributes", "rounded"})
    ->Args({6, 1, 1})
    ->Args({6, 1, 0})
    ->Args({3, 1, 1})
    ->Args({3, 0, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
