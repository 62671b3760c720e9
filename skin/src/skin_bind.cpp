#include "treekit/skin/skin_bind.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <numeric>
#include <string>
#include <unordered_map>

#include <tbb/parallel_for.h>
#include <glm/common.hpp>
#include <glm/geometric.hpp>

#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/stems.h"

namespace treekit {
namespace {

struct Box {
  glm::vec3 min{std::numeric_limits<float>::max()};
  glm::vec3 max{-std::numeric_limits<float>::max()};
  void grow(glm::vec3 p) {
    min = glm::min(min, p);
    max = glm::max(max, p);
  }
  void grow(const Box& b) {
    min = glm::min(min, b.min);
    max = glm::max(max, b.max);
  }
  bool contains(glm::vec3 p) const {
    return p.x >= min.x && p.y >= min.y && p.z >= min.z && p.x <= max.x && p.y <= max.y && p.z <= max.z;
  }
};

// A short piece of one branch curve: its chord, parameter range and reach box.
struct CurvePiece {
  glm::vec3 a{0.0f}, b{0.0f};
  float u0 = 0.0f, u1 = 0.0f;
  std::uint32_t branch = 0;
  Box box;
};

// Bounding-volume hierarchy over the pieces' reach boxes, split at the median of the
// longest axis (deterministic: nth_element on a fixed input with a total order).
struct PieceTree {
  struct Node {
    Box box;
    std::uint32_t first = 0, count = 0;  // leaf: pieces order[first .. first + count)
    std::uint32_t left = 0, right = 0;   // inner: children
  };
  std::vector<Node> nodes;
  std::vector<std::uint32_t> order;
};

constexpr std::uint32_t kLeafPieces = 4;

std::uint32_t build_node(PieceTree& tree, const std::vector<CurvePiece>& pieces, std::uint32_t first,
                         std::uint32_t count) {
  const std::uint32_t index = static_cast<std::uint32_t>(tree.nodes.size());
  tree.nodes.emplace_back();
  Box box, centres;
  for (std::uint32_t i = first; i < first + count; ++i) {
    box.grow(pieces[tree.order[i]].box);
    centres.grow(0.5f * (pieces[tree.order[i]].box.min + pieces[tree.order[i]].box.max));
  }
  tree.nodes[index].box = box;
  if (count <= kLeafPieces) {
    tree.nodes[index].first = first;
    tree.nodes[index].count = count;
    return index;
  }
  const glm::vec3 extent = centres.max - centres.min;
  const int axis = extent.x >= extent.y && extent.x >= extent.z ? 0 : (extent.y >= extent.z ? 1 : 2);
  const std::uint32_t half = count / 2;
  auto centre = [&](std::uint32_t p) { return pieces[p].box.min[axis] + pieces[p].box.max[axis]; };
  std::nth_element(tree.order.begin() + first, tree.order.begin() + first + half, tree.order.begin() + first + count,
                   [&](std::uint32_t l, std::uint32_t r) {
                     const float cl = centre(l), cr = centre(r);
                     return cl < cr || (cl == cr && l < r);
                   });
  const std::uint32_t left = build_node(tree, pieces, first, half);
  const std::uint32_t right = build_node(tree, pieces, first + half, count - half);
  tree.nodes[index].left = left;
  tree.nodes[index].right = right;
  return index;
}

PieceTree build_piece_tree(const std::vector<CurvePiece>& pieces) {
  PieceTree tree;
  tree.order.resize(pieces.size());
  std::iota(tree.order.begin(), tree.order.end(), 0u);
  tree.nodes.reserve(2 * pieces.size() / kLeafPieces + 2);
  if (!pieces.empty()) build_node(tree, pieces, 0, static_cast<std::uint32_t>(pieces.size()));
  return tree;
}

template <class Visit>
void for_each_piece_containing(const PieceTree& tree, glm::vec3 p, Visit&& visit) {
  if (tree.nodes.empty()) return;
  std::array<std::uint32_t, 128> stack;
  std::size_t top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const PieceTree::Node& node = tree.nodes[stack[--top]];
    if (!node.box.contains(p)) continue;
    if (node.count > 0) {
      for (std::uint32_t i = node.first; i < node.first + node.count; ++i) visit(tree.order[i]);
    } else {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
}

float smoothstep01(float x) {
  x = std::clamp(x, 0.0f, 1.0f);
  return x * x * (3.0f - 2.0f * x);
}

// Per-branch data the binding needs besides the curve.
struct BranchInfo {
  float max_radius = 0.0f;
  bool is_child = false;
  std::uint32_t stem = 0;  // index of its stem (stems.h)
  glm::vec3 base{0.0f}, base_tangent{0.0f, 0.0f, 1.0f};
};

struct Candidate {
  std::uint32_t branch = 0;
  float u = 0.0f;
  float distance = 0.0f;  // to the curve
  float radius = 0.0f;    // at u
  float surface = 0.0f;   // distance - radius
  float weight = 0.0f;
};

// Nearest point of `curve` to x, starting from the chord projection on one piece.
void refine_on_curve(const BranchCurve& curve, const CurvePiece& piece, glm::vec3 x, Candidate& c) {
  const glm::vec3 ab = piece.b - piece.a;
  const float len2 = glm::dot(ab, ab);
  const float t = len2 > 0.0f ? std::clamp(glm::dot(x - piece.a, ab) / len2, 0.0f, 1.0f) : 0.0f;
  float u = piece.u0 + t * (piece.u1 - piece.u0);
  // dp/du is close to the chord's length per unit u (chord-length knots).
  const float du_per_metre = len2 > 0.0f ? (piece.u1 - piece.u0) / std::sqrt(len2) : 0.0f;
  CurvePoint cp = evaluate(curve, u);
  for (int it = 0; it < 4; ++it) {
    const float step = glm::dot(x - cp.position, cp.tangent) * du_per_metre;
    const float next = std::clamp(u + step, 0.0f, 1.0f);
    if (next == u) break;
    const CurvePoint np = evaluate(curve, next);
    if (glm::length(x - np.position) > glm::length(x - cp.position)) break;  // keep descending only
    u = next;
    cp = np;
  }
  c.u = u;
  c.distance = glm::length(x - cp.position);
  c.radius = cp.radius;
  c.surface = c.distance - cp.radius;
}

struct Influences {
  std::array<Candidate, kMaxSkinInfluences> items;
  int count = 0;
  bool far = false;
};

void check_inputs(const Mesh& mesh, const Tree& rest, const BindOptions& options) {
  if (mesh.positions.empty()) throw InvalidParameter("bind: the mesh has no vertices");
  if (rest.branches.empty()) throw InvalidParameter("bind: the tree has no branches");
  if (!(options.reach > 1.0f) || !std::isfinite(options.reach))
    throw InvalidParameter("bind: reach must be a finite number above 1 (radii)");
  if (!(options.blend > 0.0f) || !std::isfinite(options.blend))
    throw InvalidParameter("bind: blend must be a positive finite number (radii)");
  if (options.max_influences < 1 || options.max_influences > kMaxSkinInfluences)
    throw InvalidParameter("bind: max_influences must be 1 to 4");
  for (std::size_t v = 0; v < mesh.positions.size(); ++v) {
    const glm::vec3 p = mesh.positions[v];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      throw InvalidParameter("bind: vertex " + std::to_string(v) + " has a non-finite position");
  }
}

// The rest tree as the search reads it: curves, their initial normals, the pieces of every
// curve and the hierarchy over the pieces' reach boxes.
struct BranchSampling {
  std::vector<BranchCurve> curves;
  std::vector<BranchInfo> info;
  // The rest frames rest_skeleton gives (curve_frames.h), so deform reads the offsets back.
  std::vector<glm::vec3> initial_normals;
  std::vector<CurvePiece> pieces;  // by branch, then u
  PieceTree piece_tree;
  std::size_t stem_count = 1;
  // Per vertex: the stem (BranchInfo::stem) its piece of the mesh belongs to, or -1 where
  // any stem may hold it; empty: no vertex is restricted (a tree on one trunk).
  std::vector<std::int32_t> vertex_stem;
};

// Each branch's curve, largest radius and base point and tangent.
void sample_curves(const Tree& rest, std::vector<BranchCurve>& curves, std::vector<BranchInfo>& info) {
  const std::size_t branch_count = rest.branches.size();
  curves.resize(branch_count);
  info.resize(branch_count);
  tbb::parallel_for(std::size_t{0}, branch_count, [&](std::size_t b) {
    curves[b] = make_curve(rest.branches[b].cvs);
    float rmax = 0.0f;
    for (const ControlVertex& cv : rest.branches[b].cvs) rmax = std::max(rmax, cv.radius);
    const CurvePoint base = evaluate(curves[b], 0.0f);
    info[b] = {rmax, rest.branches[b].parent != kNoParent, 0, base.position, base.tangent};
  });
  const std::vector<std::uint32_t> stem = stem_of_branch(rest, build_topology(rest));
  for (std::size_t b = 0; b < branch_count; ++b) info[b].stem = stem[b];
}

// Pieces of every curve, each with the box a vertex it may hold can lie in.
std::vector<CurvePiece> curve_pieces(const std::vector<BranchCurve>& curves, const std::vector<BranchInfo>& info,
                                     const BindOptions& options) {
  const int per_segment = std::max(1, options.pieces_per_segment);
  std::vector<CurvePiece> pieces;
  for (std::uint32_t b = 0; b < curves.size(); ++b) {
    const BranchCurve& curve = curves[b];
    for (std::size_t seg = 0; seg + 1 < curve.knots.size(); ++seg) {
      const float r_hold = std::max({curve.radii[seg], curve.radii[seg + 1], 0.5f * info[b].max_radius});
      for (int j = 0; j < per_segment; ++j) {
        CurvePiece piece;
        piece.branch = b;
        const float k0 = curve.knots[seg], h = curve.knots[seg + 1] - k0;
        piece.u0 = k0 + h * float(j) / float(per_segment);
        piece.u1 = j + 1 == per_segment ? curve.knots[seg + 1] : k0 + h * float(j + 1) / float(per_segment);
        piece.a = evaluate_position(curve, piece.u0);
        piece.b = evaluate_position(curve, piece.u1);
        Box box;
        float bulge = 0.0f;
        for (int q = 0; q <= 4; ++q) {
          const float t = float(q) / 4.0f;
          const glm::vec3 p = evaluate_position(curve, piece.u0 + t * (piece.u1 - piece.u0));
          box.grow(p);
          bulge = std::max(bulge, glm::length(p - glm::mix(piece.a, piece.b, t)));
        }
        const glm::vec3 pad(options.reach * r_hold + 2.0f * bulge);
        box.min -= pad;
        box.max += pad;
        piece.box = box;
        pieces.push_back(piece);
      }
    }
  }
  return pieces;
}

BranchSampling sample_branches(const Tree& rest, const BindOptions& options) {
  BranchSampling s;
  sample_curves(rest, s.curves, s.info);
  s.stem_count = stem_roots(rest).size();
  s.initial_normals = branch_initial_normals(rest, s.curves);
  s.pieces = curve_pieces(s.curves, s.info, options);
  s.piece_tree = build_piece_tree(s.pieces);
  return s;
}

// Squared distance from x to the chord of a piece.
float chord_distance2(const CurvePiece& piece, glm::vec3 x) {
  const glm::vec3 ab = piece.b - piece.a;
  const float len2 = glm::dot(ab, ab);
  const float t = len2 > 0.0f ? std::clamp(glm::dot(x - piece.a, ab) / len2, 0.0f, 1.0f) : 0.0f;
  const glm::vec3 d = x - (piece.a + t * ab);
  return glm::dot(d, d);
}

// Whether BindOptions::may_hold lets piece p's branch hold vertex v, and (by_stem) the
// branch is on the stem of v's piece of the mesh.
bool allowed(const BranchSampling& s, const BindOptions& options, std::size_t v, std::uint32_t p, bool by_stem = true) {
  if (by_stem && !s.vertex_stem.empty() && s.vertex_stem[v] >= 0 &&
      s.info[s.pieces[p].branch].stem != static_cast<std::uint32_t>(s.vertex_stem[v]))
    return false;
  return !options.may_hold || options.may_hold(static_cast<std::uint32_t>(v), s.pieces[p].branch);
}

// Among the pieces whose reach box holds x, the nearest by chord distance per branch
// (piece, chord distance²), branches in increasing index order.
void nearest_piece_per_branch(const BranchSampling& s, const BindOptions& options, std::size_t v, glm::vec3 x,
                              std::vector<std::pair<std::uint32_t, float>>& best) {
  thread_local std::vector<std::uint32_t> hits;
  hits.clear();
  for_each_piece_containing(s.piece_tree, x, [&](std::uint32_t p) {
    if (allowed(s, options, v, p)) hits.push_back(p);
  });
  std::sort(hits.begin(), hits.end());  // pieces are ordered by branch, then u
  best.clear();
  for (std::uint32_t p : hits) {
    const CurvePiece& piece = s.pieces[p];
    const float dist2 = chord_distance2(piece, x);
    if (!best.empty() && s.pieces[best.back().first].branch == piece.branch) {
      if (dist2 < best.back().second) best.back() = {p, dist2};
    } else {
      best.emplace_back(p, dist2);
    }
  }
}

// The nearest point on each branch's curve from its best piece, kept where the branch
// reaches x (within reach × its holding radius).
void reaching_candidates(const BranchSampling& s, const BindOptions& options, glm::vec3 x,
                         const std::vector<std::pair<std::uint32_t, float>>& best, std::vector<Candidate>& candidates) {
  candidates.clear();
  for (const auto& [p, dist2] : best) {
    Candidate c;
    c.branch = s.pieces[p].branch;
    refine_on_curve(s.curves[c.branch], s.pieces[p], x, c);
    const float hold = std::max(c.radius, 0.5f * s.info[c.branch].max_radius);
    if (c.distance <= options.reach * hold) candidates.push_back(c);
  }
}

// Nothing reaches: the nearest tube surface over every branch (rare; brute force); over
// every stem if none of the vertex's own may hold it.
void far_influence(const BranchSampling& s, const BindOptions& options, std::size_t v, glm::vec3 x, Influences& out,
                   bool by_stem = true) {
  out.far = true;
  Candidate nearest;
  nearest.surface = std::numeric_limits<float>::max();
  std::uint32_t last_branch = std::numeric_limits<std::uint32_t>::max();
  Candidate branch_best;
  float branch_chord = std::numeric_limits<float>::max();
  std::uint32_t branch_piece = 0;
  auto flush = [&] {
    if (last_branch == std::numeric_limits<std::uint32_t>::max()) return;
    branch_best.branch = last_branch;
    refine_on_curve(s.curves[last_branch], s.pieces[branch_piece], x, branch_best);
    if (branch_best.surface < nearest.surface) nearest = branch_best;
  };
  for (std::uint32_t p = 0; p < s.pieces.size(); ++p) {
    if (!allowed(s, options, v, p, by_stem)) continue;
    const CurvePiece& piece = s.pieces[p];
    if (piece.branch != last_branch) {
      flush();
      last_branch = piece.branch;
      branch_chord = std::numeric_limits<float>::max();
    }
    const float dist2 = chord_distance2(piece, x);
    if (dist2 < branch_chord) {
      branch_chord = dist2;
      branch_piece = p;
    }
  }
  flush();
  if (!(nearest.surface < std::numeric_limits<float>::max())) {
    if (by_stem && !s.vertex_stem.empty() && s.vertex_stem[v] >= 0) return far_influence(s, options, v, x, out, false);
    throw InvalidParameter("bind: no branch may hold vertex " + std::to_string(v) + " (BindOptions::may_hold)");
  }
  nearest.weight = 1.0f;
  out.items[0] = nearest;
  out.count = 1;
}

// Weights of the candidates reaching x: the primary (nearest tube surface, ties to the
// thinner branch) fully, the others fading over `blend` radii of surface distance, and a
// child branch fading out below its base; the largest `max_influences` kept, normalised,
// in branch order.
// The candidate whose tube surface is nearest (ties: the thinner branch).
std::size_t primary_candidate(const std::vector<Candidate>& candidates) {
  std::size_t primary = 0;
  for (std::size_t i = 1; i < candidates.size(); ++i) {
    const Candidate &c = candidates[i], &p = candidates[primary];
    const float tol = 1e-4f * std::min(c.radius, p.radius);
    if (c.surface < p.surface - tol || (c.surface <= p.surface + tol && c.radius < p.radius)) primary = i;
  }
  return primary;
}

void blend_candidates(const std::vector<BranchInfo>& info, const BindOptions& options, glm::vec3 x,
                      std::vector<Candidate>& candidates, Influences& out) {
  const std::size_t primary = primary_candidate(candidates);
  const Candidate& prim = candidates[primary];
  for (Candidate& c : candidates) {
    const float width = options.blend * std::max(std::min(c.radius, prim.radius), 1e-6f);
    float w = 1.0f - smoothstep01((c.surface - prim.surface) / width);
    if (info[c.branch].is_child) {
      const float axial = glm::dot(x - info[c.branch].base, info[c.branch].base_tangent);
      w *= smoothstep01(1.0f + axial / width);
    }
    c.weight = w;
  }
  candidates[primary].weight = std::max(candidates[primary].weight, 1e-3f);
  // Keep the largest weights (ties: lower branch index); candidates are in branch order.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.weight > b.weight; });
  int n = 0;
  float sum = 0.0f;
  for (const Candidate& c : candidates) {
    if (n == options.max_influences || !(c.weight > 0.0f)) break;
    out.items[n++] = c;
    sum += c.weight;
  }
  for (int i = 0; i < n; ++i) out.items[i].weight /= sum;
  // Store in branch order so the result does not depend on sort stability details.
  std::sort(out.items.begin(), out.items.begin() + n,
            [](const Candidate& a, const Candidate& b) { return a.branch < b.branch; });
  out.count = n;
}

void bind_vertex(const BranchSampling& s, const BindOptions& options, std::size_t v, glm::vec3 x, Influences& out) {
  thread_local std::vector<std::pair<std::uint32_t, float>> best;  // (piece, chord distance²)
  thread_local std::vector<Candidate> candidates;
  nearest_piece_per_branch(s, options, v, x, best);
  reaching_candidates(s, options, x, best, candidates);
  if (candidates.empty())
    far_influence(s, options, v, x, out);
  else
    blend_candidates(s.info, options, x, candidates, out);
}

// Which stem each connected piece of the mesh belongs to, when its stem is clear. The bark
// of a clump comes in pieces that each belong to one stem (a tube, a stem's hero surface),
// and stems touch at the root or cross: a vertex of one stem's bark inside another's tube,
// or within reach of it, would go with the other stem (nearest surface) or blend with it,
// and the piece would fold or stretch where the two sway apart. So a piece is held only by
// the branches of its stem: the stem of the tube surface its vertices lie on (the nearest
// in absolute distance) at up to kVotes of them, spread over it, if more than three
// quarters agree. A piece whose vertices do not agree (one mesh sculpted round several
// stems) is left unrestricted.
std::vector<std::int32_t> piece_stems(const Mesh& mesh, const BranchSampling& s, const BindOptions& options) {
  constexpr std::uint32_t kVotes = 64;
  const auto n = static_cast<std::uint32_t>(mesh.positions.size());
  std::vector<std::uint32_t> up(n);
  std::iota(up.begin(), up.end(), 0u);
  const auto find = [&](std::uint32_t v) {
    while (up[v] != v) v = up[v] = up[up[v]];
    return v;
  };
  for (const glm::uvec3& t : mesh.triangles)
    for (int c = 1; c < 3; ++c) {
      const std::uint32_t a = find(t[0]), b = find(t[c]);
      if (a != b) up[std::max(a, b)] = std::min(a, b);
    }
  // Pieces numbered in the order of their first vertex; order lists each one's vertices.
  std::vector<std::uint32_t> piece_of(n), index_of_root(n, UINT32_MAX), first(n + 1, 0), order(n);
  std::uint32_t pieces = 0;
  for (std::uint32_t v = 0; v < n; ++v) {
    const std::uint32_t r = find(v);
    if (index_of_root[r] == UINT32_MAX) index_of_root[r] = pieces++;
    piece_of[v] = index_of_root[r];
    ++first[piece_of[v] + 1];
  }
  std::partial_sum(first.begin(), first.begin() + pieces + 1, first.begin());
  {
    std::vector<std::uint32_t> cursor(first.begin(), first.begin() + pieces);
    for (std::uint32_t v = 0; v < n; ++v) order[cursor[piece_of[v]]++] = v;
  }
  std::vector<std::int32_t> piece_stem(pieces, -1);
  tbb::parallel_for(std::uint32_t{0}, pieces, [&](std::uint32_t k) {
    thread_local std::vector<std::pair<std::uint32_t, float>> best;
    thread_local std::vector<Candidate> candidates;
    const std::uint32_t begin = first[k], count = first[k + 1] - first[k];
    const std::uint32_t votes = std::min(count, kVotes);
    std::vector<std::uint32_t> tally(s.stem_count, 0);
    std::uint32_t cast = 0;
    for (std::uint32_t i = 0; i < votes; ++i) {
      const std::uint32_t v = order[begin + static_cast<std::uint32_t>(std::uint64_t(i) * count / votes)];
      nearest_piece_per_branch(s, options, v, mesh.positions[v], best);
      reaching_candidates(s, options, mesh.positions[v], best, candidates);
      if (candidates.empty()) continue;
      // The tube whose surface the vertex lies on: nearest in absolute distance. (The
      // primary, nearest signed, would be a tube the vertex is buried in.)
      std::size_t on = 0;
      for (std::size_t c = 1; c < candidates.size(); ++c)
        if (std::abs(candidates[c].surface) < std::abs(candidates[on].surface)) on = c;
      ++tally[s.info[candidates[on].branch].stem];
      ++cast;
    }
    const auto top = std::max_element(tally.begin(), tally.end());
    if (cast > 0 && 4 * std::uint64_t(*top) > 3 * std::uint64_t(cast))
      piece_stem[k] = static_cast<std::int32_t>(top - tally.begin());
  });
  std::vector<std::int32_t> vertex_stem(n);
  for (std::uint32_t v = 0; v < n; ++v) vertex_stem[v] = piece_stem[piece_of[v]];
  return vertex_stem;
}

// Every vertex on its own, in chunks between progress reports.
std::vector<Influences> bind_vertices(const Mesh& mesh, const BranchSampling& s, const BindOptions& options) {
  const std::size_t vertex_count = mesh.positions.size();
  std::vector<Influences> chosen(vertex_count);
  constexpr std::size_t kChunk = 1 << 16;
  for (std::size_t begin = 0; begin < vertex_count; begin += kChunk) {
    throw_if_cancelled(options.progress);
    report_progress(options.progress, "bind", double(begin) / double(vertex_count));
    const std::size_t end = std::min(vertex_count, begin + kChunk);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(begin, end, 256), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t v = r.begin(); v != r.end(); ++v) bind_vertex(s, options, v, mesh.positions[v], chosen[v]);
    });
  }
  return chosen;
}

// The chosen influences as the binding's CSR lists (their offsets come later).
void store_influences(const std::vector<Influences>& chosen, SkinBinding& skin) {
  const std::size_t vertex_count = chosen.size();
  skin.influence_offsets.resize(vertex_count + 1);
  skin.influence_offsets[0] = 0;
  for (std::size_t v = 0; v < vertex_count; ++v)
    skin.influence_offsets[v + 1] = skin.influence_offsets[v] + static_cast<std::uint32_t>(chosen[v].count);
  skin.influences.resize(skin.influence_offsets.back());
  for (std::size_t v = 0; v < vertex_count; ++v) {
    const Influences& in = chosen[v];
    for (int i = 0; i < in.count; ++i) {
      const Candidate& c = in.items[i];
      skin.influences[skin.influence_offsets[v] + i] = {c.branch, c.u, glm::vec3(0.0f), c.weight};
    }
  }
}

BindReport bind_report(const std::vector<Influences>& chosen) {
  BindReport report;
  report.vertices = chosen.size();
  for (const Influences& in : chosen) {
    report.far_vertices += in.far ? 1 : 0;
    report.blended_vertices += in.count > 1 ? 1 : 0;
    float primary_surface = std::numeric_limits<float>::max();
    float best_weight = -1.0f;
    for (int i = 0; i < in.count; ++i) {
      const Candidate& c = in.items[i];
      if (c.weight > best_weight) {
        best_weight = c.weight;
        primary_surface = std::abs(c.surface);
      }
    }
    report.max_surface_distance = std::max(report.max_surface_distance, primary_surface);
  }
  return report;
}

// Offsets in the rest frames: one frame evaluation per branch for all its influences.
void rest_frame_offsets(const std::vector<glm::vec3>& positions, const BranchSampling& s, const BindOptions& options,
                        SkinBinding& skin) {
  const std::size_t branch_count = s.curves.size();
  const std::size_t vertex_count = positions.size();
  std::vector<std::uint32_t> by_branch_offsets(branch_count + 1, 0);
  for (const SkinInfluence& in : skin.influences) ++by_branch_offsets[in.branch + 1];
  std::partial_sum(by_branch_offsets.begin(), by_branch_offsets.end(), by_branch_offsets.begin());
  std::vector<std::uint32_t> by_branch(skin.influences.size());
  std::vector<std::uint32_t> vertex_of(skin.influences.size());
  {
    std::vector<std::uint32_t> cursor(by_branch_offsets.begin(), by_branch_offsets.end() - 1);
    for (std::size_t v = 0; v < vertex_count; ++v)
      for (std::uint32_t k = skin.influence_offsets[v]; k < skin.influence_offsets[v + 1]; ++k) {
        by_branch[cursor[skin.influences[k].branch]++] = k;
        vertex_of[k] = static_cast<std::uint32_t>(v);
      }
  }
  throw_if_cancelled(options.progress);
  tbb::parallel_for(std::size_t{0}, branch_count, [&](std::size_t b) {
    const std::uint32_t first = by_branch_offsets[b], last = by_branch_offsets[b + 1];
    if (first == last) return;
    std::vector<float> us(last - first);
    for (std::uint32_t i = first; i < last; ++i) us[i - first] = skin.influences[by_branch[i]].u;
    const auto frames = rotation_minimising_frames(s.curves[b], us, s.initial_normals[b], options.frames);
    for (std::uint32_t i = first; i < last; ++i) {
      SkinInfluence& in = skin.influences[by_branch[i]];
      const CurveFrame& f = frames[i - first];
      const glm::vec3 d = positions[vertex_of[by_branch[i]]] - f.position;
      in.offset = {glm::dot(d, f.normal), glm::dot(d, f.binormal), glm::dot(d, f.tangent)};
    }
  });
}

}  // namespace

std::uint32_t skin_tree_checksum(const Tree& rest) {
  std::vector<std::byte> bytes;
  auto put = [&](const void* p, std::size_t n) {
    const auto* b = static_cast<const std::byte*>(p);
    bytes.insert(bytes.end(), b, b + n);
  };
  const std::uint64_t count = rest.branches.size();
  put(&count, sizeof count);
  for (const Branch& b : rest.branches) {
    put(&b.id, sizeof b.id);
    put(&b.parent, sizeof b.parent);
    put(&b.parent_u, sizeof b.parent_u);
    const std::uint64_t cvs = b.cvs.size();
    put(&cvs, sizeof cvs);
    for (const ControlVertex& cv : b.cvs) {
      put(&cv.position, sizeof cv.position);
      put(&cv.radius, sizeof cv.radius);
    }
  }
  return crc32(bytes);
}

BindResult bind_skin(Mesh mesh, const Tree& rest, const BindOptions& options) {
  check_inputs(mesh, rest, options);
  BranchSampling sampling = sample_branches(rest, options);
  // A tree on one trunk: every vertex's stem is that one, nothing to restrict.
  if (sampling.stem_count > 1) sampling.vertex_stem = piece_stems(mesh, sampling, options);
  const std::vector<Influences> chosen = bind_vertices(mesh, sampling, options);
  BindResult result;
  store_influences(chosen, result.skin);
  result.report = bind_report(chosen);
  rest_frame_offsets(mesh.positions, sampling, options, result.skin);
  report_progress(options.progress, "bind", 1.0);

  result.skin.mesh = std::move(mesh);
  result.skin.tree_checksum = skin_tree_checksum(rest);
  result.skin.branch_count = static_cast<std::uint32_t>(rest.branches.size());
  return result;
}

std::function<bool(std::uint32_t, std::uint32_t)> holders_may_hold(const Tree& rest, const VertexHolders& holders,
                                                                   std::size_t vertex_count) {
  if (holders.branch.size() != vertex_count)
    throw InvalidParameter("bind: " + std::to_string(holders.branch.size()) + " vertex holders for " +
                           std::to_string(vertex_count) + " vertices");
  auto index_of = [&](std::int64_t id) {
    const std::int32_t b = id < 0 || id > std::int64_t(UINT32_MAX) ? -1 : find_branch(rest, std::uint32_t(id));
    if (b < 0) throw InvalidParameter("bind: the mesh names branch " + std::to_string(id) + ", which the tree lacks");
    return static_cast<std::uint32_t>(b);
  };
  // Per vertex: its branch index, or -1 for the hero surface.
  auto holder = std::make_shared<std::vector<std::int32_t>>(vertex_count);
  std::unordered_map<std::int32_t, std::int32_t> cache;
  for (std::size_t v = 0; v < vertex_count; ++v) {
    const std::int32_t id = holders.branch[v];
    if (id == VertexHolders::kHeroSurface) {
      (*holder)[v] = -1;
      continue;
    }
    auto [it, inserted] = cache.try_emplace(id, 0);
    if (inserted) it->second = static_cast<std::int32_t>(index_of(id));
    (*holder)[v] = it->second;
  }
  auto hero = std::make_shared<std::vector<char>>(rest.branches.size(), 0);
  for (std::uint32_t id : holders.hero_branches) (*hero)[index_of(id)] = 1;
  // The branch each one continues end to end (a stitched chain shares its joint rings).
  auto continues = std::make_shared<std::vector<std::int32_t>>(rest.branches.size(), -1);
  for (std::size_t b = 0; b < rest.branches.size(); ++b)
    if (rest.branches[b].continues_parent && rest.branches[b].parent != kNoParent)
      (*continues)[b] = find_branch(rest, static_cast<std::uint32_t>(rest.branches[b].parent));
  return [holder, hero, continues](std::uint32_t v, std::uint32_t b) {
    const std::int32_t h = (*holder)[v];
    if (h < 0) return (*hero)[b] != 0;
    return std::int32_t(b) == h || (*continues)[std::size_t(h)] == std::int32_t(b) || (*continues)[b] == h;
  };
}

}  // namespace treekit
