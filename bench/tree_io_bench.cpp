// Reading and writing the compact tree file, binary (full and quantised) and JSON, on the
// grown black tupelo. Run with --benchmark_format=json.

#include <array>
#include <cstdint>
#include <span>

#include <benchmark/benchmark.h>

#include "treekit/tree/file_util.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/validate.h"
#include "treekit/tree/weber_penn.h"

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

// CRC-32 over the tupelo's file: the sliced one every reader and writer uses, against the
// byte-at-a-time table it replaced, in the same run.
std::uint32_t bytewise_crc32(std::span<const std::byte> bytes) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t crc = ~0u;
  for (std::byte b : bytes) crc = table[(crc ^ static_cast<std::uint32_t>(b)) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

void BM_Crc32(benchmark::State& state) {
  const std::vector<std::byte> bytes = treekit::encode_tree(tupelo());
  const bool sliced = state.range(0) == 1;
  for (auto _ : state) benchmark::DoNotOptimize(sliced ? treekit::crc32(bytes) : bytewise_crc32(bytes));
  state.SetBytesProcessed(std::int64_t(state.iterations()) * std::int64_t(bytes.size()));
}
BENCHMARK(BM_Crc32)->Arg(0)->Arg(1)->ArgName("sliced")->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
