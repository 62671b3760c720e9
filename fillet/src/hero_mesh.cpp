#include "treekit/fillet/hero_mesh.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <unordered_map>

#include <glm/geometric.hpp>

#include "clump_hero.h"
#include "treekit/fillet/surface_refine.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/decimate.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/budget.h"
#include "treekit/tree/stems.h"
#include "twig_tubes.h"

namespace treekit {
namespace {

class StageClock {
 public:
  explicit StageClock(std::vector<HeroStage>& stages) : stages_(stages) {}
  template <typename F>
  auto run(const char* name, F&& work) {
    const auto start = std::chrono::steady_clock::now();
    auto finish = [&] {
      stages_.push_back({name, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
                         peak_resident_bytes()});
    };
    if constexpr (std::is_void_v<decltype(work())>) {
      work();
      finish();
    } else {
      auto result = work();
      finish();
      return result;
    }
  }

 private:
  std::vector<HeroStage>& stages_;
};

std::string count(double n) {
  char buf[32];
  if (n >= 1e6)
    std::snprintf(buf, sizeof buf, "%.2fM", n / 1e6);
  else if (n >= 1e4)
    std::snprintf(buf, sizeof buf, "%.0fk", n / 1e3);
  else
    std::snprintf(buf, sizeof buf, "%.0f", n);
  return buf;
}

}  // namespace

double HeroMeshSummary::total_seconds() const {
  double t = 0.0;
  for (const HeroStage& s : stages) t += s.seconds;
  return t;
}

namespace detail {

// Closes the loops that `rim` (boundary edges a -> b, as their one triangle runs them)
// chains, each with a fan around the loop's centroid wound b -> a, so the piece stays
// consistently oriented. The rims are tube rings cut at a shape's end: planar, convex and
// buried in the hero surface, so the caps are never seen and the piece becomes a closed
// solid that `treekit check` can prove.
void cap_rims(Mesh& mesh, std::vector<std::uint32_t>& vertex_branch,
              const std::vector<std::pair<std::uint32_t, std::uint32_t>>& rim) {
  std::unordered_map<std::uint32_t, std::uint32_t> next;
  next.reserve(rim.size());
  for (const auto& [a, b] : rim) next.emplace(a, b);
  std::unordered_map<std::uint32_t, char> done;
  const bool normals = !mesh.normals.empty(), uvs = !mesh.uvs.empty();
  for (const auto& edge : rim) {
    if (done.count(edge.first)) continue;
    std::vector<std::uint32_t> loop;
    for (std::uint32_t v = edge.first; !done.count(v);) {
      done.emplace(v, 1);
      loop.push_back(v);
      const auto it = next.find(v);
      if (it == next.end()) break;
      v = it->second;
    }
    if (loop.size() < 3) continue;
    glm::vec3 centre(0.0f);
    glm::vec2 uv(0.0f);
    for (std::uint32_t v : loop) {
      centre += mesh.positions[v];
      if (uvs) uv += mesh.uvs[v];
    }
    centre /= float(loop.size());
    glm::vec3 area(0.0f);  // the loop's vector area: the cap faces along -area
    for (std::size_t i = 0; i < loop.size(); ++i)
      area += glm::cross(mesh.positions[loop[i]] - centre, mesh.positions[loop[(i + 1) % loop.size()]] - centre);
    const auto c = static_cast<std::uint32_t>(mesh.positions.size());
    mesh.positions.push_back(centre);
    if (normals) mesh.normals.push_back(glm::length(area) > 0.0f ? -glm::normalize(area) : glm::vec3(0, 0, -1));
    if (uvs) mesh.uvs.push_back(uv / float(loop.size()));
    vertex_branch.push_back(vertex_branch[loop.front()]);
    for (std::size_t i = 0; i < loop.size(); ++i) mesh.triangles.emplace_back(loop[(i + 1) % loop.size()], loop[i], c);
  }
}

// The tube triangles outside the voxelized parts: everything of a branch that is not a
// shape, and of a shape only what lies beyond its cut (the rim at the cut, where the shape's
// round tip cap covers it, is capped).
Mesh twig_tubes(const Tree& tree, const BranchUnion& shapes, float tolerance, const Progress* progress,
                std::vector<std::uint32_t>& vertex_branch) {
  TubeOptions tube_options;
  tube_options.tolerance = tolerance;
  tube_options.progress = progress;
  tube_options.branch_filter = [&](const Branch& branch) {
    const std::int32_t bi = find_branch(tree, branch.id);
    if (bi < 0) return false;
    const std::int32_t s = shapes.shape_of_branch[static_cast<std::size_t>(bi)];
    return s < 0 || shapes.shapes[static_cast<std::size_t>(s)].cut_u < 1.0f;
  };
  const TubeMesh tubes = make_tubes(tree, tube_options);
  const auto buried = [&](std::uint32_t v) {
    const std::int32_t s = shapes.shape_of_branch[tubes.vertex_branch[v]];
    return s >= 0 && tubes.vertex_u[v] <= shapes.shapes[static_cast<std::size_t>(s)].cut_u;
  };
  Mesh out;
  std::vector<std::uint32_t> remap(tubes.mesh.positions.size(), UINT32_MAX);
  const bool normals = !tubes.mesh.normals.empty(), uvs = !tubes.mesh.uvs.empty();
  // A kept triangle's edge between two buried vertices lies on the rim: the triangle across
  // it, in the band below the cut, has all three corners buried and is dropped.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> rim;
  for (const glm::uvec3& t : tubes.mesh.triangles) {
    const bool b[3] = {buried(t.x), buried(t.y), buried(t.z)};
    if (b[0] && b[1] && b[2]) continue;
    glm::uvec3 n;
    for (int c = 0; c < 3; ++c) {
      std::uint32_t& r = remap[t[c]];
      if (r == UINT32_MAX) {
        r = static_cast<std::uint32_t>(out.positions.size());
        out.positions.push_back(tubes.mesh.positions[t[c]]);
        if (normals) out.normals.push_back(tubes.mesh.normals[t[c]]);
        if (uvs) out.uvs.push_back(tubes.mesh.uvs[t[c]]);
        vertex_branch.push_back(tubes.vertex_branch[t[c]]);
      }
      n[c] = r;
    }
    out.triangles.push_back(n);
    for (int c = 0; c < 3; ++c)
      if (b[c] && b[(c + 1) % 3]) rim.emplace_back(n[c], n[(c + 1) % 3]);
  }
  cap_rims(out, vertex_branch, rim);
  return out;
}

void decimate_hero(TriMesh& mesh, std::size_t target_faces, double max_error, const Progress* progress,
                   HeroMeshSummary& summary) {
  DecimateOptions d;
  d.target_faces = target_faces;
  d.max_error = max_error;
  d.progress = progress;
  const DecimateReport report = decimate(mesh, d);
  summary.faces_after = report.faces_after;
  summary.decimation_error = report.max_error;
}

HeroMesh single_stem_hero_mesh(const Tree& tree, const HeroMeshOptions& options) {
  HeroMesh result;
  HeroMeshSummary& summary = result.summary;
  StageClock clock(summary.stages);
  const Progress* progress = options.progress;

  // Refused before any piece is built: at a fine voxel the shapes and fillets alone take
  // minutes, and the estimate needs only the branches' curves.
  BranchUnionOptions shape_options = options.shape;
  shape_options.progress = progress;
  check_voxel_budget(estimate_band_voxels(tree, shape_options, options.band_voxels), resolve_voxel(tree, shape_options),
                     options.max_voxels);
  throw_if_cancelled(progress);

  result.shapes = clock.run("shapes", [&] {
    report_progress(progress, "shapes", 0.0);
    BranchUnion u = make_branch_union(tree, shape_options);
    report_progress(progress, "shapes", 1.0);
    return u;
  });
  summary.voxel = result.shapes.voxel;
  summary.shapes = result.shapes.shapes.size();
  summary.crossing_branches = result.shapes.crossing_branches;
  summary.stub_branches = result.shapes.stub_branches;
  summary.estimated_voxels = estimate_band_voxels(result.shapes, options.band_voxels);
  throw_if_cancelled(progress);

  result.fillets = clock.run("fillets", [&] {
    report_progress(progress, "fillets", 0.0);
    FilletOptions fillet_options = options.fillet;
    fillet_options.progress = progress;
    auto f = make_junction_fillets(result.shapes, fillet_options);
    report_progress(progress, "fillets", 1.0);
    return f;
  });
  for (const JunctionFillet& f : result.fillets) {
    if (f.size > 0.0f) ++summary.junctions;
    if (f.size < f.requested_size) ++summary.limited_fillets;
  }
  throw_if_cancelled(progress);

  RasterizeOptions raster;
  raster.band_voxels = options.band_voxels;
  raster.max_voxels = options.max_voxels;
  raster.progress = progress;
  BrickIndex index;
  SparseDistanceField field = clock.run("voxelize", [&] {
    check_voxel_budget(result.shapes, raster);
    index = build_brick_index(result.shapes, result.fillets, raster.band_voxels, progress);
    throw_if_cancelled(progress);
    return rasterize(result.shapes, result.fillets, index, raster);
  });
  summary.bricks = field.bricks.size();
  summary.active_voxels = field.active_voxels();

  Mesh raw = clock.run("extract", [&] { return extract_surface(field, progress); });
  summary.extracted_faces = raw.triangles.size();
  if (options.keep_field)
    result.field = std::move(field);
  else
    SparseDistanceField().bricks.swap(field.bricks);

  // Cleaned in place: TriMesh has no move constructor, and copying a 2.5M-face surface out
  // of the result took 0.6 s that could not be interrupted.
  RepairResult cleaned = clock.run("clean", [&] {
    report_progress(progress, "clean", 0.0);
    RepairOptions repair;
    repair.keep_largest_component = true;
    repair.progress = progress;
    return repair_mesh(raw, repair);
  });
  summary.repair = cleaned.report;
  report_progress(progress, "clean", 1.0);
  TriMesh& mesh = cleaned.mesh;
  Mesh().triangles.swap(raw.triangles);
  throw_if_cancelled(progress);

  clock.run("refine", [&] {
    if (options.chord_tolerance_voxels <= 0.0f) return;
    report_progress(progress, "refine", 0.0);
    const float voxel = result.shapes.voxel;
    const auto distance = [&](glm::vec3 p) { return indexed_distance(result.shapes, result.fillets, index, p); };
    // Projection can jump across a gap narrower than a voxel onto a neighbouring sheet;
    // where it crosses the surface the fit is relaxed locally, every refined surface is
    // checked, and a smaller move limit tried, before falling back to the surface as
    // extracted.
    for (const float move : {0.75f, 0.3f}) {
      TriMesh candidate = mesh;
      RefineOptions refine;
      refine.chord_tolerance = options.chord_tolerance_voxels * voxel;
      refine.gradient_step = 0.1f * voxel;
      refine.max_move = move * voxel;
      refine.progress = progress;
      const RefineReport r = refine_to_surface(candidate, distance, refine);
      UntangleOptions untangle;
      untangle.progress = progress;
      const UntangleReport untangled = smooth_where_intersecting(candidate, untangle);
      const std::size_t smoothed = untangled.smoothed;
      if (!untangled.clean) {
        ++summary.refine_rejected;
        continue;
      }
      // The untangling has just proven the surface free of self-intersections, so the
      // combinatorial checks decide; only where projection brought vertices together
      // (degenerate faces) is it repaired, and a repaired surface needs the full proof.
      MeshCheckOptions check;
      check.max_intersections_counted = 1;
      check.progress = progress;
      check.check_self_intersections = false;
      const Mesh fitted = to_mesh(candidate);
      if (check_mesh(fitted, check).passed()) {
        mesh = std::move(candidate);
      } else {
        // Cancellable, but silent: its "clean" fractions would break up the refine bar.
        Progress cancel_only;
        cancel_only.cancel = progress ? progress->cancel : nullptr;
        RepairOptions repair;
        repair.progress = &cancel_only;
        RepairResult repaired = repair_mesh(fitted, repair);
        check.check_self_intersections = true;
        if (!check_mesh(to_mesh(repaired.mesh), check).passed()) {
          ++summary.refine_rejected;
          continue;
        }
        summary.repair.degenerate_removed += repaired.report.degenerate_removed + repaired.report.collapsed_triangles;
        summary.repair.degenerate_left = repaired.report.degenerate_left;
        mesh = std::move(repaired.mesh);
      }
      summary.refined_splits = r.split_edges;
      summary.refine_smoothed = smoothed;
      summary.refine_max_move = r.max_move;
      break;
    }
    report_progress(progress, "refine", 1.0);
  });
  BrickIndex().keys.swap(index.keys);
  summary.faces_before = mesh.n_faces();
  throw_if_cancelled(progress);

  clock.run("decimate", [&] { decimate_hero(mesh, options.target_faces, options.max_error, progress, summary); });
  result.hero = to_mesh(mesh);
  result.hero.normals = vertex_normals(result.hero);
  throw_if_cancelled(progress);

  if (options.twigs) {
    result.twigs = clock.run("twigs", [&] {
      return twig_tubes(tree, result.shapes, options.tube_tolerance, options.progress, result.twig_branch);
    });
    summary.twig_faces = result.twigs.triangles.size();
  }
  return result;
}

}  // namespace detail

namespace {

std::uint64_t estimated_hero_faces(std::uint64_t band_voxels) {
  return std::uint64_t(kHeroFacesPerBandVoxel * double(band_voxels));
}

std::string face_count(double n) {
  char buf[32];
  if (n >= 1e9)
    std::snprintf(buf, sizeof buf, "%.3g billion", n / 1e9);
  else
    std::snprintf(buf, sizeof buf, "%.3gM", n / 1e6);
  return buf;
}

}  // namespace

HeroMesh make_hero_mesh(const Tree& tree, const HeroMeshOptions& options) {
  // The face budget, before anything is built. Faces fall with the square of the voxel (and
  // faster, as branches drop below its limit), so a few steps of the square-root rule fit.
  HeroMeshOptions o = options;
  const std::uint64_t max_faces = options.max_faces ? options.max_faces : kDefaultHeroFaceBudget;
  const std::uint64_t band = estimate_band_voxels(tree, options.shape, options.band_voxels);
  const std::uint64_t estimate = estimated_hero_faces(band);
  float coarsened_from = 0.0f;
  std::uint64_t fitted = estimate;
  if (estimate > max_faces) {
    const float voxel = resolve_voxel(tree, options.shape);
    if (options.shape.voxel > 0.0f) {
      check_voxel_budget(band, voxel, options.max_voxels);  // memory first: the harder limit
      throw InvalidParameter("fillet: the hero surface would have about " + face_count(double(estimate)) +
                             " faces at the voxel of " + std::to_string(voxel) + " m, more than the " +
                             face_count(double(max_faces)) +
                             " allowed; give a coarser --voxel or a higher --max-faces");
    }
    coarsened_from = voxel;
    o.shape.voxel = voxel;
    for (int step = 0; step < 8 && fitted > max_faces; ++step) {
      o.shape.voxel *= 1.02f * std::sqrt(float(double(fitted) / double(max_faces)));
      fitted = estimated_hero_faces(estimate_band_voxels(tree, o.shape, options.band_voxels));
    }
  }
  HeroMesh hero =
      stem_roots(tree).size() > 1 ? detail::clump_hero_mesh(tree, o) : detail::single_stem_hero_mesh(tree, o);
  hero.summary.estimated_faces = fitted;
  hero.summary.coarsened_from_voxel = coarsened_from;
  return hero;
}

namespace {

std::string stage_times(const HeroMeshSummary& s) {
  std::string line;
  // A stage's peak memory where it rose by a sixteenth or more over the last one shown.
  std::uint64_t shown = 0;
  for (const HeroStage& st : s.stages) {
    char part[64];
    std::snprintf(part, sizeof part, " %s %.2f s", st.name.c_str(), st.seconds);
    line += part;
    if (st.peak_bytes > shown + shown / 16) {
      line += " (peak " + format_bytes(double(st.peak_bytes)) + ")";
      shown = st.peak_bytes;
    }
  }
  char total[48];
  std::snprintf(total, sizeof total, " · total %.2f s", s.total_seconds());
  return line + total;
}

// Nothing for a tree on one trunk.
std::string clump_part(const HeroMeshSummary& s) {
  if (s.stems == 0) return "";
  std::string part = " · clump of " + std::to_string(s.stems) + " stems, one surface each";
  if (s.tube_stems) part += " (" + std::to_string(s.tube_stems) + " as tubes)";
  return part;
}

std::string whole_tree_summary_line(const HeroMeshSummary& s) {
  char head[384];
  std::snprintf(head, sizeof head,
                "hero branches from %.3g m: %zu · junctions filleted %zu of %zu in %zu patches, %zu in windows of "
                "their parent (voxel %.3g–%.3g m) · faces %s (tubes %s) → %s",
                double(s.hero_min_radius), s.shapes, s.junctions, s.eligible_junctions, s.patches, s.window_junctions,
                double(s.finest_voxel), double(s.coarsest_voxel), count(double(s.faces_before)).c_str(),
                count(double(s.tube_faces)).c_str(), count(double(s.faces_after)).c_str());
  std::string line = head;
  if (s.patch_faces != s.patch_faces_extracted)
    line += " · patches decimated inside their cuts " + count(double(s.patch_faces_extracted)) + " → " +
            count(double(s.patch_faces)) + " faces";
  if (s.coarsened_from_min_radius > 0.0f) {
    char part[160];
    std::snprintf(part, sizeof part, " · limit raised from %.3g m to keep within the face budget (--max-faces)",
                  double(s.coarsened_from_min_radius));
    line += part;
  }
  std::string tubes;
  const auto add = [&](std::size_t n, const char* why) {
    if (n) tubes += (tubes.empty() ? "" : ", ") + std::to_string(n) + " " + why;
  };
  add(s.hugging_junctions, "run along their parent");
  add(s.base_junctions, "too near the parent's base");
  add(s.thin_junctions, "too thin for their patch");
  add(s.unjoined_junctions, ("patch not joined (" + s.unjoined_reasons + ")").c_str());
  add(s.crossing_branches, "cross another branch");
  if (s.cut_branches) line += " · " + std::to_string(s.cut_branches) + " cut short before a crossing (the rest tubes)";
  add(s.stub_branches, "stubs");
  if (!tubes.empty()) line += " · left as tubes: " + tubes;
  if (s.detached_components) line += " · " + std::to_string(s.detached_components) + " pieces apart";
  line += clump_part(s);
  if (s.refine_smoothed) line += " · " + std::to_string(s.refine_smoothed) + " vertices relaxed to untangle";
  if (s.fit_dropped)
    line += " · fit to the union dropped (it crossed the surface where relaxing could not undo it)";
  else if (s.unfitted_patches)
    line += " · " + std::to_string(s.unfitted_patches) +
            " patches made again without the fit to the union (it crossed the surface where relaxing could not undo "
            "it)";
  if (s.refine_rejected) line += " · self-intersections left";
  if (s.decimation_error > 0.0) {
    char e[48];
    std::snprintf(e, sizeof e, " · error %.3g m", s.decimation_error);
    line += e;
  }
  if (s.twig_faces) line += " · twigs " + count(double(s.twig_faces)) + " faces";
  return line + " ·" + stage_times(s);
}

}  // namespace

std::string summary_line(const HeroMeshSummary& s) {
  if (s.hero_min_radius > 0.0f) return whole_tree_summary_line(s);
  char head[256];
  std::snprintf(head, sizeof head, "voxels %s (voxel %.4g m, %zu branches, %zu fillets) · faces %s → %s · error %.3g m",
                count(double(s.active_voxels)).c_str(), double(s.voxel), s.shapes, s.junctions,
                count(double(s.faces_before)).c_str(), count(double(s.faces_after)).c_str(), s.decimation_error);
  std::string line = head;
  if (s.coarsened_from_voxel > 0.0f) {
    char part[160];
    std::snprintf(part, sizeof part, " · voxel coarsened from %.4g m to keep within the face budget (about %s faces)",
                  double(s.coarsened_from_voxel), count(double(s.estimated_faces)).c_str());
    line += part;
  }
  line += clump_part(s);
  if (s.refine_smoothed) line += " · " + std::to_string(s.refine_smoothed) + " vertices relaxed to untangle the fit";
  if (s.refine_rejected)
    line += " · " + std::to_string(s.refine_rejected) + " refinements refused (self-intersections)";
  if (s.crossing_branches) line += " · " + std::to_string(s.crossing_branches) + " crossing branches as tubes";
  if (s.stub_branches) line += " · " + std::to_string(s.stub_branches) + " stubs as tubes";
  if (s.repair.dropped_components)
    line += " · dropped " + std::to_string(s.repair.dropped_components) + " specks (" +
            std::to_string(s.repair.dropped_triangles) + " faces)";
  if (s.twig_faces) line += " · twigs " + count(double(s.twig_faces)) + " faces";
  return line + " ·" + stage_times(s);
}

VertexHolders hero_vertex_holders(const Tree& tree, const HeroMesh& hero) {
  VertexHolders holders;
  holders.branch.assign(hero.hero.positions.size(), VertexHolders::kHeroSurface);
  holders.branch.reserve(hero.hero.positions.size() + hero.twig_branch.size());
  for (std::uint32_t b : hero.twig_branch) holders.branch.push_back(static_cast<std::int32_t>(tree.branches[b].id));
  for (std::size_t b = 0; b < hero.shapes.shape_of_branch.size(); ++b)
    if (hero.shapes.shape_of_branch[b] >= 0) holders.hero_branches.push_back(tree.branches[b].id);
  return holders;
}

std::function<bool(std::uint32_t vertex, std::uint32_t branch)> hero_surface_may_hold(const Tree& tree,
                                                                                      const Mesh& mesh,
                                                                                      const BranchUnionOptions& shape) {
  // A clump has a hero surface per stem thick enough, each from its own stem's union: the
  // largest components, as many as those stems (each stem's surface is far larger than any
  // twig tube: it holds every junction of the stem at the voxel's resolution).
  std::size_t hero_components = 1;
  std::vector<std::int32_t> shape_of_branch = stem_roots(tree).size() > 1
                                                  ? detail::clump_shape_of_branch(tree, shape, hero_components)
                                                  : make_branch_union(tree, shape).shape_of_branch;
  MeshCheckOptions all_parts;
  all_parts.check_self_intersections = false;
  all_parts.max_components_listed = SIZE_MAX;
  MeshCheckReport pieces = check_mesh(mesh, all_parts);
  std::vector<char> on_hero(mesh.positions.size(), 0);
  if (hero_components == 1) {
    const auto largest = std::max_element(pieces.components.begin(), pieces.components.end(),
                                          [](const auto& a, const auto& b) { return a.triangles < b.triangles; });
    if (largest != pieces.components.end())
      for (std::uint32_t t : largest->triangle_indices)
        for (int c = 0; c < 3; ++c) on_hero[mesh.triangles[t][c]] = 1;
  } else {
    std::stable_sort(pieces.components.begin(), pieces.components.end(),
                     [](const auto& a, const auto& b) { return a.triangles > b.triangles; });
    for (std::size_t k = 0; k < std::min(hero_components, pieces.components.size()); ++k)
      for (std::uint32_t t : pieces.components[k].triangle_indices)
        for (int c = 0; c < 3; ++c) on_hero[mesh.triangles[t][c]] = 1;
  }
  return [shape_of_branch = std::move(shape_of_branch), on_hero = std::move(on_hero)](
             std::uint32_t v, std::uint32_t b) { return !on_hero[v] || shape_of_branch[b] >= 0; };
}

}  // namespace treekit
