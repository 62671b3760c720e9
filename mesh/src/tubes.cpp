#include "treekit/mesh/tubes.h"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <functional>
#include <numbers>
#include <span>
#include <string>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/segment_distance.h"

namespace treekit {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;
constexpr int kMaxRefinement = 9;  // at most 512 rings per CV segment

struct Ring {
  glm::vec3 centre{0.0f};
  glm::vec3 tangent{0.0f, 0.0f, 1.0f};
  glm::vec3 normal{1.0f, 0.0f, 0.0f};
  glm::vec3 binormal{0.0f, 1.0f, 0.0f};
  float radius = 0.0f;
  float arc = 0.0f;  // arc length along the chain, metres
  float u = 0.0f;
  std::uint32_t branch = 0;
  int lobes = 0;
  float lobe_depth = 0.0f;
  bool forced = false;  // chain ends and joints are never dropped
  bool apex = false;    // radius too small for a ring: a single vertex on the axis
};

// Below this radius a ring is a point: such rings are dropped or become apices.
float smallest_ring_radius(const TubeOptions& options) { return std::max(1e-6f, 1e-3f * options.tolerance); }

float lobe_scale(int lobes, float lobe_depth) { return lobes > 0 ? 1.0f + std::abs(lobe_depth) : 1.0f; }
float outer_radius(const Ring& r) { return r.radius * lobe_scale(r.lobes, r.lobe_depth); }

std::string branch_name(const Tree& tree, std::uint32_t index) {
  return "branch " + std::to_string(tree.branches[index].id);
}

// Parameter of the fraction n / 2^kMaxRefinement of CV segment s, computed the way
// rotation_minimising_frames computes its grid (knot + length * fraction, the fraction exact
// in float), so that samples on that grid hit it bit for bit and get the grid's frame
// instead of a reflection across a vanishing step.
float segment_parameter(const BranchCurve& curve, std::size_t s, int n) {
  const float k0 = curve.knots[s], h = curve.knots[s + 1] - k0;
  return n == (1 << kMaxRefinement) ? curve.knots[s + 1] : k0 + h * (float(n) / float(1 << kMaxRefinement));
}

// Splits the fractions [n0, n1] of segment s until the outer fibre of the tube deviates
// from its chord by at most `tolerance` (the curve's own sagitta plus the radius's share
// of the bend) and the chord is no longer than `spacing` asks at its middle or either end
// (a zone of close rings round a child's base can hold one end of a long segment and not
// its middle).
void refine(const BranchCurve& curve, std::size_t s, int n0, int n1, const CurvePoint& p0, const CurvePoint& p1,
            float radius_scale, float tolerance, const std::function<float(glm::vec3, float)>& spacing,
            std::vector<float>& out) {
  const int nm = (n0 + n1) / 2;
  const CurvePoint pm = evaluate(curve, segment_parameter(curve, s, nm));
  const float sagitta = glm::length(pm.position - 0.5f * (p0.position + p1.position));
  const float half_bend = 0.5f * std::acos(std::clamp(glm::dot(p0.tangent, p1.tangent), -1.0f, 1.0f));
  const float radius = std::max({p0.radius, pm.radius, p1.radius}) * radius_scale;
  const float deviation = sagitta + radius * (1.0f - std::cos(half_bend));
  const bool too_long = spacing && glm::length(p1.position - p0.position) >
                                       std::min({spacing(p0.position, p0.radius), spacing(pm.position, pm.radius),
                                                 spacing(p1.position, p1.radius)});
  if (n1 - n0 > 1 && (deviation > tolerance || too_long)) {
    refine(curve, s, n0, nm, p0, pm, radius_scale, tolerance, spacing, out);
    refine(curve, s, nm, n1, pm, p1, radius_scale, tolerance, spacing, out);
  } else {
    out.push_back(segment_parameter(curve, s, n1));
  }
}

std::vector<float> ring_parameters(const BranchCurve& curve, float radius_scale, float tolerance,
                                   const std::function<float(glm::vec3, float)>& spacing) {
  std::vector<float> us{0.0f};
  constexpr int kFull = 1 << kMaxRefinement;
  for (std::size_t s = 0; s + 1 < curve.knots.size(); ++s)
    refine(curve, s, 0, kFull, evaluate(curve, curve.knots[s]), evaluate(curve, curve.knots[s + 1]), radius_scale,
           tolerance, spacing, us);
  return us;
}

glm::vec3 end_tangent(const Branch& b) { return evaluate(make_curve(b.cvs), 1.0f).tangent; }
glm::vec3 start_tangent(const Branch& b) { return evaluate(make_curve(b.cvs), 0.0f).tangent; }

// Rings along a chain, one shared ring at each joint. Every branch's frame starts from its
// initial normal (branch_initial_normals), which for a continuation is its parent's normal
// at u = 1 carried onto its tangent: no twist across a joint.
std::vector<Ring> chain_rings(const Tree& tree, const std::vector<std::uint32_t>& chain,
                              std::span<const glm::vec3> initial_normals, const TubeOptions& options) {
  std::vector<Ring> rings;
  for (std::size_t k = 0; k < chain.size(); ++k) {
    const Branch& branch = tree.branches[chain[k]];
    const BranchCurve curve = make_curve(branch.cvs);
    std::function<float(glm::vec3, float)> spacing;
    if (options.max_ring_spacing)
      spacing = [&, index = chain[k]](glm::vec3 p, float radius) { return options.max_ring_spacing(index, p, radius); };
    std::vector<float> us =
        ring_parameters(curve, lobe_scale(branch.lobes, branch.lobe_depth), options.tolerance, spacing);
    if (options.end_parameter) {
      const float end = options.end_parameter(chain[k]);
      if (end > 0.0f && end < 1.0f) {
        std::erase_if(us, [end](float u) { return u >= end; });
        us.push_back(end);
      }
    }
    const std::vector<CurveFrame> frames = rotation_minimising_frames(curve, us, initial_normals[chain[k]]);
    const float base_arc = rings.empty() ? 0.0f : rings.back().arc;
    for (std::size_t q = 0; q < frames.size(); ++q) {
      const CurveFrame& f = frames[q];
      if (k > 0 && q == 0) {
        // The joint: the parent's end ring, turned into the bisector plane of the two
        // tangents (tube_chains admits only joints that bend by less than 90 degrees).
        Ring& joint = rings.back();
        joint.tangent = glm::normalize(joint.tangent + f.tangent);
        joint.normal = glm::normalize(joint.normal - glm::dot(joint.normal, joint.tangent) * joint.tangent);
        joint.binormal = glm::cross(joint.tangent, joint.normal);
        joint.radius = 0.5f * (joint.radius + f.radius);
        joint.forced = true;
        continue;
      }
      Ring r;
      r.centre = f.position;
      r.tangent = f.tangent;
      r.normal = f.normal;
      r.binormal = f.binormal;
      r.radius = std::max(0.0f, f.radius);
      r.arc = q == 0 ? base_arc : rings.back().arc + arc_length(curve, us[q - 1], us[q]);
      r.u = f.u;
      r.branch = chain[k];
      r.lobes = branch.lobes;
      r.lobe_depth = branch.lobe_depth;
      rings.push_back(r);
    }
  }
  rings.front().forced = true;
  rings.back().forced = true;
  return rings;
}

// Drops rings that nearly coincide with their neighbour, turns vanishing end rings into
// apices, and clamps radii where the curve bends tighter than the tube, so that every
// ring lies strictly in front of the previous ring's plane and behind the next one's.
void space_rings(std::vector<Ring>& rings, const Tree& tree, const TubeOptions& options) {
  const float min_spacing = std::max(1e-6f, 0.01f * options.tolerance);
  const float min_radius = smallest_ring_radius(options);
  auto fail = [&](const char* what) {
    throw InvalidTree(branch_name(tree, rings.front().branch) + ": " + what + "; its tube cannot be meshed");
  };

  std::vector<Ring> kept;
  kept.reserve(rings.size());
  for (const Ring& r : rings) {
    if (!kept.empty() && glm::distance(r.centre, kept.back().centre) < min_spacing) {
      // A ring on top of the previous one: ordinary rings are dropped, a joint or the
      // chain end replaces its predecessor (the chain start is never replaced).
      if (r.forced && kept.size() > 1) kept.back() = r;
      continue;
    }
    kept.push_back(r);
  }
  if (kept.size() < 2) fail("chain is shorter than the smallest ring spacing");
  kept.front().forced = kept.back().forced = true;

  // Vanishing rings inside the chain go (a joint keeps a minimal ring).
  {
    std::vector<Ring> thick;
    thick.reserve(kept.size());
    for (std::size_t i = 0; i < kept.size(); ++i) {
      Ring r = kept[i];
      const bool end = i == 0 || i + 1 == kept.size();
      if (!end && r.radius < min_radius) {
        if (!r.forced) continue;
        r.radius = min_radius;
      }
      thick.push_back(r);
    }
    kept = std::move(thick);
  }

  for (int pass = 0; pass < 64; ++pass) {
    bool changed = false;
    for (std::size_t i = 0; i + 1 < kept.size(); ++i) {
      Ring& a = kept[i];
      Ring& b = kept[i + 1];
      const glm::vec3 d = b.centre - a.centre;
      const float ahead_a = glm::dot(d, a.tangent);  // b's centre in front of a's plane
      const float ahead_b = glm::dot(d, b.tangent);  // a's centre behind b's plane
      if (ahead_a <= 0.5f * min_spacing || ahead_b <= 0.5f * min_spacing) {
        // The curve turns back between the two rings: drop one that may go.
        std::size_t drop = !b.forced ? i + 1 : (!a.forced ? i : kept.size());
        if (drop == kept.size()) fail("curve folds back on itself at a joint");
        kept.erase(kept.begin() + static_cast<std::ptrdiff_t>(drop));
        changed = true;
        break;
      }
      const float sine = glm::length(glm::cross(a.tangent, b.tangent));
      if (sine < 1e-6f) continue;
      const float limit_b = 0.9f * ahead_a / sine, limit_a = 0.9f * ahead_b / sine;
      if (outer_radius(b) > limit_b) {
        b.radius = limit_b / lobe_scale(b.lobes, b.lobe_depth);
        changed = true;
      }
      if (outer_radius(a) > limit_a) {
        a.radius = limit_a / lobe_scale(a.lobes, a.lobe_depth);
        changed = true;
      }
    }
    if (!changed) break;
  }
  // Rings clamped to nothing in the middle are dropped; at the ends they become apices.
  std::vector<Ring> out;
  out.reserve(kept.size());
  for (std::size_t i = 0; i < kept.size(); ++i) {
    Ring r = kept[i];
    const bool end = i == 0 || i + 1 == kept.size();
    if (r.radius < min_radius) {
      if (!end) continue;
      r.apex = true;
      r.radius = 0.0f;
    }
    out.push_back(r);
  }
  if (out.size() < 2 || (out.size() == 2 && out.front().apex && out.back().apex))
    fail("radius is zero along the whole chain");
  rings = std::move(out);
}

struct ChainBuilder {
  Mesh mesh;
  std::vector<std::uint32_t> triangle_branch, vertex_branch, cap_centres, poles;
  std::vector<float> vertex_u;

  std::uint32_t vertex(glm::vec3 p, glm::vec3 n, glm::vec2 uv, std::uint32_t branch, float u) {
    mesh.positions.push_back(p);
    mesh.normals.push_back(n);
    mesh.uvs.push_back(uv);
    vertex_branch.push_back(branch);
    vertex_u.push_back(u);
    return static_cast<std::uint32_t>(mesh.positions.size() - 1);
  }
  void triangle(std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t branch) {
    mesh.triangles.emplace_back(a, b, c);
    triangle_branch.push_back(branch);
  }
  // Ring vertices at angles 2πi/n from the ring's normal, counter-clockwise about its
  // tangent. `offset` moves the ring along the tangent, `scale` shrinks it (tip cap).
  std::uint32_t ring(const Ring& r, int sides, float offset, float scale, float cap_angle, float v) {
    const auto first = static_cast<std::uint32_t>(mesh.positions.size());
    const glm::vec3 centre = r.centre + offset * r.tangent;
    for (int i = 0; i < sides; ++i) {
      const float theta = 2.0f * kPi * float(i) / float(sides);
      const float c = std::cos(theta), s = std::sin(theta);
      const glm::vec3 radial = c * r.normal + s * r.binormal;
      const glm::vec3 around = -s * r.normal + c * r.binormal;
      const float lobe = r.lobes > 0 ? r.lobe_depth * std::sin(float(r.lobes) * theta) : 0.0f;
      const float rho = r.radius * (1.0f + lobe);
      const float drho =
          r.lobes > 0 ? r.radius * r.lobe_depth * float(r.lobes) * std::cos(float(r.lobes) * theta) : 0.0f;
      glm::vec3 section_normal = glm::normalize(rho * radial - drho * around);
      const glm::vec3 n = glm::normalize(std::cos(cap_angle) * section_normal + std::sin(cap_angle) * r.tangent);
      vertex(centre + scale * rho * radial, n, {float(i) / float(sides), v}, r.branch, r.u);
    }
    return first;
  }
  // A band between two rings with possibly different side counts, merged by angle.
  void zipper(std::uint32_t a, int na, std::uint32_t b, int nb, std::uint32_t branch) {
    int i = 0, j = 0;
    auto A = [&](int k) { return a + static_cast<std::uint32_t>(k % na); };
    auto B = [&](int k) { return b + static_cast<std::uint32_t>(k % nb); };
    while (i < na || j < nb) {
      const bool advance_a = j == nb || (i < na && std::int64_t(i + 1) * nb <= std::int64_t(j + 1) * na);
      if (advance_a) {
        triangle(A(i), A(i + 1), B(j), branch);
        ++i;
      } else {
        triangle(A(i), B(j + 1), B(j), branch);
        ++j;
      }
    }
  }
  // Fan from a point behind the ring (base cap or cone) / in front of it (tip).
  void fan_behind(std::uint32_t point, std::uint32_t ring_first, int n, std::uint32_t branch) {
    for (int i = 0; i < n; ++i)
      triangle(point, ring_first + static_cast<std::uint32_t>((i + 1) % n), ring_first + static_cast<std::uint32_t>(i),
               branch);
  }
  void fan_ahead(std::uint32_t ring_first, int n, std::uint32_t point, std::uint32_t branch) {
    for (int i = 0; i < n; ++i)
      triangle(ring_first + static_cast<std::uint32_t>(i), ring_first + static_cast<std::uint32_t>((i + 1) % n), point,
               branch);
  }
};

// Whether the tube over `rings` might come back onto itself, tested conservatively in the
// rings alone. The band between two rings lies inside the capsule around their centres of
// the larger outer radius (the rounded tip: a capsule of the last ring's radius out to the
// tip). Bands between which the axis turns by at most 90 degrees cannot meet (consecutive
// rings never cross, each lies in front of the one before); any two others must have
// capsules apart. What fails this is searched exactly (tube_check.h, mesh --verify).
bool may_touch_itself(const std::vector<Ring>& rings, const TubeOptions& options) {
  constexpr float kQuarterTurn = 1.5707964f;
  struct Capsule {
    glm::vec3 a, b;
    float radius;
    float turned;  // axis turning from the first ring to this capsule's start
  };
  std::vector<Capsule> capsules;
  capsules.reserve(rings.size());
  float turned = 0.0f;
  for (std::size_t i = 1; i < rings.size(); ++i) {
    capsules.push_back(
        {rings[i - 1].centre, rings[i].centre, std::max(outer_radius(rings[i - 1]), outer_radius(rings[i])), turned});
    turned += std::acos(std::clamp(glm::dot(rings[i - 1].tangent, rings[i].tangent), -1.0f, 1.0f));
  }
  if (turned <= kQuarterTurn) return false;
  const Ring& last = rings.back();
  if (options.tip_cap == TipCap::Rounded && !last.apex)
    capsules.push_back({last.centre, last.centre + last.radius * last.tangent, outer_radius(last), turned});
  // The turning up to the end of capsule k is that at the start of capsule k + 1.
  const auto end_turned = [&](std::size_t k) { return k + 1 < capsules.size() ? capsules[k + 1].turned : turned; };
  for (std::size_t k = 0; k < capsules.size(); ++k)
    for (std::size_t l = k + 2; l < capsules.size(); ++l) {
      if (end_turned(l) - capsules[k].turned <= kQuarterTurn) continue;
      const float reach = capsules[k].radius + capsules[l].radius;
      if (segment_closest_points(capsules[k].a, capsules[k].b, capsules[l].a, capsules[l].b).distance <= reach)
        return true;
    }
  return false;
}

TubeMesh build_chain(const Tree& tree, const std::vector<std::uint32_t>& chain,
                     std::span<const glm::vec3> initial_normals, const TubeOptions& options) {
  std::vector<Ring> rings = chain_rings(tree, chain, initial_normals, options);
  space_rings(rings, tree, options);

  ChainBuilder out;
  int chain_sides = 0;
  float chain_radius = 0.0f;
  if (options.stepped_sides)
    for (const Ring& r : rings)
      if (!r.apex) {
        chain_sides = std::max(chain_sides, ring_sides(r.radius, r.lobes, r.lobe_depth, options));
        chain_radius = std::max(chain_radius, r.radius);
      }
  const auto sides_of = [&](const Ring& r) {
    const int needed = ring_sides(r.radius, r.lobes, r.lobe_depth, options);
    if (chain_sides == 0 || r.radius <= 0.0f) return needed;
    // The sides a ring needs grow with the square root of its radius: halve them each time
    // the radius falls by 4, never below what the ring needs.
    int halvings = std::max(0, int(std::floor(std::log(chain_radius / r.radius) / std::log(4.0f))));
    int sides = chain_sides >> std::min(halvings, 16);
    while (sides < needed && halvings > 0) sides = chain_sides >> --halvings;
    return std::max({sides, needed, options.min_sides});
  };
  const Ring& first = rings.front();
  int prev_sides = 0;
  std::uint32_t prev_first = 0;
  std::uint32_t start_point = 0;
  bool start_is_apex = first.apex;
  if (first.apex) {
    start_point = out.vertex(first.centre, -first.tangent, {0.0f, first.arc}, first.branch, first.u);
    out.poles.push_back(start_point);
  } else {
    prev_sides = sides_of(first);
    const std::uint32_t centre = out.vertex(first.centre, -first.tangent, {0.0f, first.arc}, first.branch, first.u);
    out.cap_centres.push_back(centre);
    out.poles.push_back(centre);
    prev_first = out.ring(first, prev_sides, 0.0f, 1.0f, 0.0f, first.arc);
    out.fan_behind(centre, prev_first, prev_sides, first.branch);
  }

  for (std::size_t i = 1; i < rings.size(); ++i) {
    const Ring& r = rings[i];
    // Triangles between ring i-1 and ring i belong to the branch of ring i; the joint
    // ring carries its parent's index, so a continuation starts right after its joint.
    if (r.apex) {  // a cone to the tip point
      const std::uint32_t tip = out.vertex(r.centre, r.tangent, {0.0f, r.arc}, r.branch, r.u);
      out.poles.push_back(tip);
      out.fan_ahead(prev_first, prev_sides, tip, r.branch);
      break;
    }
    const int sides = sides_of(r);
    const std::uint32_t ring_first = out.ring(r, sides, 0.0f, 1.0f, 0.0f, r.arc);
    if (i == 1 && start_is_apex)
      out.fan_behind(start_point, ring_first, sides, r.branch);
    else
      out.zipper(prev_first, prev_sides, ring_first, sides, r.branch);
    prev_first = ring_first;
    prev_sides = sides;
    if (i + 1 == rings.size()) {  // tip cap
      if (options.tip_cap == TipCap::Flat) {
        const std::uint32_t centre = out.vertex(r.centre, r.tangent, {0.0f, r.arc}, r.branch, r.u);
        out.cap_centres.push_back(centre);
        out.poles.push_back(centre);
        out.fan_ahead(prev_first, prev_sides, centre, r.branch);
      } else {
        // A hemisphere: rings every angle step whose chord stays within the tolerance.
        const float ratio = std::clamp(1.0f - options.tolerance / std::max(outer_radius(r), 1e-12f), -1.0f, 1.0f);
        const float step = 2.0f * std::acos(ratio);
        const int count = std::max(1, static_cast<int>(std::ceil(0.5f * kPi / std::max(step, 1e-3f))));
        for (int k = 1; k < count; ++k) {
          const float phi = 0.5f * kPi * float(k) / float(count);
          Ring cap = r;
          cap.radius = r.radius * std::cos(phi);
          const int cap_sides = ring_sides(cap.radius, r.lobes, r.lobe_depth, options);
          const std::uint32_t cap_first =
              out.ring(r, cap_sides, r.radius * std::sin(phi), std::cos(phi), phi, r.arc + r.radius * phi);
          out.zipper(prev_first, prev_sides, cap_first, cap_sides, r.branch);
          prev_first = cap_first;
          prev_sides = cap_sides;
        }
        const std::uint32_t tip = out.vertex(r.centre + r.radius * r.tangent, r.tangent,
                                             {0.0f, r.arc + 0.5f * kPi * r.radius}, r.branch, r.u);
        out.poles.push_back(tip);
        out.fan_ahead(prev_first, prev_sides, tip, r.branch);
      }
    }
  }

  TubeMesh result;
  result.mesh = std::move(out.mesh);
  result.triangle_branch = std::move(out.triangle_branch);
  result.vertex_branch = std::move(out.vertex_branch);
  result.vertex_u = std::move(out.vertex_u);
  result.cap_centres = std::move(out.cap_centres);
  result.poles = std::move(out.poles);
  TubePiece piece;
  piece.branches = chain;
  for (std::size_t i = 1; i < rings.size(); ++i)
    piece.turning += std::acos(std::clamp(glm::dot(rings[i - 1].tangent, rings[i].tangent), -1.0f, 1.0f));
  piece.may_touch_itself = may_touch_itself(rings, options);
  piece.vertex_count = static_cast<std::uint32_t>(result.mesh.positions.size());
  piece.triangle_count = static_cast<std::uint32_t>(result.mesh.triangles.size());
  result.pieces.push_back(std::move(piece));
  return result;
}

void append_tube(TubeMesh& to, const TubeMesh& from) {
  const auto vertex_offset = static_cast<std::uint32_t>(to.mesh.positions.size());
  const auto triangle_offset = static_cast<std::uint32_t>(to.mesh.triangles.size());
  append(to.mesh, from.mesh);
  to.triangle_branch.insert(to.triangle_branch.end(), from.triangle_branch.begin(), from.triangle_branch.end());
  to.vertex_branch.insert(to.vertex_branch.end(), from.vertex_branch.begin(), from.vertex_branch.end());
  to.vertex_u.insert(to.vertex_u.end(), from.vertex_u.begin(), from.vertex_u.end());
  for (std::uint32_t c : from.cap_centres) to.cap_centres.push_back(c + vertex_offset);
  for (std::uint32_t p : from.poles) to.poles.push_back(p + vertex_offset);
  for (TubePiece p : from.pieces) {
    p.first_vertex += vertex_offset;
    p.first_triangle += triangle_offset;
    to.pieces.push_back(std::move(p));
  }
}

void check_options(const TubeOptions& options) {
  if (!(options.tolerance > 0.0f) || !std::isfinite(options.tolerance))
    throw InvalidParameter("tubes: tolerance must be a positive number of metres");
  if (options.min_sides < 3 || options.max_sides < options.min_sides)
    throw InvalidParameter("tubes: need 3 <= min_sides <= max_sides");
}

}  // namespace

std::vector<char> faceted_triangles(const Tree& tree, const TubeMesh& tubes) {
  if (tree.style.smooth_levels == 255) return {};
  std::vector<char> faceted(tubes.triangle_branch.size(), 0);
  for (std::size_t t = 0; t < faceted.size(); ++t)
    faceted[t] = tree.branches[tubes.triangle_branch[t]].level >= tree.style.smooth_levels ? 1 : 0;
  return faceted;
}

int ring_sides(float radius, int lobes, float lobe_depth, const TubeOptions& options) {
  const float outer = radius * lobe_scale(lobes, lobe_depth);
  int sides = options.min_sides;
  if (outer > 0.5f * options.tolerance) {
    // A regular n-gon inscribed in a circle of radius r is r(1 - cos(π/n)) from it.
    const float half_angle = std::acos(std::clamp(1.0f - options.tolerance / outer, -1.0f, 1.0f));
    sides = std::max(sides, static_cast<int>(std::ceil(kPi / std::max(half_angle, 1e-4f))));
  }
  const float amplitude = radius * std::abs(lobe_depth);
  if (lobes > 0 && amplitude > options.tolerance) {
    // Chords of the lobe wave a·sin(kθ) deviate by a·h²/8 at a step h of kθ.
    const float step = std::sqrt(8.0f * options.tolerance / amplitude);
    sides = std::max(sides, static_cast<int>(std::ceil(2.0f * kPi * float(lobes) / step)));
  }
  return std::clamp(sides, options.min_sides, options.max_sides);
}

std::vector<std::vector<std::uint32_t>> tube_chains(const Tree& tree, const TubeOptions& options) {
  const TreeTopology topology = build_topology(tree);
  const std::size_t n = tree.branches.size();
  std::vector<char> included(n, 0);
  for (std::uint32_t i : topology.order) {
    const Branch& b = tree.branches[i];
    const std::int32_t p = topology.parent_index[i];
    bool keep = options.max_level < 0 || b.level <= options.max_level;
    if (p >= 0 && options.max_level >= 0 && !included[static_cast<std::size_t>(p)] &&
        tree.branches[static_cast<std::size_t>(p)].level > options.max_level)
      keep = false;
    if (keep) {  // a branch of zero radius has no tube
      float largest = 0.0f;
      for (const ControlVertex& cv : b.cvs) largest = std::max(largest, cv.radius);
      keep = largest >= std::max(options.min_radius, smallest_ring_radius(options));
    }
    if (keep && options.branch_filter) keep = options.branch_filter(b);
    included[i] = keep ? 1 : 0;
  }

  // The continuation that carries each parent's chain on.
  std::vector<std::int32_t> main_continuation(n, -1);
  if (options.junctions == TubeOptions::Junctions::Stitch) {
    std::vector<float> best(n, 0.0f);
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::int32_t p = topology.parent_index[i];
      if (!included[i] || p < 0 || !included[static_cast<std::size_t>(p)] || !tree.branches[i].continues_parent)
        continue;
      const auto pi = static_cast<std::size_t>(p);
      // Only joints bending by less than 90 degrees are stitched.
      const float alignment = glm::dot(end_tangent(tree.branches[pi]), start_tangent(tree.branches[i]));
      if (alignment <= 0.0f) continue;
      if (main_continuation[pi] < 0 || alignment > best[pi]) {
        main_continuation[pi] = static_cast<std::int32_t>(i);
        best[pi] = alignment;
      }
    }
  }
  std::vector<char> continues(n, 0);
  for (std::int32_t c : main_continuation)
    if (c >= 0) continues[static_cast<std::size_t>(c)] = 1;

  std::vector<std::vector<std::uint32_t>> chains;
  for (std::uint32_t i : topology.order) {
    if (!included[i] || continues[i]) continue;
    std::vector<std::uint32_t> chain{i};
    while (main_continuation[chain.back()] >= 0)
      chain.push_back(static_cast<std::uint32_t>(main_continuation[chain.back()]));
    chains.push_back(std::move(chain));
  }
  return chains;
}

TubeMesh make_chain_tube(const Tree& tree, const std::vector<std::uint32_t>& chain, const TubeOptions& options) {
  check_options(options);
  if (chain.empty()) return {};
  for (std::uint32_t b : chain)
    if (b >= tree.branches.size())
      throw InvalidParameter("tubes: chain names branch index " + std::to_string(b) + " out of range");
  return build_chain(tree, chain, branch_initial_normals(tree), options);
}

TubeMesh make_tubes(const Tree& tree, const TubeOptions& options) {
  check_options(options);
  const std::vector<std::vector<std::uint32_t>> chains = tube_chains(tree, options);
  std::vector<glm::vec3> computed;
  if (options.initial_normals.empty()) computed = branch_initial_normals(tree);
  const std::span<const glm::vec3> initial_normals =
      options.initial_normals.empty() ? computed : options.initial_normals;
  if (initial_normals.size() != tree.branches.size())
    throw InvalidParameter("tubes: initial_normals holds " + std::to_string(initial_normals.size()) + " normals for " +
                           std::to_string(tree.branches.size()) + " branches");
  std::vector<TubeMesh> parts(chains.size());
  std::atomic<bool> cancelled{false};
  // Each chain is meshed into its own slot and the slots are concatenated in order, so
  // the result does not depend on the number of threads.
  tbb::parallel_for(std::size_t{0}, chains.size(), [&](std::size_t c) {
    if (cancelled.load(std::memory_order_relaxed)) return;
    if (cancel_requested(options.progress)) {
      cancelled = true;
      return;
    }
    parts[c] = build_chain(tree, chains[c], initial_normals, options);
  });
  if (cancelled) throw Cancelled();
  report_progress(options.progress, "tubes", 1.0);
  TubeMesh result;
  std::size_t vertices = 0, triangles = 0;
  for (const TubeMesh& p : parts) {
    vertices += p.mesh.positions.size();
    triangles += p.mesh.triangles.size();
  }
  result.mesh.positions.reserve(vertices);
  result.mesh.normals.reserve(vertices);
  result.mesh.uvs.reserve(vertices);
  result.mesh.triangles.reserve(triangles);
  for (const TubeMesh& p : parts) append_tube(result, p);
  return result;
}

}  // namespace treekit
