#include "treekit/tree/curve.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

namespace treekit {
namespace {

struct HermiteBasis {
  float h00, h10, h01, h11;  // position weights
  float d00, d10, d01, d11;  // derivative weights (per unit of local s)
};

HermiteBasis basis(float s) {
  const float s2 = s * s, s3 = s2 * s;
  return {2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s,    -2 * s3 + 3 * s2, s3 - s2,
          6 * s2 - 6 * s,      3 * s2 - 4 * s + 1, -6 * s2 + 6 * s,  3 * s2 - 2 * s};
}

glm::vec3 reflect_across(glm::vec3 v, glm::vec3 axis, float axis_len2) {
  return v - (2.0f / axis_len2) * glm::dot(axis, v) * axis;
}

// The frame normal `r` (perpendicular to t0) carried by the smallest rotation that takes
// t0 onto t1: the limit of the rotation-minimising frame over a vanishing step.
glm::vec3 minimal_rotation(glm::vec3 r, glm::vec3 t0, glm::vec3 t1) {
  const float c = glm::dot(t0, t1);
  if (c <= -0.9999f) return r;  // reversal: no unique rotation, keep the normal
  return r - (glm::dot(r, t1) / (1.0f + c)) * (t0 + t1);
}

// One double-reflection step (Wang, Jüttler, Zheng, Liu 2008) from frame normal `r` at
// (x0, t0) to the point x1 with tangent t1. Steps shorter than `min_step` are float noise
// in direction: reflecting across them would twist the frame arbitrarily, so they use the
// minimal rotation instead.
glm::vec3 double_reflect(glm::vec3 r, glm::vec3 x0, glm::vec3 t0, glm::vec3 x1, glm::vec3 t1, float min_step) {
  const glm::vec3 v1 = x1 - x0;
  const float c1 = glm::dot(v1, v1);
  glm::vec3 r1;
  if (c1 <= min_step * min_step) {
    r1 = minimal_rotation(r, t0, t1);
  } else {
    const glm::vec3 rl = reflect_across(r, v1, c1);
    const glm::vec3 tl = reflect_across(t0, v1, c1);
    const glm::vec3 v2 = t1 - tl;
    const float c2 = glm::dot(v2, v2);
    r1 = c2 > 1e-12f ? reflect_across(rl, v2, c2) : rl;
  }
  // Re-orthonormalise against drift.
  r1 -= glm::dot(r1, t1) * t1;
  const float len = glm::length(r1);
  return len > 1e-12f ? r1 / len : default_normal(t1);
}

glm::vec3 safe_normalize(glm::vec3 v, glm::vec3 fallback) {
  const float len = glm::length(v);
  return len > 1e-20f ? v / len : fallback;
}

// Slopes of the monotone piecewise cubic through (knots, radii), Fritsch–Carlson with
// Fritsch–Butland's weights for uneven knots (as PCHIP): zero where the radius turns, a
// weighted harmonic mean of the two secants elsewhere, and the three-point end formula
// kept to the side of its secant. Linear radii give their own slope everywhere.
std::vector<float> radius_slopes(const std::vector<float>& knots, const std::vector<float>& radii) {
  const std::size_t n = radii.size();
  std::vector<float> m(n, 0.0f);
  // Knot spacing and secant of segment i (no temporaries: make_curve is on the per-frame
  // path of the skin and the tubes).
  const auto h = [&](std::size_t i) { return double(knots[i + 1]) - double(knots[i]); };
  const auto delta = [&](std::size_t i) { return h(i) > 0.0 ? (double(radii[i + 1]) - double(radii[i])) / h(i) : 0.0; };
  if (n == 2) {
    m[0] = m[1] = float(delta(0));
    return m;
  }
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double d0 = delta(i - 1), d1 = delta(i);
    if (d0 * d1 <= 0.0) continue;
    const double w1 = 2.0 * h(i) + h(i - 1), w2 = h(i) + 2.0 * h(i - 1);
    m[i] = float((w1 + w2) / (w1 / d0 + w2 / d1));
  }
  const auto end_slope = [](double h0, double h1, double d0, double d1) {
    const double s = h0 + h1 > 0.0 ? ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1) : d0;
    if (s * d0 <= 0.0) return 0.0;
    if (d0 * d1 < 0.0 && std::abs(s) > 3.0 * std::abs(d0)) return 3.0 * d0;
    return s;
  };
  m[0] = float(end_slope(h(0), h(1), delta(0), delta(1)));
  m[n - 1] = float(end_slope(h(n - 2), h(n - 3), delta(n - 2), delta(n - 3)));
  return m;
}

}  // namespace

BranchCurve make_curve(std::span<const ControlVertex> cvs) {
  assert(cvs.size() >= 2);
  BranchCurve c;
  const std::size_t n = cvs.size();
  c.points.resize(n);
  c.radii.resize(n);
  c.knots.resize(n);
  c.derivatives.resize(n);
  double total = 0.0;
  std::vector<double> cumulative(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    c.points[i] = cvs[i].position;
    c.radii[i] = cvs[i].radius;
    if (i > 0) total += glm::length(cvs[i].position - cvs[i - 1].position);
    cumulative[i] = total;
  }
  c.polyline_length = static_cast<float>(total);
  const double inv = total > 0.0 ? 1.0 / total : 0.0;
  for (std::size_t i = 0; i < n; ++i) c.knots[i] = static_cast<float>(cumulative[i] * inv);
  c.knots[n - 1] = 1.0f;

  c.radius_slopes = radius_slopes(c.knots, c.radii);
  auto secant = [&](std::size_t i) {  // dp/du over segment i
    const float h = c.knots[i + 1] - c.knots[i];
    return h > 0.0f ? (c.points[i + 1] - c.points[i]) / h : glm::vec3(0.0f);
  };
  if (n == 2) {
    c.derivatives[0] = c.derivatives[1] = secant(0);
    return c;
  }
  // Interior: the derivative of the parabola through three neighbouring CVs (Bessel),
  // which is exact for CVs evenly spaced on a circle's arc and keeps the spline C1.
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const float h0 = c.knots[i] - c.knots[i - 1], h1 = c.knots[i + 1] - c.knots[i];
    const float sum = h0 + h1;
    c.derivatives[i] = sum > 0.0f ? (h1 * secant(i - 1) + h0 * secant(i)) / sum : glm::vec3(0.0f);
  }
  // Ends: the same parabola's derivative at the end CV.
  c.derivatives[0] = 2.0f * secant(0) - c.derivatives[1];
  c.derivatives[n - 1] = 2.0f * secant(n - 2) - c.derivatives[n - 2];
  return c;
}

std::size_t segment_at(const BranchCurve& curve, float u) {
  const auto& k = curve.knots;
  if (u <= k.front()) return 0;
  if (u >= k.back()) return k.size() - 2;
  const auto it = std::upper_bound(k.begin(), k.end(), u);
  return std::min<std::size_t>(static_cast<std::size_t>(it - k.begin()) - 1, k.size() - 2);
}

namespace {
struct SegmentEval {
  glm::vec3 position;
  glm::vec3 derivative;  // dp/du
  float radius;
};

SegmentEval eval_segment(const BranchCurve& c, std::size_t seg, float u) {
  const float k0 = c.knots[seg], h = c.knots[seg + 1] - k0;
  const float s = h > 0.0f ? std::clamp((u - k0) / h, 0.0f, 1.0f) : 0.0f;
  const HermiteBasis b = basis(s);
  const glm::vec3 &p0 = c.points[seg], &p1 = c.points[seg + 1];
  const glm::vec3 m0 = c.derivatives[seg] * h, m1 = c.derivatives[seg + 1] * h;
  SegmentEval e;
  e.position = b.h00 * p0 + b.h10 * m0 + b.h01 * p1 + b.h11 * m1;
  const glm::vec3 dps = b.d00 * p0 + b.d10 * m0 + b.d01 * p1 + b.d11 * m1;
  e.derivative = h > 0.0f ? dps / h : p1 - p0;
  e.radius = b.h00 * c.radii[seg] + b.h10 * (c.radius_slopes[seg] * h) + b.h01 * c.radii[seg + 1] +
             b.h11 * (c.radius_slopes[seg + 1] * h);
  return e;
}

glm::vec3 segment_direction(const BranchCurve& c, std::size_t seg) {
  return safe_normalize(c.points[seg + 1] - c.points[seg], glm::vec3(0, 0, 1));
}
}  // namespace

CurvePoint evaluate(const BranchCurve& curve, float u) {
  u = std::clamp(u, 0.0f, 1.0f);
  const std::size_t seg = segment_at(curve, u);
  const SegmentEval e = eval_segment(curve, seg, u);
  return {e.position, safe_normalize(e.derivative, segment_direction(curve, seg)), e.radius};
}

glm::vec3 evaluate_position(const BranchCurve& curve, float u) {
  u = std::clamp(u, 0.0f, 1.0f);
  return eval_segment(curve, segment_at(curve, u), u).position;
}

float arc_length(const BranchCurve& curve, float u0, float u1) {
  u0 = std::clamp(u0, 0.0f, 1.0f);
  u1 = std::clamp(u1, 0.0f, 1.0f);
  if (u1 <= u0) return 0.0f;
  static constexpr std::array<double, 5> x = {0.0, -0.5384693101056831, 0.5384693101056831, -0.9061798459386640,
                                              0.9061798459386640};
  static constexpr std::array<double, 5> w = {0.5688888888888889, 0.4786286704993665, 0.4786286704993665,
                                              0.2369268850561891, 0.2369268850561891};
  double total = 0.0;
  for (std::size_t seg = segment_at(curve, u0); seg + 1 < curve.knots.size(); ++seg) {
    const float a = std::max(u0, curve.knots[seg]);
    const float b = std::min(u1, curve.knots[seg + 1]);
    if (b > a) {
      const double half = 0.5 * (b - a), mid = 0.5 * (a + b);
      for (int q = 0; q < 5; ++q) {
        const float uq = static_cast<float>(mid + half * x[q]);
        total += w[q] * half * glm::length(eval_segment(curve, seg, uq).derivative);
      }
    }
    if (curve.knots[seg + 1] >= u1) break;
  }
  return static_cast<float>(total);
}

glm::vec3 default_normal(glm::vec3 tangent) {
  const glm::vec3 helper = std::abs(tangent.z) < 0.9f ? glm::vec3(0, 0, 1) : glm::vec3(1, 0, 0);
  return safe_normalize(glm::cross(helper, tangent), glm::vec3(1, 0, 0));
}

std::vector<CurveFrame> rotation_minimising_frames(const BranchCurve& curve, std::span<const float> us,
                                                   glm::vec3 initial_normal, const FrameOptions& options) {
  const int steps = std::max(1, options.steps_per_segment);
  const std::size_t segments = curve.knots.size() - 1;
  const std::size_t grid = segments * static_cast<std::size_t>(steps) + 1;

  // Frames on the fixed grid.
  std::vector<float> grid_u(grid);
  std::vector<glm::vec3> grid_x(grid), grid_t(grid), grid_r(grid);
  for (std::size_t s = 0; s < segments; ++s)
    for (int j = 0; j < steps; ++j)
      grid_u[s * steps + j] = curve.knots[s] + (curve.knots[s + 1] - curve.knots[s]) * (float(j) / float(steps));
  grid_u[grid - 1] = 1.0f;
  for (std::size_t g = 0; g < grid; ++g) {
    const std::size_t seg = std::min(g / steps, segments - 1);
    const SegmentEval e = eval_segment(curve, seg, grid_u[g]);
    grid_x[g] = e.position;
    grid_t[g] = safe_normalize(e.derivative, segment_direction(curve, seg));
  }
  // Far below any real step of the grid, far above float noise for this curve's size.
  float extent = 0.0f;
  for (const glm::vec3& p : curve.points) extent = std::max(extent, glm::length(p));
  const float min_step = 1e-5f * std::max(curve.polyline_length, 1e-3f) / float(steps) + 1e-6f * extent;
  glm::vec3 r0 = initial_normal - glm::dot(initial_normal, grid_t[0]) * grid_t[0];
  grid_r[0] = safe_normalize(r0, default_normal(grid_t[0]));
  for (std::size_t g = 1; g < grid; ++g)
    grid_r[g] = double_reflect(grid_r[g - 1], grid_x[g - 1], grid_t[g - 1], grid_x[g], grid_t[g], min_step);

  std::vector<CurveFrame> frames(us.size());
  for (std::size_t q = 0; q < us.size(); ++q) {
    const float u = std::clamp(us[q], 0.0f, 1.0f);
    const std::size_t seg = segment_at(curve, u);
    const SegmentEval e = eval_segment(curve, seg, u);
    const glm::vec3 t = safe_normalize(e.derivative, segment_direction(curve, seg));
    // Grid point at or before u, within the same segment.
    const float local = curve.knots[seg + 1] > curve.knots[seg]
                            ? (u - curve.knots[seg]) / (curve.knots[seg + 1] - curve.knots[seg])
                            : 0.0f;
    std::size_t g =
        seg * steps + std::min<std::size_t>(steps - 1, static_cast<std::size_t>(std::max(0.0f, local) * steps));
    if (g + 1 < grid && grid_u[g + 1] <= u) ++g;
    const glm::vec3 r =
        grid_u[g] == u ? grid_r[g] : double_reflect(grid_r[g], grid_x[g], grid_t[g], e.position, t, min_step);
    CurveFrame& f = frames[q];
    f.position = e.position;
    f.tangent = t;
    f.normal = r;
    f.binormal = glm::cross(t, r);
    f.radius = e.radius;
    f.u = u;
  }
  return frames;
}

namespace {

// The trunk's normal at u = 0: towards the first branch that leaves it (children before
// grandchildren, lower parent_u first, then storage order), that is the start tangent of
// the first one turned at least kLeaves away from the trunk's base tangent, projected onto
// the plane normal to it; else towards the side the trunk bends to; else default_normal.
constexpr float kLeaves = 0.1f;  // sine of the least angle that counts as leaving

glm::vec3 trunk_initial_normal(const Tree& tree, const TreeTopology& topo, std::span<const BranchCurve> curves,
                               std::uint32_t trunk) {
  const glm::vec3 t0 = evaluate(curves[trunk], 0.0f).tangent;
  std::vector<std::uint32_t> generation{trunk}, next, children;
  while (!generation.empty()) {
    next.clear();
    for (std::uint32_t b : generation) {
      children.assign(topo.children.begin() + topo.child_offsets[b], topo.children.begin() + topo.child_offsets[b + 1]);
      std::sort(children.begin(), children.end(), [&](std::uint32_t x, std::uint32_t y) {
        const float ux = tree.branches[x].parent_u, uy = tree.branches[y].parent_u;
        return ux != uy ? ux < uy : x < y;
      });
      for (std::uint32_t c : children) {
        const glm::vec3 d = evaluate(curves[c], 0.0f).tangent;
        const glm::vec3 across = d - glm::dot(d, t0) * t0;
        const float len = glm::length(across);
        if (len >= kLeaves) return across / len;
      }
      next.insert(next.end(), children.begin(), children.end());
    }
    generation.swap(next);
  }
  const BranchCurve& curve = curves[trunk];
  glm::vec3 side(0.0f);
  for (const glm::vec3& p : curve.points) {
    const glm::vec3 off = p - curve.points.front();
    side += off - glm::dot(off, t0) * t0;
  }
  const float len = glm::length(side);
  if (len > 1e-4f * curve.polyline_length * float(curve.points.size())) return side / len;
  return default_normal(t0);
}

// A child's normal at u = 0 from its parent's frame where it starts.
glm::vec3 carried_initial_normal(const CurveFrame& parent, glm::vec3 tangent) {
  const glm::vec3 projected = parent.normal - glm::dot(parent.normal, tangent) * tangent;
  const float len = glm::length(projected);
  if (len >= 1e-3f) return projected / len;
  // The child leaves along the parent's normal: carry the frame by the smallest rotation
  // from the parent's tangent onto the child's instead.
  glm::vec3 turned = minimal_rotation(parent.normal, parent.tangent, tangent);
  turned -= glm::dot(turned, tangent) * tangent;
  const float turned_len = glm::length(turned);
  return turned_len > 1e-6f ? turned / turned_len : default_normal(tangent);
}

}  // namespace

std::vector<glm::vec3> branch_initial_normals(const Tree& tree, std::span<const BranchCurve> curves) {
  const std::size_t n = tree.branches.size();
  assert(curves.size() == n);
  const TreeTopology topo = build_topology(tree);
  std::vector<glm::vec3> normals(n, glm::vec3(0.0f));
  // Generations: trunks first, then every branch one level below the last.
  std::vector<std::uint32_t> depth(n, 0);
  std::uint32_t deepest = 0;
  for (std::uint32_t b : topo.order) {
    if (topo.parent_index[b] < 0) continue;
    depth[b] = depth[static_cast<std::size_t>(topo.parent_index[b])] + 1;
    deepest = std::max(deepest, depth[b]);
  }
  std::vector<std::vector<std::uint32_t>> generations(deepest + 1);
  for (std::uint32_t b : topo.order) generations[depth[b]].push_back(b);

  const std::vector<std::uint32_t>& trunks = generations.front();
  tbb::parallel_for(std::size_t{0}, trunks.size(),
                    [&](std::size_t i) { normals[trunks[i]] = trunk_initial_normal(tree, topo, curves, trunks[i]); });
  // Each parent writes only its own children's normals, from its frames at their parent_u.
  for (const std::vector<std::uint32_t>& parents : generations)
    tbb::parallel_for(std::size_t{0}, parents.size(), [&](std::size_t i) {
      const std::uint32_t p = parents[i];
      const std::uint32_t c0 = topo.child_offsets[p], c1 = topo.child_offsets[p + 1];
      if (c0 == c1) return;
      std::vector<float> us;
      us.reserve(c1 - c0);
      for (std::uint32_t k = c0; k < c1; ++k) us.push_back(tree.branches[topo.children[k]].parent_u);
      const std::vector<CurveFrame> frames = rotation_minimising_frames(curves[p], us, normals[p]);
      for (std::uint32_t k = c0; k < c1; ++k) {
        const std::uint32_t c = topo.children[k];
        normals[c] = carried_initial_normal(frames[k - c0], evaluate(curves[c], 0.0f).tangent);
      }
    });
  return normals;
}

std::vector<glm::vec3> branch_initial_normals(const Tree& tree) {
  std::vector<BranchCurve> curves(tree.branches.size());
  tbb::parallel_for(std::size_t{0}, curves.size(),
                    [&](std::size_t b) { curves[b] = make_curve(tree.branches[b].cvs); });
  return branch_initial_normals(tree, curves);
}

}  // namespace treekit
