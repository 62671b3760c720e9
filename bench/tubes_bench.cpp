// Tube meshing speed (triangles per second), the checks, and `treekit mesh` of black tupelo
// with leaves to GLB (tree read, tubes, topology check, leaf instances, GLB encoded and
// written). Run with --benchmark_format=json.

#include <unistd.h>
#include <filesystem>
#include <string>

#include <benchmark/benchmark.h>

#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/mesh_check.h"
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

// What `treekit mesh tupelo.tree -o tupelo.glb` does, from the file on disk to the file on disk.
void BM_MeshTupeloToGlb(benchmark::State& state) {
  const fs::path dir = fs::temp_directory_path() / ("treekit_tubes_bench_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  treekit::write_tree(tupelo(), dir / "tupelo.tree");
  std::size_t bytes = 0, turning_triangles = 0;
  for (auto _ : state) {
    const treekit::Tree tree = treekit::read_tree(dir / "tupelo.tree");
    const treekit::TubeMesh tubes = treekit::make_tubes(tree);
    // As the command does: topology everywhere, self-intersections on the pieces whose
    // axis turns by more than 90 degrees (on all of them with --verify, argument 1).
    const treekit::MeshCheckReport report = treekit::check_mesh(tubes.mesh, {.check_self_intersections = false});
    treekit::Mesh turning;
    for (const treekit::TubePiece& p : tubes.pieces)
      if (state.range(0) != 0 || p.turning > 1.5707964f)
        turning.triangles.insert(turning.triangles.end(), tubes.mesh.triangles.begin() + p.first_triangle,
                                 tubes.mesh.triangles.begin() + p.first_triangle + p.triangle_count);
    turning.positions = tubes.mesh.positions;
    const treekit::MeshCheckReport overlaps = treekit::check_mesh(turning, {.check_self_intersections = true});
    if (!report.passed() || !overlaps.passed()) state.SkipWithError("tube mesh failed its check");
    turning_triangles = turning.triangles.size();
    treekit::MeshScene scene;
    scene.bark = tubes.mesh;
    scene.bark_uv_poles = tubes.poles;
    scene.leaf_prototype = treekit::make_leaf_prototype(treekit::LeafShape::Blade, {.aspect = tree.style.leaf_aspect});
    scene.leaf_instances = treekit::leaf_instances(tree);
    treekit::write_scene(dir / "tupelo.glb", scene);
    bytes = fs::file_size(dir / "tupelo.glb");
  }
  state.counters["glb_bytes"] = static_cast<double>(bytes);
  state.counters["intersection_tested_triangles"] = static_cast<double>(turning_triangles);
  state.counters["leaves"] = static_cast<double>(tupelo().leaves.size());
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
BENCHMARK(BM_MeshTupeloToGlb)->ArgName("verify_all")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
