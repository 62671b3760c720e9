#include "treekit/meshops/mesh_repair.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <unordered_map>

#include <glm/geometric.hpp>

#include "treekit/meshops/disjoint_sets.h"

namespace treekit {
namespace {

// Every 2^16 elements: about 10 ms of the slowest loop (add_face) on a 2.5M-triangle surface,
// and no measurable cost.
void check_cancel_every(const Progress* progress, std::size_t i) {
  if ((i & 0xFFFFu) == 0) throw_if_cancelled(progress);
}

std::uint64_t cell_key(std::int64_t x, std::int64_t y, std::int64_t z) {
  const auto h = [](std::int64_t v) { return static_cast<std::uint64_t>(v) & 0x1FFFFF; };
  return h(x) | (h(y) << 21) | (h(z) << 42);
}

// Representative vertex for each input vertex: the lowest index among those it is welded to.
std::vector<std::uint32_t> weld(const std::vector<glm::vec3>& positions, float distance, const Progress* progress) {
  const std::size_t n = positions.size();
  DisjointSets sets(n);
  if (distance <= 0.0f) {
    struct BitsHash {
      std::size_t operator()(const std::array<std::uint32_t, 3>& k) const {
        return (std::size_t(k[0]) * 73856093u) ^ (std::size_t(k[1]) * 19349663u) ^ (std::size_t(k[2]) * 83492791u);
      }
    };
    std::unordered_map<std::array<std::uint32_t, 3>, std::uint32_t, BitsHash> first;
    first.reserve(n);
    for (std::uint32_t i = 0; i < n; ++i) {
      check_cancel_every(progress, i);
      glm::vec3 p = positions[i] + glm::vec3(0.0f);  // folds -0 into +0
      std::array<std::uint32_t, 3> key{};
      std::memcpy(key.data(), &p, sizeof(p));
      const auto [it, inserted] = first.emplace(key, i);
      if (!inserted) sets.unite(it->second, i);
    }
  } else {
    const float inv = 1.0f / distance;
    std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> grid;
    grid.reserve(n);
    for (std::uint32_t i = 0; i < n; ++i) {
      check_cancel_every(progress, i);
      const glm::vec3 c = glm::floor(positions[i] * inv);
      grid[cell_key(std::int64_t(c.x), std::int64_t(c.y), std::int64_t(c.z))].push_back(i);
    }
    const float d2 = distance * distance;
    for (std::uint32_t i = 0; i < n; ++i) {
      check_cancel_every(progress, i);
      const glm::vec3 c = glm::floor(positions[i] * inv);
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const auto it = grid.find(cell_key(std::int64_t(c.x) + dx, std::int64_t(c.y) + dy, std::int64_t(c.z) + dz));
            if (it == grid.end()) continue;
            for (std::uint32_t j : it->second)
              if (j < i) {
                const glm::vec3 d = positions[i] - positions[j];
                if (glm::dot(d, d) <= d2) sets.unite(i, j);
              }
          }
    }
  }
  std::vector<std::uint32_t> rep(n);
  for (std::uint32_t i = 0; i < n; ++i) rep[i] = sets.find(i);
  return rep;
}

double triangle_volume(glm::dvec3 a, glm::dvec3 b, glm::dvec3 c) { return glm::dot(a, glm::cross(b, c)) / 6.0; }

float height_ratio(const TriMesh& mesh, TriMesh::FaceHandle f) {
  std::array<TriMesh::Point, 3> p;
  int i = 0;
  for (auto v : mesh.fv_range(f)) p[static_cast<std::size_t>(i++)] = mesh.point(v);
  const float longest2 = std::max({(p[1] - p[0]).sqrnorm(), (p[2] - p[1]).sqrnorm(), (p[0] - p[2]).sqrnorm()});
  if (longest2 <= 0.0f) return 0.0f;
  const float area2 = ((p[1] - p[0]) % (p[2] - p[0])).norm();  // twice the area
  return area2 / longest2;                                     // height / longest edge
}

// Removes degenerate faces by collapsing their shortest edge or flipping their longest.
void remove_degenerate(TriMesh& mesh, float threshold, RepairReport& report, const Progress* progress) {
  std::size_t fixed_total = 0;
  for (int pass = 0; pass < 8; ++pass) {
    std::size_t changed = 0, visited = 0;
    for (auto f : mesh.faces()) {
      check_cancel_every(progress, ++visited);
      if (mesh.status(f).deleted() || height_ratio(mesh, f) >= threshold) continue;
      std::array<TriMesh::HalfedgeHandle, 3> hs;
      int i = 0;
      for (auto h : mesh.fh_range(f)) hs[static_cast<std::size_t>(i++)] = h;
      std::sort(hs.begin(), hs.end(),
                [&](auto a, auto b) { return mesh.calc_edge_sqr_length(a) < mesh.calc_edge_sqr_length(b); });
      bool fixed = false;
      for (auto h : {hs[0], mesh.opposite_halfedge_handle(hs[0])}) {
        if (mesh.is_collapse_ok(h)) {
          mesh.collapse(h);
          fixed = true;
          break;
        }
      }
      if (!fixed) {
        const auto e = mesh.edge_handle(hs[2]);
        if (mesh.is_flip_ok(e)) {
          mesh.flip(e);
          fixed = true;
        }
      }
      if (fixed) ++changed;
    }
    report.degenerate_removed += changed;
    fixed_total += changed;
    if (changed == 0) break;
  }
  throw_if_cancelled(progress);
  // Nothing deleted leaves nothing to collect, and collecting 2.5M faces costs 0.15 s that
  // cannot be interrupted.
  if (fixed_total > 0) mesh.garbage_collection();
  throw_if_cancelled(progress);
  for (auto f : mesh.faces())
    if (height_ratio(mesh, f) < threshold) ++report.degenerate_left;
}

}  // namespace

double signed_volume(const Mesh& mesh) {
  double v = 0.0;
  for (const glm::uvec3& t : mesh.triangles)
    v += triangle_volume(mesh.positions[t.x], mesh.positions[t.y], mesh.positions[t.z]);
  return v;
}

TriMesh to_trimesh(const Mesh& mesh) {
  TriMesh m;
  m.reserve(mesh.positions.size(), 3 * mesh.triangles.size() / 2, mesh.triangles.size());
  std::vector<TriMesh::VertexHandle> v;
  v.reserve(mesh.positions.size());
  for (const glm::vec3& p : mesh.positions) v.push_back(m.add_vertex(TriMesh::Point(p.x, p.y, p.z)));
  for (const glm::uvec3& t : mesh.triangles) m.add_face(v[t.x], v[t.y], v[t.z]);
  return m;
}

Mesh to_mesh(const TriMesh& mesh) {
  Mesh out;
  out.positions.reserve(mesh.n_vertices());
  for (auto v : mesh.vertices()) {
    const auto& p = mesh.point(v);
    out.positions.emplace_back(p[0], p[1], p[2]);
  }
  out.triangles.reserve(mesh.n_faces());
  for (auto f : mesh.faces()) {
    glm::uvec3 t;
    int i = 0;
    for (auto v : mesh.fv_range(f)) t[i++] = static_cast<std::uint32_t>(v.idx());
    out.triangles.push_back(t);
  }
  return out;
}

RepairResult repair_mesh(const Mesh& input, const RepairOptions& options) {
  const Progress* progress = options.progress;
  throw_if_cancelled(progress);
  RepairResult result;
  RepairReport& report = result.report;
  report.input_vertices = input.positions.size();
  report.input_triangles = input.triangles.size();

  // Weld and drop triangles that repeat a vertex.
  const std::vector<std::uint32_t> rep = weld(input.positions, options.weld_distance, progress);
  report_progress(progress, "clean", 0.1);
  std::vector<glm::uvec3> triangles;
  triangles.reserve(input.triangles.size());
  for (const glm::uvec3& t : input.triangles) {
    check_cancel_every(progress, triangles.size() + report.collapsed_triangles);
    const glm::uvec3 w(rep[t.x], rep[t.y], rep[t.z]);
    if (w.x == w.y || w.y == w.z || w.z == w.x) {
      ++report.collapsed_triangles;
      continue;
    }
    triangles.push_back(w);
  }

  // Components (vertex-connected) and their signed volumes; flip inward ones.
  throw_if_cancelled(progress);
  DisjointSets sets(input.positions.size());
  for (const glm::uvec3& t : triangles) {
    sets.unite(t.x, t.y);
    sets.unite(t.y, t.z);
  }
  throw_if_cancelled(progress);
  std::unordered_map<std::uint32_t, double> volume;
  for (const glm::uvec3& t : triangles)
    volume[sets.find(t.x)] += triangle_volume(input.positions[t.x], input.positions[t.y], input.positions[t.z]);
  if (options.orient_outward) {
    for (const auto& [root, v] : volume)
      if (v < 0.0) ++report.flipped_components;
    for (glm::uvec3& t : triangles)
      if (volume[sets.find(t.x)] < 0.0) std::swap(t.y, t.z);
  }
  throw_if_cancelled(progress);
  report_progress(progress, "clean", 0.2);

  if (options.keep_largest_component && volume.size() > 1) {
    std::unordered_map<std::uint32_t, std::size_t> size;
    for (const glm::uvec3& t : triangles) ++size[sets.find(t.x)];
    std::uint32_t largest = 0;
    std::size_t most = 0;
    for (const auto& [root, n] : size)
      if (n > most || (n == most && root < largest)) {
        largest = root;
        most = n;
      }
    report.dropped_components = size.size() - 1;
    report.dropped_triangles = triangles.size() - most;
    std::erase_if(triangles, [&](const glm::uvec3& t) { return sets.find(t.x) != largest; });
  }

  throw_if_cancelled(progress);
  // Halfedge mesh over the referenced vertices, in input order.
  TriMesh& mesh = result.mesh;
  std::vector<TriMesh::VertexHandle> handle(input.positions.size());
  std::vector<char> used(input.positions.size(), 0);
  for (const glm::uvec3& t : triangles) used[t.x] = used[t.y] = used[t.z] = 1;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < input.positions.size(); ++i) {
    if (!used[i]) continue;
    const glm::vec3& p = input.positions[i];
    handle[i] = mesh.add_vertex(TriMesh::Point(p.x, p.y, p.z));
    ++kept;
  }
  report.welded_vertices = input.positions.size() - kept;
  mesh.request_face_status();
  mesh.request_edge_status();
  mesh.request_vertex_status();
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    check_cancel_every(progress, i);
    if ((i & 0xFFFFu) == 0) report_progress(progress, "clean", 0.2 + 0.5 * double(i) / double(triangles.size()));
    const glm::uvec3& t = triangles[i];
    const auto f = mesh.add_face(handle[t.x], handle[t.y], handle[t.z]);
    if (!f.is_valid()) ++report.non_manifold_triangles;
  }
  // add_face may leave isolated vertices behind when it refuses a face.
  std::size_t isolated = 0;
  for (auto v : mesh.vertices())
    if (mesh.is_isolated(v)) {
      mesh.delete_vertex(v, false);
      ++isolated;
    }
  throw_if_cancelled(progress);
  if (isolated > 0) mesh.garbage_collection();  // as in remove_degenerate
  throw_if_cancelled(progress);
  report_progress(progress, "clean", 0.8);

  remove_degenerate(mesh, options.degenerate_height_ratio, report, progress);
  report_progress(progress, "clean", 0.95);

  for (auto e : mesh.edges())
    if (mesh.is_boundary(e)) ++report.boundary_edges;
  const Mesh plain = to_mesh(mesh);
  report.signed_volume = signed_volume(plain);
  DisjointSets final_sets(plain.positions.size());
  for (const glm::uvec3& t : plain.triangles) {
    final_sets.unite(t.x, t.y);
    final_sets.unite(t.y, t.z);
  }
  for (std::uint32_t i = 0; i < plain.positions.size(); ++i)
    if (final_sets.find(i) == i) ++report.components;
  return result;
}

}  // namespace treekit
