// Posing cost. Per CV on one thread (the rigged loop against a straightforward posing that
// rebuilds each parent's curve and rotates every CV), and a forest of 1,000 black tupelos
// posed per frame on two cores, against a memory-bandwidth baseline (copying the same
// posed-CV bytes) measured in the same run. Run with --benchmark_format=json.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <vector>

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <glm/gtx/quaternion.hpp>

#include "treekit/tree/animation.h"
#include "treekit/tree/animation_quantize.h"
#include "treekit/tree/bend.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/forest.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/pose_rig.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

namespace {

using namespace treekit;

const Tree& tupelo() {
  static const Tree tree = grow_tree(bundled_species_params("black_tupelo"), GrowOptions{});
  return tree;
}

const PoseRig& tupelo_rig() {
  static const PoseRig rig = make_pose_rig(tupelo());
  return rig;
}

ForceField breeze() {
  ForceField f;
  f.wind.direction = glm::normalize(glm::vec3(1.0f, 0.3f, 0.0f));
  f.wind.speed = 6.0f;
  return f;
}

void tree_counters(benchmark::State& state, std::size_t cvs_per_iteration) {
  const double cvs = double(cvs_per_iteration) * double(state.iterations());
  state.counters["cvs"] = double(total_cvs(tupelo()));
  state.counters["branches"] = double(tupelo().branches.size());
  state.counters["ns_per_cv"] =
      benchmark::Counter(cvs * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// The rigged, allocation-free loop: bends given, one thread.
void BM_PoseRigSingleThread(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const PoseRig& rig = tupelo_rig();
  const std::vector<glm::vec3> bends = sample_bends(rig, breeze(), 1.0);
  PosedFrame frame;
  PoseOptions o;
  o.parallel = false;
  pose_with_bends(rig, bends, frame, o);
  for (auto _ : state) {
    pose_with_bends(rig, bends, frame, o);
    benchmark::DoNotOptimize(frame.cvs.data());
    benchmark::ClobberMemory();
  }
  tree_counters(state, rig.rest_cvs.size());
}
BENCHMARK(BM_PoseRigSingleThread)->Unit(benchmark::kMicrosecond);

// A synthetic tree with long branches (a 64-CV trunk, 64 limbs of 48 CVs, 8 twigs of 24 CVs
// on each): the per-CV bend loop itself, with the per-branch work spread over many CVs.
const Tree& long_branched_tree() {
  static const Tree tree = [] {
    Tree t;
    auto line = [](glm::vec3 base, glm::vec3 dir, float length, int n, float r0) {
      std::vector<ControlVertex> cvs(static_cast<std::size_t>(n));
      for (int i = 0; i < n; ++i) {
        const float s = float(i) / float(n - 1);
        cvs[i] = {base + dir * (length * s) + glm::vec3(0.0f, 0.0f, 0.2f * length * s * s), r0 * (1.0f - 0.9f * s)};
      }
      return cvs;
    };
    Branch trunk;
    trunk.cvs = line({0, 0, 0}, {0, 0, 1}, 15.0f, 64, 0.4f);
    t.branches.push_back(trunk);
    for (int i = 0; i < 64; ++i) {
      const float u = 0.2f + 0.75f * float(i) / 63.0f, a = 2.4f * float(i);
      Branch limb;
      limb.id = static_cast<std::uint32_t>(t.branches.size());
      limb.parent = 0;
      limb.parent_u = u;
      limb.level = 1;
      limb.cvs = line(evaluate_position(make_curve(trunk.cvs), u),
                      glm::normalize(glm::vec3(std::cos(a), std::sin(a), 0.5f)), 4.0f, 48, 0.08f);
      t.branches.push_back(limb);
      const std::uint32_t li = limb.id;
      for (int k = 0; k < 8; ++k) {
        const float v = 0.2f + 0.7f * float(k) / 7.0f, b = a + 1.1f * float(k + 1);
        Branch twig;
        twig.id = static_cast<std::uint32_t>(t.branches.size());
        twig.parent = static_cast<std::int32_t>(li);
        twig.parent_u = v;
        twig.level = 2;
        twig.cvs = line(evaluate_position(make_curve(t.branches[li].cvs), v),
                        glm::normalize(glm::vec3(std::cos(b), std::sin(b), 0.7f)), 1.0f, 24, 0.02f);
        t.branches.push_back(twig);
      }
    }
    return t;
  }();
  return tree;
}

void BM_PoseRigLongBranchesSingleThread(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const PoseRig rig = make_pose_rig(long_branched_tree());
  const std::vector<glm::vec3> bends = sample_bends(rig, breeze(), 1.0);
  PosedFrame frame;
  PoseOptions o;
  o.parallel = false;
  pose_with_bends(rig, bends, frame, o);
  for (auto _ : state) {
    pose_with_bends(rig, bends, frame, o);
    benchmark::DoNotOptimize(frame.cvs.data());
    benchmark::ClobberMemory();
  }
  const double cvs = double(rig.rest_cvs.size()) * double(state.iterations());
  state.counters["cvs"] = double(rig.rest_cvs.size());
  state.counters["branches"] = double(rig.branches.size());
  state.counters["ns_per_cv"] =
      benchmark::Counter(cvs * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_PoseRigLongBranchesSingleThread)->Unit(benchmark::kMicrosecond);

// Sampling the breeze into bends (per branch, one thread), reported per CV for comparison.
void BM_SampleBendsSingleThread(benchmark::State& state) {
  const PoseRig& rig = tupelo_rig();
  const ForceField field = breeze();
  std::vector<glm::vec3> bends(rig.branches.size());
  SampleOptions s;
  s.parallel = false;
  double t = 0.0;
  for (auto _ : state) {
    sample_bends(rig, field, t, bends, s);
    t += 1.0 / 24.0;
    benchmark::DoNotOptimize(bends.data());
  }
  tree_counters(state, rig.rest_cvs.size());
  state.counters["ns_per_branch"] = benchmark::Counter(double(rig.branches.size()) * double(state.iterations()) * 1e-9,
                                                       benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_SampleBendsSingleThread)->Unit(benchmark::kMicrosecond);

// A straightforward posing, for the anchor in the same run: per branch the posed parent's
// curve is rebuilt and evaluated at parent_u, and every CV is rotated by a quaternion and
// bent with a normalize.
void BM_PoseStraightforwardSingleThread(benchmark::State& state) {
  const Tree& rest = tupelo();
  const TreeTopology topo = build_topology(rest);
  const PoseRig& rig = tupelo_rig();
  const std::vector<glm::vec3> bends = sample_bends(rig, breeze(), 1.0);
  Tree posed = rest;
  std::vector<glm::quat> J(rest.branches.size());
  for (auto _ : state) {
    for (std::uint32_t b : topo.order) {
      const Branch& rb = rest.branches[b];
      auto& out = posed.branches[b].cvs;
      glm::vec3 root = rb.cvs[0].position;
      glm::quat q(1, 0, 0, 0);
      if (topo.parent_index[b] >= 0) {
        const std::size_t p = static_cast<std::size_t>(topo.parent_index[b]);
        const CurvePoint now = evaluate(make_curve(posed.branches[p].cvs), rb.parent_u);
        const glm::vec3 z = J[p] * evaluate(make_curve(rest.branches[p].cvs), rb.parent_u).tangent;
        q = glm::normalize(glm::rotation(z, now.tangent) * J[p]);
        root = now.position;
      }
      J[b] = q;
      out[0].position = root;
      const float inv = 1.0f / float(rb.cvs.size() - 1);
      for (std::size_t i = 1; i < rb.cvs.size(); ++i) {
        const glm::vec3 seg = q * (rb.cvs[i].position - rb.cvs[i - 1].position);
        const float w = float(i) * inv;
        const float len = glm::length(seg);
        out[i].position = out[i - 1].position + len * glm::normalize(seg + (len * w * w) * bends[b]);
      }
    }
    benchmark::DoNotOptimize(posed.branches.data());
    benchmark::ClobberMemory();
  }
  tree_counters(state, rig.rest_cvs.size());
}
BENCHMARK(BM_PoseStraightforwardSingleThread)->Unit(benchmark::kMillisecond);

constexpr int kForestSide = 32;  // 32 × 32 grid, the first 1,000 places used
constexpr int kForestTrees = 1000;

const LoadedForest& forest() {
  static const LoadedForest lf = [] {
    LoadedForest f = single_tree_forest(tupelo(), "black_tupelo.tree");
    f.forest.instances.clear();
    f.instance_tree.clear();
    for (int i = 0; i < kForestTrees; ++i) {
      ForestInstance inst;
      inst.placement.translation = glm::vec3(12.0f * float(i % kForestSide), 12.0f * float(i / kForestSide), 0.0f);
      inst.placement.rotation = glm::angleAxis(2.4f * float(i), glm::vec3(0, 0, 1));
      inst.seed = static_cast<std::uint32_t>(i);
      f.forest.instances.push_back(inst);
      f.instance_tree.push_back(0);
    }
    return f;
  }();
  return lf;
}

// The same posed-CV bytes written by a plain copy from the shared rest CVs, one instance
// per task as in pose_forest. Returns seconds per frame.
double copy_baseline_seconds(std::vector<PosedFrame>& frames, int repeats) {
  const PoseRig& rig = tupelo_rig();
  const auto start = std::chrono::steady_clock::now();
  for (int r = 0; r < repeats; ++r) {
    tbb::parallel_for(std::size_t{0}, frames.size(), [&](std::size_t i) {
      std::memcpy(frames[i].cvs.data(), rig.rest_cvs.data(), rig.rest_cvs.size() * sizeof(ControlVertex));
    });
    benchmark::ClobberMemory();
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / repeats;
}

void forest_counters(benchmark::State& state, double seconds_per_frame, double copy_seconds) {
  const double cvs = double(tupelo_rig().rest_cvs.size()) * kForestTrees;
  state.counters["trees"] = kForestTrees;
  state.counters["cvs_per_frame"] = cvs;
  state.counters["posed_bytes_per_frame"] = cvs * sizeof(ControlVertex);
  state.counters["ms_per_frame"] = seconds_per_frame * 1e3;
  state.counters["ns_per_cv"] = seconds_per_frame * 1e9 / cvs;
  state.counters["copy_ms_per_frame"] = copy_seconds * 1e3;
  state.counters["copy_GBps"] = 2.0 * cvs * sizeof(ControlVertex) / copy_seconds * 1e-9;  // read + write
  state.counters["ratio_to_copy"] = seconds_per_frame / copy_seconds;
}

// A frame of the whole forest on two cores: the breeze sampled at every branch tip of every
// tree, then every tree posed.
void BM_ForestFrameTwoCores(benchmark::State& state) {
  tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
  const LoadedForest& lf = forest();
  const ForceField field = breeze();
  std::vector<PosedFrame> frames;
  pose_forest(lf, field, 0.0, frames);
  double t = 0.0;
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) {
    pose_forest(lf, field, t, frames);
    t += 1.0 / 24.0;
    benchmark::ClobberMemory();
  }
  const double per_frame =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / double(state.iterations());
  forest_counters(state, per_frame, copy_baseline_seconds(frames, 5));
}
BENCHMARK(BM_ForestFrameTwoCores)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// The same forest posed from bends already sampled (as when posing from a .treeanim cache).
void BM_ForestPoseFromBendsTwoCores(benchmark::State& state) {
  tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
  const LoadedForest& lf = forest();
  const ForceField field = breeze();
  std::vector<std::vector<glm::vec3>> bends(kForestTrees);
  std::vector<std::span<const glm::vec3>> views(kForestTrees);
  for (int i = 0; i < kForestTrees; ++i) {
    const ForestInstance& inst = lf.forest.instances[static_cast<std::size_t>(i)];
    bends[i] = sample_bends(tupelo_rig(), field, 1.0, SampleOptions{inst.placement, inst.seed, false});
    views[i] = bends[i];
  }
  std::vector<PosedFrame> frames;
  pose_forest_with_bends(lf, views, frames);
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) {
    pose_forest_with_bends(lf, views, frames);
    benchmark::ClobberMemory();
  }
  const double per_frame =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / double(state.iterations());
  forest_counters(state, per_frame, copy_baseline_seconds(frames, 5));
}
BENCHMARK(BM_ForestPoseFromBendsTwoCores)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// The black tupelo's cache of 240 frames (10 s) of data/forces/breeze.json (gusts and
// turbulence), quantised within `max_error_mm` (argument): quantising and encoding timed,
// the file's bytes per frame against float bends and against baking tube mesh positions
// (animation_footprint's estimate, the figure `treekit animate` prints), and the error measured.
void BM_QuantisedBreezeCache(benchmark::State& state) {
  const ForceField field = forces_from_json(R"({"seed": 1, "wind": {"direction": [1.0, 0.35, 0.0], "speed": 5.0,
    "gust_strength": 0.4, "gust_length": 25.0, "gust_width": 40.0, "gust_time": 8.0, "turbulence": 0.25,
    "turbulence_length": 3.0, "turbulence_time": 1.5, "sway": 0.35, "damping_ratio": 0.15}})");
  const AnimatedTree tree{&tupelo_rig(), tree_signature(tupelo()), {}};
  BakeOptions bake;
  bake.last_frame = 239;
  const TreeAnimation floats = bake_animation(std::span(&tree, 1), field, bake);
  QuantizeOptions options;
  options.max_error = double(state.range(0)) * 1e-3;
  QuantizeReport report;
  std::size_t bytes = 0;
  for (auto _ : state) {
    TreeAnimation q = floats;
    report = quantize_animation(q, std::span(&tree, 1), options);
    bytes = encode_animation(q).size();
  }
  const double frames = double(floats.frame_count);
  const double float_bytes = double(encode_animation(floats).size()) / frames;
  const AnimationFootprint footprint = animation_footprint(tupelo(), false);
  state.counters["bytes_per_frame"] = double(bytes) / frames;
  state.counters["float_bytes_per_frame"] = float_bytes;
  state.counters["smaller_than_floats"] = float_bytes * frames / double(bytes);
  state.counters["smaller_than_baked_tube_positions"] = footprint.baked_mesh_bytes * frames / double(bytes);
  state.counters["max_error_m"] = report.max_error;
  state.counters["mean_error_m"] = report.mean_error;
}
BENCHMARK(BM_QuantisedBreezeCache)
    ->ArgName("max_error_mm")
    ->Arg(1)
    ->Arg(5)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
