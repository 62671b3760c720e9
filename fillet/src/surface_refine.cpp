#include "treekit/fillet/surface_refine.h"

#include "treekit/meshops/disjoint_sets.h"
#include "treekit/meshops/mesh_check.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

namespace treekit {
namespace {

glm::vec3 to_glm(const TriMesh::Point& p) { return {p[0], p[1], p[2]}; }

// Newton steps towards the zero set along the (forward-difference) gradient, never
// leaving a ball of radius max_move around the start.
// `d_start`: the distance at p when the caller has it already (NaN: not known).
glm::vec3 project(const std::function<float(glm::vec3)>& distance, glm::vec3 p, const RefineOptions& o,
                  float d_start = std::numeric_limits<float>::quiet_NaN()) {
  const glm::vec3 start = p;
  const float h = o.gradient_step;
  // Close enough: a hundredth of the gradient step (a thousandth of a voxel in the hero
  // pipeline), ten times inside the chord tolerance; float distances at tree scale are not
  // much finer than that anyway.
  const float tolerance = 0.01f * h;
  for (int i = 0; i < o.newton_steps; ++i) {
    const float d = i == 0 && !std::isnan(d_start) ? d_start : distance(p);
    if (std::abs(d) < tolerance) break;
    // Forward differences: the field is a distance, nearly linear over a tenth of a voxel,
    // and this halves the evaluations of the refine stage's hot loop.
    const glm::vec3 g((distance(p + glm::vec3(h, 0, 0)) - d) / h, (distance(p + glm::vec3(0, h, 0)) - d) / h,
                      (distance(p + glm::vec3(0, 0, h)) - d) / h);
    const float g2 = glm::dot(g, g);
    if (g2 < 1e-12f) break;
    p -= (d / g2) * g;
    const glm::vec3 moved = p - start;
    const float m = glm::length(moved);
    if (m > o.max_move) {
      p = start + moved * (o.max_move / m);
      break;
    }
  }
  return p;
}

glm::vec3 face_normal(const TriMesh& mesh, TriMesh::FaceHandle f, TriMesh::VertexHandle moved, glm::vec3 at) {
  glm::vec3 p[3];
  int i = 0;
  for (auto v : mesh.fv_range(f)) p[i++] = v == moved ? at : to_glm(mesh.point(v));
  return glm::cross(p[1] - p[0], p[2] - p[0]);
}

// Whether putting v at `at` keeps every face around it within 60° of its current normal
// (a projection that jumps to a nearby sheet folds the faces instead).
bool keeps_faces(const TriMesh& mesh, TriMesh::VertexHandle v, glm::vec3 at) {
  for (auto f : mesh.vf_range(v)) {
    const glm::vec3 before = face_normal(mesh, f, v, to_glm(mesh.point(v)));
    const glm::vec3 after = face_normal(mesh, f, v, at);
    const float lb = glm::length(before), la = glm::length(after);
    if (la <= 0.0f) return false;
    if (lb > 0.0f && glm::dot(before, after) < 0.5f * lb * la) return false;
  }
  return true;
}

double angle_at(const glm::vec3& apex, const glm::vec3& b, const glm::vec3& c) {
  const glm::vec3 u = glm::normalize(b - apex), v = glm::normalize(c - apex);
  return std::acos(std::clamp(double(glm::dot(u, v)), -1.0, 1.0));
}

double dihedral(const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, const glm::vec3& d) {
  // Triangles (a, b, c) and (b, a, d) sharing edge (a, b).
  const glm::vec3 n0 = glm::cross(b - a, c - a), n1 = glm::cross(a - b, d - b);
  const float l0 = glm::length(n0), l1 = glm::length(n1);
  if (l0 <= 0.0f || l1 <= 0.0f) return 3.14159265358979;
  return std::acos(std::clamp(double(glm::dot(n0, n1)) / (double(l0) * double(l1)), -1.0, 1.0));
}

// Flips edges towards Delaunay (opposite angles summing to less than π) where that does
// not fold the surface: splitting leaves needles, whose normals are poor even with every
// vertex on the surface.
std::size_t improve_by_flips(TriMesh& mesh, const RefineOptions& options) {
  std::size_t flips = 0;
  const double max_fold = 20.0 * 3.14159265358979 / 180.0;
  // An edge's verdict depends on its two faces only: after the first pass, only edges
  // around a flip need another look.
  std::vector<char> dirty(mesh.n_edges(), 1);
  for (int pass = 0; pass < options.flip_passes; ++pass) {
    std::size_t count = 0;
    for (auto e : mesh.edges()) {
      if ((e.idx() & 0x3FFF) == 0) throw_if_cancelled(options.progress);
      if (!dirty[static_cast<std::size_t>(e.idx())]) continue;
      dirty[static_cast<std::size_t>(e.idx())] = 0;
      if (mesh.is_boundary(e)) continue;
      const auto h0 = mesh.halfedge_handle(e, 0), h1 = mesh.halfedge_handle(e, 1);
      const glm::vec3 a = to_glm(mesh.point(mesh.from_vertex_handle(h0)));
      const glm::vec3 b = to_glm(mesh.point(mesh.to_vertex_handle(h0)));
      const glm::vec3 c = to_glm(mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(h0))));
      const glm::vec3 d = to_glm(mesh.point(mesh.to_vertex_handle(mesh.next_halfedge_handle(h1))));
      if (angle_at(c, a, b) + angle_at(d, b, a) <= 3.14159265358979 + 1e-6) continue;  // already Delaunay
      // After the flip: triangles (c, d, b)... sharing edge (d, c): (d, c, a) and (c, d, b).
      const double before = dihedral(a, b, c, d);
      const double after = dihedral(d, c, a, b);
      if (after > std::max(before, max_fold)) continue;
      if (!mesh.is_flip_ok(e)) continue;  // last: it walks the vertex rings
      mesh.flip(e);
      for (auto h : {h0, h1})
        for (auto around = mesh.next_halfedge_handle(h); around != h; around = mesh.next_halfedge_handle(around))
          dirty[static_cast<std::size_t>(mesh.edge_handle(around).idx())] = 1;
      ++count;
    }
    flips += count;
    if (count == 0) break;
  }
  return flips;
}

// The intersecting pairs that involve a triangle with a vertex in `moved`, when the mesh had
// none before they moved: only triangles whose box overlaps the box of a connected region
// of moved triangles can be in one, so only those are searched (a hero surface is millions
// of triangles; a relaxed region, a few dozen).
std::vector<std::array<std::uint32_t, 2>> pairs_near(const Mesh& flat, const std::vector<char>& moved,
                                                     const Progress* progress) {
  std::vector<std::uint32_t> moved_triangles;
  for (std::uint32_t t = 0; t < flat.triangles.size(); ++t) {
    const glm::uvec3& tri = flat.triangles[t];
    if (moved[tri.x] || moved[tri.y] || moved[tri.z]) moved_triangles.push_back(t);
  }
  if (moved_triangles.empty()) return {};
  DisjointSets sets(flat.positions.size());
  for (std::uint32_t t : moved_triangles) {
    const glm::uvec3& tri = flat.triangles[t];
    sets.unite(tri.x, tri.y), sets.unite(tri.y, tri.z);
  }
  struct Box {
    glm::vec3 lo{std::numeric_limits<float>::max()}, hi{std::numeric_limits<float>::lowest()};
  };
  std::vector<Box> regions;
  std::vector<std::int64_t> region_of(flat.positions.size(), -1);
  for (std::uint32_t t : moved_triangles) {
    const glm::uvec3& tri = flat.triangles[t];
    std::int64_t& r = region_of[sets.find(tri.x)];
    if (r < 0) r = std::int64_t(regions.size()), regions.emplace_back();
    Box& box = regions[std::size_t(r)];
    for (int c = 0; c < 3; ++c) {
      box.lo = glm::min(box.lo, flat.positions[tri[c]]);
      box.hi = glm::max(box.hi, flat.positions[tri[c]]);
    }
  }
  Mesh near;
  near.positions = flat.positions;
  std::vector<std::uint32_t> original;
  for (std::uint32_t t = 0; t < flat.triangles.size(); ++t) {
    const glm::uvec3& tri = flat.triangles[t];
    const glm::vec3 lo = glm::min(glm::min(flat.positions[tri.x], flat.positions[tri.y]), flat.positions[tri.z]);
    const glm::vec3 hi = glm::max(glm::max(flat.positions[tri.x], flat.positions[tri.y]), flat.positions[tri.z]);
    for (const Box& box : regions)
      if (glm::all(glm::lessThanEqual(lo, box.hi)) && glm::all(glm::lessThanEqual(box.lo, hi))) {
        near.triangles.push_back(tri);
        original.push_back(t);
        break;
      }
  }
  std::vector<std::array<std::uint32_t, 2>> pairs = self_intersecting_pairs(near, SIZE_MAX, progress);
  for (auto& pair : pairs) {
    pair = {original[pair[0]], original[pair[1]]};
    if (pair[0] > pair[1]) std::swap(pair[0], pair[1]);
  }
  return pairs;
}

}  // namespace

RefineReport refine_to_surface(TriMesh& mesh, const std::function<float(glm::vec3)>& distance,
                               const RefineOptions& options) {
  RefineReport report;
  if (!(options.chord_tolerance > 0.0f) || !(options.gradient_step > 0.0f) || !(options.max_move > 0.0f)) return report;

  // Project every vertex, in pre-sized slots.
  {
    const std::size_t n = mesh.n_vertices();
    std::vector<glm::vec3> moved(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024), [&](const auto& r) {
      if (cancel_requested(options.progress)) return;  // thrown after the loop
      for (std::size_t i = r.begin(); i != r.end(); ++i)
        moved[i] = project(distance, to_glm(mesh.point(TriMesh::VertexHandle{static_cast<int>(i)})), options);
    });
    throw_if_cancelled(options.progress);
    for (std::size_t i = 0; i < n; ++i) {
      const TriMesh::VertexHandle v{static_cast<int>(i)};
      if (options.guard_folds && !keeps_faces(mesh, v, moved[i])) continue;
      report.max_move = std::max(report.max_move, double(glm::length(moved[i] - to_glm(mesh.point(v)))));
      mesh.set_point(v, TriMesh::Point(moved[i].x, moved[i].y, moved[i].z));
    }
    report.projected_vertices = n;
  }
  throw_if_cancelled(options.progress);

  // After the first pass only edges at a vertex the last pass added can have changed.
  int first_new_vertex = 0;
  for (int pass = 0; pass < options.max_passes; ++pass) {
    const std::size_t edges = mesh.n_edges();
    std::vector<char> split(edges, 0);
    std::vector<glm::vec3> target(edges);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, edges, 1024), [&](const auto& r) {
      if (cancel_requested(options.progress)) return;  // thrown after the loop
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        const TriMesh::EdgeHandle e{static_cast<int>(i)};
        const auto h = mesh.halfedge_handle(e, 0);
        if (mesh.from_vertex_handle(h).idx() < first_new_vertex && mesh.to_vertex_handle(h).idx() < first_new_vertex)
          continue;
        const glm::vec3 mid =
            0.5f * (to_glm(mesh.point(mesh.from_vertex_handle(h))) + to_glm(mesh.point(mesh.to_vertex_handle(h))));
        const float d = distance(mid);
        if (std::abs(d) <= options.chord_tolerance) continue;
        split[i] = 1;
        target[i] = project(distance, mid, options, d);
      }
    });
    throw_if_cancelled(options.progress);
    std::size_t count = 0;
    first_new_vertex = static_cast<int>(mesh.n_vertices());
    for (std::size_t i = 0; i < edges; ++i) {
      if (!split[i]) continue;
      const TriMesh::EdgeHandle e{static_cast<int>(i)};
      const auto h = mesh.halfedge_handle(e, 0);
      const glm::vec3 mid =
          0.5f * (to_glm(mesh.point(mesh.from_vertex_handle(h))) + to_glm(mesh.point(mesh.to_vertex_handle(h))));
      const auto v = mesh.add_vertex(TriMesh::Point(mid.x, mid.y, mid.z));
      mesh.split_edge(e, v);
      const glm::vec3& p = target[i];
      if (!options.guard_folds || keeps_faces(mesh, v, p)) mesh.set_point(v, TriMesh::Point(p.x, p.y, p.z));
      ++count;
    }
    report.split_edges += count;
    report.passes = pass + 1;
    throw_if_cancelled(options.progress);
    report_progress(options.progress, "refine", double(pass + 1) / options.max_passes);
    if (count == 0) break;
  }
  report.flipped_edges = improve_by_flips(mesh, options);
  return report;
}

UntangleReport smooth_where_intersecting(TriMesh& mesh, const UntangleOptions& options) {
  UntangleReport report;
  std::size_t& smoothed = report.smoothed;
  std::vector<char> touched(mesh.n_vertices(), 0);
  // The whole surface is searched once; after that only round what the last round moved.
  std::vector<char> moved;
  for (int round = 0; round < options.max_rounds; ++round) {
    const Mesh flat = to_mesh(mesh);
    const auto pairs = round == 0 ? self_intersecting_pairs(flat, SIZE_MAX, options.progress)
                                  : pairs_near(flat, moved, options.progress);
    throw_if_cancelled(options.progress);
    if (pairs.empty()) {
      report.clean = true;
      return report;
    }
    std::vector<TriMesh::VertexHandle> front;
    std::vector<char> in(mesh.n_vertices(), 0);
    for (const auto& pair : pairs)
      for (std::uint32_t t : pair)
        for (int c = 0; c < 3; ++c) {
          const std::uint32_t v = flat.triangles[t][c];
          if (!in[v]) {
            in[v] = 1;
            front.push_back(TriMesh::VertexHandle{static_cast<int>(v)});
          }
        }
    std::vector<TriMesh::VertexHandle> region = front;
    for (int ring = 0; ring < options.rings + round; ++ring) {
      std::vector<TriMesh::VertexHandle> next;
      for (auto v : front)
        for (auto w : mesh.vv_range(v))
          if (!in[static_cast<std::size_t>(w.idx())]) {
            in[static_cast<std::size_t>(w.idx())] = 1;
            next.push_back(w);
          }
      region.insert(region.end(), next.begin(), next.end());
      front = std::move(next);
    }
    // Jacobi steps (every new position from the old ones), so the order is irrelevant.
    std::vector<TriMesh::Point> next(region.size());
    for (int it = 0; it < options.smoothing_steps; ++it) {
      for (std::size_t r = 0; r < region.size(); ++r) {
        TriMesh::Point sum(0, 0, 0);
        int n = 0;
        for (auto w : mesh.vv_range(region[r])) {
          sum += mesh.point(w);
          ++n;
        }
        next[r] = n ? sum / float(n) : mesh.point(region[r]);
      }
      for (std::size_t r = 0; r < region.size(); ++r) mesh.set_point(region[r], next[r]);
    }
    moved.assign(mesh.n_vertices(), 0);
    for (auto v : region) {
      moved[static_cast<std::size_t>(v.idx())] = 1;
      if (!touched[static_cast<std::size_t>(v.idx())]) {
        touched[static_cast<std::size_t>(v.idx())] = 1;
        ++smoothed;
      }
    }
  }
  const Mesh flat = to_mesh(mesh);
  const auto left = pairs_near(flat, moved, options.progress);
  report.clean = left.empty();
  for (const auto& pair : left)
    for (std::uint32_t t : pair) {
      const glm::uvec3& tri = flat.triangles[t];
      report.tangled.push_back((flat.positions[tri.x] + flat.positions[tri.y] + flat.positions[tri.z]) / 3.0f);
    }
  return report;
}

}  // namespace treekit
