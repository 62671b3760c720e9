#include "treekit/mesh/tube_structure.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

namespace treekit {
namespace {

// Reused from piece to piece on a thread: no allocation per piece once the largest is seen.
struct Scratch {
  std::vector<std::uint32_t> offsets;  // per local vertex: start of its corners
  std::vector<std::uint32_t> fill;
  // Per corner at a vertex a of triangle (a, b, c): b (where the edge leaves a) and c (where
  // the edge into a comes from). Around a manifold vertex, b -> c walks its single fan.
  std::vector<std::uint32_t> out_to, in_from;
  std::vector<std::uint32_t> queue;
  std::vector<char> seen;
};

std::string count_text(std::size_t n, const char* one, const char* many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

std::optional<std::string> check_piece(const Mesh& mesh, const TubePiece& piece, Scratch& s) {
  const std::uint32_t v0 = piece.first_vertex, nv = piece.vertex_count;
  const std::uint32_t t0 = piece.first_triangle, nt = piece.triangle_count;
  if (nt == 0) return "no triangles";
  if (std::uint64_t{v0} + nv > mesh.positions.size() || std::uint64_t{t0} + nt > mesh.triangles.size())
    return "its vertex or triangle range runs past the mesh";

  s.offsets.assign(nv + 1, 0);
  std::size_t zero_area = 0;
  double volume = 0.0;
  const glm::dvec3 origin(mesh.positions[v0]);
  for (std::uint32_t t = t0; t < t0 + nt; ++t) {
    const glm::uvec3 f = mesh.triangles[t];
    for (int k = 0; k < 3; ++k)
      if (f[k] < v0 || f[k] >= v0 + nv) return "triangle " + std::to_string(t) + " uses a vertex of another piece";
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) return "triangle " + std::to_string(t) + " repeats a vertex";
    const glm::dvec3 a = glm::dvec3(mesh.positions[f[0]]) - origin, b = glm::dvec3(mesh.positions[f[1]]) - origin,
                     c = glm::dvec3(mesh.positions[f[2]]) - origin;
    // Edges from the floats themselves: the differences and the products in the cross
    // product are exact in double, so a zero here is exact collinearity.
    const glm::dvec3 p0(mesh.positions[f[0]]);
    const glm::dvec3 n = glm::cross(glm::dvec3(mesh.positions[f[1]]) - p0, glm::dvec3(mesh.positions[f[2]]) - p0);
    if (!std::isfinite(n.x + n.y + n.z)) return "triangle " + std::to_string(t) + " has a non-finite corner";
    if (n == glm::dvec3(0.0)) ++zero_area;
    volume += glm::dot(a, glm::cross(b, c));
    for (int k = 0; k < 3; ++k) ++s.offsets[f[k] - v0 + 1];
  }
  if (zero_area > 0) return count_text(zero_area, "triangle of zero area", "triangles of zero area");
  for (std::uint32_t v = 0; v < nv; ++v) s.offsets[v + 1] += s.offsets[v];
  const std::uint32_t corners = s.offsets[nv];
  s.out_to.resize(corners);
  s.in_from.resize(corners);
  s.fill.assign(s.offsets.begin(), s.offsets.end() - 1);
  for (std::uint32_t t = t0; t < t0 + nt; ++t) {
    const glm::uvec3 f = mesh.triangles[t] - glm::uvec3(v0);
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t at = s.fill[f[k]]++;
      s.out_to[at] = f[(k + 1) % 3];
      s.in_from[at] = f[(k + 2) % 3];
    }
  }

  std::size_t repeated_edges = 0, open_edges = 0, extra_fans = 0;
  std::uint32_t used_vertices = 0;
  for (std::uint32_t v = 0; v < nv; ++v) {
    const std::uint32_t begin = s.offsets[v], end = s.offsets[v + 1];
    if (begin == end) continue;
    ++used_vertices;
    // Sorted by where the edge leaves to (insertion sort: a vertex has a handful of
    // corners, a cap centre a ring's worth), so each fan step is a binary search.
    for (std::uint32_t i = begin + 1; i < end; ++i)
      for (std::uint32_t j = i; j > begin && s.out_to[j - 1] > s.out_to[j]; --j) {
        std::swap(s.out_to[j - 1], s.out_to[j]);
        std::swap(s.in_from[j - 1], s.in_from[j]);
      }
    for (std::uint32_t i = begin + 1; i < end; ++i)
      if (s.out_to[i] == s.out_to[i - 1]) ++repeated_edges;  // a directed edge twice: non-manifold or flipped
    const auto find_out = [&](std::uint32_t target) -> std::int64_t {
      const auto first = s.out_to.begin() + begin, last = s.out_to.begin() + end;
      const auto it = std::lower_bound(first, last, target);
      return it != last && *it == target ? it - s.out_to.begin() : -1;
    };
    // Every edge coming in must go out again: the edge {v, c} is used in both directions.
    bool closed = true;
    for (std::uint32_t i = begin; i < end; ++i)
      if (find_out(s.in_from[i]) < 0) {
        ++open_edges;
        closed = false;
      }
    if (!closed || repeated_edges > 0) continue;
    // One fan: walking b -> c from the first corner comes back after visiting every corner.
    std::uint32_t steps = 0;
    std::int64_t at = begin;
    do {
      at = find_out(s.in_from[static_cast<std::size_t>(at)]);
      ++steps;
    } while (at != begin && at >= 0 && steps <= end - begin);
    if (steps != end - begin) ++extra_fans;
  }
  if (repeated_edges > 0)
    return count_text(repeated_edges, "edge used twice in one direction (non-manifold or inconsistently oriented)",
                      "edges used twice in one direction (non-manifold or inconsistently oriented)");
  if (open_edges > 0) return count_text(open_edges, "boundary edge (not closed)", "boundary edges (not closed)");
  if (extra_fans > 0) return count_text(extra_fans, "non-manifold vertex", "non-manifold vertices");

  // Connected: every used vertex reached from the first over the edges.
  s.seen.assign(nv, 0);
  s.queue.clear();
  const std::uint32_t start = mesh.triangles[t0][0] - v0;
  s.queue.push_back(start);
  s.seen[start] = 1;
  for (std::size_t head = 0; head < s.queue.size(); ++head) {
    const std::uint32_t v = s.queue[head];
    for (std::uint32_t i = s.offsets[v]; i < s.offsets[v + 1]; ++i)
      if (!s.seen[s.out_to[i]]) {
        s.seen[s.out_to[i]] = 1;
        s.queue.push_back(s.out_to[i]);
      }
  }
  if (s.queue.size() != used_vertices)
    return "not connected (" + std::to_string(used_vertices - s.queue.size()) + " vertices apart from the rest)";
  const std::int64_t euler = std::int64_t{used_vertices} - std::int64_t{3} * nt / 2 + nt;
  if (euler != 2)
    return "genus " + std::to_string((2 - euler) / 2) + " (V - E + F = " + std::to_string(euler) + "), not a sphere";
  if (!(volume > 0.0)) return "oriented inward (signed volume " + std::to_string(volume / 6.0) + ")";
  return std::nullopt;
}

}  // namespace

TubeStructureResult check_tube_structure(const TubeMesh& tubes, const TubeStructureOptions& options) {
  const std::size_t n = tubes.pieces.size();
  std::vector<std::optional<std::string>> problems(n);
  tbb::enumerable_thread_specific<Scratch> scratch;
  throw_if_cancelled(options.progress);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64), [&](const tbb::blocked_range<std::size_t>& r) {
    throw_if_cancelled(options.progress);
    Scratch& s = scratch.local();
    for (std::size_t i = r.begin(); i < r.end(); ++i) problems[i] = check_piece(tubes.mesh, tubes.pieces[i], s);
  });
  for (std::size_t i = 0; i < n; ++i)
    if (problems[i]) return {false, i, *problems[i]};
  return {};
}

std::string describe_piece(const Tree& tree, const TubePiece& piece) {
  std::string s = piece.branches.size() > 1 ? "branches " : "branch ";
  for (std::size_t i = 0; i < piece.branches.size(); ++i) {
    if (i == 4) {
      s += ", ...";
      break;
    }
    s += (i ? ", " : "") + std::to_string(tree.branches[piece.branches[i]].id);
  }
  return s;
}

}  // namespace treekit
