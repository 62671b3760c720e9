// Growing the four Weber–Penn species from the bundled presets, with leaves and pruning as
// each preset asks. Run with --benchmark_format=json.

#include <map>
#include <string>

#include <benchmark/benchmark.h>

#include "treekit/tree/species_params.h"
#include "treekit/tree/tree.h"
#include "treekit/tree/weber_penn.h"

namespace {

void BM_Grow(benchmark::State& state, const std::string& species) {
  const treekit::WeberPennParams params = treekit::bundled_species_params(species);
  treekit::Tree tree;
  for (auto _ : state) {
    tree = treekit::grow_tree(params, {.seed = 1});
    benchmark::DoNotOptimize(tree.branches.data());
  }
  std::map<int, int> per_level;
  for (const treekit::Branch& b : tree.branches) ++per_level[b.level];
  state.counters["branches"] = static_cast<double>(tree.branches.size());
  state.counters["cvs"] = static_cast<double>(treekit::total_cvs(tree));
  state.counters["leaves"] = static_cast<double>(tree.leaves.size());
  for (const auto& [level, count] : per_level)
    state.counters["level" + std::to_string(level)] = static_cast<double>(count);
  state.counters["stems_per_second"] =
      benchmark::Counter(static_cast<double>(tree.branches.size()), benchmark::Counter::kIsIterationInvariantRate);
}

BENCHMARK_CAPTURE(BM_Grow, black_tupelo, std::string("black_tupelo"))->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Grow, ca_black_oak, std::string("ca_black_oak"))->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Grow, quaking_aspen, std::string("quaking_aspen"))->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Grow, weeping_willow, std::string("weeping_willow"))->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

// A trunk with 100,000 children (black tupelo, 1Branches 1e5, two levels): appending the
// grown stems batch by batch must stay linear (it was quadratic: 22 s, now about 2 s).
void BM_GrowManyTrunkChildren(benchmark::State& state) {
  treekit::WeberPennParams params = treekit::bundled_species_params("black_tupelo");
  params.level[1].branches = 100000;
  treekit::Tree tree;
  for (auto _ : state) {
    tree = treekit::grow_tree(params, {.seed = 1, .levels = 2});
    benchmark::DoNotOptimize(tree.branches.data());
  }
  state.counters["branches"] = static_cast<double>(tree.branches.size());
}
BENCHMARK(BM_GrowManyTrunkChildren)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

BENCHMARK_MAIN();
