// Reading and writing the compact tree file, binary (full and quantised) and JSON, on the
// grown black tupelo. Run with --benchmark_format=json.

#include <benchmark/benchmark.h>

#include "treekit/species_params.h"
#include "treekit/tree_io.h"
#include "treekit/validate.h"
#include "treekit/weber_penn.h"

namespace {

const treekit::Tree& tupelo() {
  static const treekit::Tree tree = treekit::grow_tree(treekit::bundled_species_params("black_tupelo"));
  return tree;
}

void set_counters(benchmark::State& state, std::size_t bytes) {
  const auto& tree = tupelo();
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes));
  state.counters["file_bytes"] = static_cast<double>(bytes);
  state.counters["bytes_per_cv"] = static_cast<double>(bytes) / static_cast<double>(treekit::total_cvs(tree));
  state.counters["cvs"] = static_cast<double>(treekit::total_cvs(tree));
  state.counters["branches"] = static_cast<double>(tree.branches.size());
  state.counters["leaves"] = static_cast<double>(tree.leaves.size());
}

void BM_EncodeBinary(benchmark::State& state) {
  const bool quantize = state.range(0) != 0;
  std::size_t bytes = 0;
  for (auto _ : state) {
    auto out = treekit::encode_tree(tupelo(), {.quantize = quantize});
    bytes = out.size();
    benchmark::DoNotOptimize(out.data());
  }
  set_counters(state, bytes);
}
BENCHMARK(BM_EncodeBinary)->Arg(0)->Arg(1)->ArgName("quantize")->Unit(benchmark::kMillisecond);

void BM_DecodeBinary(benchmark::State& state) {
  const auto bytes = treekit::encode_tree(tupelo(), {.quantize = state.range(0) != 0});
  for (auto _ : state) {
    auto tree = treekit::decode_tree(bytes);
    benchmark::DoNotOptimize(tree.branches.data());
  }
  set_counters(state, bytes.size());
}
BENCHMARK(BM_DecodeBinary)->Arg(0)->Arg(1)->ArgName("quantize")->Unit(benchmark::kMillisecond);

void BM_DecodeAndValidate(benchmark::State& state) {
  const auto bytes = treekit::encode_tree(tupelo());
  for (auto _ : state) {
    auto tree = treekit::decode_tree(bytes);
    treekit::validate(tree);
    benchmark::DoNotOptimize(tree.branches.data());
  }
  set_counters(state, bytes.size());
}
BENCHMARK(BM_DecodeAndValidate)->Unit(benchmark::kMillisecond);

void BM_WriteJson(benchmark::State& state) {
  std::size_t bytes = 0;
  for (auto _ : state) {
    auto text = treekit::tree_to_json(tupelo());
    bytes = text.size();
    benchmark::DoNotOptimize(text.data());
  }
  set_counters(state, bytes);
}
BENCHMARK(BM_WriteJson)->Unit(benchmark::kMillisecond);

void BM_ReadJson(benchmark::State& state) {
  const auto text = treekit::tree_to_json(tupelo());
  for (auto _ : state) {
    auto tree = treekit::tree_from_json(text);
    benchmark::DoNotOptimize(tree.branches.data());
  }
  set_counters(state, text.size());
}
BENCHMARK(BM_ReadJson)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
