#include "treekit/fillet/branch_sdf.h"
#include "treekit/tree/segment_distance.h"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <limits>
#include <string>

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <unistd.h>
#include <glm/geometric.hpp>

#include "treekit/fillet/fillet.h"
#include "treekit/tree/budget.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

constexpr float kPi = 3.14159265358979f;

float round_cone_distance(glm::vec3 p, glm::vec3 a, glm::vec3 b, float r1, float r2) {
  // Quílez: exact distance to the convex hull of two spheres.
  const glm::vec3 ba = b - a;
  const float l2 = glm::dot(ba, ba);
  const float rr = r1 - r2;
  const float a2 = l2 - rr * rr;
  if (l2 <= 1e-20f || a2 <= 0.0f) {  // one sphere contains the other
    return std::min(glm::length(p - a) - r1, glm::length(p - b) - r2);
  }
  const float il2 = 1.0f / l2;
  const glm::vec3 pa = p - a;
  const float y = glm::dot(pa, ba);
  const float z = y - l2;
  const glm::vec3 x = pa * l2 - ba * y;
  const float x2 = glm::dot(x, x);
  const float y2 = y * y * l2;
  const float z2 = z * z * l2;
  const float k = (rr > 0.0f ? 1.0f : (rr < 0.0f ? -1.0f : 0.0f)) * rr * rr * x2;
  if ((z > 0.0f ? 1.0f : (z < 0.0f ? -1.0f : 0.0f)) * a2 * z2 > k) return std::sqrt(x2 + z2) * il2 - r2;
  if ((y > 0.0f ? 1.0f : (y < 0.0f ? -1.0f : 0.0f)) * a2 * y2 < k) return std::sqrt(x2 + y2) * il2 - r1;
  return (std::sqrt(x2 * a2 * il2) + y * rr) * il2 - r1;
}

std::uint64_t brick_key(glm::ivec3 brick) {
  constexpr std::int64_t bias = std::int64_t{1} << 20;
  const auto f = [](int v) { return static_cast<std::uint64_t>(std::int64_t(v) + bias) & 0x1FFFFF; };
  return (f(brick.x) << 42) | (f(brick.y) << 21) | f(brick.z);
}

glm::ivec3 brick_of_key(std::uint64_t key) {
  constexpr std::int64_t bias = std::int64_t{1} << 20;
  const auto g = [](std::uint64_t v) { return static_cast<int>(std::int64_t(v & 0x1FFFFF) - bias); };
  return {g(key >> 42), g(key >> 21), g(key)};
}

int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

glm::ivec3 brick_containing(glm::vec3 world, float voxel) {
  const glm::vec3 idx = glm::floor(world / voxel + 0.5f);
  return {floor_div(int(idx.x), kBrickSize), floor_div(int(idx.y), kBrickSize), floor_div(int(idx.z), kBrickSize)};
}

glm::vec3 brick_centre(glm::ivec3 brick, float voxel) {
  return (glm::vec3(brick * kBrickSize) + 0.5f * float(kBrickSize - 1)) * voxel;
}

// Parameter at which the piecewise linear radius first falls below `r_min`; 1 if never.
float cut_parameter(const BranchCurve& curve, float r_min) {
  for (std::size_t i = 0; i + 1 < curve.radii.size(); ++i) {
    const float r0 = curve.radii[i], r1 = curve.radii[i + 1];
    if (r1 < r_min && r0 >= r_min) {
      const float t = (r0 - r_min) / (r0 - r1);
      return curve.knots[i] + t * (curve.knots[i + 1] - curve.knots[i]);
    }
  }
  return 1.0f;
}

// Parameters splitting [u0, u1] into pieces whose chords stay within `tolerance` of the curve.
void split_span(const BranchCurve& curve, float u0, float u1, float tolerance, float max_length,
                std::vector<float>& us) {
  const float length = glm::length(evaluate_position(curve, u1) - evaluate_position(curve, u0));
  int m = std::max(1, int(std::ceil(length / max_length)));
  for (; m < 4096; m *= 2) {
    float worst = 0.0f;
    for (int i = 0; i < m && worst <= tolerance; ++i) {
      const float a = u0 + (u1 - u0) * float(i) / float(m), b = u0 + (u1 - u0) * float(i + 1) / float(m);
      const glm::vec3 pa = evaluate_position(curve, a), pb = evaluate_position(curve, b);
      for (float s : {0.25f, 0.5f, 0.75f}) {
        const glm::vec3 q = evaluate_position(curve, a + s * (b - a));
        const glm::vec3 chord = pa + s * (pb - pa);
        worst = std::max(worst, glm::length(q - chord));
      }
    }
    if (worst <= tolerance) break;
  }
  for (int i = 1; i <= m; ++i) us.push_back(u0 + (u1 - u0) * float(i) / float(m));
}

// Whether the new shape touches an accepted one anywhere but around its own base. Near
// its base it meets its parent by design, and siblings attached next to it there too;
// those contacts are joined through the parent and close no loop. Anywhere else a contact
// (within min_gap_voxels: closer than the band resolves, or than wind keeps apart) is a
// handle.
// A contact of a new shape with an accepted one: the arc length along the new shape
// where it is first found (its pieces in order), and the extent of the junction zone.
struct Contact {
  bool found = false;
  float arc = 0.0f;       // from the shape's base
  float junction = 0.0f;  // contacts with related shapes within this arc belong to the junction
};

Contact first_contact(const BranchUnion& u, const BranchShape& shape, std::int32_t parent_shape, float voxel,
                      float min_gap, bool whole_base_contact, const Progress* progress) {
  Contact contact;
  if (shape.piece_count == 0) return contact;
  const ShapePiece& first = u.pieces[shape.first_piece];
  const glm::vec3 base = first.a;
  float parent_radius = 0.0f;
  if (parent_shape >= 0)
    parent_radius = std::max(0.0f, -shape_distance(u, static_cast<std::uint32_t>(parent_shape), base));
  const float own_radius = first.ra;
  // Arc length from the base within which contacts belong to the junction.
  float junction = 2.0f * parent_radius + 3.0f * own_radius + 2.0f * voxel;
  if (whole_base_contact && parent_shape >= 0) {
    // A child leaving its parent at a shallow angle stays in contact with it further out:
    // as long as that contact runs on unbroken from the base it is one region, no loop.
    const BranchShape& parent = u.shapes[static_cast<std::size_t>(parent_shape)];
    float along = 0.0f;
    for (std::uint32_t i = 0; i < shape.piece_count; ++i) {
      throw_if_cancelled(progress);
      const ShapePiece& p = u.pieces[shape.first_piece + i];
      const float rp = std::max(p.ra, p.rb) * (1.0f + shape.lobe_depth);
      bool touching = false;
      for (std::uint32_t j = 0; j < parent.piece_count && !touching; ++j) {
        const ShapePiece& q = u.pieces[parent.first_piece + j];
        const float rq = std::max(q.ra, q.rb) * (1.0f + parent.lobe_depth);
        touching = segment_closest_points(p.a, p.b, q.a, q.b).distance < rp + rq + min_gap;
      }
      if (!touching) break;
      along += glm::length(p.b - p.a);
    }
    junction = std::max(junction, along);
  }
  contact.junction = junction;
  glm::vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
  for (std::uint32_t i = 0; i < shape.piece_count; ++i) {
    const ShapePiece& p = u.pieces[shape.first_piece + i];
    const float r = std::max(p.ra, p.rb) * (1.0f + shape.lobe_depth) + min_gap;
    lo = glm::min(lo, glm::min(p.a, p.b) - r);
    hi = glm::max(hi, glm::max(p.a, p.b) + r);
  }
  const std::int32_t grandparent =
      parent_shape >= 0 ? u.shapes[static_cast<std::size_t>(parent_shape)].parent_shape : -1;
  for (std::uint32_t o = 0; o < u.shapes.size(); ++o) {
    const BranchShape& other = u.shapes[o];
    // Siblings count only when they share the attachment point (clones of a split).
    const bool sibling_at_same_point = parent_shape >= 0 && other.parent_shape == parent_shape &&
                                       glm::length(u.pieces[other.first_piece].a - base) <= voxel;
    const bool related = std::int32_t(o) == parent_shape || std::int32_t(o) == grandparent || sibling_at_same_point;
    for (std::uint32_t j = 0; j < other.piece_count; ++j) {
      throw_if_cancelled(progress);  // every piece pair of the two shapes: long at fine voxels
      const ShapePiece& q = u.pieces[other.first_piece + j];
      const float rq = std::max(q.ra, q.rb) * (1.0f + other.lobe_depth);
      if (glm::any(glm::lessThan(glm::max(q.a, q.b) + rq, lo)) ||
          glm::any(glm::greaterThan(glm::min(q.a, q.b) - rq, hi)))
        continue;
      float along = 0.0f;
      for (std::uint32_t i = 0; i < shape.piece_count; ++i) {
        const ShapePiece& p = u.pieces[shape.first_piece + i];
        const float length = glm::length(p.b - p.a);
        const SegmentClosestPoints c = segment_closest_points(p.a, p.b, q.a, q.b);
        const float d = c.distance, s = c.s;
        const float rp = std::max(p.ra, p.rb) * (1.0f + shape.lobe_depth);
        if (d < rp + rq + min_gap) {
          const float arc = along + s * length;
          if (!(related && arc <= junction) && (!contact.found || arc < contact.arc)) {
            contact.found = true;
            contact.arc = arc;
            if (!whole_base_contact) return contact;  // whether, not where: the uniform grid's question
          }
        }
        along += length;
      }
    }
  }
  return contact;
}

}  // namespace

float thickest_trunk_radius(const Tree& tree) {
  float r = 0.0f;
  for (const Branch& b : tree.branches)
    if (b.parent == kNoParent && !b.cvs.empty()) r = std::max(r, b.cvs.front().radius);
  return r;
}

float resolve_voxel(const Tree& tree, const BranchUnionOptions& options) {
  float voxel = options.voxel;
  if (voxel == 0.0f) {
    if (!(options.voxels_per_trunk_radius > 0.0f))
      throw InvalidParameter("fillet: voxels_per_trunk_radius must be positive, got " +
                             std::to_string(options.voxels_per_trunk_radius));
    voxel = thickest_trunk_radius(tree) / options.voxels_per_trunk_radius;
  }
  if (!(voxel > 0.0f) || !std::isfinite(voxel))
    throw InvalidParameter("fillet: voxel size must be positive, got " + std::to_string(voxel));
  return voxel;
}

namespace {

// Intersected with the half-space above a trunk's base plane, the rim rounded over
// base_rounding by a polynomial smooth maximum (a sharp rim folds the surface fitted to
// it). Exact on the flat and on the wall away from the rim.
float cut_at_base(const BranchShape& shape, glm::vec3 p, float d) {
  if (!shape.flat_base) return d;
  const float h = -glm::dot(p - shape.base_point, shape.base_normal);
  const float k = shape.base_rounding;
  const float blend = k > 0.0f ? std::max(k - std::abs(d - h), 0.0f) / k : 0.0f;
  return std::max(d, h) + 0.25f * k * blend * blend;
}

// The lobed round cone's distance (below).
float lobed_piece_distance(const ShapePiece& piece, const BranchShape& shape, glm::vec3 p);

}  // namespace

float piece_distance(const ShapePiece& piece, const BranchShape& shape, glm::vec3 p) {
  return cut_at_base(shape, p, lobed_piece_distance(piece, shape, p));
}

namespace {

float lobed_piece_distance(const ShapePiece& piece, const BranchShape& shape, glm::vec3 p) {
  const float d = round_cone_distance(p, piece.a, piece.b, piece.ra, piece.rb);
  if (shape.lobes == 0 || shape.lobe_depth == 0.0f) return d;
  const glm::vec3 axis = piece.b - piece.a;
  const float l2 = glm::dot(axis, axis);
  const float t = l2 > 0.0f ? std::clamp(glm::dot(p - piece.a, axis) / l2, 0.0f, 1.0f) : 0.0f;
  const glm::vec3 tangent = l2 > 0.0f ? axis / std::sqrt(l2) : glm::vec3(0, 0, 1);
  glm::vec3 n = piece.normal_a + t * (piece.normal_b - piece.normal_a);
  n -= glm::dot(n, tangent) * tangent;
  const float nl = glm::length(n);
  if (nl < 1e-12f) return d;
  n /= nl;
  const glm::vec3 bn = glm::cross(tangent, n);
  const glm::vec3 q = p - (piece.a + t * axis);
  const float x = glm::dot(q, n), y = glm::dot(q, bn);
  // sin and cos of lobes × angle as the imaginary and real parts of ((x + iy)/|x + iy|)^L:
  // no atan2 or sincos in the rasterizer's and the fit's innermost loop.
  float sin_l = 0.0f, cos_l = 1.0f;
  if (const float rho = std::sqrt(x * x + y * y); rho > 0.0f) {
    const float cx = x / rho, cy = y / rho;
    for (int i = 0; i < shape.lobes; ++i) {
      const float re = cos_l * cx - sin_l * cy;
      sin_l = cos_l * cy + sin_l * cx;
      cos_l = re;
    }
  }
  const float radius = piece.ra + t * (piece.rb - piece.ra);
  const float lobes = float(shape.lobes);
  // Over the round end caps the lobes fade with the sine of the polar angle to the power
  // `lobes`: sin^L(polar) sin(L angle) is the imaginary part of ((x + iy)/|q|)^L, smooth
  // at the poles, where the angle around the axis is undefined.
  const float q_length = glm::length(q);
  const float sine = q_length > 0.0f ? std::sqrt(x * x + y * y) / q_length : 0.0f;
  float fade = sine * sine;
  for (int i = 2; i < shape.lobes; ++i) fade *= sine;
  const float offset = fade * radius * shape.lobe_depth * sin_l;
  const float slope = shape.lobe_depth * lobes * cos_l;
  return (d - offset) / std::sqrt(1.0f + slope * slope);
}

}  // namespace

float shape_distance(const BranchUnion& shapes, std::uint32_t shape_index, glm::vec3 p) {
  const BranchShape& shape = shapes.shapes[shape_index];
  float d = std::numeric_limits<float>::max();
  for (std::uint32_t i = 0; i < shape.piece_count; ++i)
    d = std::min(d, piece_distance(shapes.pieces[shape.first_piece + i], shape, p));
  return d;
}

float union_distance(const BranchUnion& shapes, glm::vec3 p) {
  float d = std::numeric_limits<float>::max();
  for (std::uint32_t s = 0; s < shapes.shapes.size(); ++s) d = std::min(d, shape_distance(shapes, s, p));
  return d;
}

BranchUnion make_branch_union(const Tree& tree, const BranchUnionOptions& options) {
  BranchUnion result;
  const float trunk_r = thickest_trunk_radius(tree);
  const float voxel = resolve_voxel(tree, options);
  result.voxel = voxel;
  const float r_min = options.min_radius_voxels * voxel;
  const float tolerance = options.chord_tolerance_voxels * voxel;
  const float max_length = options.max_piece_voxels * voxel;

  const TreeTopology topology = build_topology(tree);
  const std::vector<glm::vec3> initial_normals = branch_initial_normals(tree);
  result.shape_of_branch.assign(tree.branches.size(), -1);
  if (!(options.min_emergence_radii >= 0.0f))
    throw InvalidParameter("fillet: min_emergence_radii must be at least 0, got " +
                           std::to_string(options.min_emergence_radii));
  for (std::uint32_t bi : topology.order) {
    throw_if_cancelled(options.progress);
    const Branch& branch = tree.branches[bi];
    if (branch.cvs.size() < 2 || branch.cvs.front().radius < r_min) continue;
    const std::int32_t parent = topology.parent_index[bi];
    std::int32_t parent_shape = -1;
    if (parent >= 0) {
      parent_shape = result.shape_of_branch[static_cast<std::size_t>(parent)];
      if (parent_shape < 0 || branch.parent_u > result.shapes[static_cast<std::size_t>(parent_shape)].cut_u)
        continue;  // its parent is a tube where it starts: so is it
    }
    const BranchCurve curve = make_curve(branch.cvs);
    const std::size_t pieces_before = result.pieces.size();
    BranchShape shape;
    shape.branch = bi;
    shape.parent_shape = parent_shape;
    shape.cut_u = options.cut_radius_voxels < 0.0f    ? cut_parameter(curve, r_min)
                  : options.cut_radius_voxels == 0.0f ? 1.0f
                                                      : cut_parameter(curve, options.cut_radius_voxels * voxel);
    shape.lobes = branch.lobes;
    shape.lobe_depth = branch.lobe_depth;
    shape.flat_base = parent < 0;
    if (shape.flat_base) {
      const CurvePoint base = evaluate(curve, 0.0f);
      shape.base_point = base.position;
      shape.base_normal = base.tangent;
      shape.base_rounding = 2.0f * voxel;
    }
    shape.first_piece = static_cast<std::uint32_t>(result.pieces.size());

    // The pieces from the base to shape.cut_u, in the frame the tubes use (a continuation
    // carries its parent's normal at u = 1 on); returns the frame at the end.
    const auto sweep = [&]() {
      std::vector<float> us{0.0f};
      for (std::size_t s = 0; s + 1 < curve.knots.size() && curve.knots[s] < shape.cut_u; ++s)
        split_span(curve, curve.knots[s], std::min(curve.knots[s + 1], shape.cut_u), tolerance, max_length, us);

      const std::vector<CurveFrame> frames = rotation_minimising_frames(curve, us, initial_normals[bi]);
      for (std::size_t i = 0; i + 1 < frames.size(); ++i) {
        ShapePiece piece;
        piece.a = frames[i].position;
        piece.b = frames[i + 1].position;
        // The hull of two spheres is wider than the cone through their radii by
        // sqrt(1 + slope²); shrink both so the cross-section radius is the branch's.
        const float length = glm::length(frames[i + 1].position - frames[i].position);
        const float slope = length > 0.0f ? (frames[i].radius - frames[i + 1].radius) / length : 0.0f;
        const float hull = 1.0f / std::sqrt(1.0f + slope * slope);
        piece.ra = frames[i].radius * hull;
        piece.rb = frames[i + 1].radius * hull;
        piece.normal_a = frames[i].normal;
        piece.normal_b = frames[i + 1].normal;
        piece.ua = frames[i].u;
        piece.ub = frames[i + 1].u;
        piece.branch = bi;
        const float slant =
            std::sqrt(glm::dot(piece.b - piece.a, piece.b - piece.a) + (piece.ra - piece.rb) * (piece.ra - piece.rb));
        result.lateral_area += double(kPi) * double(piece.ra + piece.rb) * double(slant);
        result.pieces.push_back(piece);
      }
      shape.piece_count = static_cast<std::uint32_t>(result.pieces.size()) - shape.first_piece;
      return frames.back();
    };
    const double area_before = result.lateral_area;
    CurveFrame end = sweep();
    const auto stub = [&](const CurveFrame& e) {
      return parent_shape >= 0 && !branch.continues_parent && options.min_emergence_radii > 0.0f &&
             shape_distance(result, static_cast<std::uint32_t>(parent_shape), e.position) <
                 options.min_emergence_radii * branch.cvs.front().radius;
    };
    if (stub(end)) {
      result.pieces.resize(pieces_before);
      ++result.stub_branches;
      continue;
    }
    if (options.avoid_crossings) {
      const float min_gap = options.min_gap_voxels * voxel;
      Contact contact =
          first_contact(result, shape, parent_shape, voxel, min_gap, options.cut_before_crossings, options.progress);
      // Cut short before the contact, its round cap clear of what it touched (the rest, and
      // what hangs from it, tubes), while the cut leaves the shape beyond its junction.
      for (int round = 0; contact.found && options.cut_before_crossings && round < 8; ++round) {
        const ShapePiece& first = result.pieces[shape.first_piece];
        const float keep = contact.arc - (2.0f * std::max(first.ra, first.rb) + 2.0f * min_gap);
        if (!(keep > contact.junction)) break;
        float along = 0.0f, cut_u = shape.cut_u;
        for (std::uint32_t i = 0; i < shape.piece_count; ++i) {
          const ShapePiece& p = result.pieces[shape.first_piece + i];
          const float length = glm::length(p.b - p.a);
          if (along + length >= keep) {
            cut_u = p.ua + (length > 0.0f ? (keep - along) / length : 0.0f) * (p.ub - p.ua);
            break;
          }
          along += length;
        }
        if (!(cut_u < shape.cut_u)) break;
        result.pieces.resize(pieces_before);
        result.lateral_area = area_before;
        shape.cut_u = cut_u;
        end = sweep();
        if (stub(end)) break;
        contact =
            first_contact(result, shape, parent_shape, voxel, min_gap, options.cut_before_crossings, options.progress);
        if (!contact.found) ++result.cut_branches;
      }
      if (contact.found || stub(end)) {
        // Its union with what is already there would close a loop (a handle): a tube instead.
        result.pieces.resize(pieces_before);
        ++result.crossing_branches;
        continue;
      }
    }
    const float tip_r = end.radius;
    result.lateral_area += 2.0 * double(kPi) * double(tip_r) * double(tip_r);  // round tip cap
    result.shape_of_branch[bi] = static_cast<std::int32_t>(result.shapes.size());
    result.shapes.push_back(shape);
  }
  if (result.shapes.empty())
    throw InvalidTree("fillet: no branch has a radius of at least " + std::to_string(options.min_radius_voxels) +
                      " voxels of " + std::to_string(voxel) + " m (thickest trunk base radius " +
                      std::to_string(trunk_r) + " m)");
  return result;
}

std::size_t SparseDistanceField::active_voxels() const {
  std::size_t n = 0;
  for (const auto& brick : bricks)
    for (float v : brick)
      if (std::abs(v) < band) ++n;
  return n;
}

std::uint64_t estimate_band_voxels(const BranchUnion& shapes, float band_voxels) {
  const double surface_voxels = shapes.lateral_area / (double(shapes.voxel) * double(shapes.voxel));
  return static_cast<std::uint64_t>(std::ceil(surface_voxels * 2.0 * double(band_voxels)));
}

std::uint64_t estimate_band_voxels(const Tree& tree, const BranchUnionOptions& options, float band_voxels) {
  const float voxel = resolve_voxel(tree, options);
  const float r_min = options.min_radius_voxels * voxel;
  const TreeTopology topology = build_topology(tree);
  // Per branch: the parameter where it turns thinner than the voxels, -1 when it is no shape.
  std::vector<float> cut(tree.branches.size(), -1.0f);
  double area = 0.0;
  for (std::uint32_t bi : topology.order) {
    throw_if_cancelled(options.progress);
    const Branch& branch = tree.branches[bi];
    if (branch.cvs.size() < 2 || branch.cvs.front().radius < r_min) continue;
    if (const std::int32_t parent = topology.parent_index[bi];
        parent >= 0 &&
        !(cut[static_cast<std::size_t>(parent)] >= 0.0f && branch.parent_u <= cut[static_cast<std::size_t>(parent)]))
      continue;
    const BranchCurve curve = make_curve(branch.cvs);
    const float cut_u = cut[bi] = cut_parameter(curve, r_min);
    // Frustums between eight samples of every knot span up to the cut, radii linear per span.
    constexpr int kSamples = 8;
    float tip_r = curve.radii.front();
    for (std::size_t s = 0; s + 1 < curve.knots.size() && curve.knots[s] < cut_u; ++s) {
      const float u0 = curve.knots[s], u1 = std::min(curve.knots[s + 1], cut_u);
      const auto radius = [&](float u) {
        return curve.radii[s] +
               (u - curve.knots[s]) / (curve.knots[s + 1] - curve.knots[s]) * (curve.radii[s + 1] - curve.radii[s]);
      };
      glm::vec3 pa = evaluate_position(curve, u0);
      float ra = radius(u0);
      for (int i = 1; i <= kSamples; ++i) {
        const float u = u0 + (u1 - u0) * float(i) / float(kSamples);
        const glm::vec3 pb = evaluate_position(curve, u);
        const float rb = radius(u);
        const float slant = std::sqrt(glm::dot(pb - pa, pb - pa) + (ra - rb) * (ra - rb));
        area += double(kPi) * double(ra + rb) * double(slant);
        pa = pb;
        ra = rb;
      }
      tip_r = ra;
    }
    area += 2.0 * double(kPi) * double(tip_r) * double(tip_r);
  }
  const double surface_voxels = area / (double(voxel) * double(voxel));
  return static_cast<std::uint64_t>(std::min(std::ceil(surface_voxels * 2.0 * double(band_voxels)), 1.8e19));
}

std::uint64_t default_max_voxels() {
  return static_cast<std::uint64_t>(double(memory_budget().bytes) / kBytesPerBandVoxel);
}

void check_voxel_budget(std::uint64_t needed, float voxel, std::uint64_t max_voxels) {
  const std::uint64_t limit = max_voxels ? max_voxels : default_max_voxels();
  if (needed <= limit) return;
  const std::string bytes = format_bytes(double(needed) * kBytesPerBandVoxel);
  const std::string budget =
      max_voxels ? "max_voxels " + std::to_string(limit) + " (" + format_bytes(double(limit) * kBytesPerBandVoxel) + ")"
                 : "max_voxels " + std::to_string(limit) + " (the " + format_bytes(double(memory_budget().bytes)) +
                       " memory budget: " + memory_budget().source + ")";
  throw InvalidParameter("fillet: voxel size " + std::to_string(voxel) + " m needs about " + std::to_string(needed) +
                         " narrow-band voxels (about " + bytes + "), more than " + budget + "; use a larger voxel");
}

namespace {

enum class RefKind : std::uint8_t { Interior = 0, Piece = 1, Fillet = 2 };

struct BrickRef {
  std::uint64_t key;
  std::uint32_t index;  // piece or fillet
  RefKind kind;
  bool operator<(const BrickRef& o) const {
    if (key != o.key) return key < o.key;
    if (kind != o.kind) return kind < o.kind;
    return index < o.index;
  }
};

}  // namespace

void check_voxel_budget(const BranchUnion& shapes, const RasterizeOptions& options) {
  check_voxel_budget(estimate_band_voxels(shapes, options.band_voxels), shapes.voxel, options.max_voxels);
}

BrickIndex build_brick_index(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets, float band_voxels,
                             const Progress* progress) {
  const float voxel = shapes.voxel;
  BrickIndex index;
  index.voxel = voxel;
  index.band = band_voxels * voxel;
  const float band = index.band;
  const float half_diagonal = 0.5f * float(kBrickSize - 1) * std::sqrt(3.0f) * voxel;

  // Bricks each piece can reach, into per-piece slots.
  std::vector<std::vector<BrickRef>> per_piece(shapes.pieces.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, shapes.pieces.size(), 16), [&](const auto& range) {
    if (cancel_requested(progress)) return;  // the caller throws after the loop
    for (std::size_t pi = range.begin(); pi != range.end(); ++pi) {
      const ShapePiece& piece = shapes.pieces[pi];
      const BranchShape& shape = shapes.shapes[static_cast<std::size_t>(shapes.shape_of_branch[piece.branch])];
      const float r_max = std::max(piece.ra, piece.rb);
      const float lobe_margin = r_max * shape.lobe_depth;
      const float reach = r_max + lobe_margin + band;
      const glm::ivec3 lo = brick_containing(glm::min(piece.a, piece.b) - reach, voxel);
      const glm::ivec3 hi = brick_containing(glm::max(piece.a, piece.b) + reach, voxel);
      const float margin = band + half_diagonal + lobe_margin;
      auto& out = per_piece[pi];
      for (int x = lo.x; x <= hi.x; ++x)
        for (int y = lo.y; y <= hi.y; ++y)
          for (int z = lo.z; z <= hi.z; ++z) {
            const glm::ivec3 brick(x, y, z);
            // With a trunk's base cut (a lower bound too): bricks inside its round cap but
            // on or below the cut are evaluated, not taken as inside.
            const glm::vec3 centre = brick_centre(brick, voxel);
            const float d =
                cut_at_base(shape, centre, round_cone_distance(centre, piece.a, piece.b, piece.ra, piece.rb));
            if (d > margin) continue;
            out.push_back(
                {brick_key(brick), static_cast<std::uint32_t>(pi), d < -margin ? RefKind::Interior : RefKind::Piece});
          }
    }
  });

  throw_if_cancelled(progress);
  std::vector<BrickRef> refs;
  {
    std::size_t total = 0;
    for (const auto& v : per_piece) total += v.size();
    refs.reserve(total);
    for (auto& v : per_piece) {
      refs.insert(refs.end(), v.begin(), v.end());
      std::vector<BrickRef>().swap(v);
    }
  }
  for (std::uint32_t fi = 0; fi < fillets.size(); ++fi) {
    throw_if_cancelled(progress);
    const JunctionFillet& f = fillets[fi];
    if (f.size <= 0.0f) continue;
    const float reach = f.reach + band;
    const glm::ivec3 lo = brick_containing(f.centre - reach, voxel), hi = brick_containing(f.centre + reach, voxel);
    for (int x = lo.x; x <= hi.x; ++x)
      for (int y = lo.y; y <= hi.y; ++y)
        for (int z = lo.z; z <= hi.z; ++z) {
          const glm::ivec3 brick(x, y, z);
          if (crease_distance(f, brick_centre(brick, voxel)) > f.weight_outer + half_diagonal) continue;
          refs.push_back({brick_key(brick), fi, RefKind::Fillet});
        }
  }
  throw_if_cancelled(progress);
  tbb::parallel_sort(refs.begin(), refs.end());
  throw_if_cancelled(progress);

  for (std::size_t i = 0; i < refs.size(); ++i) {
    if (i == 0 || refs[i].key != refs[i - 1].key) {
      index.keys.push_back(refs[i].key);
      index.offsets.push_back(static_cast<std::uint32_t>(index.entries.size()));
      index.interior.push_back(0);
    }
    if (refs[i].kind == RefKind::Interior)
      index.interior.back() = 1;
    else if (refs[i].kind == RefKind::Piece)
      index.entries.push_back(refs[i].index);
    else
      index.entries.push_back(BrickIndex::kFilletEntry | refs[i].index);
  }
  index.offsets.push_back(static_cast<std::uint32_t>(index.entries.size()));
  return index;
}

BrickIndex keep_bricks(const BrickIndex& index,
                       const std::function<bool(std::size_t brick, glm::vec3 lo, glm::vec3 hi)>& keep) {
  BrickIndex kept;
  kept.voxel = index.voxel;
  kept.band = index.band;
  const float size = float(kBrickSize) * index.voxel;
  for (std::size_t b = 0; b < index.keys.size(); ++b) {
    const glm::vec3 lo = glm::vec3(brick_of_key(index.keys[b])) * size;
    if (!keep(b, lo, lo + glm::vec3(size))) continue;
    kept.keys.push_back(index.keys[b]);
    kept.offsets.push_back(static_cast<std::uint32_t>(kept.entries.size()));
    kept.interior.push_back(index.interior[b]);
    kept.entries.insert(kept.entries.end(), index.entries.begin() + index.offsets[b],
                        index.entries.begin() + index.offsets[b + 1]);
  }
  kept.offsets.push_back(static_cast<std::uint32_t>(kept.entries.size()));
  return kept;
}

namespace {

float brick_distance(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets, const BrickIndex& index,
                     std::size_t brick, glm::vec3 p) {
  float d = index.band;
  for (std::uint32_t e = index.offsets[brick]; e < index.offsets[brick + 1]; ++e) {
    const std::uint32_t entry = index.entries[e];
    if (entry & BrickIndex::kFilletEntry) {
      d = std::min(d, fillet_distance(shapes, fillets[entry & ~BrickIndex::kFilletEntry], p));
    } else {
      const ShapePiece& piece = shapes.pieces[entry];
      d = std::min(
          d, piece_distance(piece, shapes.shapes[static_cast<std::size_t>(shapes.shape_of_branch[piece.branch])], p));
    }
  }
  return std::clamp(d, -index.band, index.band);
}

}  // namespace

namespace {

constexpr std::size_t kNoBrick = std::numeric_limits<std::size_t>::max();

// The position in `index` of the brick holding p, or kNoBrick.
std::size_t brick_at(const BrickIndex& index, glm::vec3 p) {
  const std::uint64_t key = brick_key(brick_containing(p, index.voxel));
  const auto it = std::lower_bound(index.keys.begin(), index.keys.end(), key);
  return it == index.keys.end() || *it != key ? kNoBrick : static_cast<std::size_t>(it - index.keys.begin());
}

}  // namespace

float indexed_distance(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets, const BrickIndex& index,
                       glm::vec3 p) {
  const std::size_t brick = brick_at(index, p);
  if (brick == kNoBrick) return index.band;
  if (index.interior[brick]) return -index.band;
  return brick_distance(shapes, fillets, index, brick, p);
}

std::span<const std::uint32_t> brick_entries(const BrickIndex& index, glm::vec3 p) {
  const std::size_t brick = brick_at(index, p);
  if (brick == kNoBrick || index.interior[brick]) return {};
  return std::span<const std::uint32_t>(index.entries)
      .subspan(index.offsets[brick], index.offsets[brick + 1] - index.offsets[brick]);
}

SparseDistanceField rasterize(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets,
                              const RasterizeOptions& options) {
  check_voxel_budget(shapes, options);
  return rasterize(shapes, fillets, build_brick_index(shapes, fillets, options.band_voxels, options.progress), options);
}

SparseDistanceField rasterize(const BranchUnion& shapes, const std::vector<JunctionFillet>& fillets,
                              const BrickIndex& index, const RasterizeOptions& options) {
  check_voxel_budget(shapes, options);
  const float voxel = shapes.voxel;
  SparseDistanceField field;
  field.voxel = voxel;
  field.band = index.band;
  const float band = field.band;
  const Progress* progress = options.progress;
  report_progress(progress, "voxelize", 0.0);
  const std::size_t brick_count = index.keys.size();
  std::vector<std::array<float, 512>> values(brick_count);
  std::vector<char> keep(brick_count, 0);
  const float nudge = 1e-3f * voxel;  // no value exactly on the iso-surface: no coincident vertices
  const std::size_t chunk = 2048;
  for (std::size_t c0 = 0; c0 < brick_count; c0 += chunk) {
    const std::size_t c1 = std::min(brick_count, c0 + chunk);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(c0, c1, 4), [&](const auto& range) {
      for (std::size_t bi = range.begin(); bi != range.end(); ++bi) {
        if (cancel_requested(progress)) return;  // thrown after the loop
        if (index.interior[bi]) continue;        // every voxel is deeper than the band inside some piece
        const glm::ivec3 origin = brick_of_key(index.keys[bi]) * kBrickSize;
        auto& brick = values[bi];
        // brick_distance at every voxel, entry by entry over the voxels rather than voxel by
        // voxel over the entries: the same minima taken in the same order, with a piece's
        // constants and its shape looked up once a brick.
        std::array<glm::vec3, 512> points;
        for (int x = 0; x < kBrickSize; ++x)
          for (int y = 0; y < kBrickSize; ++y)
            for (int z = 0; z < kBrickSize; ++z)
              points[static_cast<std::size_t>((x * kBrickSize + y) * kBrickSize + z)] =
                  glm::vec3(origin + glm::ivec3(x, y, z)) * voxel;
        brick.fill(index.band);
        for (std::uint32_t e = index.offsets[bi]; e < index.offsets[bi + 1]; ++e) {
          const std::uint32_t entry = index.entries[e];
          if (entry & BrickIndex::kFilletEntry) {
            const JunctionFillet& fillet = fillets[entry & ~BrickIndex::kFilletEntry];
            for (std::size_t v = 0; v < points.size(); ++v)
              brick[v] = std::min(brick[v], fillet_distance(shapes, fillet, points[v]));
          } else {
            const ShapePiece& piece = shapes.pieces[entry];
            const BranchShape& shape = shapes.shapes[static_cast<std::size_t>(shapes.shape_of_branch[piece.branch])];
            for (std::size_t v = 0; v < points.size(); ++v)
              brick[v] = std::min(brick[v], piece_distance(piece, shape, points[v]));
          }
        }
        bool any = false;
        for (float& d : brick) {
          d = std::clamp(d, -band, band);
          if (std::abs(d) < nudge) d = d < 0.0f ? -nudge : nudge;
          any = any || std::abs(d) < band;
        }
        keep[bi] = any ? 1 : 0;
      }
    });
    throw_if_cancelled(progress);
    report_progress(progress, "voxelize", double(c1) / double(brick_count));
  }

  std::size_t kept = 0;
  for (char k : keep) kept += k ? 1 : 0;
  field.brick_origins.reserve(kept);
  field.bricks.reserve(kept);
  for (std::size_t bi = 0; bi < brick_count; ++bi) {
    if (!keep[bi]) continue;
    field.brick_origins.push_back(brick_of_key(index.keys[bi]) * kBrickSize);
    field.bricks.push_back(values[bi]);
  }
  report_progress(progress, "voxelize", 1.0);
  return field;
}

}  // namespace treekit
