#include "treekit/fillet/fillet.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

namespace treekit {
namespace {

constexpr float kPi = 3.14159265358979f;

// The axis of a shape's sweep, parametrised by arc length along its pieces.
struct Sweep {
  const BranchUnion* shapes = nullptr;
  const BranchShape* shape = nullptr;
  std::vector<float> start;  // arc length at the start of each piece
  float length = 0.0f;

  Sweep(const BranchUnion& u, std::uint32_t s) : shapes(&u), shape(&u.shapes[s]) {
    for (std::uint32_t i = 0; i < shape->piece_count; ++i) {
      start.push_back(length);
      const ShapePiece& p = u.pieces[shape->first_piece + i];
      length += glm::length(p.b - p.a);
    }
  }

  struct Sample {
    glm::vec3 position, tangent, normal, binormal;
    float radius;
  };

  Sample at(float s) const {
    s = std::clamp(s, 0.0f, length);
    const auto it = std::upper_bound(start.begin(), start.end(), s);
    const std::size_t i = it == start.begin() ? 0 : std::size_t(it - start.begin()) - 1;
    const ShapePiece& p = shapes->pieces[shape->first_piece + i];
    const float l = glm::length(p.b - p.a);
    const float t = l > 0.0f ? std::clamp((s - start[i]) / l, 0.0f, 1.0f) : 0.0f;
    Sample out;
    out.position = p.a + t * (p.b - p.a);
    out.tangent = l > 0.0f ? (p.b - p.a) / l : glm::vec3(0, 0, 1);
    glm::vec3 n = p.normal_a + t * (p.normal_b - p.normal_a);
    n -= glm::dot(n, out.tangent) * out.tangent;
    out.normal = glm::normalize(n);
    out.binormal = glm::cross(out.tangent, out.normal);
    out.radius = p.ra + t * (p.rb - p.ra);
    return out;
  }

  // A point on the surface at arc length s, angle phi around the axis.
  glm::vec3 surface(float s, float phi) const {
    const Sample a = at(s);
    float r = a.radius;
    if (shape->lobes) r *= 1.0f + shape->lobe_depth * std::sin(float(shape->lobes) * phi);
    return a.position + r * (std::cos(phi) * a.normal + std::sin(phi) * a.binormal);
  }
};

float segment_distance(glm::vec3 p, glm::vec3 a, glm::vec3 b) {
  const glm::vec3 ab = b - a;
  const float l2 = glm::dot(ab, ab);
  const float t = l2 > 0.0f ? std::clamp(glm::dot(p - a, ab) / l2, 0.0f, 1.0f) : 0.0f;
  return glm::length(p - (a + t * ab));
}

float pieces_distance(const BranchUnion& shapes, const std::vector<std::uint32_t>& pieces, glm::vec3 p) {
  float d = std::numeric_limits<float>::max();
  for (std::uint32_t pi : pieces) {
    const ShapePiece& piece = shapes.pieces[pi];
    d = std::min(
        d, piece_distance(piece, shapes.shapes[static_cast<std::size_t>(shapes.shape_of_branch[piece.branch])], p));
  }
  return d;
}

// Pieces of a shape whose surface comes within `radius` of `centre`.
std::vector<std::uint32_t> pieces_near(const BranchUnion& shapes, std::uint32_t shape, glm::vec3 centre, float radius) {
  std::vector<std::uint32_t> out;
  const BranchShape& s = shapes.shapes[shape];
  for (std::uint32_t i = 0; i < s.piece_count; ++i) {
    const ShapePiece& p = shapes.pieces[s.first_piece + i];
    const float r = std::max(p.ra, p.rb) * (1.0f + s.lobe_depth);
    if (segment_distance(centre, p.a, p.b) - r <= radius) out.push_back(s.first_piece + i);
  }
  return out;
}

std::vector<std::uint32_t> all_pieces(const BranchUnion& shapes, std::uint32_t shape) {
  std::vector<std::uint32_t> out(shapes.shapes[shape].piece_count);
  for (std::uint32_t i = 0; i < out.size(); ++i) out[i] = shapes.shapes[shape].first_piece + i;
  return out;
}

float smoothstep01(float t) {
  t = std::clamp(t, 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

// Whether two shapes are clones of one split: same parent, bases at the same point.
bool same_point_siblings(const BranchUnion& shapes, std::uint32_t a, std::uint32_t b) {
  const BranchShape& sa = shapes.shapes[a];
  const BranchShape& sb = shapes.shapes[b];
  if (a == b || sa.parent_shape < 0 || sa.parent_shape != sb.parent_shape) return false;
  if (sa.piece_count == 0 || sb.piece_count == 0) return false;
  return glm::length(shapes.pieces[sa.first_piece].a - shapes.pieces[sb.first_piece].a) <= shapes.voxel;
}

// Builds one junction's fillet between `child` and the surface it leaves, `partner`: its
// parent, or for the clones of a split an earlier clone (the crotch of the fork). Size 0
// when the child never leaves the partner.
JunctionFillet make_fillet(const BranchUnion& shapes, std::uint32_t child, std::uint32_t partner,
                           const FilletOptions& options) {
  JunctionFillet f;
  const BranchShape& cs = shapes.shapes[child];
  f.child_shape = child;
  f.parent_shape = partner;
  f.between_siblings = std::int32_t(partner) != cs.parent_shape;
  const float voxel = shapes.voxel;
  const Sweep sweep(shapes, child);
  // Only the parent's pieces near the child's base can hold the crease.
  const glm::vec3 base = sweep.at(0.0f).position;
  const float parent_radius_there = -pieces_distance(shapes, all_pieces(shapes, f.parent_shape), base);
  const float search_end =
      std::min(sweep.length, 4.0f * std::max(parent_radius_there, 0.0f) + 6.0f * sweep.at(0.0f).radius + 8.0f * voxel);
  const std::vector<std::uint32_t> parent_near =
      pieces_near(shapes, f.parent_shape, base, search_end + 2.0f * sweep.at(0.0f).radius);
  const auto d_parent = [&](glm::vec3 p) { return pieces_distance(shapes, parent_near, p); };

  // Where the child's axis leaves the parent.
  const float step = 0.25f * voxel;
  float exit_s = -1.0f;
  // The searches below step a quarter voxel at a time: long at fine voxels, so each step
  // checks for cancellation (the unfinished fillet is dropped, make_junction_fillets throws).
  const Progress* progress = options.progress;
  for (float s = 0.0f; s <= search_end; s += step) {
    if (cancel_requested(progress)) return f;
    if (d_parent(sweep.at(s).position) >= 0.0f) {
      exit_s = s;
      break;
    }
  }
  if (exit_s < 0.0f) return f;
  f.child_radius = sweep.at(exit_s).radius;

  // The crease: along each surface line of the child, the first point outside the parent.
  const int n = std::max(8, options.crease_samples);
  for (int i = 0; i < n; ++i) {
    const float phi = 2.0f * kPi * float(i) / float(n);
    float prev = 0.0f;
    for (float s = 0.0f; s <= search_end; s += step) {
      if (cancel_requested(progress)) return f;
      if (d_parent(sweep.surface(s, phi)) >= 0.0f) {
        float lo = prev, hi = s;
        for (int it = 0; it < 20 && s > 0.0f; ++it) {
          const float mid = 0.5f * (lo + hi);
          (d_parent(sweep.surface(mid, phi)) >= 0.0f ? hi : lo) = mid;
        }
        f.crease.push_back(sweep.surface(hi, phi));
        break;
      }
      prev = s;
    }
  }
  if (f.crease.size() < 3) {
    f.crease.clear();
    return f;
  }
  glm::vec3 centre(0.0f);
  for (const glm::vec3& p : f.crease) centre += p;
  f.centre = centre / float(f.crease.size());
  float ring = 0.0f;
  for (const glm::vec3& p : f.crease) ring = std::max(ring, glm::length(p - f.centre));

  f.requested_size = options.fillet * f.child_radius;
  // A child that starts where its partner's axis does (a clone at its parent's tip, two
  // clones of one split) shares the partner's surface on the outside of the turn, and
  // there a blend of two coinciding distances only swells the joint (by up to k/4) into
  // a knuckle. The crease it has to round on the inside is as sharp as the turn, so the
  // collar is scaled by the sine of the angle between the two axes there.
  {
    const ShapePiece& first = shapes.pieces[cs.first_piece];
    const BranchShape& ps = shapes.shapes[partner];
    const ShapePiece* shared = nullptr;
    if (f.between_siblings)
      shared = &shapes.pieces[ps.first_piece];
    else if (glm::length(first.a - shapes.pieces[ps.first_piece + ps.piece_count - 1].b) <= voxel)
      shared = &shapes.pieces[ps.first_piece + ps.piece_count - 1];
    if (shared) {
      const glm::vec3 child_axis = glm::normalize(first.b - first.a);
      const glm::vec3 partner_axis = glm::normalize(shared->b - shared->a);
      const float sine = glm::length(glm::cross(child_axis, partner_axis));
      f.requested_size *= std::sqrt(std::clamp(sine, 0.0f, 1.0f));
    }
  }
  float k = f.requested_size;
  // Keep the collar off every branch that is not locally connected to the crease anyway.
  const float region = ring + options.falloff_outer * k + 2.0f * voxel;
  float clearance = std::numeric_limits<float>::max();
  for (std::uint32_t o = 0; o < shapes.shapes.size(); ++o) {
    if (cancel_requested(progress)) return f;
    if (o == child || o == f.parent_shape) continue;
    // The clones of a split and the branch they split from all meet at the fork.
    if (std::int32_t(o) == cs.parent_shape || same_point_siblings(shapes, child, o)) continue;
    const BranchShape& os = shapes.shapes[o];
    if (os.parent_shape == static_cast<std::int32_t>(child) ||
        os.parent_shape == static_cast<std::int32_t>(f.parent_shape)) {
      // A sibling or a child of the child attached right here is joined to the collar
      // through the surface it stands on: not a bridge.
      const ShapePiece& first = shapes.pieces[os.first_piece];
      if (glm::length(first.a - f.centre) <= region + first.ra) continue;
    }
    const std::vector<std::uint32_t> near = pieces_near(shapes, o, f.centre, region);
    for (const glm::vec3& x : f.crease) clearance = std::min(clearance, pieces_distance(shapes, near, x));
  }
  if (clearance < std::numeric_limits<float>::max())
    k = std::min(k, std::max(0.0f, options.clearance_fraction * clearance / options.falloff_outer));
  f.size = k;
  f.weight_inner = options.falloff_inner * k;
  f.weight_outer = options.falloff_outer * k;
  f.reach = ring + f.weight_outer + voxel;
  // Pieces that can decide either distance within reach (the blend matters only where
  // both distances are below ~k).
  const float pieces_reach = 2.0f * f.reach + k;
  f.child_pieces = pieces_near(shapes, child, f.centre, pieces_reach);
  f.parent_pieces = pieces_near(shapes, f.parent_shape, f.centre, pieces_reach);
  return f;
}

}  // namespace

std::vector<JunctionFillet> make_junction_fillets(const BranchUnion& shapes, const FilletOptions& options) {
  std::vector<std::uint32_t> children;
  for (std::uint32_t s = 0; s < shapes.shapes.size(); ++s) {
    if (shapes.shapes[s].parent_shape < 0) continue;
    children.push_back(s);
  }
  // Each child against its parent, and each clone of a split against every earlier clone.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  for (std::uint32_t c : children) {
    pairs.emplace_back(c, static_cast<std::uint32_t>(shapes.shapes[c].parent_shape));
    for (std::uint32_t o : children) {
      if (o >= c) break;
      if (same_point_siblings(shapes, c, o)) pairs.emplace_back(c, o);
    }
  }
  std::vector<JunctionFillet> fillets(pairs.size());
  if (options.fillet <= 0.0f) return {};
  tbb::parallel_for(std::size_t{0}, pairs.size(), [&](std::size_t i) {
    if (cancel_requested(options.progress)) return;
    fillets[i] = make_fillet(shapes, pairs[i].first, pairs[i].second, options);
  });
  throw_if_cancelled(options.progress);
  // A junction without a crease (a continuation, a child buried in its parent) has nothing to fillet.
  std::erase_if(fillets, [](const JunctionFillet& f) { return f.crease.empty(); });
  return fillets;
}

float crease_distance(const JunctionFillet& fillet, glm::vec3 p) {
  float d = std::numeric_limits<float>::max();
  const std::size_t n = fillet.crease.size();
  for (std::size_t i = 0; i < n; ++i)
    d = std::min(d, segment_distance(p, fillet.crease[i], fillet.crease[(i + 1) % n]));
  return d;
}

float fillet_weight(const JunctionFillet& fillet, glm::vec3 p) {
  if (fillet.size <= 0.0f) return 0.0f;
  const float d = crease_distance(fillet, p);
  if (d <= fillet.weight_inner) return 1.0f;
  if (d >= fillet.weight_outer) return 0.0f;
  return 1.0f - smoothstep01((d - fillet.weight_inner) / (fillet.weight_outer - fillet.weight_inner));
}

float fillet_distance(const BranchUnion& shapes, const JunctionFillet& fillet, glm::vec3 p) {
  const float w = fillet_weight(fillet, p);
  if (w <= 0.0f) return std::numeric_limits<float>::max();  // the plain union decides
  const float a = pieces_distance(shapes, fillet.child_pieces, p);
  const float b = pieces_distance(shapes, fillet.parent_pieces, p);
  return smooth_min(a, b, fillet.size * w);
}

float filleted_union_distance(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets, glm::vec3 p) {
  float d = union_distance(shapes, p);
  for (const JunctionFillet& f : fillets)
    if (glm::length(p - f.centre) <= f.reach) d = std::min(d, fillet_distance(shapes, f, p));
  return d;
}

}  // namespace treekit
