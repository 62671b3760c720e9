#include "treekit/fillet/whole_tree_hero.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numeric>
#include <unordered_map>

#include <tbb/parallel_for.h>
#include <glm/common.hpp>
#include <glm/geometric.hpp>

#include "clump_hero.h"
#include "treekit/fillet/branch_sdf.h"
#include "treekit/fillet/surface_refine.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/tubes.h"
#include "treekit/meshops/decimate.h"
#include "treekit/meshops/disjoint_sets.h"
#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/budget.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/stems.h"
#include "twig_tubes.h"

namespace treekit {
namespace {

constexpr float kPi = 3.14159265358979f;
// A patch triangle's corner that is a vertex of the tube mesh, not of the patch.
constexpr std::uint32_t kTubeVertex = 0x80000000u;
constexpr int kStart = -1;  // a span that starts at its chain's base
// How far from a parent's tube (lobes aside) a window's cut is made, in voxels.
constexpr float kWindowCutReachVoxels = 3.0f;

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
// the tip), both included. A window span covers only some quads of the bands between those
// rings, `quads` (keys band · n + column, sorted; column k runs from side k to side k + 1
// of rings with n sides each): the rectangle of bands lo .. hi - 1 and columns k0 .. k1 - 1
// (k0 in [0, n), taken modulo n).
struct Span {
  std::uint32_t chain = 0;
  int lo = 0, hi = 0;
  bool window = false;
  int k0 = 0, k1 = 0;
  int n = 0;
  std::vector<std::uint32_t> quads;
};

// Whole cross-sections of `chain` from ring lo to ring hi.
Span ring_span(std::uint32_t chain, int lo, int hi) {
  Span s;
  s.chain = chain;
  s.lo = lo;
  s.hi = hi;
  return s;
}

bool has_quad(const Span& w, int band, int column) {
  if (band < w.lo || band >= w.hi) return false;
  const std::uint32_t key = std::uint32_t(band) * std::uint32_t(w.n) + std::uint32_t(((column % w.n) + w.n) % w.n);
  return std::binary_search(w.quads.begin(), w.quads.end(), key);
}

// Makes a window the rectangle of its quads (bands lo .. hi - 1, columns k0 .. k1 - 1 by
// the shortest arc round the tube), so its border is one loop of tube edges with no
// concave corner. False when it turns more than max_turn of the way round.
bool shape_window(Span& w, float max_turn) {
  if (w.quads.empty() || w.n < 3) return false;
  const int n = w.n;
  std::vector<char> used(std::size_t(n), 0);
  int lo = std::numeric_limits<int>::max(), hi = std::numeric_limits<int>::min();
  for (std::uint32_t q : w.quads) {
    lo = std::min(lo, int(q) / n), hi = std::max(hi, int(q) / n + 1);
    used[std::size_t(int(q) % n)] = 1;
  }
  int gap = 0, gap_end = 0;  // the longest run of unused columns, and the column after it
  for (int start = 0; start < n; ++start) {
    if (used[std::size_t(start)] || !used[std::size_t((start + n - 1) % n)]) continue;
    int len = 0;
    while (len < n && !used[std::size_t((start + len) % n)]) ++len;
    if (len > gap) gap = len, gap_end = (start + len) % n;
  }
  if (gap < 2) return false;
  w.lo = lo, w.hi = hi, w.k0 = gap_end, w.k1 = gap_end + (n - gap);
  if (float(w.k1 - w.k0) > max_turn * float(n)) return false;
  w.quads.clear();
  for (int band = w.lo; band < w.hi; ++band)
    for (int column = w.k0; column < w.k1; ++column) w.quads.push_back(std::uint32_t(band * n + column % n));
  std::sort(w.quads.begin(), w.quads.end());
  return true;
}

// Whether two windows of one chain share a tube vertex (a quad of one within one quad of
// the other, corners included).
bool windows_touch(const Span& a, const Span& b) {
  if (a.lo > b.hi || b.lo > a.hi) return false;
  for (std::uint32_t q : b.quads) {
    const int band = int(q) / b.n, column = int(q) % b.n;
    for (int db = -1; db <= 1; ++db)
      for (int dc = -1; dc <= 1; ++dc)
        if (has_quad(a, band + db, column + dc)) return true;
  }
  return false;
}

struct Junction {
  std::uint32_t child_shape = 0;
  glm::vec3 exit{0.0f};  // where the child's axis leaves its partner (exit_point)
  std::uint32_t child_chain = 0, partner_chain = 0;
  float child_radius = 0.0f;
  float voxel = 0.0f;
  Span child, partner;
  Span partner_rings;     // whole cross-sections of the partner, if partner is a window
  bool rings_ok = false;  // partner_rings was found
  enum class Status { Ok, Hugging, AtBase, Thin } status = Status::Ok;
  Status rings_status = Status::Ok;  // why partner_rings was not found
};

struct Cluster {
  std::vector<std::uint32_t> junctions;
  std::vector<Span> spans;  // disjoint: no two on one chain share a ring band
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
  std::size_t extracted_faces = 0, faces = 0;  // before and after decimating inside the cuts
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

// Where a child's axis leaves its parent's surface: the first point of it outside every
// piece of the parent. A window is centred there, not at the child's base on the parent's
// axis (a limb rising at 20 degrees from a 30 cm trunk leaves it 10 cm above its base).
glm::vec3 exit_point(const BranchUnion& u, const BranchShape& child, const BranchShape& parent) {
  glm::vec3 last = u.pieces[child.first_piece].a;
  for (std::uint32_t i = 0; i < child.piece_count; ++i) {
    const ShapePiece& piece = u.pieces[child.first_piece + i];
    const float step = 0.25f * std::max(std::min(piece.ra, piece.rb), 1e-6f);
    const int steps = std::max(1, int(std::ceil(glm::length(piece.b - piece.a) / step)));
    for (int k = i == 0 ? 0 : 1; k <= steps; ++k) {
      const glm::vec3 p = glm::mix(piece.a, piece.b, float(k) / float(steps));
      float d = std::numeric_limits<float>::max();
      for (std::uint32_t j = 0; j < parent.piece_count && d >= 0.0f; ++j)
        d = std::min(d, piece_distance(u.pieces[parent.first_piece + j], parent, p));
      if (d >= 0.0f) return p;
      last = p;
    }
  }
  return last;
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

// The partner's span of whole cross-sections for a junction: end rings whose disks stand
// clear of the whole child chain.
bool find_ring_span(const BranchUnion& u, const Chain& child, const Chain& partner, std::size_t nearest, glm::vec3 base,
                    float clear, float hug_limit, Junction& j) {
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
  j.partner_rings = ring_span(j.partner_chain, int(nearest), int(partner.rings.size()));
  int hi = int(nearest) + 1;
  for (; hi < int(partner.rings.size()); ++hi) {
    const TubeRing& ring = partner.rings[static_cast<std::size_t>(hi)];
    if (glm::length(ring.centre - base) > hug_limit + 4.0f * ring.radius) {
      j.rings_status = Junction::Status::Hugging;
      return false;
    }
    if (disk_clear(ring)) break;
  }
  j.partner_rings.hi = hi;
  int lo = int(nearest) - 1;
  for (; lo >= 0; --lo) {
    const TubeRing& ring = partner.rings[static_cast<std::size_t>(lo)];
    if (glm::length(ring.centre - base) > hug_limit + 4.0f * ring.radius) {
      j.rings_status = Junction::Status::Hugging;
      return false;
    }
    if (disk_clear(ring)) break;
  }
  if (lo < 0) {
    j.rings_status = Junction::Status::AtBase;
    return false;
  }
  j.partner_rings.lo = lo;
  return true;
}

// The partner's window for a junction: the quads of its tube that come within `margin` of
// the child or of where its fillet changes the surface (sampled at margin / 2), so the
// window's border runs where the filleted union is the partner's own surface. False when the rings there differ in
// side count, the window would reach the chain's ends or run further than `reach` from the
// child's base, or turn more than max_turn of the way round.
bool find_window(const BranchUnion& u, const Chain& child, const Chain& partner, const TubeMesh& tubes,
                 const JunctionFillet& fillet, std::size_t nearest, glm::vec3 base, float margin, float reach,
                 float max_turn, Span& window) {
  const int ring_count = int(partner.rings.size());
  if (ring_count < 4 || max_turn <= 0.0f || margin <= 0.0f) return false;
  const std::uint32_t n = partner.rings[nearest].count;
  const std::vector<glm::vec3>& positions = tubes.mesh.positions;
  std::vector<std::uint32_t> touched;  // quads: band · n + column
  const float step = 0.5f * margin;
  // The smooth minimum of the partner's distance (0 on its surface) and the child's changes
  // nothing where the child is further than the fillet's size k: the partner's surface is
  // the filleted union's there.
  // The child's part buried in the partner does not count: a child nearly as thick as its
  // partner starts on the partner's axis, as near the far side as the near one.
  const float reach_of_child = fillet.size + margin;
  std::vector<std::uint32_t> partner_near;
  const auto is_touched = [&](const std::vector<std::uint32_t>& near, glm::vec3 q) {
    for (std::uint32_t i : near) {
      const ShapePiece& piece = u.pieces[i];
      const BranchShape& shape = u.shapes[static_cast<std::size_t>(u.shape_of_branch[piece.branch])];
      if (piece_distance(piece, shape, q) >= reach_of_child) continue;
      const glm::vec3 ab = piece.b - piece.a;
      const float len2 = glm::dot(ab, ab);
      const float t = len2 > 0.0f ? std::clamp(glm::dot(q - piece.a, ab) / len2, 0.0f, 1.0f) : 0.0f;
      const glm::vec3 axis = piece.a + t * ab;
      const float radius = piece.ra + t * (piece.rb - piece.ra);
      if (pieces_distance(u, partner_near, axis) + radius >= 0.0f) return true;
    }
    return false;
  };
  // Columns of band b (between rings b and b + 1) that are touched; -1 when the rings'
  // side counts differ or the band is further than `reach` from the base.
  const auto band_hits = [&](int b) {
    const TubeRing& r0 = partner.rings[std::size_t(b)];
    const TubeRing& r1 = partner.rings[std::size_t(b + 1)];
    if (r0.count != n || r1.count != n) return -1;
    const glm::vec3 centre = 0.5f * (r0.centre + r1.centre);
    const float extent = 0.5f * glm::length(r1.centre - r0.centre) + std::max(r0.radius, r1.radius);
    if (glm::length(centre - base) > reach + extent) return -1;
    std::vector<std::uint32_t> near;
    for (std::uint32_t i : child.pieces)
      if (pieces_distance(u, {i}, centre) < extent + reach_of_child) near.push_back(i);
    if (near.empty()) return 0;
    partner_near.clear();
    for (std::uint32_t i : partner.pieces)
      if (pieces_distance(u, {i}, centre) < extent) partner_near.push_back(i);
    int hits = 0;
    for (std::uint32_t k = 0; k < n; ++k) {
      const glm::vec3 c00 = positions[r0.first + k], c01 = positions[r0.first + (k + 1) % n];
      const glm::vec3 c10 = positions[r1.first + k], c11 = positions[r1.first + (k + 1) % n];
      const glm::vec3 mid = 0.25f * (c00 + c01 + c10 + c11);
      float radius = 0.0f;
      for (const glm::vec3& c : {c00, c01, c10, c11}) radius = std::max(radius, glm::length(c - mid));
      if (pieces_distance(u, near, mid) >= radius + reach_of_child) continue;  // nothing near this quad
      const int around = std::max(1, int(std::ceil(std::max(glm::length(c01 - c00), glm::length(c11 - c10)) / step)));
      const int along = std::max(1, int(std::ceil(std::max(glm::length(c10 - c00), glm::length(c11 - c01)) / step)));
      bool hit = false;
      for (int i = 0; i <= along && !hit; ++i)
        for (int j = 0; j <= around && !hit; ++j) {
          const float s = float(i) / float(along), t = float(j) / float(around);
          const glm::vec3 q = glm::mix(glm::mix(c00, c01, t), glm::mix(c10, c11, t), s);
          hit = is_touched(near, q);
        }
      if (hit) touched.push_back(std::uint32_t(b) * n + k), ++hits;
    }
    return hits;
  };
  // Touched bands next to the nearest ring, and on down and up until one is not.
  int first = std::numeric_limits<int>::max(), last = std::numeric_limits<int>::min();
  for (int b = int(nearest) - 1;; --b) {
    if (b < 0) return false;
    const int hits = band_hits(b);
    if (hits < 0) return false;
    if (hits == 0) break;
    first = std::min(first, b), last = std::max(last, b);
  }
  for (int b = int(nearest);; ++b) {
    if (b + 1 >= ring_count) return false;
    const int hits = band_hits(b);
    if (hits < 0) return false;
    if (hits == 0) break;
    first = std::min(first, b), last = std::max(last, b);
  }
  if (first > last) return false;
  window.chain = 0;
  window.window = true;
  window.n = int(n);
  window.quads = std::move(touched);
  if (!shape_window(window, max_turn)) return false;
  // The cuts need the rings on either side of the window, with the same sides.
  return window.lo >= 1 && window.hi + 1 < ring_count && partner.rings[std::size_t(window.lo - 1)].count == n &&
         partner.rings[std::size_t(window.hi + 1)].count == n;
}

// Finds the spans of one junction (see whole_tree_hero.h, step 3).
void find_spans(const BranchUnion& u, const std::vector<Chain>& chains, const TubeMesh& tubes,
                const JunctionFillet* fillet, const WholeTreeHeroOptions& options, Junction& j) {
  const Chain& child = chains[j.child_chain];
  const Chain& partner = chains[j.partner_chain];
  const float k = options.fillet.fillet * j.child_radius;
  const float clear = options.fillet.falloff_outer * k + 4.0f * j.voxel;
  const float hug_limit = 40.0f * j.child_radius;

  const glm::vec3 base = u.pieces[child.pieces.front()].a;
  if (partner.rings.empty()) {
    j.status = Junction::Status::AtBase;
    return;
  }
  // Where the child leaves the partner chain, in its chain parameter: the ring nearest the
  // point where its axis leaves the partner's surface.
  std::size_t nearest = 0;
  float best = std::numeric_limits<float>::max();
  for (std::size_t r = 0; r < partner.rings.size(); ++r) {
    const float d = glm::length(partner.rings[r].centre - j.exit);
    if (d < best) best = d, nearest = r;
  }
  // The child starts on the partner's axis: it runs the partner's radius inside it.
  const float partner_radius = partner.rings[nearest].radius;
  // The child's end ring: out of the partner, its disk clear of it.
  j.child = ring_span(j.child_chain, kStart, int(child.rings.size()));
  for (std::size_t r = 1; r < child.rings.size(); ++r) {
    const TubeRing& ring = child.rings[r];
    if (glm::length(ring.centre - base) > hug_limit + partner_radius) {
      j.status = Junction::Status::Hugging;
      return;
    }
    if (pieces_distance(u, partner.pieces, ring.centre) - 1.25f * ring.radius >= clear) {
      j.child.hi = int(r);
      break;
    }
  }
  j.rings_ok = find_ring_span(u, child, partner, nearest, base, clear, hug_limit, j);
  Span window;
  if (fillet && find_window(u, child, partner, tubes, *fillet, nearest, base, 4.0f * j.voxel, hug_limit,
                            options.max_window_turn, window)) {
    window.chain = j.partner_chain;
    j.partner = window;
  } else if (j.rings_ok) {
    j.partner = j.partner_rings;
  } else {
    j.status = j.rings_status;
  }
}

struct Clustering {
  std::vector<Cluster> clusters;
  std::vector<std::uint32_t> demoted;  // junctions whose window had to become whole rings, which they lack
};

// Spans on one chain that share a tube vertex join: windows stay a
// window while their union turns at most max_turn of the way round, and become the whole
// cross-sections of their junctions' ring spans otherwise. Junctions that share a span
// are one cluster.
Clustering make_clusters(const std::vector<Junction>& junctions, const std::vector<Chain>& chains, float max_turn) {
  struct Element {
    Span span;
    std::vector<std::uint32_t> junctions;
    bool alive = true;
  };
  Clustering result;
  std::vector<std::vector<Element>> per_chain(chains.size());
  std::vector<std::uint32_t> ok;
  for (std::uint32_t i = 0; i < junctions.size(); ++i) {
    const Junction& j = junctions[i];
    if (j.status != Junction::Status::Ok) continue;
    ok.push_back(i);
    per_chain[j.child.chain].push_back({j.child, {i}});
    per_chain[j.partner.chain].push_back({j.partner, {i}});
  }
  const auto overlap = [](const Span& a, const Span& b) {
    if (a.window && b.window) return windows_touch(a, b);
    // Spans sharing a ring; a band of tube triangles between two end rings serves both
    // (each of its triangles has an edge on one ring only).
    return a.lo <= b.hi && b.lo <= a.hi;
  };
  DisjointSets sets(junctions.size());
  for (std::size_t c = 0; c < chains.size(); ++c) {
    std::vector<Element>& elements = per_chain[c];
    // Whole cross-sections for a window's junctions, from their ring spans.
    const auto to_rings = [&](Element& e) {
      if (!e.span.window) return true;
      Span rings = ring_span(e.span.chain, std::numeric_limits<int>::max(), std::numeric_limits<int>::min());
      for (std::uint32_t j : e.junctions) {
        if (junctions[j].partner.chain != c || !junctions[j].partner.window) continue;
        if (!junctions[j].rings_ok) {
          result.demoted.push_back(j);
          continue;
        }
        rings.lo = std::min(rings.lo, junctions[j].partner_rings.lo);
        rings.hi = std::max(rings.hi, junctions[j].partner_rings.hi);
      }
      rings.lo = std::min(rings.lo, e.span.lo);
      rings.hi = std::max(rings.hi, e.span.hi);
      e.span = rings;
      return result.demoted.empty();
    };
    for (bool merged = true; merged;) {
      merged = false;
      for (std::size_t a = 0; a < elements.size(); ++a)
        for (std::size_t b = a + 1; b < elements.size() && elements[a].alive; ++b) {
          Element &x = elements[a], &y = elements[b];
          if (!y.alive) continue;
          if (!overlap(x.span, y.span)) continue;
          Span joined = x.span;
          joined.lo = std::min(x.span.lo, y.span.lo);
          joined.hi = std::max(x.span.hi, y.span.hi);
          if (x.span.window && y.span.window) {
            joined.quads.insert(joined.quads.end(), y.span.quads.begin(), y.span.quads.end());
            if (!shape_window(joined, max_turn)) {
              Element both{joined, x.junctions};
              both.junctions.insert(both.junctions.end(), y.junctions.begin(), y.junctions.end());
              if (!to_rings(both)) return result;
              joined = both.span;
            }
          } else {
            // A window joined with whole cross-sections becomes whole cross-sections.
            joined.window = false;
            joined.quads.clear();
            for (const Element* w : {&x, &y}) {
              if (!w->span.window) continue;
              Element e = *w;
              if (!to_rings(e)) return result;
              joined.lo = std::min(joined.lo, e.span.lo);
              joined.hi = std::max(joined.hi, e.span.hi);
            }
          }
          x.junctions.insert(x.junctions.end(), y.junctions.begin(), y.junctions.end());
          y.alive = false;
          x.span = joined;
          merged = true;
        }
    }
    for (const Element& e : elements)
      if (e.alive)
        for (std::uint32_t j : e.junctions) sets.unite(e.junctions.front(), j);
  }
  std::unordered_map<std::uint32_t, std::size_t> index;
  for (std::uint32_t i : ok) {
    const std::uint32_t root = sets.find(i);
    auto [it, fresh] = index.emplace(root, result.clusters.size());
    if (fresh) result.clusters.emplace_back();
    Cluster& cl = result.clusters[it->second];
    cl.junctions.push_back(i);
    cl.voxel = cl.voxel == 0.0f ? junctions[i].voxel : std::min(cl.voxel, junctions[i].voxel);
  }
  for (const std::vector<Element>& elements : per_chain)
    for (const Element& e : elements)
      if (e.alive) result.clusters[index.at(sets.find(e.junctions.front()))].spans.push_back(e.span);
  return result;
}

// --- one patch ---------------------------------------------------------------------------

float wrap(float a) {
  while (a <= -kPi) a += 2.0f * kPi;
  while (a > kPi) a -= 2.0f * kPi;
  return a;
}

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t(a) << 32) | b;
}

// Which boundary (a ring plane, or a window's border) each patch vertex lies on, -1 for
// none. An edge whose two ends lie on one boundary runs along its cut: each cut is one zero
// set, split edge by edge, so no other edge joins two of its vertices.
struct CutMarks {
  std::vector<int> boundary;
  bool along(std::uint32_t a, std::uint32_t b) const { return boundary[a] >= 0 && boundary[a] == boundary[b]; }
};

// A cut: a signed distance h from a surface, and the direction that moves p off it (p - h ·
// dir is on the surface, to first order). Returns kCutHere where the surface cuts,
// kCutSign where h only tells the side (an edge from there may still be cut), 0 where h is
// not defined.
constexpr int kCutSign = 1, kCutHere = 2;
using CutField = std::function<int(glm::vec3 p, float& h, glm::vec3& dir)>;

// Where the cuts of one patch find what they may cut: cells listing the vertices in them and
// the triangles whose first vertex is in them, kept up to date as the cuts split triangles
// and add vertices. A ring's cut then visits the cells round its ring, not the whole patch:
// the aspen's trunk crowded with limbs is one patch of whole cross-sections with hundreds
// of ring cuts, each of which passed over all of its 10M triangles.
class CutIndex {
 public:
  CutIndex(const Mesh& mesh, float cell) : cell_(cell) {
    for (std::uint32_t v = 0; v < mesh.positions.size(); ++v) add_vertex(v, mesh.positions[v]);
    for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t) add_triangle(t, mesh.positions[mesh.triangles[t].x]);
  }
  void add_vertex(std::uint32_t v, glm::vec3 p) { cells_[key(cell_of(p))].vertices.push_back(v); }
  void add_triangle(std::uint32_t t, glm::vec3 first) { cells_[key(cell_of(first))].triangles.push_back(t); }
  bool same_cell(glm::vec3 a, glm::vec3 b) const { return cell_of(a) == cell_of(b); }
  // The vertices and triangles (sorted, once each) listed in the cells that meet the cube of
  // half-side r round c.
  void near(glm::vec3 c, float r, std::vector<std::uint32_t>& vertices, std::vector<std::uint32_t>& triangles) const {
    vertices.clear();
    triangles.clear();
    const glm::ivec3 lo = cell_of(c - glm::vec3(r)), hi = cell_of(c + glm::vec3(r));
    for (int x = lo.x; x <= hi.x; ++x)
      for (int y = lo.y; y <= hi.y; ++y)
        for (int z = lo.z; z <= hi.z; ++z) {
          const auto it = cells_.find(key({x, y, z}));
          if (it == cells_.end()) continue;
          vertices.insert(vertices.end(), it->second.vertices.begin(), it->second.vertices.end());
          triangles.insert(triangles.end(), it->second.triangles.begin(), it->second.triangles.end());
        }
    std::sort(vertices.begin(), vertices.end());
    std::sort(triangles.begin(), triangles.end());
    triangles.erase(std::unique(triangles.begin(), triangles.end()), triangles.end());
  }

 private:
  struct Cell {
    std::vector<std::uint32_t> vertices, triangles;
  };
  glm::ivec3 cell_of(glm::vec3 p) const { return glm::ivec3(glm::floor(p / cell_)); }
  static std::uint64_t key(glm::ivec3 c) {
    const auto part = [](int i) { return std::uint64_t(std::uint32_t(i + (1 << 20)) & 0x1fffffu); };
    return (part(c.x) << 42) | (part(c.y) << 21) | part(c.z);
  }
  float cell_;
  std::unordered_map<std::uint64_t, Cell> cells_;
};

// Splits `mesh` along the zero set of `field` where it is defined; vertices within `snap`
// of it are moved onto it first. Marks the vertices on it with `boundary`. A triangle that
// is split keeps its index for its first part; the others are added at the end.
// Where a cut can cut: a ball outside of which `field` is never kCutHere. A triangle it
// cuts has every vertex within two of the longest edges it can meet of that ball, so only
// the index's cells there are visited (a cut without a reach visits everything).
struct CutReach {
  glm::vec3 centre{0.0f};
  float radius = std::numeric_limits<float>::infinity();
};

void split_at(Mesh& mesh, CutMarks& marks, CutIndex& index, const CutField& field, int boundary, float snap,
              const CutReach& reach = {}, float longest_edge = 0.0f) {
  const std::size_t n0 = mesh.positions.size();
  const float asked = reach.radius + 2.0f * longest_edge + snap;
  const bool everywhere = !std::isfinite(asked);
  const float asked2 = everywhere ? std::numeric_limits<float>::infinity() : asked * asked;
  // The thread's arrays, kept from one cut to the next (fresh pages each time were a quarter
  // of the aspen's cutting).
  thread_local std::vector<std::uint32_t> vertices, triangles;
  thread_local std::vector<float> h;
  thread_local std::vector<char> defined;
  if (everywhere) {
    vertices.resize(n0);
    std::iota(vertices.begin(), vertices.end(), 0u);
    triangles.resize(mesh.triangles.size());
    std::iota(triangles.begin(), triangles.end(), 0u);
  } else {
    // Vertices earlier cuts snapped may be listed in the cell next to theirs.
    index.near(reach.centre, asked + 4.0f * snap, vertices, triangles);
  }
  if (h.size() < n0) h.resize(std::max(n0, 2 * h.size()), 0.0f);
  if (defined.size() < n0) defined.resize(std::max(n0, 2 * defined.size()), 0);
  for (const std::uint32_t v : vertices) {
    glm::vec3& p = mesh.positions[v];
    const glm::vec3 off = p - reach.centre;
    if (!everywhere && glm::dot(off, off) > asked2) continue;
    glm::vec3 dir;
    const int where = field(p, h[v], dir);
    if (!where) continue;
    defined[v] = 1;
    if (where == kCutHere && std::abs(h[v]) < snap) {
      p -= h[v] * dir;
      h[v] = 0.0f;
      marks.boundary[v] = boundary;
    }
  }
  std::unordered_map<std::uint64_t, std::uint32_t> cuts;
  const auto cut_vertex = [&](std::uint32_t a, std::uint32_t b) -> std::int64_t {
    if (!defined[a] || !defined[b]) return -1;
    if (!((h[a] < 0.0f && h[b] > 0.0f) || (h[a] > 0.0f && h[b] < 0.0f))) return -1;
    const float t = h[a] / (h[a] - h[b]);
    glm::vec3 q = mesh.positions[a] + t * (mesh.positions[b] - mesh.positions[a]);
    float hq;
    glm::vec3 dir;
    if (field(q, hq, dir) != kCutHere) return -1;
    const auto [it, fresh] = cuts.emplace(edge_key(a, b), std::uint32_t(mesh.positions.size()));
    if (fresh) {
      mesh.positions.push_back(q - hq * dir);
      // On the cuts both ends are on (a corner of a window).
      marks.boundary.push_back(boundary);
      index.add_vertex(it->second, mesh.positions.back());
    }
    return it->second;
  };
  for (const std::uint32_t slot : triangles) {
    const glm::uvec3 t = mesh.triangles[slot];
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
    if (n == 3) continue;
    // Two parts, each convex, split at the zero vertices.
    bool first = true;
    for (const float part_side : {-1.0f, 1.0f}) {
      std::uint32_t part[6];
      int m = 0;
      for (int i = 0; i < n; ++i)
        if (sign[i] == 0.0f || (sign[i] < 0.0f) == (part_side < 0.0f)) part[m++] = poly[i];
      for (int i = 1; i + 1 < m; ++i) {
        const glm::uvec3 piece(part[0], part[i], part[i + 1]);
        if (first) {
          first = false;
          mesh.triangles[slot] = piece;
          if (!index.same_cell(mesh.positions[piece.x], mesh.positions[t.x]))
            index.add_triangle(slot, mesh.positions[piece.x]);
        } else {
          index.add_triangle(std::uint32_t(mesh.triangles.size()), mesh.positions[piece.x]);
          mesh.triangles.push_back(piece);
        }
      }
    }
  }
  // Clean for the next cut: only what this one asked.
  for (const std::uint32_t v : vertices) defined[v] = 0, h[v] = 0.0f;
}

// A window of a chain's tube in the coordinates the cut uses: sigma, the ring index
// (fractional between two ring planes), and phi, the side index (fractional, unwrapped
// about the window's middle), with tube vertex k of ring i at exactly (i, k). The window's
// border is the loop of tube edges round its quads, counter-clockwise in (phi, sigma);
// the cut is the signed distance from it, measured along the surface (positive inside).
class WindowFrame {
 public:
  WindowFrame(const Chain& chain, const TubeMesh& tubes, const Span& w) : span_(w) {
    n_ = w.n;
    first_ = std::max(w.lo - 2, 0);
    const int last = std::min(w.hi + 2, int(chain.rings.size()) - 1);
    float arc = 0.0f;
    for (int i = first_; i <= last; ++i) {
      const TubeRing& r = chain.rings[std::size_t(i)];
      if (int(r.count) != n_) break;  // the frame ends where the sides change
      Ring f;
      f.centre = r.centre;
      f.tangent = r.tangent;
      const auto planar = [&](glm::vec3 d) { return d - glm::dot(d, r.tangent) * r.tangent; };
      f.e1 = glm::normalize(planar(tubes.mesh.positions[r.first] - r.centre));
      const glm::vec3 quarter =
          glm::normalize(planar(tubes.mesh.positions[r.first + std::uint32_t(n_ / 4)] - r.centre));
      f.sign = glm::dot(glm::cross(r.tangent, f.e1), quarter) >= 0.0f ? 1.0f : -1.0f;
      float radius = 0.0f;
      for (std::uint32_t k = 0; k < r.count; ++k)
        radius += glm::length(planar(tubes.mesh.positions[r.first + k] - r.centre));
      f.radius = radius / float(r.count);
      for (std::uint32_t k = 0; k < r.count; ++k)
        spread_ =
            std::max(spread_, std::abs(glm::length(planar(tubes.mesh.positions[r.first + k] - r.centre)) - f.radius));
      if (!rings_.empty()) arc += glm::length(r.centre - rings_.back().centre);
      f.arc = arc;
      rings_.push_back(f);
    }
    // The border: directed edges with the window on their left, chained into one loop.
    std::unordered_map<std::uint64_t, glm::ivec2> next;
    const auto key = [](glm::ivec2 v) { return (std::uint64_t(std::uint32_t(v.x)) << 32) | std::uint32_t(v.y); };
    const auto inside = [&](int column, int band) { return has_quad(span_, band, column); };
    for (std::uint32_t q : span_.quads) {
      const int band = int(q) / n_;
      int x = int(q) % n_;
      if (x < span_.k0) x += n_;  // unwrapped: k0 <= x < k1
      const int y = band;
      if (!inside(x, y - 1)) next.emplace(key({x, y}), glm::ivec2(x + 1, y));
      if (!inside(x + 1, y)) next.emplace(key({x + 1, y}), glm::ivec2(x + 1, y + 1));
      if (!inside(x, y + 1)) next.emplace(key({x + 1, y + 1}), glm::ivec2(x, y + 1));
      if (!inside(x - 1, y)) next.emplace(key({x, y + 1}), glm::ivec2(x, y));
    }
    // Start at the lowest corner of the lowest band, as the rectangle did (lo, k0).
    glm::ivec2 start(std::numeric_limits<int>::max(), std::numeric_limits<int>::max());
    for (const auto& [k, to] : next) {
      (void)to;
      const glm::ivec2 v(int(k >> 32), int(k & 0xFFFFFFFFu));
      if (v.y < start.y || (v.y == start.y && v.x < start.x)) start = v;
    }
    for (glm::ivec2 v = start; border_.size() <= next.size();) {
      border_.push_back(v);
      const auto it = next.find(key(v));
      if (it == next.end()) break;
      v = it->second;
      if (v == start) break;
    }
    closed_ = border_.size() == next.size();
  }

  struct Coords {
    float sigma = 0.0f, phi = 0.0f;
    float rho = 0.0f, radius = 0.0f;  // distance from the axis, and the tube's radius there
    float arc = 0.0f;                 // along the chain's ring centres from the frame's first ring
    glm::vec3 around{0.0f};           // unit direction of growing phi
    glm::vec3 tangent{0.0f};          // unit direction of growing sigma
  };
  bool coords(glm::vec3 p, Coords& c) const {
    float best = std::numeric_limits<float>::max();
    bool found = false;
    for (std::size_t i = 0; i + 1 < rings_.size(); ++i) {
      const Ring &a = rings_[i], &b = rings_[i + 1];
      const float ha = glm::dot(p - a.centre, a.tangent), hb = glm::dot(p - b.centre, b.tangent);
      if (!(ha >= 0.0f && hb < 0.0f)) continue;
      const float t = ha / (ha - hb);
      const glm::vec3 centre = glm::mix(a.centre, b.centre, t);
      const float d = glm::length(p - centre);
      if (d >= best) continue;
      best = d;
      found = true;
      const glm::vec3 tangent = glm::normalize(glm::mix(a.tangent, b.tangent, t));
      glm::vec3 e1 = glm::mix(a.e1, b.e1, t);
      e1 = glm::normalize(e1 - glm::dot(e1, tangent) * tangent);
      const glm::vec3 e2 = a.sign * glm::cross(tangent, e1);
      glm::vec3 r = p - centre;
      r -= glm::dot(r, tangent) * tangent;
      c.sigma = float(first_ + int(i)) + t;
      c.rho = glm::length(r);
      c.radius = glm::mix(a.radius, b.radius, t);
      c.arc = glm::mix(a.arc, b.arc, t);
      c.tangent = tangent;
      const float angle = std::atan2(glm::dot(r, e2), glm::dot(r, e1));
      const float middle = 0.5f * float(span_.k0 + span_.k1);
      const float middle_angle = 2.0f * kPi * middle / float(n_);
      c.phi = middle + wrap(angle - middle_angle) * float(n_) / (2.0f * kPi);
      c.around = c.rho > 0.0f ? a.sign * glm::cross(tangent, r / c.rho) : glm::vec3(0.0f);
    }
    return found;
  }

  // The border edge nearest p (in metres along the surface), how far along it (0..1), the
  // distance and the direction (around, along) from that point to p.
  struct Nearest {
    std::size_t edge = 0;
    float t = 0.0f, distance = 0.0f;
    glm::vec2 away{0.0f};
  };
  Nearest nearest(const Coords& c) const {
    Nearest best;
    best.distance = std::numeric_limits<float>::max();
    const float per_side = 2.0f * kPi * c.radius / float(n_);
    const auto metric = [&](glm::ivec2 v) { return glm::vec2((float(v.x) - c.phi) * per_side, ring_arc(v.y) - c.arc); };
    for (std::size_t e = 0; e < border_.size(); ++e) {
      const glm::vec2 a = metric(border_[e]), b = metric(border_[(e + 1) % border_.size()]);
      const glm::vec2 ab = b - a;
      const float len2 = glm::dot(ab, ab);
      const float t = len2 > 0.0f ? std::clamp(-glm::dot(a, ab) / len2, 0.0f, 1.0f) : 0.0f;
      const glm::vec2 q = a + t * ab;  // nearest point, relative to p
      const float d = glm::length(q);
      if (d < best.distance) {
        best.edge = e, best.t = t, best.distance = d;
        best.away = d > 0.0f ? -q / d : glm::normalize(glm::vec2(-ab.y, ab.x));
      }
    }
    return best;
  }

  bool inside(const Coords& c) const { return has_quad(span_, int(std::floor(c.sigma)), int(std::floor(c.phi))); }

  // The cut: defined near the tube's surface (within `reach` of it, lobes aside) round the
  // window's rectangle and one quad beyond. Only there: further out, a child rising from the
  // window would be cut where it passes over the border (a window only a little taller than
  // its child, between rings close together, has its border right under the child).
  CutField field(float reach) const {
    return [this, reach](glm::vec3 p, float& h, glm::vec3& dir) {
      Coords c;
      if (!coords(p, c) || std::abs(c.rho - c.radius) > reach + spread_) return 0;
      if (c.sigma < float(span_.lo) - 1.0f || c.sigma > float(span_.hi) + 1.0f || c.phi < float(span_.k0) - 1.0f ||
          c.phi > float(span_.k1) + 1.0f)
        return 0;
      const Nearest near = nearest(c);
      const bool in = inside(c);
      h = in ? near.distance : -near.distance;
      // Towards growing h: away from the border inside, towards it outside.
      const glm::vec2 g = in ? near.away : -near.away;
      dir = g.x * c.around + g.y * c.tangent;
      const float len = glm::length(dir);
      dir = len > 0.0f ? dir / len : c.tangent;
      return kCutHere;
    };
  }

  // Position along the border, in edges from its first vertex.
  float border_position(glm::vec3 p) const {
    Coords c;
    if (!coords(p, c)) return 0.0f;
    const Nearest near = nearest(c);
    return float(near.edge) + near.t;
  }
  std::size_t border_size() const { return border_.size(); }
  glm::ivec2 border_vertex(std::size_t i) const { return border_[i]; }  // (side, ring)
  // Whether the frame covers the window and one ring beyond each end, and the border closes.
  bool complete() const {
    return closed_ && border_.size() >= 4 && first_ <= std::max(span_.lo - 1, 0) &&
           first_ + int(rings_.size()) - 1 >= span_.hi + 1;
  }

 private:
  float ring_arc(int ring) const {
    const int i = std::clamp(ring - first_, 0, int(rings_.size()) - 1);
    return rings_[std::size_t(i)].arc;
  }
  struct Ring {
    glm::vec3 centre, tangent, e1;
    float sign = 1.0f;
    float radius = 0.0f;
    float arc = 0.0f;
  };
  Span span_;
  int n_ = 0, first_ = 0;
  float spread_ = 0.0f;  // largest distance of a ring vertex from its ring's mean radius (lobes)
  std::vector<Ring> rings_;
  std::vector<glm::ivec2> border_;
  bool closed_ = false;
};

// Angle of p about the ring's axis, in the ring's plane basis.
struct RingAngle {
  glm::vec3 centre{0.0f}, e1{1.0f, 0.0f, 0.0f}, e2{0.0f, 1.0f, 0.0f};
  float operator()(glm::vec3 p) const {
    const glm::vec3 d = p - centre;
    return std::atan2(glm::dot(d, e2), glm::dot(d, e1));
  }
};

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

// One loop where a patch meets the tubes: a span's end ring, or a window's border. Both
// sides of it are parametrised by one angle round it: about the ring's axis, or 2π times
// the position along the window's border over its length.
struct Boundary {
  std::uint32_t chain = 0;
  RingAngle angle;  // an end ring: the angle about its axis
  const WindowFrame* window = nullptr;
  std::vector<std::uint32_t> cycle;  // tube vertices in order round the loop
  std::vector<float> cycle_angle;    // their angles, non-decreasing from 0 for a window

  float angle_of(glm::vec3 p) const {
    if (!window) return angle(p);
    return wrap(2.0f * kPi * window->border_position(p) / float(window->border_size()));
  }
  // The point of the tube's border at angle a (a window: between its cycle vertices).
  glm::vec3 border_at(const std::vector<glm::vec3>& tube_positions, float a) const {
    float t = a < 0.0f ? a + 2.0f * kPi : a;
    const std::size_t m = cycle.size();
    std::size_t i = std::size_t(std::upper_bound(cycle_angle.begin(), cycle_angle.end(), t) - cycle_angle.begin());
    i = i == 0 ? 0 : i - 1;
    const float t0 = cycle_angle[i], t1 = i + 1 < m ? cycle_angle[i + 1] : 2.0f * kPi;
    const float f = t1 > t0 ? std::clamp((t - t0) / (t1 - t0), 0.0f, 1.0f) : 0.0f;
    return glm::mix(tube_positions[cycle[i]], tube_positions[cycle[(i + 1) % m]], f);
  }
};

// The cut loop should turn monotonically round its boundary, but the fitted surface
// wobbles by a few hundredths of a voxel along it, and two neighbouring points can come in
// the wrong order. Such pairs are moved apart along the loop (an end ring's within its
// plane, keeping their distance from the axis; a window's along its border), never by more
// than `max_move`; returns false if that is not enough.
bool make_loop_monotone(const Boundary& boundary, const std::vector<glm::vec3>& tube_positions,
                        const std::vector<std::uint32_t>& loop, Mesh& mesh, float max_move) {
  const std::size_t n = loop.size();
  if (n < 3) return false;
  std::vector<float> theta(n);
  for (std::size_t i = 0; i < n; ++i) theta[i] = boundary.angle_of(mesh.positions[loop[i]]);
  float total = 0.0f;
  for (std::size_t i = 0; i < n; ++i) total += wrap(theta[(i + 1) % n] - theta[i]);
  const float dir = total > 0.0f ? 1.0f : -1.0f;
  // Unwrapped along the loop, in the direction it turns, from just after its longest step
  // (the place least likely to turn back).
  std::size_t start = 0;
  float longest = -std::numeric_limits<float>::max();
  for (std::size_t i = 0; i < n; ++i) {
    const float step = dir * wrap(theta[(i + 1) % n] - theta[i]);
    if (step > longest) longest = step, start = (i + 1) % n;
  }
  const auto at = [&](std::size_t j) { return (start + j) % n; };
  std::vector<float> t(n, 0.0f);  // t[j]: of loop vertex at(j)
  for (std::size_t j = 1; j < n; ++j) t[j] = t[j - 1] + dir * wrap(theta[at(j)] - theta[at(j - 1)]);
  const float full = 2.0f * kPi;
  const std::vector<float> before = t;
  // The nearest non-decreasing sequence (pool adjacent violators), then strictly increasing
  // by a tiny step, and still short of a full turn.
  const float gap = 1e-4f;
  std::vector<float> value;
  std::vector<std::size_t> weight;
  for (std::size_t i = 0; i < n; ++i) {
    value.push_back(t[i]);
    weight.push_back(1);
    while (value.size() > 1 && value[value.size() - 2] > value.back()) {
      const std::size_t w = weight[weight.size() - 2] + weight.back();
      const float v =
          (value[value.size() - 2] * float(weight[weight.size() - 2]) + value.back() * float(weight.back())) / float(w);
      value.pop_back(), weight.pop_back();
      value.back() = v, weight.back() = w;
    }
  }
  for (std::size_t b = 0, i = 0; b < value.size(); ++b)
    for (std::size_t k = 0; k < weight[b]; ++k) t[i++] = value[b];
  for (std::size_t i = 1; i < n; ++i) t[i] = std::max(t[i], t[i - 1] + gap);
  if (t[n - 1] >= t[0] + full - gap) return false;
  for (std::size_t i = 0; i < n; ++i) {
    if (t[i] == before[i]) continue;
    glm::vec3& p = mesh.positions[loop[at(i)]];
    const float old_angle = theta[at(0)] + dir * before[i], new_angle = theta[at(0)] + dir * t[i];
    glm::vec3 moved;
    if (boundary.window) {
      moved =
          p + boundary.border_at(tube_positions, wrap(new_angle)) - boundary.border_at(tube_positions, wrap(old_angle));
    } else {
      const RingAngle& angle = boundary.angle;
      const glm::vec3 d = p - angle.centre;
      const float x = glm::dot(d, angle.e1), y = glm::dot(d, angle.e2);
      const float r = std::sqrt(x * x + y * y);
      moved = p + (r * std::cos(new_angle) - x) * angle.e1 + (r * std::sin(new_angle) - y) * angle.e2;
    }
    if (glm::length(moved - p) > max_move) return false;
    p = moved;
  }
  return true;
}

class PatchBuilder {
 public:
  PatchBuilder(const Tree& tree, const BranchUnion& global, const std::vector<Chain>& chains, const TubeMesh& tubes,
               const std::vector<float>& vertex_s, const std::vector<std::vector<std::uint32_t>>& tube_edge_triangles,
               const std::vector<std::uint32_t>& chain_of_branch, const WholeTreeHeroOptions& options)
      : tree_(tree),
        global_(global),
        chains_(chains),
        tubes_(tubes),
        vertex_s_(vertex_s),
        edge_triangles_(tube_edge_triangles),
        chain_of_branch_(chain_of_branch),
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
    std::vector<WindowFrame> frames;
    frames.reserve(cluster.spans.size());
    for (const Span& span : cluster.spans)
      if (span.window) {
        frames.emplace_back(chains_[span.chain], tubes_, span);
        if (!frames.back().complete()) return failed("a window without the rings around it");
      }
    BrickIndex index = build_brick_index(local, fillets, raster.band_voxels, nullptr);
    if (!frames.empty()) index = clip_to_windows(cluster, local, index, voxel);
    const SparseDistanceField field = rasterize(local, fillets, index, raster);
    patch.band_voxels = field.active_voxels();
    Mesh raw = extract_surface(field, nullptr);
    RepairOptions repair;
    repair.keep_largest_component = true;
    if (!frames.empty()) {
      // Where the bricks were left out the band ends in walls that are not the union's
      // surface: they go before the fit (which would chase them), leaving an open surface
      // whose winding volumeToMesh already made outward.
      std::vector<char> on_surface(raw.positions.size());
      for (std::size_t v = 0; v < raw.positions.size(); ++v)
        on_surface[v] = std::abs(indexed_distance(local, fillets, index, raw.positions[v])) < voxel;
      std::erase_if(raw.triangles,
                    [&](const glm::uvec3& t) { return !on_surface[t.x] || !on_surface[t.y] || !on_surface[t.z]; });
      repair.orient_outward = false;
    }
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

    // Cut at the spans' end rings and round the windows.
    std::vector<Boundary> boundaries;
    CutMarks marks{std::vector<int>(mesh.positions.size(), -1)};
    const float snap = 0.2f * voxel;
    // A cut's new edges lie in the triangles it splits, no longer than their longest, and a
    // snap moves a vertex by less than `snap`: the extracted mesh's longest edge and two
    // voxels bound every edge a ring cut meets (a window's cut, whose reach is not a ball,
    // asks every vertex).
    float longest_edge = 0.0f;
    for (const glm::uvec3& t : mesh.triangles)
      for (int c = 0; c < 3; ++c)
        longest_edge = std::max(longest_edge, glm::length(mesh.positions[t[c]] - mesh.positions[t[(c + 1) % 3]]));
    longest_edge += 2.0f * voxel;
    CutIndex cut_index(mesh, std::max(4.0f * voxel, longest_edge));
    std::size_t next_frame = 0;
    for (const Span& span : cluster.spans) {
      const Chain& chain = chains_[span.chain];
      if (span.window) {
        const WindowFrame& frame = frames[next_frame++];
        Boundary b;
        b.chain = span.chain;
        b.window = &frame;
        for (std::size_t j = 0; j < frame.border_size(); ++j) {
          const glm::ivec2 v = frame.border_vertex(j);
          const TubeRing& r = chain.rings[std::size_t(v.y)];
          b.cycle.push_back(r.first + std::uint32_t(((v.x % int(r.count)) + int(r.count)) % int(r.count)));
          b.cycle_angle.push_back(2.0f * kPi * float(j) / float(frame.border_size()));
        }
        const int id = int(boundaries.size());
        boundaries.push_back(std::move(b));
        split_at(mesh, marks, cut_index, frame.field(kWindowCutReachVoxels * voxel), id, snap);
        continue;
      }
      for (const int ring_index : {span.lo, span.hi}) {
        if (ring_index < 0 || ring_index >= int(chain.rings.size())) continue;
        const TubeRing& r = chain.rings[std::size_t(ring_index)];
        Boundary b;
        b.chain = span.chain;
        b.angle = ring_angle(r, tubes_.mesh.positions[r.first]);
        for (std::uint32_t k = 0; k < r.count; ++k) {
          b.cycle.push_back(r.first + k);
          b.cycle_angle.push_back(b.angle(tubes_.mesh.positions[r.first + k]));
        }
        const int id = int(boundaries.size());
        boundaries.push_back(std::move(b));
        // Away from the patch: back along the chain at its low end, on at its high end.
        const glm::vec3 normal = ring_index == span.lo ? -r.tangent : r.tangent;
        const glm::vec3 centre = r.centre;
        const float disk = 1.25f * r.radius;
        const CutField plane = [centre, normal, disk](glm::vec3 p, float& h, glm::vec3& dir) {
          const glm::vec3 d = p - centre;
          h = glm::dot(d, normal);
          dir = normal;
          return glm::length(d - h * normal) <= disk ? kCutHere : kCutSign;
        };
        split_at(mesh, marks, cut_index, plane, id, snap, CutReach{centre, disk}, longest_edge);
      }
    }

    // Keep what is reached from the first junction without crossing a cut loop.
    std::vector<char> keep = reachable(mesh, marks, junctions[cluster.junctions.front()], voxel, !frames.empty());
    std::vector<glm::uvec3> kept;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
      if (keep[t]) kept.push_back(mesh.triangles[t]);
    mesh.triangles = std::move(kept);
    patch.extracted_faces = mesh.triangles.size();
    if (options_.patch_tolerance_voxels > 0.0f) {
      DecimateOptions simplify;
      simplify.max_error = double(options_.patch_tolerance_voxels * voxel);
      simplify.max_normal_cone_degrees = options_.patch_normal_cone_degrees;
      simplify.keep_boundary = true;  // the cut loops are zipped to the tubes as they are
      simplify.max_attempts = 3;
      simplify.retry_shrink = 0.5;
      simplify.piece_faces = options_.patch_piece_faces;
      decimate_keeping_indices(mesh, simplify);
    }
    patch.faces = mesh.triangles.size();

    // Boundary loops: one per boundary, on its cuts.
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
    std::vector<std::vector<std::uint32_t>> loop_of(boundaries.size());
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
      const int id = marks.boundary[loop.front()];
      if (id < 0) return failed("a boundary off the cuts");
      for (std::uint32_t v : loop)
        if (marks.boundary[v] != id) return failed("a loop on two cuts");
      if (!loop_of[static_cast<std::size_t>(id)].empty()) return failed("two loops on one cut");
      loop_of[static_cast<std::size_t>(id)] = std::move(loop);
    }
    for (const auto& loop : loop_of)
      if (loop.size() < 3) return failed("a cut without its loop");
    {
      // The patch must be a sphere with one hole per cut loop (Euler characteristic 2 minus
      // the loops): zipped to the tubes of a tree of chains it then adds no handle. Where
      // two of its branches touch each other beyond their junctions it has a handle of its
      // own, and the hero would have genus 1.
      std::vector<char> used(mesh.positions.size(), 0);
      std::int64_t vertices = 0;
      for (const glm::uvec3& t : mesh.triangles)
        for (int c = 0; c < 3; ++c)
          if (!used[t[c]]) used[t[c]] = 1, ++vertices;
      const auto faces = std::int64_t(mesh.triangles.size());
      const std::int64_t edges = (3 * faces + std::int64_t(next.size())) / 2;
      const std::int64_t euler = vertices - edges + faces;
      if (euler != 2 - std::int64_t(loop_of.size())) return failed("a handle (two of its branches touch)");
    }

    // Tube triangles inside the spans go.
    std::vector<char> removed_tube(tubes_.mesh.triangles.size(), 0);
    for (const Span& span : cluster.spans) {
      const Chain& chain = chains_[span.chain];
      const TubePiece& piece = tubes_.pieces[span.chain];
      const float lo = ring_s(chain, span.lo, true), hi = ring_s(chain, span.hi, false);
      // A window's: the triangles of its quads. A tube vertex's ring and side.
      const auto ring_side = [&](std::uint32_t v, int& ring, int& side) {
        const auto it = std::upper_bound(chain.rings.begin(), chain.rings.end(), v,
                                         [](std::uint32_t x, const TubeRing& r) { return x < r.first; });
        if (it == chain.rings.begin()) return false;
        const TubeRing& r = *(it - 1);
        if (v >= r.first + r.count) return false;
        ring = int(it - chain.rings.begin()) - 1;
        side = int(v - r.first);
        return true;
      };
      const auto in_window = [&](const glm::uvec3& tri) {
        int rings[3], sides[3];
        for (int c = 0; c < 3; ++c)
          if (!ring_side(tri[c], rings[c], sides[c])) return false;
        const int band = std::min({rings[0], rings[1], rings[2]});
        if (std::max({rings[0], rings[1], rings[2]}) != band + 1) return false;
        const int lo_side = std::min({sides[0], sides[1], sides[2]}),
                  hi_side = std::max({sides[0], sides[1], sides[2]});
        const int column = hi_side - lo_side > 1 ? hi_side : lo_side;  // across the seam: column n - 1
        return has_quad(span, band, column);
      };
      for (std::uint32_t t = piece.first_triangle; t < piece.first_triangle + piece.triangle_count; ++t) {
        const glm::uvec3& tri = tubes_.mesh.triangles[t];
        bool inside = true;
        if (span.window)
          inside = in_window(tri);
        else
          for (int c = 0; c < 3 && inside; ++c) inside = vertex_s_[tri[c]] >= lo && vertex_s_[tri[c]] <= hi;
        if (inside) {
          removed_tube[t] = 1;
          patch.removed_tube_triangles.push_back(t);
        }
      }
    }

    // Zip each loop with its boundary's tube vertices.
    std::vector<std::uint32_t> replaced(mesh.positions.size(), UINT32_MAX);  // own vertex -> tube vertex
    std::vector<std::vector<std::pair<std::uint64_t, std::vector<std::uint32_t>>>> patch_inserts(boundaries.size());
    for (std::size_t c = 0; c < boundaries.size(); ++c)
      if (!make_loop_monotone(boundaries[c], tubes_.mesh.positions, loop_of[c], mesh, 0.5f * voxel))
        return failed("a loop that turns back");
    for (std::size_t c = 0; c < boundaries.size(); ++c) {
      if (const char* why =
              zip(boundaries[c], loop_of[c], mesh, removed_tube, replaced, patch, voxel, patch_inserts[c]))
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
    // Each vertex's branch: that of the piece nearest to it, the first of the pieces in
    // order on a tie. Its brick lists, in order, every piece within the band less the
    // brick's diagonal of it (two voxels at least); a vertex nearer than half the band to
    // one of them has its nearest piece among them. The others look at every piece (in a
    // patch of whole cross-sections, hundreds).
    patch.branch.resize(patch.positions.size());
    const auto distance_to = [&](const ShapePiece& piece, glm::vec3 p) {
      return std::abs(
          piece_distance(piece, local.shapes[static_cast<std::size_t>(local.shape_of_branch[piece.branch])], p));
    };
    tbb::parallel_for(std::size_t{0}, patch.positions.size(), [&](std::size_t v) {
      const glm::vec3 p = patch.positions[v];
      float best = std::numeric_limits<float>::max();
      for (const std::uint32_t entry : brick_entries(index, p)) {
        if (entry & BrickIndex::kFilletEntry) continue;
        const float d = distance_to(local.pieces[entry], p);
        if (d < best) best = d, patch.branch[v] = local.pieces[entry].branch;
      }
      if (best < 0.5f * index.band) return;
      best = std::numeric_limits<float>::max();
      for (const ShapePiece& piece : local.pieces) {
        const float d = distance_to(piece, p);
        if (d < best) best = d, patch.branch[v] = piece.branch;
      }
    });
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

  // Which bricks a patch with windows needs: those of the pieces not on a windowed chain
  // (the children, whole cross-sections), and those within reach of a window's quads and
  // of the quads next to them.
  BrickIndex clip_to_windows(const Cluster& cluster, const BranchUnion& local, const BrickIndex& index,
                             float voxel) const {
    std::vector<char> windowed(chains_.size(), 0);
    std::vector<glm::vec3> samples;
    const float spacing = 4.0f * voxel;
    for (const Span& span : cluster.spans) {
      if (!span.window) continue;
      windowed[span.chain] = 1;
      const Chain& chain = chains_[span.chain];
      const auto vertex = [&](int ring, int side) {
        const TubeRing& r = chain.rings[std::size_t(ring)];
        const int n = int(r.count);
        return tubes_.mesh.positions[r.first + std::uint32_t((side % n + n) % n)];
      };
      // The window's quads and those next to them (corners included).
      std::vector<std::uint32_t> sampled;
      for (std::uint32_t q : span.quads)
        for (int db = -1; db <= 1; ++db)
          for (int dc = -1; dc <= 1; ++dc) {
            const int band = int(q) / span.n + db, column = ((int(q) % span.n + dc) % span.n + span.n) % span.n;
            if (band >= 0 && band + 1 < int(chain.rings.size()))
              sampled.push_back(std::uint32_t(band * span.n + column));
          }
      std::sort(sampled.begin(), sampled.end());
      sampled.erase(std::unique(sampled.begin(), sampled.end()), sampled.end());
      for (std::uint32_t q : sampled) {
        const int i = int(q) / span.n, k = int(q) % span.n;
        const glm::vec3 c00 = vertex(i, k), c01 = vertex(i, k + 1), c10 = vertex(i + 1, k), c11 = vertex(i + 1, k + 1);
        const float around = std::max(glm::length(c01 - c00), glm::length(c11 - c10));
        const float along = std::max(glm::length(c10 - c00), glm::length(c11 - c01));
        const int na = std::max(1, int(std::ceil(around / spacing)));
        const int nl = std::max(1, int(std::ceil(along / spacing)));
        for (int a = 0; a <= nl; ++a)
          for (int b = 0; b <= na; ++b) {
            const float s = float(a) / float(nl), t = float(b) / float(na);
            const glm::vec3 p = glm::mix(glm::mix(c00, c01, t), glm::mix(c10, c11, t), s);
            samples.push_back(p);
          }
      }
    }
    const float reach = spacing + (options_.band_voxels + 2.0f) * voxel;
    return keep_bricks(index, [&](std::size_t brick, glm::vec3 lo, glm::vec3 hi) {
      for (std::uint32_t e = index.offsets[brick]; e < index.offsets[brick + 1]; ++e) {
        const std::uint32_t entry = index.entries[e];
        // A fillet's bricks stay: in the crease of a thick child its surface stands farther
        // from both pieces (and from the window's samples on the parent) than a band, and a
        // brick left out there leaves a hole in the patch, inside its cut loops.
        if (entry & BrickIndex::kFilletEntry) return true;
        if (!windowed[chain_of_branch_[local.pieces[entry].branch]]) return true;
      }
      for (const glm::vec3& q : samples) {
        const glm::vec3 outside = glm::max(glm::max(lo - q, q - hi), glm::vec3(0.0f));
        if (glm::dot(outside, outside) <= reach * reach) return true;
      }
      return false;
    });
  }

  // The triangles reached from just inside the first junction child's end ring without
  // crossing a cut loop.
  std::vector<char> reachable(const Mesh& mesh, const CutMarks& marks, const Junction& seed_junction, float voxel,
                              bool windowed) const {
    // The child's base on its parent's axis: its nearest surface is the junction's, where
    // the patch holds whole cross-sections. A windowed patch holds only a strip of the
    // parent round the window, as near that point as the junction: there the seed is on
    // the child's surface, two voxels (at most half a ring spacing) back from its end ring.
    const Chain& child = chains_[seed_junction.child_chain];
    glm::vec3 seed = global_.pieces[child.pieces.front()].a;
    if (windowed && seed_junction.child.hi >= int(child.rings.size())) {
      // The child is in the patch to its tip (no ring of it stands clear, or it has none but
      // its base and tip): its tip is on its surface, and it is the patch's.
      const ShapePiece& last = global_.pieces[child.pieces.back()];
      const glm::vec3 axis = last.b - last.a;
      const float length = glm::length(axis);
      seed = last.b + (length > 0.0f ? last.rb / length : 0.0f) * axis;
    } else if (windowed) {
      const int end = std::clamp(seed_junction.child.hi, 1, int(child.rings.size()) - 1);
      const TubeRing& ring = child.rings[std::size_t(end)];
      const glm::vec3 back = ring.centre - child.rings[std::size_t(end - 1)].centre;
      const float spacing = glm::length(back);
      seed = tubes_.mesh.positions[ring.first] -
             (spacing > 0.0f ? std::min(2.0f * voxel, 0.5f * spacing) / spacing : 0.0f) * back;
    }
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
    // The triangles round each vertex (a triangle across edge ab is round a and has b).
    const VertexTriangles round = vertex_triangles(mesh);
    std::vector<std::uint32_t> stack{std::uint32_t(start)};
    keep[start] = 1;
    while (!stack.empty()) {
      const std::uint32_t t = stack.back();
      stack.pop_back();
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t a = mesh.triangles[t][c], b = mesh.triangles[t][(c + 1) % 3];
        if (marks.along(a, b)) continue;  // a cut loop
        for (std::uint32_t k = round.offsets[a]; k < round.offsets[a + 1]; ++k) {
          const std::uint32_t o = round.triangles[k];
          const glm::uvec3& u = mesh.triangles[o];
          if (!keep[o] && (u.x == b || u.y == b || u.z == b)) keep[o] = 1, stack.push_back(o);
        }
      }
    }
    return keep;
  }

  // Merges a patch loop with its boundary's tube vertices (see whole_tree_hero.h, step 5).
  const char* zip(const Boundary& boundary, const std::vector<std::uint32_t>& loop, const Mesh& mesh,
                  const std::vector<char>& removed_tube, std::vector<std::uint32_t>& replaced, Patch& patch,
                  float voxel, std::vector<std::pair<std::uint64_t, std::vector<std::uint32_t>>>& patch_inserts) const {
    const std::vector<std::uint32_t>& cycle = boundary.cycle;
    const std::uint32_t n = std::uint32_t(cycle.size());
    std::vector<float> tube_angle(n);
    for (std::uint32_t i = 0; i < n; ++i) tube_angle[i] = wrap(boundary.cycle_angle[i]);
    std::vector<float> loop_angle(loop.size());
    for (std::size_t i = 0; i < loop.size(); ++i) loop_angle[i] = boundary.angle_of(mesh.positions[loop[i]]);
    // The loop must turn once round the boundary, monotonically.
    float turned = 0.0f;
    for (std::size_t i = 0; i < loop.size(); ++i) {
      const float step = wrap(loop_angle[(i + 1) % loop.size()] - loop_angle[i]);
      if (i > 0 && (step > 0.0f) != (turned > 0.0f)) return "a loop that turns back";
      if (step == 0.0f) return "a loop that turns back";
      turned += step;
    }
    if (std::abs(std::abs(turned) - 2.0f * kPi) > 0.1f) return "a loop that does not go once round";

    // Loop vertices within a fraction of a voxel of a tube vertex (and nearest it round the
    // loop) become that vertex.
    std::vector<int> common_of_tube(n, -1);
    for (std::uint32_t i = 0; i < n; ++i) {
      std::size_t best = 0;
      float best_d = std::numeric_limits<float>::max();
      for (std::size_t k = 0; k < loop.size(); ++k) {
        const float d = std::abs(wrap(loop_angle[k] - tube_angle[i]));
        if (d < best_d) best_d = d, best = k;
      }
      if (glm::length(mesh.positions[loop[best]] - tubes_.mesh.positions[cycle[i]]) < 0.3f * voxel &&
          replaced[loop[best]] == UINT32_MAX) {
        replaced[loop[best]] = cycle[i];
        common_of_tube[i] = int(best);
      }
    }
    const auto between = [](float a, float b, float x, float dir) {
      const float span = wrap((b - a) * dir);
      const float at = wrap((x - a) * dir);
      return at > 0.0f && at < span && span > 0.0f;
    };
    const float loop_dir = turned > 0.0f ? 1.0f : -1.0f;
    // Tube vertices inserted into the loop's edges.
    for (std::size_t k = 0; k < loop.size(); ++k) {
      const std::uint32_t a = loop[k], b = loop[(k + 1) % loop.size()];
      std::vector<std::pair<float, std::uint32_t>> points;
      for (std::uint32_t i = 0; i < n; ++i) {
        if (common_of_tube[i] >= 0) continue;
        if (between(loop_angle[k], loop_angle[(k + 1) % loop.size()], tube_angle[i], loop_dir))
          points.emplace_back(wrap((tube_angle[i] - loop_angle[k]) * loop_dir), kTubeVertex | cycle[i]);
      }
      if (points.empty()) continue;
      std::sort(points.begin(), points.end());
      std::vector<std::uint32_t> ids;
      for (const auto& p : points) ids.push_back(p.second);
      patch_inserts.emplace_back((std::uint64_t(a) << 32) | b, std::move(ids));
    }
    // Loop vertices inserted into the border's edges, in the tube triangle that stays.
    struct EdgeInsert {
      std::uint32_t triangle, from, to;  // the edge from -> to as the triangle runs it
      std::vector<std::uint32_t> ids;    // loop vertices on it, from `from` on
    };
    std::vector<EdgeInsert> inserts;
    std::vector<char> is_common(loop.size(), 0);
    for (int c : common_of_tube)
      if (c >= 0) is_common[static_cast<std::size_t>(c)] = 1;
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t a = cycle[i], b = cycle[(i + 1) % n];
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
      if (found < 0) return "a border edge without its tube triangle";
      const std::uint32_t from = forward ? a : b, to = forward ? b : a;
      const float af = forward ? tube_angle[i] : tube_angle[(i + 1) % n];
      const float at = forward ? tube_angle[(i + 1) % n] : tube_angle[i];
      const float dir = wrap(at - af) > 0.0f ? 1.0f : -1.0f;
      std::vector<std::pair<float, std::uint32_t>> points;
      for (std::size_t k = 0; k < loop.size(); ++k) {
        if (is_common[k]) continue;
        if (between(af, at, loop_angle[k], dir)) points.emplace_back(wrap((loop_angle[k] - af) * dir), loop[k]);
      }
      if (points.empty()) continue;
      std::sort(points.begin(), points.end());
      EdgeInsert insert{std::uint32_t(found), from, to, {}};
      for (const auto& p : points) insert.ids.push_back(p.second);  // own vertices, made global later
      inserts.push_back(std::move(insert));
    }
    // A kept triangle with a border edge becomes a fan from its third corner (a window is
    // a rectangle: no triangle outside it has two).
    std::sort(inserts.begin(), inserts.end(),
              [](const EdgeInsert& a, const EdgeInsert& b) { return a.triangle < b.triangle; });
    for (std::size_t i = 0; i < inserts.size();) {
      std::size_t e = i + 1;
      while (e < inserts.size() && inserts[e].triangle == inserts[i].triangle) ++e;
      const glm::uvec3& tri = tubes_.mesh.triangles[inserts[i].triangle];
      patch.removed_tube_triangles.push_back(inserts[i].triangle);
      if (e - i == 1) {
        const EdgeInsert& in = inserts[i];
        std::uint32_t x = 0;
        for (int c = 0; c < 3; ++c)
          if (tri[c] != in.from && tri[c] != in.to) x = tri[c];
        std::uint32_t prev = kTubeVertex | in.from;
        for (std::uint32_t q : in.ids) {
          patch.tube_fans.emplace_back(prev, q, kTubeVertex | x);
          prev = q;
        }
        patch.tube_fans.emplace_back(prev, kTubeVertex | in.to, kTubeVertex | x);
      } else {
        return "a tube triangle with two border edges";
      }
      i = e;
    }
    return nullptr;
  }

  const Tree& tree_;
  const BranchUnion& global_;
  const std::vector<Chain>& chains_;
  const TubeMesh& tubes_;
  const std::vector<float>& vertex_s_;
  const std::vector<std::vector<std::uint32_t>>& edge_triangles_;
  const std::vector<std::uint32_t>& chain_of_branch_;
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

namespace detail {

HeroMesh single_stem_whole_tree_hero(const Tree& tree, const WholeTreeHeroOptions& options) {
  HeroMesh result;
  HeroMeshSummary& summary = result.summary;
  const Progress* progress = options.progress;
  if (!(options.window_ring_spacing >= 0.0f) || !std::isfinite(options.window_ring_spacing) ||
      !(options.window_ring_reach >= 0.0f) || !std::isfinite(options.window_ring_reach))
    throw InvalidParameter("fillet: the window ring spacing and reach must be non-negative numbers of child radii");
  if (!(options.voxels_per_radius >= 1.0f) || !std::isfinite(options.voxels_per_radius))
    throw InvalidParameter("fillet: voxels per child radius must be at least 1, got " +
                           std::to_string(options.voxels_per_radius));
  if (options.tube_sides < 3 || options.tube_sides > 96)
    throw InvalidParameter("fillet: tube sides must be in 3..96, got " + std::to_string(options.tube_sides));
  if (!(options.patch_tolerance_voxels >= 0.0f) || !std::isfinite(options.patch_tolerance_voxels) ||
      !(options.patch_normal_cone_degrees > 0.0f) || !(options.patch_normal_cone_degrees <= 180.0f))
    throw InvalidParameter(
        "fillet: the patch tolerance must be a non-negative number of voxels and its normal cone "
        "in (0, 180] degrees, got " +
        std::to_string(options.patch_tolerance_voxels) + " and " + std::to_string(options.patch_normal_cone_degrees));
  const float r_hero = hero_min_radius(tree, options);
  summary.hero_min_radius = r_hero;
  auto stage_start = std::chrono::steady_clock::now();
  const auto stage = [&](const char* name) {
    summary.stages.push_back({name, seconds_since(stage_start), peak_resident_bytes()});
    stage_start = std::chrono::steady_clock::now();
  };

  // 1. Shapes: whole branches from the limit up.
  report_progress(progress, "shapes", 0.0);
  BranchUnionOptions shape_options;
  shape_options.voxel = 0.5f * r_hero;
  shape_options.min_radius_voxels = 2.0f;
  shape_options.cut_radius_voxels = 0.0f;
  shape_options.cut_before_crossings = true;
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
  summary.cut_branches = shapes.cut_branches;
  stage("shapes");
  throw_if_cancelled(progress);

  // 2. Tubes of the shapes' chains.
  report_progress(progress, "tubes", 0.0);
  TubeOptions tube_options;
  tube_options.tolerance = options.tube_tolerance_fraction * r_hero;
  tube_options.min_sides = options.tube_sides;
  tube_options.stepped_sides = true;
  // Rings close together round each junction (window_ring_spacing). A window is whole
  // quads, so on a straight parent, whose rings the tolerance alone puts far apart, every
  // window would be several of them tall and touch the windows of the limbs above and
  // below; and a child's span ends at its first ring clear of the fillet, which on a
  // straight child can be far out (a whole twig, tip and all, in the patch).
  struct DenseRings {
    glm::vec3 centre;
    float child_radius;
    float reach;  // in child radii, beyond the branch's own radius
  };
  std::vector<glm::vec3> exits(shapes.shapes.size(), glm::vec3(0.0f));
  tbb::parallel_for(std::size_t{0}, shapes.shapes.size(), [&](std::size_t s) {
    const BranchShape& shape = shapes.shapes[s];
    if (shape.parent_shape >= 0)
      exits[s] = exit_point(shapes, shape, shapes.shapes[static_cast<std::size_t>(shape.parent_shape)]);
  });
  std::vector<std::vector<DenseRings>> dense_rings(tree.branches.size());
  for (std::size_t s = 0; s < shapes.shapes.size(); ++s) {
    const BranchShape& shape = shapes.shapes[s];
    if (shape.parent_shape < 0) continue;
    const float r = tree.branches[shape.branch].cvs.front().radius;
    dense_rings[shapes.shapes[static_cast<std::size_t>(shape.parent_shape)].branch].push_back(
        {tree.branches[shape.branch].cvs.front().position, r, options.window_ring_reach});
    // And on the child, from where it leaves the parent to past where its span may end.
    dense_rings[shape.branch].push_back({exits[s], r, 2.0f * options.window_ring_reach});
  }
  if (options.window_ring_spacing > 0.0f)
    tube_options.max_ring_spacing = [&](std::uint32_t branch, glm::vec3 p, float radius) {
      float spacing = std::numeric_limits<float>::infinity();
      for (const DenseRings& zone : dense_rings[branch])
        if (glm::length(p - zone.centre) < radius + zone.reach * zone.child_radius)
          spacing = std::min(spacing, options.window_ring_spacing * zone.child_radius);
      return spacing;
    };
  tube_options.progress = progress;
  tube_options.branch_filter = [&](const Branch& branch) {
    const std::int32_t bi = find_branch(tree, branch.id);
    return bi >= 0 && shapes.shape_of_branch[static_cast<std::size_t>(bi)] >= 0;
  };
  // A limb cut short before a crossing ends at its cut, round.
  tube_options.end_parameter = [&](std::uint32_t branch) {
    const std::int32_t s = shapes.shape_of_branch[branch];
    return s >= 0 ? shapes.shapes[static_cast<std::size_t>(s)].cut_u : 1.0f;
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
    j.exit = exits[s];
    j.child_chain = chain;
    j.partner_chain = chain_of_branch[parent_branch];
    j.child_radius = tree.branches[shape.branch].cvs.front().radius;
    j.voxel = j.child_radius / options.voxels_per_radius;
    junctions.push_back(j);
  }
  summary.eligible_junctions = junctions.size();
  // Where each junction's fillet changes the surface, on the whole union: what its window
  // must hold.
  FilletOptions global_fillet_options = options.fillet;
  global_fillet_options.progress = progress;
  const std::vector<JunctionFillet> global_fillets = options.max_window_turn > 0.0f
                                                         ? make_junction_fillets(shapes, global_fillet_options)
                                                         : std::vector<JunctionFillet>{};
  std::vector<const JunctionFillet*> fillet_of(shapes.shapes.size(), nullptr);
  for (const JunctionFillet& f : global_fillets)
    if (!f.between_siblings) fillet_of[f.child_shape] = &f;
  tbb::parallel_for(std::size_t{0}, junctions.size(), [&](std::size_t i) {
    if (cancel_requested(progress)) return;
    find_spans(shapes, chains, tubes, fillet_of[junctions[i].child_shape], options, junctions[i]);
  });
  throw_if_cancelled(progress);
  for (const Junction& j : junctions) {
    summary.hugging_junctions += j.status == Junction::Status::Hugging;
    summary.base_junctions += j.status == Junction::Status::AtBase;
  }
  // A patch's voxel resolves its thinnest child. Where it holds whole cross-sections of a
  // chain (not a window of it), no finer than that chain's thickest ring allows (its cost
  // grows with the square of that ratio); a child too thin for its patch's voxel stays a tube.
  std::vector<Cluster> clusters;
  for (int round = 0; round < 64; ++round) {
    Clustering clustering = make_clusters(junctions, chains, options.max_window_turn);
    if (!clustering.demoted.empty()) {
      for (std::uint32_t j : clustering.demoted) junctions[j].status = junctions[j].rings_status;
      continue;
    }
    clusters = std::move(clustering.clusters);
    bool demoted = false;
    for (Cluster& c : clusters) {
      float widest = 0.0f;
      for (const Span& span : c.spans) {
        if (span.window) continue;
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

  // Budget, up front: tube faces are known, and so are those the patches replace (their
  // spans' quads); patch faces are estimated from their spans' area.
  double patch_faces = 0.0, replaced_tube_faces = 0.0;
  for (const Cluster& c : clusters) {
    double area = 0.0;
    for (const Span& span : c.spans) {
      const Chain& chain = chains[span.chain];
      if (span.window) {
        replaced_tube_faces += 2.0 * double(span.quads.size());
      } else {
        for (int r = std::max(span.lo, 0); r < std::min(span.hi, int(chain.rings.size()) - 1); ++r)
          replaced_tube_faces += 2.0 * double(chain.rings[std::size_t(r)].count);
      }
      const auto band_area = [&](int r) {
        const TubeRing& a = chain.rings[std::size_t(r)];
        const TubeRing& b = chain.rings[std::size_t(r + 1)];
        return double(kPi) * double(a.radius + b.radius) * double(glm::length(b.centre - a.centre));
      };
      if (span.window) {
        for (std::uint32_t q : span.quads) area += band_area(int(q) / span.n) / double(span.n);
        continue;
      }
      const int lo = std::max(span.lo, 0), hi = std::min(span.hi, int(chain.rings.size()) - 1);
      for (int r = lo; r < hi; ++r) area += band_area(r);
      if (span.lo < 0 || span.hi >= int(chain.rings.size()))
        area += 4.0 * double(kPi) * double(chain.rings.empty() ? 0.0f : chain.rings.front().radius) *
                double(chain.rings.empty() ? 0.0f : chain.rings.front().radius);
    }
    patch_faces += 2.2 * area / (double(c.voxel) * double(c.voxel));
  }
  // What a patch keeps of its faces after its own decimation, measured at the default
  // tolerance and cone: 28 to 33% of the black tupelo's from 1 to 3 cm, more on a small tree
  // whose patches are mostly collar. Taken high, so the estimate rarely falls short (when it
  // does, coarsen_to_budget raises the limit again after the build).
  if (options.patch_tolerance_voxels > 0.0f) patch_faces *= 0.4;
  const std::size_t max_faces = options.max_faces ? options.max_faces : kDefaultHeroMaxFaces;
  // Only patches that close replace their tubes' faces; a few do not (29 of the tupelo's 258
  // from 1 cm), so the estimate stays a little high.
  const double tube_faces = std::max(0.0, double(tubes.mesh.triangles.size()) - replaced_tube_faces);
  const double estimate = patch_faces + tube_faces;
  if (estimate > double(max_faces)) {
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "fillet: the hero surface would have about %.2fM faces (%.2fM in %zu junction patches, %.2fM in "
                  "tubes), over the budget of %.2fM (--max-faces); raise --hero-min-radius or the budget",
                  estimate / 1e6, patch_faces / 1e6, clusters.size(), tube_faces / 1e6, double(max_faces) / 1e6);
    throw HeroOverBudget(buf, estimate, max_faces);
  }

  // 4-5. Patches, in parallel, each on its own grid.
  report_progress(progress, "patches", 0.0);
  PatchBuilder builder(tree, shapes, chains, tubes, vertex_s, edge_triangles, chain_of_branch, options);
  std::vector<Patch> patches(clusters.size());
  const auto build_patches = [&](const PatchBuilder& with, const std::vector<std::size_t>& which) {
    std::atomic<std::size_t> done{0};
    tbb::parallel_for(std::size_t{0}, which.size(), [&](std::size_t k) {
      if (cancel_requested(progress)) return;
      patches[which[k]] = with.build(clusters[which[k]], junctions);
      report_progress(progress, "patches", double(++done) / double(which.size()));
    });
    throw_if_cancelled(progress);
  };
  std::vector<std::size_t> every(clusters.size());
  std::iota(every.begin(), every.end(), std::size_t{0});
  build_patches(builder, every);
  const auto tally_patches = [&] {
    summary.peak_patch_voxels = summary.patches = summary.junctions = summary.window_junctions = 0;
    summary.unjoined_junctions = summary.active_voxels = summary.patch_faces_extracted = summary.patch_faces = 0;
    summary.unjoined_reasons.clear();
    summary.finest_voxel = std::numeric_limits<float>::max();
    summary.coarsest_voxel = 0.0f;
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
      for (std::uint32_t j : clusters[i].junctions)
        for (const Span& span : clusters[i].spans)
          summary.window_junctions += span.window && span.chain == junctions[j].partner_chain &&
                                      junctions[j].partner.window && span.lo <= junctions[j].partner.lo &&
                                      span.hi >= junctions[j].partner.hi;
      summary.active_voxels += patches[i].band_voxels;
      summary.patch_faces_extracted += patches[i].extracted_faces;
      summary.patch_faces += patches[i].faces;
      summary.finest_voxel = std::min(summary.finest_voxel, clusters[i].voxel);
      summary.coarsest_voxel = std::max(summary.coarsest_voxel, clusters[i].voxel);
    }
    if (summary.patches == 0) summary.finest_voxel = 0.0f;
  };
  tally_patches();
  stage("patches");

  // Assembly: the tubes without what the patches replaced, then the patches; the hero is the
  // component of the trunk (the largest); the others (children whose junction was not
  // joined, with what hangs from them) go with the twigs. Then cleaned, and relaxed where a
  // patch's fit or a zip folded a few triangles through each other (exact predicates find
  // them).
  struct Assembly {
    RepairResult cleaned;
    Mesh detached;
    std::vector<std::uint32_t> detached_branch;
    std::size_t detached_components = 0;
    UntangleReport untangled;
  };
  const auto assemble = [&](const char* assemble_stage, const char* clean_stage) {
    Assembly out;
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
    Mesh hero;
    {
      DisjointSets sets(all.positions.size());
      for (const glm::uvec3& t : all.triangles) sets.unite(t.x, t.y), sets.unite(t.y, t.z);
      std::unordered_map<std::uint32_t, std::size_t> size;
      for (const glm::uvec3& t : all.triangles) ++size[sets.find(t.x)];
      std::uint32_t largest = 0;
      std::size_t most = 0;
      for (const auto& [root, n] : size)
        if (n > most || (n == most && root < largest)) most = n, largest = root;
      out.detached_components = size.empty() ? 0 : size.size() - 1;
      std::vector<std::uint32_t> remap(all.positions.size(), UINT32_MAX);
      for (const glm::uvec3& t : all.triangles) {
        const bool on_hero = sets.find(t.x) == largest;
        Mesh& piece = on_hero ? hero : out.detached;
        glm::uvec3 n;
        for (int c = 0; c < 3; ++c) {
          std::uint32_t& r = remap[t[c]];
          if (r == UINT32_MAX) {
            r = std::uint32_t(piece.positions.size());
            piece.positions.push_back(all.positions[t[c]]);
            if (!on_hero) out.detached_branch.push_back(vertex_branch[t[c]]);
          }
          n[c] = r;
        }
        piece.triangles.push_back(n);
      }
    }
    Mesh().positions.swap(all.positions);
    stage(assemble_stage);
    RepairOptions repair;
    repair.progress = progress;
    out.cleaned = repair_mesh(hero, repair);
    UntangleOptions untangle;
    untangle.progress = progress;
    out.untangled = smooth_where_intersecting(out.cleaned.mesh, untangle);
    stage(clean_stage);
    throw_if_cancelled(progress);
    return out;
  };
  Assembly assembly = assemble("assemble", "clean");
  if (!assembly.untangled.clean && options.chord_tolerance_voxels > 0.0f) {
    // The fit of a patch to the exact union can cross another sheet of it where limbs crowd
    // (the quaking aspen's patches of whole cross-sections) and relaxing does not always undo
    // it; the surface as extracted keeps clear. The patches round the crossings left are made
    // again without the fit and, if that is not enough, every patch is.
    WholeTreeHeroOptions unfitted_options = options;
    unfitted_options.chord_tolerance_voxels = 0.0f;
    const PatchBuilder unfitted(tree, shapes, chains, tubes, vertex_s, edge_triangles, chain_of_branch,
                                unfitted_options);
    std::vector<std::size_t> near;
    for (std::size_t i = 0; i < clusters.size(); ++i) {
      if (!patches[i].ok || patches[i].positions.empty()) continue;
      glm::vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
      for (const glm::vec3& q : patches[i].positions) lo = glm::min(lo, q), hi = glm::max(hi, q);
      const glm::vec3 margin(2.0f * clusters[i].voxel);
      for (const glm::vec3& c : assembly.untangled.tangled)
        if (glm::all(glm::greaterThanEqual(c, lo - margin)) && glm::all(glm::lessThanEqual(c, hi + margin))) {
          near.push_back(i);
          break;
        }
    }
    for (const bool all_patches : {false, true}) {
      const std::vector<std::size_t>& which = all_patches ? every : near;
      if (which.empty()) continue;
      build_patches(unfitted, which);
      tally_patches();
      summary.unfitted_patches = which.size();
      summary.fit_dropped = all_patches;
      stage("patches unfitted");
      assembly = Assembly{};  // freed before the next is made, for the peak
      assembly = assemble("assemble again", "clean again");
      if (assembly.untangled.clean) break;
    }
  }
  RepairResult& cleaned = assembly.cleaned;
  Mesh& detached = assembly.detached;
  std::vector<std::uint32_t>& detached_branch = assembly.detached_branch;
  summary.detached_components = assembly.detached_components;
  summary.repair = cleaned.report;
  summary.refine_smoothed = assembly.untangled.smoothed;
  summary.refine_rejected = assembly.untangled.clean ? 0 : 1;
  summary.faces_before = cleaned.mesh.n_faces();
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
    // Branches thinner than the limit, and the rest of the limbs cut short before a crossing.
    result.twigs = twig_tubes(tree, shapes, options.twig_tolerance, progress, result.twig_branch);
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

}  // namespace detail

namespace {

// Work done before the stages listed (a try that was redone), first in the list.
void prepend_stage(HeroMeshSummary& summary, HeroStage stage) {
  summary.stages.push_back(std::move(stage));
  std::rotate(summary.stages.begin(), summary.stages.end() - 1, summary.stages.end());
}

}  // namespace

HeroMesh make_whole_tree_hero(const Tree& tree, const WholeTreeHeroOptions& options) {
  const bool clump = stem_roots(tree).size() > 1;
  const auto make = [&](const WholeTreeHeroOptions& o) {
    return clump ? detail::clump_whole_tree_hero(tree, o) : detail::single_stem_whole_tree_hero(tree, o);
  };
  if (!options.coarsen_to_budget) return make(options);
  // The budget is checked before the patches, the costly part: a refused limit costs only
  // the shapes, tubes and spans of that limit.
  const float asked = hero_min_radius(tree, options);
  WholeTreeHeroOptions attempt = options;
  attempt.min_radius = asked;
  const auto start = std::chrono::steady_clock::now();
  std::uint64_t refused_peak = 0;
  for (int round = 0;; ++round) {
    const auto round_start = std::chrono::steady_clock::now();
    try {
      HeroMesh hero = make(attempt);
      // The estimate is an estimate: a hero built over the budget is raised again too.
      const std::size_t budget = options.max_faces ? options.max_faces : kDefaultHeroMaxFaces;
      if (hero.summary.faces_before > budget && round < 12) {
        refused_peak = peak_resident_bytes();
        const double ratio = double(hero.summary.faces_before) / double(budget);
        attempt.min_radius *= float(std::max(1.1, std::pow(ratio, 2.0 / 3.0)));
        continue;
      }
      if (round > 0) {
        hero.summary.coarsened_from_min_radius = asked;
        // The limits refused on the way count in the total, first.
        const double refused = std::chrono::duration<double>(round_start - start).count();
        prepend_stage(hero.summary, {"budget", refused, refused_peak});
      }
      return hero;
    } catch (const HeroOverBudget& over) {
      refused_peak = peak_resident_bytes();
      if (round == 12) throw;
      const double ratio = over.estimated_faces / double(std::max<std::size_t>(over.max_faces, 1));
      attempt.min_radius *= float(std::max(1.1, std::pow(ratio, 2.0 / 3.0)));
    }
  }
}

}  // namespace treekit
