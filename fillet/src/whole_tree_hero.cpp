#include "treekit/fillet/whole_tree_hero.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <unordered_map>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

#include "treekit/fillet/branch_sdf.h"
#include "treekit/fillet/surface_refine.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/decimate.h"
#include "treekit/meshops/disjoint_sets.h"
#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

constexpr float kPi = 3.14159265358979f;
// A patch triangle's corner that is a vertex of the tube mesh, not of the patch.
constexpr std::uint32_t kTubeVertex = 0x80000000u;
constexpr int kStart = -1;  // a span that starts at its chain's base

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// A full ring of a hero tube: where a span may end.
struct TubeRing {
  float s = 0.0f;  // chain parameter: position of the branch in its chain + u
  std::uint32_t first = 0, count = 0;
  glm::vec3 centre{0.0f};
  glm::vec3 tangent{0.0f, 0.0f, 1.0f};  // towards growing s: the ring runs counter-clockwise about it
  float radius = 0.0f;                  // largest distance of a ring vertex from the centre
};

struct Chain {
  std::vector<std::uint32_t> branches;  // base to tip
  std::vector<TubeRing> rings;          // every full ring but the tip's
  std::vector<std::uint32_t> pieces;    // global union pieces, base to tip
  std::vector<float> piece_s0, piece_s1;
  float end = 0.0f;  // chain parameter at the tip
};

// A span of a chain: from ring `lo` (kStart: the chain's base) to ring `hi` (rings.size():
// the tip), both included.
struct Span {
  std::uint32_t chain = 0;
  int lo = 0, hi = 0;
};

struct Junction {
  std::uint32_t child_shape = 0;
  std::uint32_t child_chain = 0, partner_chain = 0;
  float child_radius = 0.0f;
  float voxel = 0.0f;
  Span child, partner;
  enum class Status { Ok, Hugging, AtBase, Thin } status = Status::Ok;
};

struct Cluster {
  std::vector<std::uint32_t> junctions;
  std::vector<Span> spans;  // one per chain
  float voxel = 0.0f;
};

struct Patch {
  bool ok = false;
  const char* failure = "";  // why it was not joined
  std::vector<glm::vec3> positions;
  std::vector<std::uint32_t> branch;                  // per own vertex
  std::vector<glm::uvec3> triangles;                  // own vertices, or kTubeVertex | tube vertex
  std::vector<std::uint32_t> removed_tube_triangles;  // spans' insides and the ring bands replaced
  std::vector<glm::uvec3> tube_fans;                  // same encoding
  std::size_t band_voxels = 0;
};

float pieces_distance(const BranchUnion& u, const std::vector<std::uint32_t>& pieces, glm::vec3 p) {
  float d = std::numeric_limits<float>::max();
  for (std::uint32_t i : pieces) {
    const ShapePiece& piece = u.pieces[i];
    const BranchShape& shape = u.shapes[static_cast<std::size_t>(u.shape_of_branch[piece.branch])];
    d = std::min(d, piece_distance(piece, shape, p));
  }
  return d;
}

// Rings of one tube piece: blocks of consecutive vertices on one (branch, u), poles left
// out; the last block (the tip ring with its cap) is not a ring to cut at.
std::vector<TubeRing> piece_rings(const TubeMesh& tubes, const TubePiece& piece, const std::vector<float>& vertex_s) {
  std::vector<char> pole(piece.vertex_count, 0);
  for (std::uint32_t v : tubes.poles)
    if (v >= piece.first_vertex && v < piece.first_vertex + piece.vertex_count) pole[v - piece.first_vertex] = 1;
  std::vector<TubeRing> rings;
  for (std::uint32_t v = piece.first_vertex; v < piece.first_vertex + piece.vertex_count;) {
    if (pole[v - piece.first_vertex]) {
      ++v;
      continue;
    }
    std::uint32_t e = v;
    while (e < piece.first_vertex + piece.vertex_count && !pole[e - piece.first_vertex] &&
           tubes.vertex_branch[e] == tubes.vertex_branch[v] && tubes.vertex_u[e] == tubes.vertex_u[v])
      ++e;
    TubeRing ring;
    ring.s = vertex_s[v];
    ring.first = v;
    ring.count = e - v;
    for (std::uint32_t i = v; i < e; ++i) ring.centre += tubes.mesh.positions[i];
    ring.centre /= float(ring.count);
    glm::vec3 newell(0.0f);
    for (std::uint32_t i = 0; i < ring.count; ++i) {
      const glm::vec3 a = tubes.mesh.positions[v + i] - ring.centre;
      const glm::vec3 b = tubes.mesh.positions[v + (i + 1) % ring.count] - ring.centre;
      newell += glm::cross(a, b);
      ring.radius = std::max(ring.radius, glm::length(a));
    }
    if (glm::length(newell) > 0.0f) ring.tangent = glm::normalize(newell);
    rings.push_back(ring);
    v = e;
  }
  if (!rings.empty()) rings.pop_back();  // the tip ring and its cap
  return rings;
}

float ring_s(const Chain& chain, int index, bool low) {
  if (index < 0) return -std::numeric_limits<float>::max();
  if (index >= int(chain.rings.size())) return low ? chain.end : std::numeric_limits<float>::max();
  return chain.rings[static_cast<std::size_t>(index)].s;
}

// Finds the spans of one junction (see whole_tree_hero.h, step 3).
void find_spans(const BranchUnion& u, const std::vector<Chain>& chains, const WholeTreeHeroOptions& options,
                Junction& j) {
  const Chain& child = chains[j.child_chain];
  const Chain& partner = chains[j.partner_chain];
  const float k = options.fillet.fillet * j.child_radius;
  const float clear = options.fillet.falloff_outer * k + 4.0f * j.voxel;
  const float hug_limit = 40.0f * j.child_radius;

  // The child's end ring: out of the partner, its disk clear of it.
  const glm::vec3 base = u.pieces[child.pieces.front()].a;
  j.child = {j.child_chain, kStart, int(child.rings.size())};
  for (std::size_t r = 1; r < child.rings.size(); ++r) {
    const TubeRing& ring = child.rings[r];
    if (glm::length(ring.centre - base) > hug_limit) {
      j.status = Junction::Status::Hugging;
      return;
    }
    if (pieces_distance(u, partner.pieces, ring.centre) - 1.25f * ring.radius >= clear) {
      j.child.hi = int(r);
      break;
    }
  }
  // The partner's end rings: every point of their disks clear of the whole child chain.
  const auto disk_clear = [&](const TubeRing& ring) {
    if (pieces_distance(u, child.pieces, ring.centre) < clear) return false;
    glm::vec3 e1 = glm::cross(ring.tangent, glm::vec3(1, 0, 0));
    if (glm::length(e1) < 0.1f) e1 = glm::cross(ring.tangent, glm::vec3(0, 1, 0));
    e1 = glm::normalize(e1);
    const glm::vec3 e2 = glm::cross(ring.tangent, e1);
    for (float f : {0.5f, 1.0f, 1.25f})
      for (int a = 0; a < 16; ++a) {
        const float t = 2.0f * kPi * float(a) / 16.0f;
        const glm::vec3 q = ring.centre + f * ring.radius * (std::cos(t) * e1 + std::sin(t) * e2);
        if (pieces_distance(u, child.pieces, q) < clear) return false;
      }
    return true;
  };
  // Where the child leaves the partner chain, in its chain parameter: the ring nearest the base.
  std::size_t nearest = 0;
  float best = std::numeric_limits<float>::max();
  for (std::size_t r = 0; r < partner.rings.size(); ++r) {
    const float d = glm::length(partner.rings[r].centre - base);
    if (d < best) best = d, nearest = r;
  }
  j.partner = {j.partner_chain, int(nearest), int(partner.rings.size())};
  int hi = int(nearest) + 1;
  for (; hi < int(partner.rings.size()); ++hi) {
    const TubeRing& ring = partner.rings[static_cast<std::size_t>(hi)];
    if (glm::length(ring.centre - base) > hug_limit + 4.0f * ring.radius) {
      j.status = Junction::Status::Hugging;
      return;
    }
    if (disk_clear(ring)) break;
  }
  j.partner.hi = hi;
  int lo = int(nearest) - 1;
  for (; lo >= 0; --lo) {
    const TubeRing& ring = partner.rings[static_cast<std::size_t>(lo)];
    if (glm::length(ring.centre - base) > hug_limit + 4.0f * ring.radius) {
      j.status = Junction::Status::Hugging;
      return;
    }
    if (disk_clear(ring)) break;
  }
  if (lo < 0) {
    j.status = Junction::Status::AtBase;
    return;
  }
  j.partner.lo = lo;
}

std::vector<Cluster> make_clusters(const std::vector<Junction>& junctions, std::size_t chain_count) {
  struct Entry {
    int lo, hi;
    std::uint32_t junction;
  };
  std::vector<std::vector<Entry>> per_chain(chain_count);
  std::vector<std::uint32_t> ok;
  for (std::uint32_t i = 0; i < junctions.size(); ++i) {
    const Junction& j = junctions[i];
    if (j.status != Junction::Status::Ok) continue;
    ok.push_back(i);
    per_chain[j.child.chain].push_back({j.child.lo, j.child.hi, i});
    per_chain[j.partner.chain].push_back({j.partner.lo, j.partner.hi, i});
  }
  DisjointSets sets(junctions.size());
  for (auto& entries : per_chain) {
    std::sort(entries.begin(), entries.end(),
              [](const Entry& a, const Entry& b) { return a.lo != b.lo ? a.lo < b.lo : a.junction < b.junction; });
    int hi = std::numeric_limits<int>::min();
    std::uint32_t head = 0;
    for (const Entry& e : entries) {
      // Spans that share a band of tube triangles (one ring apart or less) join.
      if (hi != std::numeric_limits<int>::min() && e.lo <= hi + 1)
        sets.unite(head, e.junction);
      else
        head = e.junction;
      hi = std::max(hi, e.hi);
    }
  }
  std::unordered_map<std::uint32_t, std::size_t> index;
  std::vector<Cluster> clusters;
  for (std::uint32_t i : ok) {
    const std::uint32_t root = sets.find(i);
    auto [it, fresh] = index.emplace(root, clusters.size());
    if (fresh) clusters.emplace_back();
    Cluster& c = clusters[it->second];
    c.junctions.push_back(i);
    c.voxel = c.voxel == 0.0f ? junctions[i].voxel : std::min(c.voxel, junctions[i].voxel);
    for (const Span& s : {junctions[i].child, junctions[i].partner}) {
      auto found = std::find_if(c.spans.begin(), c.spans.end(), [&](const Span& x) { return x.chain == s.chain; });
      if (found == c.spans.end())
        c.spans.push_back(s);
      else
        found->lo = std::min(found->lo, s.lo), found->hi = std::max(found->hi, s.hi);
    }
  }
  return clusters;
}

// --- one patch ---------------------------------------------------------------------------

struct CutRing {
  glm::vec3 centre, normal;  // normal: away from the patch
  float disk = 0.0f;         // radius of the cutting disk
  std::uint32_t chain = 0;
  int ring = 0;
};

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t(a) << 32) | b;
}

// Splits `mesh` along the plane of `cut` inside its disk; vertices within `snap` of the
// plane there are moved onto it first. Marks the vertices on the plane with `id`.
void split_at_ring(Mesh& mesh, std::vector<int>& on_plane, const CutRing& cut, int id, float snap) {
  const std::size_t n0 = mesh.positions.size();
  std::vector<float> h(n0);
  const auto in_disk = [&](glm::vec3 p) {
    const glm::vec3 d = p - cut.centre;
    const glm::vec3 lateral = d - glm::dot(d, cut.normal) * cut.normal;
    return glm::length(lateral) <= cut.disk;
  };
  for (std::size_t v = 0; v < n0; ++v) {
    glm::vec3& p = mesh.positions[v];
    h[v] = glm::dot(p - cut.centre, cut.normal);
    if (std::abs(h[v]) < snap && in_disk(p)) {
      p -= h[v] * cut.normal;
      h[v] = 0.0f;
      on_plane[v] = id;
    }
  }
  std::unordered_map<std::uint64_t, std::uint32_t> cuts;
  const auto cut_vertex = [&](std::uint32_t a, std::uint32_t b) -> std::int64_t {
    if (!((h[a] < 0.0f && h[b] > 0.0f) || (h[a] > 0.0f && h[b] < 0.0f))) return -1;
    const float t = h[a] / (h[a] - h[b]);
    const glm::vec3 q = mesh.positions[a] + t * (mesh.positions[b] - mesh.positions[a]);
    if (!in_disk(q)) return -1;
    const auto [it, fresh] = cuts.emplace(edge_key(a, b), std::uint32_t(mesh.positions.size()));
    if (fresh) {
      mesh.positions.push_back(q - glm::dot(q - cut.centre, cut.normal) * cut.normal);
      on_plane.push_back(id);
    }
    return it->second;
  };
  std::vector<glm::uvec3> out;
  out.reserve(mesh.triangles.size() + mesh.triangles.size() / 8);
  for (const glm::uvec3& t : mesh.triangles) {
    std::uint32_t poly[6];
    float sign[6];
    int n = 0;
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t a = t[c], b = t[(c + 1) % 3];
      poly[n] = a;
      sign[n++] = a < n0 ? h[a] : 0.0f;
      if (a < n0 && b < n0)
        if (const std::int64_t x = cut_vertex(a, b); x >= 0) {
          poly[n] = std::uint32_t(x);
          sign[n++] = 0.0f;
        }
    }
    if (n == 3) {
      out.push_back(t);
      continue;
    }
    // Two parts, each convex, split at the zero vertices.
    for (const float side : {-1.0f, 1.0f}) {
      std::uint32_t part[6];
      int m = 0;
      for (int i = 0; i < n; ++i)
        if (sign[i] == 0.0f || (sign[i] < 0.0f) == (side < 0.0f)) part[m++] = poly[i];
      for (int i = 1; i + 1 < m; ++i) out.emplace_back(part[0], part[i], part[i + 1]);
    }
  }
  mesh.triangles = std::move(out);
}

// Angle of p about the ring's axis, in the ring's plane basis.
struct RingAngle {
  glm::vec3 centre, e1, e2;
  float operator()(glm::vec3 p) const {
    const glm::vec3 d = p - centre;
    return std::atan2(glm::dot(d, e2), glm::dot(d, e1));
  }
};

float wrap(float a) {
  while (a <= -kPi) a += 2.0f * kPi;
  while (a > kPi) a -= 2.0f * kPi;
  return a;
}

// Replaces triangle (a, b, x), which has the boundary edge a -> b, by a fan through the
// points `between` (ordered from a to b).
void fan(std::vector<glm::uvec3>& out, std::uint32_t a, std::uint32_t b, std::uint32_t x,
         const std::vector<std::uint32_t>& between) {
  std::uint32_t prev = a;
  for (std::uint32_t q : between) {
    out.emplace_back(prev, q, x);
    prev = q;
  }
  out.emplace_back(prev, b, x);
}

RingAngle ring_angle(const TubeRing& ring, glm::vec3 first_vertex) {
  RingAngle angle;
  angle.centre = ring.centre;
  angle.e1 = first_vertex - ring.centre;
  angle.e1 = glm::normalize(angle.e1 - glm::dot(angle.e1, ring.tangent) * ring.tangent);
  angle.e2 = glm::cross(ring.tangent, angle.e1);
  return angle;
}

// The cut loop should turn monotonically around the ring's axis, but the fitted surface
// wobbles by a few hundredths of a voxel along it, and two neighbouring points can come in
// the wrong order. Such pairs are moved apart along the loop (within the cut plane, keeping
// their distance from the axis), never by more than `max_move`; returns false if that is not
// enough.
bool make_loop_monotone(const RingAngle& angle, const std::vector<std::uint32_t>& loop, Mesh& mesh, float max_move) {
  const std::size_t n = loop.size();
  if (n < 3) return false;
  std::vector<float> theta(n);
  for (std::size_t i = 0; i < n; ++i) theta[i] = angle(mesh.positions[loop[i]]);
  float total = 0.0f;
  for (std::size_t i = 0; i < n; ++i) total += wrap(theta[(i + 1) % n] - theta[i]);
  const float dir = total > 0.0f ? 1.0f : -1.0f;
  // Unwrapped along the loop, in the direction it turns.
  std::vector<float> t(n, 0.0f);
  for (std::size_t i = 1; i < n; ++i) t[i] = t[i - 1] + dir * wrap(theta[i] - theta[i - 1]);
  const float full = 2.0f * kPi;
  const std::vector<float> before = t;
  const float gap = 1e-4f;
  bool changed = true;
  for (int pass = 0; pass < 32 && changed; ++pass) {
    changed = false;
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = (i + 1) % n;
      const float tj = j == 0 ? t[0] + full : t[j];
      if (tj - t[i] >= gap) continue;
      const float mid = 0.5f * (t[i] + tj);
      t[i] = mid - 0.5f * gap;
      if (j == 0)
        t[0] = mid + 0.5f * gap - full;
      else
        t[j] = mid + 0.5f * gap;
      changed = true;
    }
  }
  if (changed) return false;
  for (std::size_t i = 0; i < n; ++i) {
    if (t[i] == before[i]) continue;
    glm::vec3& p = mesh.positions[loop[i]];
    const glm::vec3 d = p - angle.centre;
    const float x = glm::dot(d, angle.e1), y = glm::dot(d, angle.e2);
    const float r = std::sqrt(x * x + y * y);
    if (r * std::abs(t[i] - before[i]) > max_move) return false;
    const float a = theta[0] + dir * t[i];
    p += (r * std::cos(a) - x) * angle.e1 + (r * std::sin(a) - y) * angle.e2;
  }
  return true;
}

class PatchBuilder {
 public:
  PatchBuilder(const Tree& tree, const BranchUnion& global, const std::vector<Chain>& chains, const TubeMesh& tubes,
               const std::vector<float>& vertex_s, const std::vector<std::vector<std::uint32_t>>& tube_edge_triangles,
               const WholeTreeHeroOptions& options)
      : tree_(tree),
        global_(global),
        chains_(chains),
        tubes_(tubes),
        vertex_s_(vertex_s),
        edge_triangles_(tube_edge_triangles),
        options_(options) {}

  Patch build(const Cluster& cluster, const std::vector<Junction>& junctions) const {
    Patch patch;
    const auto failed = [&](const char* why) {
      Patch f;
      f.failure = why;
      f.band_voxels = patch.band_voxels;
      return f;
    };
    const float voxel = cluster.voxel;
    BranchUnion local = local_union(cluster, junctions, voxel);
    if (local.shapes.empty()) return failed("no shapes");
    FilletOptions fillet_options = options_.fillet;
    fillet_options.progress = options_.progress;
    const std::vector<JunctionFillet> fillets = make_junction_fillets(local, fillet_options);
    RasterizeOptions raster;
    raster.band_voxels = options_.band_voxels;
    raster.max_voxels = std::numeric_limits<std::uint64_t>::max();
    const BrickIndex index = build_brick_index(local, fillets, raster.band_voxels, nullptr);
    const SparseDistanceField field = rasterize(local, fillets, index, raster);
    patch.band_voxels = field.active_voxels();
    Mesh raw = extract_surface(field, nullptr);
    RepairOptions repair;
    repair.keep_largest_component = true;
    RepairResult cleaned = repair_mesh(raw, repair);
    if (options_.chord_tolerance_voxels > 0.0f) {
      RefineOptions refine;
      refine.chord_tolerance = options_.chord_tolerance_voxels * voxel;
      refine.gradient_step = 0.1f * voxel;
      refine.max_move = 0.5f * voxel;
      refine.guard_folds = true;
      refine_to_surface(
          cleaned.mesh, [&](glm::vec3 p) { return indexed_distance(local, fillets, index, p); }, refine);
    }
    Mesh mesh = to_mesh(cleaned.mesh);

    // Cut at the spans' end rings.
    std::vector<CutRing> cuts;
    for (const Span& span : cluster.spans) {
      const Chain& chain = chains_[span.chain];
      if (span.lo >= 0) {
        const TubeRing& r = chain.rings[static_cast<std::size_t>(span.lo)];
        cuts.push_back({r.centre, -r.tangent, 1.25f * r.radius, span.chain, span.lo});
      }
      if (span.hi < int(chain.rings.size())) {
        const TubeRing& r = chain.rings[static_cast<std::size_t>(span.hi)];
        cuts.push_back({r.centre, r.tangent, 1.25f * r.radius, span.chain, span.hi});
      }
    }
    std::vector<int> on_plane(mesh.positions.size(), -1);
    for (std::size_t c = 0; c < cuts.size(); ++c) split_at_ring(mesh, on_plane, cuts[c], int(c), 0.2f * voxel);

    // Keep what is reached from the first junction without crossing a cut loop.
    std::vector<char> keep = reachable(mesh, on_plane, junctions[cluster.junctions.front()]);
    std::vector<glm::uvec3> kept;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
      if (keep[t]) kept.push_back(mesh.triangles[t]);
    mesh.triangles = std::move(kept);

    // Boundary loops: one per cut, on its plane.
    std::unordered_map<std::uint32_t, std::uint32_t> next;  // boundary edge a -> b
    std::unordered_map<std::uint64_t, int> directed;
    for (const glm::uvec3& t : mesh.triangles)
      for (int c = 0; c < 3; ++c) directed[(std::uint64_t(t[c]) << 32) | t[(c + 1) % 3]] += 1;
    for (const glm::uvec3& t : mesh.triangles)
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t a = t[c], b = t[(c + 1) % 3];
        if (!directed.count((std::uint64_t(b) << 32) | a)) {
          if (next.count(a)) return failed("a boundary vertex twice");
          next.emplace(a, b);
        }
      }
    std::vector<std::vector<std::uint32_t>> loop_of_cut(cuts.size());
    std::unordered_map<std::uint32_t, char> seen;
    for (const auto& [start, unused] : next) {
      (void)unused;
      if (seen.count(start)) continue;
      std::vector<std::uint32_t> loop;
      for (std::uint32_t v = start; !seen.count(v);) {
        seen.emplace(v, 1);
        loop.push_back(v);
        const auto it = next.find(v);
        if (it == next.end()) return failed("an open boundary");
        v = it->second;
      }
      const int id = on_plane[loop.front()];
      if (id < 0) return failed("a boundary off the cut planes");
      for (std::uint32_t v : loop)
        if (on_plane[v] != id) return failed("a loop on two planes");
      if (!loop_of_cut[static_cast<std::size_t>(id)].empty()) return failed("two loops on one plane");
      loop_of_cut[static_cast<std::size_t>(id)] = std::move(loop);
    }
    for (const auto& loop : loop_of_cut)
      if (loop.size() < 3) return failed("a ring without its loop");

    // Tube triangles inside the spans go.
    std::vector<char> removed_tube(tubes_.mesh.triangles.size(), 0);
    for (const Span& span : cluster.spans) {
      const Chain& chain = chains_[span.chain];
      const float lo = ring_s(chain, span.lo, true), hi = ring_s(chain, span.hi, false);
      const TubePiece& piece = tubes_.pieces[span.chain];
      for (std::uint32_t t = piece.first_triangle; t < piece.first_triangle + piece.triangle_count; ++t) {
        const glm::uvec3& tri = tubes_.mesh.triangles[t];
        bool inside = true;
        for (int c = 0; c < 3 && inside; ++c) inside = vertex_s_[tri[c]] >= lo && vertex_s_[tri[c]] <= hi;
        if (inside) {
          removed_tube[t] = 1;
          patch.removed_tube_triangles.push_back(t);
        }
      }
    }

    // Zip each loop with its ring.
    std::vector<std::uint32_t> replaced(mesh.positions.size(), UINT32_MAX);  // own vertex -> tube vertex
    std::vector<std::vector<std::pair<std::uint64_t, std::vector<std::uint32_t>>>> patch_inserts(cuts.size());
    for (std::size_t c = 0; c < cuts.size(); ++c) {
      const TubeRing& ring = chains_[cuts[c].chain].rings[static_cast<std::size_t>(cuts[c].ring)];
      if (!make_loop_monotone(ring_angle(ring, tubes_.mesh.positions[ring.first]), loop_of_cut[c], mesh, 0.5f * voxel))
        return failed("a loop that turns back");
    }
    for (std::size_t c = 0; c < cuts.size(); ++c) {
      if (const char* why = zip(cuts[c], loop_of_cut[c], mesh, removed_tube, replaced, patch, voxel, patch_inserts[c]))
        return failed(why);
    }
    // Patch triangles, with the loop edges fanned through the tube vertices inserted in them.
    const auto ref = [&](std::uint32_t v) { return replaced[v] != UINT32_MAX ? (kTubeVertex | replaced[v]) : v; };
    std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> by_edge;
    for (const auto& per_cut : patch_inserts)
      for (const auto& [key, points] : per_cut) by_edge.emplace(key, points);
    for (const glm::uvec3& t : mesh.triangles) {
      int fanned = 0;
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t a = t[c], b = t[(c + 1) % 3], x = t[(c + 2) % 3];
        const auto it = by_edge.find((std::uint64_t(a) << 32) | b);
        if (it == by_edge.end() || it->second.empty()) continue;
        if (++fanned > 1) return failed("two loop edges on one triangle");
        fan(patch.triangles, ref(a), ref(b), ref(x), it->second);
      }
      if (!fanned) patch.triangles.emplace_back(ref(t[0]), ref(t[1]), ref(t[2]));
    }
    // A triangle may have two loop edges (a corner of the patch at a thin place): refuse.
    for (const glm::uvec3& t : patch.triangles)
      if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) return failed("a collapsed triangle");

    // Compact own vertices; each is carried by the branch of its nearest local piece.
    std::vector<std::uint32_t> remap(mesh.positions.size(), UINT32_MAX);
    for (glm::uvec3& t : patch.triangles)
      for (int c = 0; c < 3; ++c) {
        if (t[c] & kTubeVertex) continue;
        std::uint32_t& r = remap[t[c]];
        if (r == UINT32_MAX) {
          r = std::uint32_t(patch.positions.size());
          patch.positions.push_back(mesh.positions[t[c]]);
        }
        t[c] = r;
      }
    for (glm::uvec3& t : patch.tube_fans)
      for (int c = 0; c < 3; ++c) {
        if (t[c] & kTubeVertex) continue;
        if (remap[t[c]] == UINT32_MAX) return failed("a fan vertex off the patch");
        t[c] = remap[t[c]];
      }
    patch.branch.resize(patch.positions.size());
    for (std::size_t v = 0; v < patch.positions.size(); ++v) {
      float best = std::numeric_limits<float>::max();
      for (const ShapePiece& piece : local.pieces) {
        const float d = std::abs(piece_distance(
            piece, local.shapes[static_cast<std::size_t>(local.shape_of_branch[piece.branch])], patch.positions[v]));
        if (d < best) best = d, patch.branch[v] = piece.branch;
      }
    }
    patch.ok = true;
    return patch;
  }

 private:
  BranchUnion local_union(const Cluster& cluster, const std::vector<Junction>& junctions, float voxel) const {
    BranchUnion local;
    local.voxel = voxel;
    local.shape_of_branch.assign(tree_.branches.size(), -1);
    std::vector<char> junction_child(global_.shapes.size(), 0);
    for (std::uint32_t j : cluster.junctions) junction_child[junctions[j].child_shape] = 1;
    std::vector<std::int32_t> local_of(global_.shapes.size(), -1);
    for (const Span& span : cluster.spans) {
      const Chain& chain = chains_[span.chain];
      const float lo = ring_s(chain, span.lo, true), hi = ring_s(chain, span.hi, false);
      const float margin = (options_.band_voxels + 3.0f) * voxel;
      // Pieces overlapping the span, and beyond its ends until `margin` of arc past the ring.
      std::size_t first = chain.pieces.size(), last = 0;
      for (std::size_t i = 0; i < chain.pieces.size(); ++i)
        if (chain.piece_s1[i] >= lo && chain.piece_s0[i] <= hi) first = std::min(first, i), last = std::max(last, i);
      if (first > last) continue;
      const auto length = [&](std::size_t i) {
        const ShapePiece& p = global_.pieces[chain.pieces[i]];
        return glm::length(p.b - p.a);
      };
      for (float run = 0.0f; first > 0 && run < margin + 2.0f * length(first);) run += length(--first);
      for (float run = 0.0f; last + 1 < chain.pieces.size() && run < margin + 2.0f * length(last);)
        run += length(++last);
      std::uint32_t current_branch = UINT32_MAX;
      for (std::size_t i = first; i <= last; ++i) {
        const ShapePiece& piece = global_.pieces[chain.pieces[i]];
        if (piece.branch != current_branch) {
          current_branch = piece.branch;
          const std::int32_t g = global_.shape_of_branch[piece.branch];
          BranchShape shape = global_.shapes[static_cast<std::size_t>(g)];
          shape.first_piece = std::uint32_t(local.pieces.size());
          shape.piece_count = 0;
          const std::int32_t gp = shape.parent_shape;
          // Parent links kept: continuations within the chain, and the cluster's junctions.
          const bool continuation = i != first && tree_.branches[piece.branch].continues_parent;
          shape.parent_shape =
              (gp >= 0 && (continuation || junction_child[std::size_t(g)])) ? gp : -1;  // global, for now
          local_of[std::size_t(g)] = std::int32_t(local.shapes.size());
          local.shape_of_branch[piece.branch] = std::int32_t(local.shapes.size());
          local.shapes.push_back(shape);
        }
        local.pieces.push_back(piece);
        ++local.shapes.back().piece_count;
      }
    }
    // Shapes must come parent before child: a junction child may have been added before its
    // partner chain. Reorder by the global order.
    std::vector<std::uint32_t> order(local.shapes.size());
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
      return global_.shape_of_branch[local.shapes[a].branch] < global_.shape_of_branch[local.shapes[b].branch];
    });
    BranchUnion sorted;
    sorted.voxel = voxel;
    sorted.shape_of_branch.assign(tree_.branches.size(), -1);
    std::vector<std::int32_t> new_index(local.shapes.size());
    for (std::uint32_t i = 0; i < order.size(); ++i) new_index[order[i]] = std::int32_t(i);
    for (std::uint32_t i : order) {
      BranchShape shape = local.shapes[i];
      const std::uint32_t first = std::uint32_t(sorted.pieces.size());
      for (std::uint32_t p = 0; p < shape.piece_count; ++p)
        sorted.pieces.push_back(local.pieces[shape.first_piece + p]);
      shape.first_piece = first;
      const std::int32_t parent_local = shape.parent_shape >= 0 ? local_of[std::size_t(shape.parent_shape)] : -1;
      shape.parent_shape = parent_local >= 0 ? new_index[std::size_t(parent_local)] : -1;
      sorted.shape_of_branch[shape.branch] = std::int32_t(sorted.shapes.size());
      sorted.shapes.push_back(shape);
    }
    return sorted;
  }

  std::vector<char> reachable(const Mesh& mesh, const std::vector<int>& on_plane, const Junction& seed_junction) const {
    const glm::vec3 seed = global_.pieces[chains_[seed_junction.child_chain].pieces.front()].a;
    std::vector<char> keep(mesh.triangles.size(), 0);
    if (mesh.triangles.empty()) return keep;
    std::size_t start = 0;
    float best = std::numeric_limits<float>::max();
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      const glm::vec3 c = (mesh.positions[mesh.triangles[t].x] + mesh.positions[mesh.triangles[t].y] +
                           mesh.positions[mesh.triangles[t].z]) /
                          3.0f;
      const float d = glm::length(c - seed);
      if (d < best) best = d, start = t;
    }
    std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> by_edge;
    for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t)
      for (int c = 0; c < 3; ++c) by_edge[edge_key(mesh.triangles[t][c], mesh.triangles[t][(c + 1) % 3])].push_back(t);
    std::vector<std::uint32_t> stack{std::uint32_t(start)};
    keep[start] = 1;
    while (!stack.empty()) {
      const std::uint32_t t = stack.back();
      stack.pop_back();
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t a = mesh.triangles[t][c], b = mesh.triangles[t][(c + 1) % 3];
        if (on_plane[a] >= 0 && on_plane[a] == on_plane[b]) continue;  // a cut loop
        for (std::uint32_t o : by_edge[edge_key(a, b)])
          if (!keep[o]) keep[o] = 1, stack.push_back(o);
      }
    }
    return keep;
  }

  // Merges a patch loop with its tube ring (see whole_tree_hero.h, step 5).
  const char* zip(const CutRing& cut, const std::vector<std::uint32_t>& loop, const Mesh& mesh,
                  const std::vector<char>& removed_tube, std::vector<std::uint32_t>& replaced, Patch& patch,
                  float voxel, std::vector<std::pair<std::uint64_t, std::vector<std::uint32_t>>>& patch_inserts) const {
    const TubeRing& ring = chains_[cut.chain].rings[static_cast<std::size_t>(cut.ring)];
    const RingAngle angle = ring_angle(ring, tubes_.mesh.positions[ring.first]);
    const std::uint32_t n = ring.count;
    std::vector<float> tube_angle(n);
    for (std::uint32_t i = 0; i < n; ++i) tube_angle[i] = angle(tubes_.mesh.positions[ring.first + i]);
    std::vector<float> loop_angle(loop.size());
    for (std::size_t i = 0; i < loop.size(); ++i) loop_angle[i] = angle(mesh.positions[loop[i]]);
    // The loop must turn once around the axis, monotonically.
    float turned = 0.0f;
    for (std::size_t i = 0; i < loop.size(); ++i) {
      const float step = wrap(loop_angle[(i + 1) % loop.size()] - loop_angle[i]);
      if (i > 0 && (step > 0.0f) != (turned > 0.0f)) return "a loop that turns back";
      if (step == 0.0f) return "a loop that turns back";
      turned += step;
    }
    if (std::abs(std::abs(turned) - 2.0f * kPi) > 0.1f) return "a loop that does not go once round";

    // Loop vertices within a fraction of a voxel of a ring vertex become that vertex.
    std::vector<int> common_of_tube(n, -1);
    for (std::uint32_t i = 0; i < n; ++i) {
      std::size_t best = 0;
      float best_d = std::numeric_limits<float>::max();
      for (std::size_t k = 0; k < loop.size(); ++k) {
        const float d = std::abs(wrap(loop_angle[k] - tube_angle[i]));
        if (d < best_d) best_d = d, best = k;
      }
      if (best_d * ring.radius < 0.3f * voxel && replaced[loop[best]] == UINT32_MAX) {
        replaced[loop[best]] = ring.first + i;
        common_of_tube[i] = int(best);
      }
    }
    const auto between = [](float a, float b, float x, float dir) {
      const float span = wrap((b - a) * dir);
      const float at = wrap((x - a) * dir);
      return at > 0.0f && at < span && span > 0.0f;
    };
    const float loop_dir = turned > 0.0f ? 1.0f : -1.0f;
    // Tube ring vertices inserted into the loop's edges.
    for (std::size_t k = 0; k < loop.size(); ++k) {
      const std::uint32_t a = loop[k], b = loop[(k + 1) % loop.size()];
      std::vector<std::pair<float, std::uint32_t>> points;
      for (std::uint32_t i = 0; i < n; ++i) {
        if (common_of_tube[i] >= 0) continue;
        if (between(loop_angle[k], loop_angle[(k + 1) % loop.size()], tube_angle[i], loop_dir))
          points.emplace_back(wrap((tube_angle[i] - loop_angle[k]) * loop_dir), kTubeVertex | (ring.first + i));
      }
      if (points.empty()) continue;
      std::sort(points.begin(), points.end());
      std::vector<std::uint32_t> ids;
      for (const auto& p : points) ids.push_back(p.second);
      patch_inserts.emplace_back((std::uint64_t(a) << 32) | b, std::move(ids));
    }
    // Loop vertices inserted into the ring's edges, in the tube triangle that stays.
    std::vector<char> is_common(loop.size(), 0);
    for (int c : common_of_tube)
      if (c >= 0) is_common[static_cast<std::size_t>(c)] = 1;
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t a = ring.first + i, b = ring.first + (i + 1) % n;
      // The kept triangle with this edge, and the direction it runs it.
      std::int64_t found = -1;
      bool forward = true;
      for (std::uint32_t t : edge_triangles_[a]) {
        if (removed_tube[t]) continue;
        const glm::uvec3& tri = tubes_.mesh.triangles[t];
        for (int c = 0; c < 3; ++c) {
          if (tri[c] == a && tri[(c + 1) % 3] == b) found = t, forward = true;
          if (tri[c] == b && tri[(c + 1) % 3] == a) found = t, forward = false;
        }
      }
      if (found < 0) return "a ring edge without its tube triangle";
      const glm::uvec3& tri = tubes_.mesh.triangles[static_cast<std::size_t>(found)];
      std::uint32_t x = 0;
      for (int c = 0; c < 3; ++c)
        if (tri[c] != a && tri[c] != b) x = tri[c];
      const std::uint32_t from = forward ? a : b, to = forward ? b : a;
      const float af = tube_angle[from - ring.first], at = tube_angle[to - ring.first];
      const float dir = wrap(at - af) > 0.0f ? 1.0f : -1.0f;
      std::vector<std::pair<float, std::uint32_t>> points;
      for (std::size_t k = 0; k < loop.size(); ++k) {
        if (is_common[k]) continue;
        if (between(af, at, loop_angle[k], dir)) points.emplace_back(wrap((loop_angle[k] - af) * dir), loop[k]);
      }
      if (points.empty()) continue;
      std::sort(points.begin(), points.end());
      std::vector<std::uint32_t> ids;
      for (const auto& p : points) ids.push_back(p.second);  // own vertices, made global later
      patch.removed_tube_triangles.push_back(std::uint32_t(found));
      // Own vertex ids here are patch-mesh ids, compacted with the patch's own below.
      std::uint32_t prev = kTubeVertex | from;
      for (std::uint32_t q : ids) {
        patch.tube_fans.emplace_back(prev, q, kTubeVertex | x);
        prev = q;
      }
      patch.tube_fans.emplace_back(prev, kTubeVertex | to, kTubeVertex | x);
    }
    return nullptr;
  }

  const Tree& tree_;
  const BranchUnion& global_;
  const std::vector<Chain>& chains_;
  const TubeMesh& tubes_;
  const std::vector<float>& vertex_s_;
  const std::vector<std::vector<std::uint32_t>>& edge_triangles_;
  const WholeTreeHeroOptions& options_;
};

}  // namespace

float hero_min_radius(const Tree& tree, const WholeTreeHeroOptions& options) {
  if (!(options.min_radius >= 0.0f) || !std::isfinite(options.min_radius))
    throw InvalidParameter("fillet: hero-min-radius must be a non-negative number of metres, got " +
                           std::to_string(options.min_radius));
  if (options.min_radius > 0.0f) return options.min_radius;
  if (!(options.min_radius_fraction > 0.0f) || !(options.min_radius_fraction <= 1.0f))
    throw InvalidParameter("fillet: min_radius_fraction must be in (0, 1], got " +
                           std::to_string(options.min_radius_fraction));
  return options.min_radius_fraction * thickest_trunk_radius(tree);
}

HeroMesh make_whole_tree_hero(const Tree& tree, const WholeTreeHeroOptions& options) {
  HeroMesh result;
  HeroMeshSummary& summary = result.summary;
  const Progress* progress = options.progress;
  if (!(options.voxels_per_radius >= 1.0f) || !std::isfinite(options.voxels_per_radius))
    throw InvalidParameter("fillet: voxels per child radius must be at least 1, got " +
                           std::to_string(options.voxels_per_radius));
  if (options.tube_sides < 3 || options.tube_sides > 96)
    throw InvalidParameter("fillet: tube sides must be in 3..96, got " + std::to_string(options.tube_sides));
  const float r_hero = hero_min_radius(tree, options);
  summary.hero_min_radius = r_hero;
  auto stage_start = std::chrono::steady_clock::now();
  const auto stage = [&](const char* name) {
    summary.stages.push_back({name, seconds_since(stage_start)});
    stage_start = std::chrono::steady_clock::now();
  };

  // 1. Shapes: whole branches from the limit up.
  report_progress(progress, "shapes", 0.0);
  BranchUnionOptions shape_options;
  shape_options.voxel = 0.5f * r_hero;
  shape_options.min_radius_voxels = 2.0f;
  shape_options.cut_radius_voxels = 0.0f;
  shape_options.progress = progress;
  try {
    result.shapes = make_branch_union(tree, shape_options);
  } catch (const InvalidTree&) {
    throw InvalidTree("fillet: no branch has a base radius of at least " + std::to_string(r_hero) +
                      " m (--hero-min-radius)");
  }
  const BranchUnion& shapes = result.shapes;
  summary.voxel = shapes.voxel;
  summary.shapes = shapes.shapes.size();
  summary.crossing_branches = shapes.crossing_branches;
  summary.stub_branches = shapes.stub_branches;
  stage("shapes");
  throw_if_cancelled(progress);

  // 2. Tubes of the shapes' chains.
  report_progress(progress, "tubes", 0.0);
  TubeOptions tube_options;
  tube_options.tolerance = options.tube_tolerance_fraction * r_hero;
  tube_options.min_sides = options.tube_sides;
  tube_options.progress = progress;
  tube_options.branch_filter = [&](const Branch& branch) {
    const std::int32_t bi = find_branch(tree, branch.id);
    return bi >= 0 && shapes.shape_of_branch[static_cast<std::size_t>(bi)] >= 0;
  };
  const TubeMesh tubes = make_tubes(tree, tube_options);
  std::vector<std::uint32_t> chain_of_branch(tree.branches.size(), UINT32_MAX), position(tree.branches.size(), 0);
  std::vector<Chain> chains(tubes.pieces.size());
  for (std::uint32_t c = 0; c < tubes.pieces.size(); ++c) {
    chains[c].branches = tubes.pieces[c].branches;
    chains[c].end = float(chains[c].branches.size());
    for (std::uint32_t i = 0; i < chains[c].branches.size(); ++i) {
      chain_of_branch[chains[c].branches[i]] = c;
      position[chains[c].branches[i]] = i;
    }
  }
  std::vector<float> vertex_s(tubes.mesh.positions.size());
  for (std::size_t v = 0; v < vertex_s.size(); ++v)
    vertex_s[v] = float(position[tubes.vertex_branch[v]]) + tubes.vertex_u[v];
  for (std::uint32_t c = 0; c < tubes.pieces.size(); ++c)
    chains[c].rings = piece_rings(tubes, tubes.pieces[c], vertex_s);
  for (std::uint32_t i = 0; i < shapes.pieces.size(); ++i) {
    const ShapePiece& piece = shapes.pieces[i];
    Chain& chain = chains[chain_of_branch[piece.branch]];
    chain.pieces.push_back(i);
    chain.piece_s0.push_back(float(position[piece.branch]) + piece.ua);
    chain.piece_s1.push_back(float(position[piece.branch]) + piece.ub);
  }
  // Chains list their pieces base to tip: shapes come parent first, so they already do.
  std::vector<std::vector<std::uint32_t>> edge_triangles(tubes.mesh.positions.size());
  for (std::uint32_t t = 0; t < tubes.mesh.triangles.size(); ++t)
    for (int c = 0; c < 3; ++c) edge_triangles[tubes.mesh.triangles[t][c]].push_back(t);
  stage("tubes");
  throw_if_cancelled(progress);

  // 3. Junctions and their spans.
  std::vector<Junction> junctions;
  for (std::uint32_t s = 0; s < shapes.shapes.size(); ++s) {
    const BranchShape& shape = shapes.shapes[s];
    if (shape.parent_shape < 0) continue;
    const std::uint32_t parent_branch = shapes.shapes[static_cast<std::size_t>(shape.parent_shape)].branch;
    const std::uint32_t chain = chain_of_branch[shape.branch];
    if (chain == chain_of_branch[parent_branch]) continue;  // a stitched continuation
    if (position[shape.branch] != 0) continue;
    Junction j;
    j.child_shape = s;
    j.child_chain = chain;
    j.partner_chain = chain_of_branch[parent_branch];
    j.child_radius = tree.branches[shape.branch].cvs.front().radius;
    j.voxel = j.child_radius / options.voxels_per_radius;
    junctions.push_back(j);
  }
  summary.eligible_junctions = junctions.size();
  tbb::parallel_for(std::size_t{0}, junctions.size(), [&](std::size_t i) {
    if (cancel_requested(progress)) return;
    find_spans(shapes, chains, options, junctions[i]);
  });
  throw_if_cancelled(progress);
  for (const Junction& j : junctions) {
    summary.hugging_junctions += j.status == Junction::Status::Hugging;
    summary.base_junctions += j.status == Junction::Status::AtBase;
  }
  // A patch's voxel resolves its thinnest child, but no finer than its thickest branch
  // allows (a patch holds whole cross-sections of its chains, so its cost grows with the
  // square of that ratio); a child too thin for its patch's voxel stays a tube.
  std::vector<Cluster> clusters;
  for (int round = 0; round < 16; ++round) {
    clusters = make_clusters(junctions, chains.size());
    bool demoted = false;
    for (Cluster& c : clusters) {
      float widest = 0.0f;
      for (const Span& span : c.spans) {
        const Chain& chain = chains[span.chain];
        for (int r = std::max(span.lo, 0); r <= std::min(span.hi, int(chain.rings.size()) - 1); ++r)
          widest = std::max(widest, chain.rings[std::size_t(r)].radius);
      }
      c.voxel = std::max(c.voxel, widest / options.max_voxels_per_radius);
      for (std::uint32_t j : c.junctions)
        if (junctions[j].child_radius < options.min_voxels_per_child_radius * c.voxel) {
          junctions[j].status = Junction::Status::Thin;
          demoted = true;
        }
    }
    if (!demoted) break;
  }
  for (const Junction& j : junctions) summary.thin_junctions += j.status == Junction::Status::Thin;
  stage("spans");

  // Budget, up front: tube faces are known, patch faces estimated from their spans' area.
  double patch_faces = 0.0;
  for (const Cluster& c : clusters) {
    double area = 0.0;
    for (const Span& span : c.spans) {
      const Chain& chain = chains[span.chain];
      const int lo = std::max(span.lo, 0), hi = std::min(span.hi, int(chain.rings.size()) - 1);
      for (int r = lo; r < hi; ++r) {
        const TubeRing& a = chain.rings[std::size_t(r)];
        const TubeRing& b = chain.rings[std::size_t(r + 1)];
        area += double(kPi) * double(a.radius + b.radius) * double(glm::length(b.centre - a.centre));
      }
      if (span.lo < 0 || span.hi >= int(chain.rings.size()))
        area += 4.0 * double(kPi) * double(chain.rings.empty() ? 0.0f : chain.rings.front().radius) *
                double(chain.rings.empty() ? 0.0f : chain.rings.front().radius);
    }
    patch_faces += 2.2 * area / (double(c.voxel) * double(c.voxel));
  }
  const std::size_t max_faces = options.max_faces ? options.max_faces : kDefaultHeroMaxFaces;
  const double estimate = patch_faces + double(tubes.mesh.triangles.size());
  if (estimate > double(max_faces)) {
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "fillet: the hero surface would have about %.2fM faces (%.2fM in %zu junction patches, %.2fM in "
                  "tubes), over the budget of %.2fM (--max-faces); raise --hero-min-radius or the budget",
                  estimate / 1e6, patch_faces / 1e6, clusters.size(), double(tubes.mesh.triangles.size()) / 1e6,
                  double(max_faces) / 1e6);
    throw InvalidParameter(buf);
  }

  // 4-5. Patches, in parallel, each on its own grid.
  report_progress(progress, "patches", 0.0);
  PatchBuilder builder(tree, shapes, chains, tubes, vertex_s, edge_triangles, options);
  std::vector<Patch> patches(clusters.size());
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(std::size_t{0}, clusters.size(), [&](std::size_t i) {
    if (cancel_requested(progress)) return;
    patches[i] = builder.build(clusters[i], junctions);
    report_progress(progress, "patches", double(++done) / double(clusters.size()));
  });
  throw_if_cancelled(progress);
  summary.finest_voxel = std::numeric_limits<float>::max();
  for (std::size_t i = 0; i < clusters.size(); ++i) {
    summary.peak_patch_voxels = std::max(summary.peak_patch_voxels, patches[i].band_voxels);
    if (!patches[i].ok) {
      if (summary.unjoined_reasons.find(patches[i].failure) == std::string::npos)
        summary.unjoined_reasons += std::string(summary.unjoined_reasons.empty() ? "" : "; ") + patches[i].failure;
      summary.unjoined_junctions += clusters[i].junctions.size();
      continue;
    }
    ++summary.patches;
    summary.junctions += clusters[i].junctions.size();
    summary.active_voxels += patches[i].band_voxels;
    summary.finest_voxel = std::min(summary.finest_voxel, clusters[i].voxel);
    summary.coarsest_voxel = std::max(summary.coarsest_voxel, clusters[i].voxel);
  }
  if (summary.patches == 0) summary.finest_voxel = 0.0f;
  stage("patches");
  throw_if_cancelled(progress);

  // Assembly: the tubes without what the patches replaced, then the patches.
  std::vector<char> removed(tubes.mesh.triangles.size(), 0);
  for (const Patch& p : patches)
    if (p.ok)
      for (std::uint32_t t : p.removed_tube_triangles) removed[t] = 1;
  Mesh all;
  all.positions = tubes.mesh.positions;
  std::vector<std::uint32_t> vertex_branch = tubes.vertex_branch;
  for (std::uint32_t t = 0; t < tubes.mesh.triangles.size(); ++t)
    if (!removed[t]) all.triangles.push_back(tubes.mesh.triangles[t]);
  for (const Patch& p : patches) {
    if (!p.ok) continue;
    const auto offset = std::uint32_t(all.positions.size());
    const auto global = [&](std::uint32_t v) { return (v & kTubeVertex) ? (v & ~kTubeVertex) : offset + v; };
    all.positions.insert(all.positions.end(), p.positions.begin(), p.positions.end());
    vertex_branch.insert(vertex_branch.end(), p.branch.begin(), p.branch.end());
    for (const glm::uvec3& t : p.triangles) all.triangles.emplace_back(global(t.x), global(t.y), global(t.z));
    for (const glm::uvec3& t : p.tube_fans) all.triangles.emplace_back(global(t.x), global(t.y), global(t.z));
  }
  // The hero is the component of the trunk (the largest); the others (children whose
  // junction was not joined, with what hangs from them) go with the twigs.
  Mesh hero, detached;
  std::vector<std::uint32_t> detached_branch;
  {
    DisjointSets sets(all.positions.size());
    for (const glm::uvec3& t : all.triangles) sets.unite(t.x, t.y), sets.unite(t.y, t.z);
    std::unordered_map<std::uint32_t, std::size_t> size;
    for (const glm::uvec3& t : all.triangles) ++size[sets.find(t.x)];
    std::uint32_t largest = 0;
    std::size_t most = 0;
    for (const auto& [root, n] : size)
      if (n > most || (n == most && root < largest)) most = n, largest = root;
    summary.detached_components = size.empty() ? 0 : size.size() - 1;
    std::vector<std::uint32_t> remap(all.positions.size(), UINT32_MAX);
    for (const glm::uvec3& t : all.triangles) {
      const bool on_hero = sets.find(t.x) == largest;
      Mesh& out = on_hero ? hero : detached;
      glm::uvec3 n;
      for (int c = 0; c < 3; ++c) {
        std::uint32_t& r = remap[t[c]];
        if (r == UINT32_MAX) {
          r = std::uint32_t(out.positions.size());
          out.positions.push_back(all.positions[t[c]]);
          if (!on_hero) detached_branch.push_back(vertex_branch[t[c]]);
        }
        n[c] = r;
      }
      out.triangles.push_back(n);
    }
  }
  Mesh().positions.swap(all.positions);
  stage("assemble");

  RepairOptions repair;
  repair.progress = progress;
  RepairResult cleaned = repair_mesh(hero, repair);
  summary.repair = cleaned.report;
  {
    // Where a patch's fit or a zip folded a few triangles through each other (exact
    // predicates find them), the vertices around are relaxed.
    UntangleOptions untangle;
    untangle.progress = progress;
    bool clean = false;
    summary.refine_smoothed = smooth_where_intersecting(cleaned.mesh, &clean, untangle);
    summary.refine_rejected = clean ? 0 : 1;
  }
  summary.faces_before = cleaned.mesh.n_faces();
  stage("clean");
  throw_if_cancelled(progress);
  DecimateOptions d;
  d.target_faces = options.target_faces;
  d.max_error = options.max_error;
  d.progress = progress;
  const DecimateReport report = decimate(cleaned.mesh, d);
  summary.faces_after = report.faces_after;
  summary.decimation_error = report.max_error;
  stage("decimate");
  result.hero = to_mesh(cleaned.mesh);
  result.hero.normals = vertex_normals(result.hero);
  summary.tube_faces = tubes.mesh.triangles.size();

  if (options.twigs) {
    TubeOptions twig_options;
    twig_options.tolerance = options.twig_tolerance;
    twig_options.progress = progress;
    twig_options.branch_filter = [&](const Branch& branch) {
      const std::int32_t bi = find_branch(tree, branch.id);
      return bi >= 0 && shapes.shape_of_branch[static_cast<std::size_t>(bi)] < 0;
    };
    TubeMesh twigs = make_tubes(tree, twig_options);
    result.twigs = std::move(twigs.mesh);
    result.twig_branch = std::move(twigs.vertex_branch);
    result.twigs.normals.clear();
    result.twigs.uvs.clear();
    stage("twigs");
  }
  if (!detached.triangles.empty()) {
    append(result.twigs, detached);
    result.twig_branch.insert(result.twig_branch.end(), detached_branch.begin(), detached_branch.end());
  }
  if (!result.twigs.triangles.empty()) result.twigs.normals = vertex_normals(result.twigs);
  summary.twig_faces = result.twigs.triangles.size();
  return result;
}

}  // namespace treekit
