#include "clump_hero.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "treekit/fillet/branch_sdf.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/decimate.h"
#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/budget.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/stems.h"

namespace treekit::detail {
namespace {

// Whether make_branch_union makes any shape of `stem` at r_min: a branch takes part only if
// its parent does, so exactly when the root does (the same test, on the same figures).
bool root_is_thick_enough(const Tree& stem, float r_min) {
  for (const Branch& b : stem.branches)
    if (b.parent == kNoParent) return b.cvs.size() >= 2 && !(b.cvs.front().radius < r_min);
  return false;
}

void add_stage(std::vector<HeroStage>& stages, const HeroStage& stage) {
  for (HeroStage& s : stages)
    if (s.name == stage.name) {
      s.seconds += stage.seconds;
      s.peak_bytes = std::max(s.peak_bytes, stage.peak_bytes);
      return;
    }
  stages.push_back(stage);
}

// The figures of one stem's hero added to the clump's: counts summed, extremes kept.
void add_summary(HeroMeshSummary& all, const HeroMeshSummary& part) {
  all.shapes += part.shapes;
  all.crossing_branches += part.crossing_branches;
  all.stub_branches += part.stub_branches;
  all.junctions += part.junctions;
  all.limited_fillets += part.limited_fillets;
  all.estimated_voxels += part.estimated_voxels;
  all.active_voxels += part.active_voxels;
  all.bricks += part.bricks;
  all.extracted_faces += part.extracted_faces;
  all.faces_before += part.faces_before;
  RepairReport& r = all.repair;
  const RepairReport& q = part.repair;
  r.input_vertices += q.input_vertices;
  r.input_triangles += q.input_triangles;
  r.welded_vertices += q.welded_vertices;
  r.collapsed_triangles += q.collapsed_triangles;
  r.non_manifold_triangles += q.non_manifold_triangles;
  r.degenerate_removed += q.degenerate_removed;
  r.degenerate_left += q.degenerate_left;
  r.flipped_components += q.flipped_components;
  r.dropped_components += q.dropped_components;
  r.dropped_triangles += q.dropped_triangles;
  r.components += q.components;
  r.boundary_edges += q.boundary_edges;
  r.signed_volume += q.signed_volume;
  all.refined_splits += part.refined_splits;
  all.refine_max_move = std::max(all.refine_max_move, part.refine_max_move);
  all.refine_rejected += part.refine_rejected;
  all.refine_smoothed += part.refine_smoothed;
  all.unfitted_patches += part.unfitted_patches;
  all.fit_dropped = all.fit_dropped || part.fit_dropped;
  all.eligible_junctions += part.eligible_junctions;
  all.hugging_junctions += part.hugging_junctions;
  all.base_junctions += part.base_junctions;
  all.thin_junctions += part.thin_junctions;
  all.unjoined_junctions += part.unjoined_junctions;
  if (!part.unjoined_reasons.empty() && all.unjoined_reasons.find(part.unjoined_reasons) == std::string::npos)
    all.unjoined_reasons += (all.unjoined_reasons.empty() ? "" : "; ") + part.unjoined_reasons;
  if (part.patches) {
    all.finest_voxel = all.patches ? std::min(all.finest_voxel, part.finest_voxel) : part.finest_voxel;
    all.coarsest_voxel = std::max(all.coarsest_voxel, part.coarsest_voxel);
  }
  all.patches += part.patches;
  all.window_junctions += part.window_junctions;
  all.tube_faces += part.tube_faces;
  all.patch_faces_extracted += part.patch_faces_extracted;
  all.patch_faces += part.patch_faces;
  all.cut_branches += part.cut_branches;
  all.detached_components += part.detached_components;
  all.peak_patch_voxels = std::max(all.peak_patch_voxels, part.peak_patch_voxels);
  for (const HeroStage& s : part.stages) add_stage(all.stages, s);
}

// A stem's shapes and fillets added to the clump's, their branch indices those of the whole
// tree (`to_tree`) and their shape and piece indices after the earlier stems'.
void add_shapes(HeroMesh& all, const HeroMesh& part, const std::vector<std::uint32_t>& to_tree) {
  BranchUnion& u = all.shapes;
  const auto shape0 = static_cast<std::uint32_t>(u.shapes.size());
  const auto piece0 = static_cast<std::uint32_t>(u.pieces.size());
  u.voxel = part.shapes.voxel;
  for (BranchShape s : part.shapes.shapes) {
    s.branch = to_tree[s.branch];
    if (s.parent_shape >= 0) s.parent_shape += static_cast<std::int32_t>(shape0);
    s.first_piece += piece0;
    u.shapes.push_back(s);
  }
  for (ShapePiece p : part.shapes.pieces) {
    p.branch = to_tree[p.branch];
    u.pieces.push_back(p);
  }
  for (std::size_t b = 0; b < part.shapes.shape_of_branch.size(); ++b)
    if (const std::int32_t s = part.shapes.shape_of_branch[b]; s >= 0)
      u.shape_of_branch[to_tree[b]] = s + static_cast<std::int32_t>(shape0);
  u.lateral_area += part.shapes.lateral_area;
  u.crossing_branches += part.shapes.crossing_branches;
  u.stub_branches += part.shapes.stub_branches;
  u.cut_branches += part.shapes.cut_branches;
  for (JunctionFillet f : part.fillets) {
    f.child_shape += shape0;
    f.parent_shape += shape0;
    for (std::uint32_t& p : f.child_pieces) p += piece0;
    for (std::uint32_t& p : f.parent_pieces) p += piece0;
    all.fillets.push_back(std::move(f));
  }
}

// The stems' narrow bands as one: every stem is on the same grid, so bricks at the same
// origin overlap, and the union's distance there is the smaller one (within the band, where
// it matters). Bricks stay sorted by origin, x first, as rasterize leaves them.
SparseDistanceField merge_fields(std::vector<SparseDistanceField>& fields) {
  SparseDistanceField out;
  std::vector<std::pair<glm::ivec3, const std::array<float, 512>*>> all;
  for (const SparseDistanceField& f : fields) {
    if (f.bricks.empty()) continue;
    out.voxel = f.voxel;
    out.band = f.band;
    for (std::size_t b = 0; b < f.bricks.size(); ++b) all.emplace_back(f.brick_origins[b], &f.bricks[b]);
  }
  const auto before = [](const glm::ivec3& a, const glm::ivec3& b) {
    return a.x != b.x ? a.x < b.x : a.y != b.y ? a.y < b.y : a.z < b.z;
  };
  std::stable_sort(all.begin(), all.end(), [&](const auto& a, const auto& b) { return before(a.first, b.first); });
  for (const auto& [origin, values] : all) {
    if (!out.brick_origins.empty() && out.brick_origins.back() == origin) {
      std::array<float, 512>& into = out.bricks.back();
      for (std::size_t i = 0; i < into.size(); ++i) into[i] = std::min(into[i], (*values)[i]);
      continue;
    }
    out.brick_origins.push_back(origin);
    out.bricks.push_back(*values);
  }
  return out;
}

// Decimation once over every stem's surface, so target_faces is the clump's and the faces
// go where the error is least, whichever stem that is.
void decimate_clump(HeroMesh& all, std::size_t target_faces, double max_error, const Progress* progress) {
  HeroMeshSummary& summary = all.summary;
  summary.faces_after = all.hero.triangles.size();
  if (target_faces == 0 && max_error == 0.0) return;
  const auto start = std::chrono::steady_clock::now();
  TriMesh mesh = to_trimesh(all.hero);
  decimate_hero(mesh, target_faces, max_error, progress, summary);
  all.hero = to_mesh(mesh);
  all.hero.normals = vertex_normals(all.hero);
  add_stage(summary.stages,
            {"decimate", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
             peak_resident_bytes()});
}

// Appends a stem's twigs (branch indices of the stem tree) to the clump's.
void add_twigs(HeroMesh& all, const Mesh& twigs, const std::vector<std::uint32_t>& twig_branch,
               const std::vector<std::uint32_t>& to_tree) {
  if (twigs.triangles.empty()) return;
  append(all.twigs, twigs);
  for (std::uint32_t b : twig_branch) all.twig_branch.push_back(to_tree[b]);
}

// Starts the clump's result: empty surfaces, a union over every branch of the tree.
HeroMesh empty_clump_hero(const Tree& tree, std::size_t stems) {
  HeroMesh all;
  all.shapes.shape_of_branch.assign(tree.branches.size(), -1);
  all.summary.stems = stems;
  return all;
}

}  // namespace

std::vector<std::int32_t> clump_shape_of_branch(const Tree& tree, const BranchUnionOptions& shape,
                                                std::size_t& hero_stems) {
  BranchUnionOptions per_stem = shape;
  per_stem.voxel = resolve_voxel(tree, shape);
  const float r_min = shape.min_radius_voxels * per_stem.voxel;
  std::vector<std::int32_t> shape_of_branch(tree.branches.size(), -1);
  hero_stems = 0;
  for (const StemTree& stem : split_stems(tree)) {
    if (!root_is_thick_enough(stem.tree, r_min)) continue;
    ++hero_stems;
    const BranchUnion u = make_branch_union(stem.tree, per_stem);
    for (std::size_t b = 0; b < u.shape_of_branch.size(); ++b)
      if (u.shape_of_branch[b] >= 0) shape_of_branch[stem.branches[b]] = u.shape_of_branch[b];
  }
  return shape_of_branch;
}

HeroMesh clump_hero_mesh(const Tree& tree, const HeroMeshOptions& options) {
  // One grid for every stem: the voxel from the thickest stem (or the one given), and the
  // whole clump's band counted against the budget before any stem is built.
  const float voxel = resolve_voxel(tree, options.shape);
  HeroMeshOptions per_stem = options;
  per_stem.shape.voxel = voxel;
  per_stem.target_faces = 0;
  per_stem.max_error = 0.0;
  check_voxel_budget(estimate_band_voxels(tree, per_stem.shape, options.band_voxels), voxel, options.max_voxels);
  const float r_min = options.shape.min_radius_voxels * voxel;

  const std::vector<StemTree> stems = split_stems(tree);
  HeroMesh all = empty_clump_hero(tree, stems.size());
  all.summary.voxel = voxel;
  all.shapes.voxel = voxel;
  std::vector<SparseDistanceField> fields;
  TubeOptions tubes;
  tubes.tolerance = options.tube_tolerance;
  tubes.progress = options.progress;
  for (const StemTree& stem : stems) {
    throw_if_cancelled(options.progress);
    if (!root_is_thick_enough(stem.tree, r_min)) {
      ++all.summary.tube_stems;
      if (options.twigs) {
        const TubeMesh t = make_tubes(stem.tree, tubes);
        add_twigs(all, t.mesh, t.vertex_branch, stem.branches);
      }
      continue;
    }
    HeroMesh part = single_stem_hero_mesh(stem.tree, per_stem);
    add_summary(all.summary, part.summary);
    add_shapes(all, part, stem.branches);
    append(all.hero, part.hero);
    add_twigs(all, part.twigs, part.twig_branch, stem.branches);
    if (options.keep_field) fields.push_back(std::move(part.field));
  }
  if (all.summary.tube_stems == stems.size())
    throw InvalidTree("fillet: no branch has a radius of at least " + std::to_string(options.shape.min_radius_voxels) +
                      " voxels of " + std::to_string(voxel) + " m (thickest trunk base radius " +
                      std::to_string(thickest_trunk_radius(tree)) + " m)");
  if (options.keep_field) all.field = merge_fields(fields);
  decimate_clump(all, options.target_faces, options.max_error, options.progress);
  all.summary.twig_faces = all.twigs.triangles.size();
  return all;
}

HeroMesh clump_whole_tree_hero(const Tree& tree, const WholeTreeHeroOptions& options) {
  // The limit from the thickest stem, as for one trunk; each stem then has it in metres.
  const float r_hero = hero_min_radius(tree, options);
  WholeTreeHeroOptions per_stem = options;
  per_stem.min_radius = r_hero;
  per_stem.target_faces = 0;
  per_stem.max_error = 0.0;
  // make_whole_tree_hero's own test: shapes from 2 voxels of half the limit.
  const float r_min = 2.0f * (0.5f * r_hero);
  const std::size_t budget = options.max_faces ? options.max_faces : kDefaultHeroMaxFaces;

  const std::vector<StemTree> stems = split_stems(tree);
  HeroMesh all = empty_clump_hero(tree, stems.size());
  all.summary.hero_min_radius = r_hero;
  TubeOptions twigs;
  twigs.tolerance = options.twig_tolerance;
  twigs.progress = options.progress;
  for (std::size_t k = 0; k < stems.size(); ++k) {
    const StemTree& stem = stems[k];
    throw_if_cancelled(options.progress);
    if (!root_is_thick_enough(stem.tree, r_min)) {
      ++all.summary.tube_stems;
      if (options.twigs) {
        TubeMesh t = make_tubes(stem.tree, twigs);
        t.mesh.uvs.clear();  // as the whole-tree hero's own twigs: normals only
        t.mesh.normals = vertex_normals(t.mesh);
        add_twigs(all, t.mesh, t.vertex_branch, stem.branches);
      }
      continue;
    }
    // The budget is the clump's: each stem may use what the ones before it left.
    if (all.summary.faces_before >= budget) {
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "fillet: the clump's hero surfaces reach the budget of %.2fM faces (--max-faces) after %zu of "
                    "its %zu stems; raise --hero-min-radius or the budget",
                    double(budget) / 1e6, k, stems.size());
      // The estimate: the faces so far, spread over every stem still to come.
      throw HeroOverBudget(
          buf, double(all.summary.faces_before) * double(stems.size()) / double(std::max<std::size_t>(k, 1)), budget);
    }
    per_stem.max_faces = budget - all.summary.faces_before;
    HeroMesh part = single_stem_whole_tree_hero(stem.tree, per_stem);
    add_summary(all.summary, part.summary);
    all.summary.voxel = part.summary.voxel;
    add_shapes(all, part, stem.branches);
    append(all.hero, part.hero);
    add_twigs(all, part.twigs, part.twig_branch, stem.branches);
  }
  if (all.summary.tube_stems == stems.size())
    throw InvalidTree("fillet: no branch has a base radius of at least " + std::to_string(r_hero) +
                      " m (--hero-min-radius)");
  decimate_clump(all, options.target_faces, options.max_error, options.progress);
  all.summary.twig_faces = all.twigs.triangles.size();
  return all;
}

}  // namespace treekit::detail
