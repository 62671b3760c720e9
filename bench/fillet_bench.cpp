// The hero mesh of a species tree at default settings, stage by stage, against the naive
// OpenVDB pipeline at the same voxel size: meshToLevelSet of the tube mesh, a closing by
// LevelSetFilter::offset, volumeToMesh.
//
//   fillet_bench --benchmark_format=json [--benchmark_filter=...]
// Counters: seconds per stage, peak RSS (GiB, of the whole process so far), faces,
// and for the hero and naive surfaces the Euler characteristic, genus and component count
// (from the cleaned halfedge mesh; check_mesh adds dihedral angles and self-intersections
// for the hero).

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetFilter.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/VolumeToMesh.h>

#include "test_trees.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/fillet/whole_tree_hero.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

namespace {

double peak_rss_gib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / (1024.0 * 1024.0);  // ru_maxrss is in KiB
}

const treekit::Tree& species_tree(const std::string& name) {
  static std::map<std::string, treekit::Tree> trees;
  auto it = trees.find(name);
  if (it == trees.end()) it = trees.emplace(name, treekit::grow_tree(treekit::bundled_species_params(name))).first;
  return it->second;
}

const char* const kSpecies[] = {"black_tupelo", "ca_black_oak", "quaking_aspen", "weeping_willow"};

// Seconds per stage and in all, and peak RSS so far.
void count_stages(benchmark::State& state, const treekit::HeroMeshSummary& s) {
  for (const treekit::HeroStage& st : s.stages) {
    state.counters[st.name + "_s"] = st.seconds;
    state.counters[st.name + "_peak_gib"] = double(st.peak_bytes) / (1024.0 * 1024.0 * 1024.0);
  }
  state.counters["total_s"] = s.total_seconds();
  state.counters["peak_rss_gib"] = peak_rss_gib();
}

// What `treekit check` says of the hero surface.
void count_check(benchmark::State& state, const treekit::Mesh& hero) {
  const treekit::MeshCheckReport check = treekit::check_mesh(hero);
  state.counters["hero_passed"] = check.passed() ? 1 : 0;
  state.counters["hero_components"] = double(check.components.size());
  state.counters["hero_genus"] = check.components.empty() ? -1.0 : double(check.components.front().genus);
  state.counters["hero_self_intersections"] =
      check.components.empty() ? -1.0 : double(check.components.front().self_intersections);
  state.counters["dihedral_p99_deg"] = check.dihedral_p99;
  state.counters["dihedral_max_deg"] = check.dihedral_max;
}

long euler(const treekit::TriMesh& m) { return long(m.n_vertices()) - long(m.n_edges()) + long(m.n_faces()); }

// Seconds of our pipeline for black tupelo, shared with the naive benchmark's ratio.
double g_hero_seconds = 0.0;

void hero_mesh(benchmark::State& state) {
  const std::string species = kSpecies[state.range(0)];
  const treekit::Tree& tree = species_tree(species);
  treekit::HeroMesh hero;
  for (auto _ : state) {
    hero = treekit::make_hero_mesh(tree, {});
    benchmark::DoNotOptimize(hero.hero.triangles.data());
  }
  const treekit::HeroMeshSummary& s = hero.summary;
  count_stages(state, s);
  if (state.range(0) == 0) g_hero_seconds = s.total_seconds();
  state.counters["voxel_m"] = s.voxel;
  state.counters["active_voxels"] = double(s.active_voxels);
  state.counters["branches_voxelized"] = double(s.shapes);
  state.counters["fillets"] = double(s.junctions);
  state.counters["fillets_limited"] = double(s.limited_fillets);
  state.counters["faces"] = double(s.faces_before);
  state.counters["twig_faces"] = double(s.twig_faces);
  // Every twig piece closed (those continuing a voxelized branch are capped in the hero).
  state.counters["twigs_passed"] =
      treekit::check_mesh(hero.twigs, {.check_self_intersections = false}).passed() ? 1 : 0;
  count_check(state, hero.hero);
  state.SetLabel(species + ": " + treekit::summary_line(s));
}

// A slender plant: the 19 stems of the example soft rush, 3.4 mm at the base. Arg 1: the face
// budget (the default), so the trunk's voxel is coarsened to fit it; arg 0: no budget, the
// trunk's voxel as it is (what the fillet did before the budget).
void hero_mesh_slender_clump(benchmark::State& state) {
  static const treekit::Tree tree =
      treekit::grow_tree(treekit::load_species_params(std::string(TREEKIT_DATA) + "/examples/soft_rush.xml"), {});
  treekit::HeroMeshOptions options;
  if (state.range(0) == 0) options.max_faces = std::size_t(1) << 40;
  treekit::HeroMesh hero;
  for (auto _ : state) {
    hero = treekit::make_hero_mesh(tree, options);
    benchmark::DoNotOptimize(hero.hero.triangles.data());
  }
  const treekit::HeroMeshSummary& s = hero.summary;
  count_stages(state, s);
  state.counters["voxel_m"] = s.voxel;
  state.counters["coarsened_from_voxel_m"] = s.coarsened_from_voxel;
  state.counters["estimated_faces"] = double(s.estimated_faces);
  state.counters["faces"] = double(s.faces_before);
  count_check(state, hero.hero);
  state.SetLabel(std::string(state.range(0) ? "face budget: " : "no budget: ") + treekit::summary_line(s));
}

void naive_pipeline(benchmark::State& state) {
  using clock = std::chrono::steady_clock;
  const treekit::Tree& tree = species_tree("black_tupelo");
  const treekit::BranchUnion shapes = treekit::make_branch_union(tree, {});
  const float voxel = shapes.voxel;
  // The closing radius: the median fillet size our pipeline uses, in whole half voxels
  // (offset() moves the surface at most half a voxel per pass).
  std::vector<float> sizes;
  for (const auto& f : treekit::make_junction_fillets(shapes)) sizes.push_back(f.size);
  std::nth_element(sizes.begin(), sizes.begin() + std::ptrdiff_t(sizes.size() / 2), sizes.end());
  const float radius = sizes.empty() ? 4.0f * voxel : sizes[sizes.size() / 2];
  treekit::TubeOptions tube_options;
  tube_options.branch_filter = [&](const treekit::Branch& b) {
    return shapes.shape_of_branch[std::size_t(treekit::find_branch(tree, b.id))] >= 0;
  };
  double mesh_s = 0, to_volume_s = 0, close_s = 0, extract_s = 0;
  long chi = 0;
  std::size_t components = 0, faces = 0;
  openvdb::initialize();
  for (auto _ : state) {
    auto t0 = clock::now();
    const treekit::TubeMesh tubes = treekit::make_tubes(tree, tube_options);
    auto t1 = clock::now();
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> triangles;
    for (const glm::vec3& p : tubes.mesh.positions) points.emplace_back(p.x, p.y, p.z);
    for (const glm::uvec3& t : tubes.mesh.triangles) triangles.emplace_back(t.x, t.y, t.z);
    const auto transform = openvdb::math::Transform::createLinearTransform(double(voxel));
    const float band = 3.0f + radius / voxel;  // room for the dilation
    auto grid = openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*transform, points, triangles, band);
    auto t2 = clock::now();
    openvdb::tools::LevelSetFilter<openvdb::FloatGrid> filter(*grid);
    filter.offset(-radius);
    filter.offset(radius);
    auto t3 = clock::now();
    std::vector<openvdb::Vec3s> out_points;
    std::vector<openvdb::Vec3I> out_triangles;
    std::vector<openvdb::Vec4I> out_quads;
    openvdb::tools::volumeToMesh(*grid, out_points, out_triangles, out_quads, 0.0, 0.0);
    auto t4 = clock::now();
    treekit::Mesh raw;
    for (const auto& p : out_points) raw.positions.emplace_back(p.x(), p.y(), p.z());
    for (const auto& t : out_triangles) raw.triangles.emplace_back(t[0], t[2], t[1]);
    for (const auto& q : out_quads) {
      raw.triangles.emplace_back(q[0], q[2], q[1]);
      raw.triangles.emplace_back(q[0], q[3], q[2]);
    }
    const treekit::RepairResult repaired = treekit::repair_mesh(raw);
    chi = euler(repaired.mesh);
    components = repaired.report.components;
    faces = repaired.mesh.n_faces();
    using sec = std::chrono::duration<double>;
    mesh_s = sec(t1 - t0).count();
    to_volume_s = sec(t2 - t1).count();
    close_s = sec(t3 - t2).count();
    extract_s = sec(t4 - t3).count();
  }
  const double total = mesh_s + to_volume_s + close_s + extract_s;
  state.counters["tubes_s"] = mesh_s;
  state.counters["mesh_to_level_set_s"] = to_volume_s;
  state.counters["closing_s"] = close_s;
  state.counters["extract_s"] = extract_s;
  state.counters["total_s"] = total;
  state.counters["closing_radius_voxels"] = radius / voxel;
  state.counters["faces"] = double(faces);
  state.counters["euler_characteristic"] = double(chi);
  state.counters["components"] = double(components);
  state.counters["genus_if_one_component"] = components == 1 ? double(2 - chi) / 2.0 : -1.0;
  if (g_hero_seconds > 0.0) state.counters["naive_over_hero_time"] = total / g_hero_seconds;
  state.counters["peak_rss_gib"] = peak_rss_gib();
}

// The timed loop of a whole-tree hero benchmark, with the stage counters.
treekit::HeroMesh time_whole_tree_hero(benchmark::State& state, const treekit::Tree& tree,
                                       const treekit::WholeTreeHeroOptions& options) {
  treekit::HeroMesh hero;
  for (auto _ : state) {
    hero = treekit::make_whole_tree_hero(tree, options);
    benchmark::DoNotOptimize(hero.hero.triangles.data());
  }
  count_stages(state, hero.summary);
  return hero;
}

// The measure of coverage: of the branches with a base radius of 1 cm or more (the
// trunk aside), how many are on the hero surface (a shape), and how many junctions are not
// filleted (left as tubes although shapes).
void count_one_centimetre_coverage(benchmark::State& state, const treekit::Tree& tree, const treekit::HeroMesh& hero) {
  std::size_t thick = 0, on_hero = 0;
  for (std::size_t b = 0; b < tree.branches.size(); ++b) {
    const treekit::Branch& branch = tree.branches[b];
    if (branch.parent == treekit::kNoParent || branch.cvs.empty() || branch.cvs.front().radius < 0.01f) continue;
    ++thick;
    on_hero += hero.shapes.shape_of_branch[b] >= 0 ? 1 : 0;
  }
  state.counters["branches_1cm"] = double(thick);
  state.counters["branches_1cm_on_hero"] = double(on_hero);
  const treekit::HeroMeshSummary& s = hero.summary;
  state.counters["junctions_not_filleted"] = double(s.eligible_junctions - s.junctions);
  state.counters["cut_before_crossing"] = double(s.cut_branches);
  state.counters["crossing_tubes"] = double(s.crossing_branches);
}

// The counters every whole-tree hero benchmark of a species shows.
void count_whole_tree(benchmark::State& state, const treekit::HeroMeshSummary& s) {
  state.counters["hero_min_radius_m"] = s.hero_min_radius;
  state.counters["junctions_eligible"] = double(s.eligible_junctions);
  state.counters["junctions_filleted"] = double(s.junctions);
  state.counters["patches"] = double(s.patches);
  state.counters["patches_unfitted"] = double(s.unfitted_patches);  // their fit crossed the surface
  state.counters["fit_dropped"] = s.fit_dropped ? 1.0 : 0.0;
  state.counters["faces"] = double(s.faces_before);
  state.counters["tube_faces"] = double(s.tube_faces);
}

// The whole-tree hero of black tupelo at --hero-min-radius 6, 4, 3, 2 and 1 cm (the default): faces, seconds
// and peak RSS against the junctions filleted. `faces_per_junction_slope` (on the last
// run) is the log-log slope of faces against filleted junctions from the first run.
struct WholeTreeRun {
  double junctions = 0.0, faces = 0.0;
};
std::vector<WholeTreeRun> g_whole_tree_runs;

void whole_tree_hero(benchmark::State& state) {
  const treekit::Tree& tree = species_tree("black_tupelo");
  treekit::WholeTreeHeroOptions options;
  options.min_radius = float(state.range(0)) / 100.0f;
  options.max_faces = 40'000'000;
  const treekit::HeroMesh hero = time_whole_tree_hero(state, tree, options);
  const treekit::HeroMeshSummary& s = hero.summary;
  count_whole_tree(state, s);
  count_one_centimetre_coverage(state, tree, hero);
  state.counters["hero_branches"] = double(s.shapes);
  state.counters["finest_voxel_m"] = s.finest_voxel;
  count_check(state, hero.hero);
  g_whole_tree_runs.push_back({double(s.junctions), double(s.faces_before)});
  const WholeTreeRun& first = g_whole_tree_runs.front();
  if (g_whole_tree_runs.size() > 1 && s.junctions > 0 && first.junctions > 0 && s.junctions != first.junctions)
    state.counters["faces_per_junction_slope"] =
        std::log(double(s.faces_before) / first.faces) / std::log(double(s.junctions) / first.junctions);
}

// Four limbs of 1.5 cm on a trunk of 30 or 60 cm (first argument, cm), each junction in a
// window of the trunk's tube (second argument 1) or in whole cross-sections of it (0, what
// the whole-tree hero did before windows): band voxels, faces and seconds. With windows the
// cost follows the limbs, so doubling the trunk should change it little.
void whole_tree_hero_windows(benchmark::State& state) {
  const treekit::Tree tree = treekit::testing::make_thick_trunk_tree(float(state.range(0)) / 100.0f, 0.015f);
  treekit::WholeTreeHeroOptions options;
  options.min_radius = 0.01f;
  options.max_window_turn = state.range(1) ? treekit::WholeTreeHeroOptions{}.max_window_turn : 0.0f;
  options.max_faces = 40'000'000;
  const treekit::HeroMesh hero = time_whole_tree_hero(state, tree, options);
  const treekit::HeroMeshSummary& s = hero.summary;
  state.counters["trunk_radius_m"] = float(state.range(0)) / 100.0f;
  state.counters["junctions_filleted"] = double(s.junctions);
  state.counters["window_junctions"] = double(s.window_junctions);
  state.counters["band_voxels"] = double(s.active_voxels);
  state.counters["faces"] = double(s.faces_before);
  count_check(state, hero.hero);
}

// Black tupelo at --hero-min-radius 4 cm with the rings the tolerance places (second
// argument 0, what the whole-tree hero did before) or the default window rings, half a
// child radius apart round each junction (1).
void whole_tree_hero_window_rings(benchmark::State& state) {
  const treekit::Tree& tree = species_tree("black_tupelo");
  treekit::WholeTreeHeroOptions options;
  options.min_radius = float(state.range(0)) / 100.0f;
  options.window_ring_spacing = state.range(1) ? treekit::WholeTreeHeroOptions{}.window_ring_spacing : 0.0f;
  options.max_faces = 40'000'000;
  const treekit::HeroMesh hero = time_whole_tree_hero(state, tree, options);
  const treekit::HeroMeshSummary& s = hero.summary;
  count_whole_tree(state, s);
  state.counters["window_ring_spacing"] = options.window_ring_spacing;
  state.counters["window_junctions"] = double(s.window_junctions);
  count_check(state, hero.hero);
}

// Black tupelo at --hero-min-radius 2 cm (first argument) with its patches as extracted
// and fitted (second argument 0, what the whole-tree hero did before) or each decimated
// inside its cuts at the default tolerance and normal cone (1): faces, seconds, the check.
void whole_tree_hero_patch_decimation(benchmark::State& state) {
  const treekit::Tree& tree = species_tree("black_tupelo");
  treekit::WholeTreeHeroOptions options;
  options.min_radius = float(state.range(0)) / 100.0f;
  if (!state.range(1)) options.patch_tolerance_voxels = 0.0f;
  options.max_faces = 40'000'000;
  const treekit::HeroMesh hero = time_whole_tree_hero(state, tree, options);
  const treekit::HeroMeshSummary& s = hero.summary;
  count_whole_tree(state, s);
  state.counters["patch_faces_extracted"] = double(s.patch_faces_extracted);
  state.counters["patch_faces"] = double(s.patch_faces);
  count_check(state, hero.hero);
}

// Black tupelo at --hero-min-radius auto: from 1.5% (just under 1 cm), the limit raised
// until the estimate fits the default budget (6M faces). The refused limits' shapes, tubes
// and spans are in the time (the stage "budget").
void whole_tree_hero_auto_of(benchmark::State& state, const char* species) {
  const treekit::Tree& tree = species_tree(species);
  treekit::WholeTreeHeroOptions options;
  options.coarsen_to_budget = true;
  const treekit::HeroMesh hero = time_whole_tree_hero(state, tree, options);
  const treekit::HeroMeshSummary& s = hero.summary;
  count_whole_tree(state, s);
  count_one_centimetre_coverage(state, tree, hero);
  state.counters["raised_from_m"] = s.coarsened_from_min_radius;
  count_check(state, hero.hero);
}

void whole_tree_hero_auto(benchmark::State& state) { whole_tree_hero_auto_of(state, "black_tupelo"); }

// Every reference species at --hero-min-radius auto (as whole_tree_hero_auto), in the order
// of kSpecies. The peak RSS counter is the process's so far: run one species alone
// (--benchmark_filter=whole_tree_hero_species_auto/2) for its own.
void whole_tree_hero_species_auto(benchmark::State& state) {
  const char* species = kSpecies[state.range(0)];
  state.SetLabel(species);
  whole_tree_hero_auto_of(state, species);
}

}  // namespace

BENCHMARK(whole_tree_hero_auto)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(whole_tree_hero_species_auto)->DenseRange(0, 3)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(whole_tree_hero)
    ->Arg(6)
    ->Arg(4)
    ->Arg(3)
    ->Arg(2)
    ->Arg(1)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(whole_tree_hero_window_rings)
    ->Args({4, 0})
    ->Args({4, 1})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(whole_tree_hero_patch_decimation)
    ->Args({2, 0})
    ->Args({2, 1})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(whole_tree_hero_windows)
    ->ArgsProduct({{30, 60}, {1, 0}})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(hero_mesh)->DenseRange(0, 3)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(hero_mesh_slender_clump)->Arg(1)->Arg(0)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(naive_pipeline)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK_MAIN();
