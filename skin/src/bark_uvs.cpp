#include "treekit/skin/bark_uvs.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

constexpr float kTwoPi = 2.0f * std::numbers::pi_v<float>;

// Where a corner sits in a branch's chart: the curve parameter and the offset from the
// curve point in the rest frame there (normal, binormal, tangent), as a skin influence has,
// with the arc length from the branch's base and the radius at u.
struct ChartPoint {
  float u = 0.0f;
  glm::vec3 offset{0.0f};
  float arc = 0.0f;
  float radius = 0.0f;
};

struct BranchCharts {
  std::vector<BranchCurve> curves;
  std::vector<glm::vec3> initial_normals;
  std::vector<std::vector<float>> knot_arc;  // arc length from the branch's base to each CV
  std::vector<float> v_start;                // arc length from the root of its line to its base
  std::vector<char> root;                    // a trunk: its base may be a flat cut
};

BranchCharts branch_charts(const Tree& rest) {
  BranchCharts c;
  const std::size_t n = rest.branches.size();
  c.curves.reserve(n);
  for (const Branch& b : rest.branches) c.curves.push_back(make_curve(b.cvs));
  c.initial_normals = branch_initial_normals(rest, c.curves);
  c.knot_arc.resize(n);
  for (std::size_t b = 0; b < n; ++b) {
    const BranchCurve& curve = c.curves[b];
    std::vector<float>& arc = c.knot_arc[b];
    arc.resize(curve.knots.size(), 0.0f);
    for (std::size_t i = 1; i < arc.size(); ++i)
      arc[i] = arc[i - 1] + arc_length(curve, curve.knots[i - 1], curve.knots[i]);
  }
  const TreeTopology topology = build_topology(rest);
  c.v_start.assign(n, 0.0f);
  c.root.assign(n, 0);
  for (std::uint32_t b : topology.order) {
    const std::int32_t p = topology.parent_index[b];
    if (p < 0) {
      c.root[b] = 1;
      continue;
    }
    const BranchCurve& parent = c.curves[std::size_t(p)];
    const float pu = std::clamp(rest.branches[b].parent_u, 0.0f, 1.0f);
    const std::size_t seg = segment_at(parent, pu);
    c.v_start[b] =
        c.v_start[std::size_t(p)] + c.knot_arc[std::size_t(p)][seg] + arc_length(parent, parent.knots[seg], pu);
  }
  return c;
}

float arc_to(const BranchCharts& c, std::uint32_t b, float u) {
  const BranchCurve& curve = c.curves[b];
  const std::size_t seg = segment_at(curve, u);
  return c.knot_arc[b][seg] + arc_length(curve, curve.knots[seg], u);
}

// The nearest point of branch b's curve to x, for a corner the branch does not hold (a
// triangle at the edge of a blend whose corners share no branch). Rare: a sampled search
// refined by golden sections is plenty.
ChartPoint project_onto(const BranchCharts& c, const FrameOptions& frames, std::uint32_t b, glm::vec3 x) {
  const BranchCurve& curve = c.curves[b];
  constexpr int kSamples = 64;
  auto distance2 = [&](float u) {
    const glm::vec3 d = x - evaluate_position(curve, u);
    return glm::dot(d, d);
  };
  int best = 0;
  float best_d = distance2(0.0f);
  for (int i = 1; i <= kSamples; ++i) {
    const float d = distance2(float(i) / kSamples);
    if (d < best_d) best_d = d, best = i;
  }
  float lo = std::max(0.0f, float(best - 1) / kSamples), hi = std::min(1.0f, float(best + 1) / kSamples);
  constexpr float kGolden = 0.6180339887f;
  for (int i = 0; i < 40; ++i) {
    const float a = hi - kGolden * (hi - lo), z = lo + kGolden * (hi - lo);
    if (distance2(a) < distance2(z))
      hi = z;
    else
      lo = a;
  }
  ChartPoint p;
  p.u = 0.5f * (lo + hi);
  p.arc = arc_to(c, b, p.u);
  p.radius = evaluate(curve, p.u).radius;
  const float us[1] = {p.u};
  const CurveFrame f = rotation_minimising_frames(curve, us, c.initial_normals[b], frames)[0];
  const glm::vec3 d = x - f.position;
  p.offset = {glm::dot(d, f.normal), glm::dot(d, f.binormal), glm::dot(d, f.tangent)};
  return p;
}

struct TriangleChart {
  std::array<glm::vec2, 3> uv;
  std::uint32_t branch = 0;
  bool base = false;
  int projected = 0;
};

// `along` holds, per influence of `skin`, the arc length to its u and the radius there: a
// vertex is a corner of about six triangles, each of which would compute them again.
TriangleChart map_triangle(const Mesh& mesh, const SkinBinding& skin, const std::vector<glm::vec2>& along,
                           const BranchCharts& charts, const BarkUvOptions& options, std::size_t t) {
  const glm::uvec3 tri = mesh.triangles[t];
  // The branch that holds the three corners most.
  std::array<std::uint32_t, 3 * kMaxSkinInfluences> branches{};
  std::array<float, 3 * kMaxSkinInfluences> scores{};
  int candidates = 0;
  for (int k = 0; k < 3; ++k)
    for (std::uint32_t i = skin.influence_offsets[tri[k]]; i < skin.influence_offsets[tri[k] + 1]; ++i) {
      const SkinInfluence& inf = skin.influences[i];
      int at = 0;
      while (at < candidates && branches[at] != inf.branch) ++at;
      if (at == candidates) branches[candidates] = inf.branch, scores[candidates++] = 0.0f;
      scores[at] += inf.weight;
    }
  int best = 0;
  for (int i = 1; i < candidates; ++i)
    if (scores[i] > scores[best] || (scores[i] == scores[best] && branches[i] < branches[best])) best = i;
  TriangleChart out;
  out.branch = branches[best];
  const std::uint32_t b = out.branch;

  std::array<ChartPoint, 3> at;
  for (int k = 0; k < 3; ++k) {
    bool found = false;
    for (std::uint32_t i = skin.influence_offsets[tri[k]]; i < skin.influence_offsets[tri[k] + 1]; ++i)
      if (skin.influences[i].branch == b) {
        at[k] = {skin.influences[i].u, skin.influences[i].offset, along[i].x, along[i].y};
        found = true;
        break;
      }
    if (!found) {
      at[k] = project_onto(charts, options.bind.frames, b, mesh.positions[tri[k]]);
      ++out.projected;
    }
  }
  const float scale = 1.0f / options.texture_size;

  // A trunk's flat base: every corner at the start of the curve on a face that looks back
  // along it. Unrolling would crush the disc onto one ring; its own plane maps it as it is.
  if (charts.root[b] && at[0].u <= 1e-3f && at[1].u <= 1e-3f && at[2].u <= 1e-3f) {
    const glm::vec3 n = glm::cross(at[1].offset - at[0].offset, at[2].offset - at[0].offset);
    const float length = glm::length(n);
    if (length > 0.0f && n.z < -0.7f * length) {
      for (int k = 0; k < 3; ++k) out.uv[k] = glm::vec2(at[k].offset.x, -at[k].offset.y) * scale;
      out.base = true;
      return out;
    }
  }

  std::array<float, 3> angle{}, radius{};
  std::array<bool, 3> pole{};
  int poles = 0;
  for (int k = 0; k < 3; ++k) {
    radius[k] = at[k].radius;
    const float rho = std::hypot(at[k].offset.x, at[k].offset.y);
    pole[k] = !(rho > 1e-5f * std::max(radius[k], 1e-4f));
    poles += pole[k];
    if (!pole[k]) {
      // A tube's ring puts a vertex on angle 0 itself: rounding must not send it round to 2π
      // in one pose of the tree and keep it at 0 in another.
      angle[k] = std::atan2(at[k].offset.y, at[k].offset.x);
      if (angle[k] < -1e-3f) angle[k] += kTwoPi;
    }
  }
  // Across the line at angle 0 the corners unroll on one side of it.
  float lo = kTwoPi, hi = 0.0f;
  for (int k = 0; k < 3; ++k)
    if (!pole[k]) lo = std::min(lo, angle[k]), hi = std::max(hi, angle[k]);
  if (hi - lo > std::numbers::pi_v<float>)
    for (int k = 0; k < 3; ++k)
      if (!pole[k] && angle[k] < std::numbers::pi_v<float>) angle[k] += kTwoPi;
  // A corner on the axis (a tip's apex) has no angle: it takes its neighbours' mean.
  if (poles > 0 && poles < 3) {
    float sum = 0.0f;
    for (int k = 0; k < 3; ++k)
      if (!pole[k]) sum += angle[k];
    for (int k = 0; k < 3; ++k)
      if (pole[k]) angle[k] = sum / float(3 - poles);
  }
  for (int k = 0; k < 3; ++k) {
    out.uv[k] = glm::vec2(angle[k] * radius[k], charts.v_start[b] + at[k].arc + at[k].offset.z) * scale;
  }
  return out;
}

void check_options(const BarkUvOptions& options) {
  if (!(options.texture_size > 0.0f) || !std::isfinite(options.texture_size))
    throw InvalidParameter("bark_uvs: texture_size must be a positive number of metres, not " +
                           std::to_string(options.texture_size));
}

// Area-weighted median density and the share of area within 2× of it, from a histogram of
// log2 density (1/256 of an octave: the median is good to 0.3%).
void density_report(const Mesh& mesh, const std::vector<glm::vec2>& uvs, float texture_size, BarkUvReport& report) {
  constexpr int kBinsPerOctave = 256, kOctaves = 32;
  constexpr int kBins = kBinsPerOctave * kOctaves;
  std::vector<double> histogram(kBins, 0.0);
  double total = 0.0;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const glm::uvec3 tri = mesh.triangles[t];
    const float area = 0.5f * glm::length(glm::cross(mesh.positions[tri[1]] - mesh.positions[tri[0]],
                                                     mesh.positions[tri[2]] - mesh.positions[tri[0]]));
    if (!(area > 0.0f)) continue;
    const glm::vec2 a = uvs[3 * t + 1] - uvs[3 * t], c = uvs[3 * t + 2] - uvs[3 * t];
    const float uv_area = 0.5f * std::abs(a.x * c.y - a.y * c.x);
    const float density = std::sqrt(uv_area / area) * texture_size;
    const int bin = density > 0.0f ? int(std::floor((std::log2(density) + kOctaves / 2) * kBinsPerOctave)) : 0;
    histogram[std::size_t(std::clamp(bin, 0, kBins - 1))] += area;
    total += area;
  }
  if (!(total > 0.0)) return;
  double below = 0.0;
  int median = 0;
  while (median < kBins - 1 && below + histogram[std::size_t(median)] < 0.5 * total)
    below += histogram[std::size_t(median++)];
  report.density_median = std::exp2(float(median + 0.5) / kBinsPerOctave - kOctaves / 2);
  double within = 0.0;
  for (int i = std::max(0, median - kBinsPerOctave); i <= std::min(kBins - 1, median + kBinsPerOctave); ++i)
    within += histogram[std::size_t(i)];
  report.area_within_2x = float(within / total);
}

}  // namespace

BarkUvResult bark_uvs(const Mesh& mesh, const Tree& rest, const BarkUvOptions& options) {
  check_options(options);
  Mesh positions;
  positions.positions = mesh.positions;
  positions.triangles = mesh.triangles;
  const SkinBinding skin = bind_skin(std::move(positions), rest, options.bind).skin;
  const BranchCharts charts = branch_charts(rest);
  std::vector<glm::vec2> along(skin.influences.size());
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, along.size(), 4096), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) {
          const SkinInfluence& inf = skin.influences[i];
          along[i] = {arc_to(charts, inf.branch, inf.u), evaluate(charts.curves[inf.branch], inf.u).radius};
        }
      });

  const std::size_t triangles = mesh.triangles.size();
  BarkUvResult result;
  result.corner_uvs.resize(3 * triangles);
  std::vector<std::uint32_t> chart(triangles);
  std::vector<char> base(triangles);
  std::vector<int> projected(triangles);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, triangles, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t) {
      const TriangleChart c = map_triangle(mesh, skin, along, charts, options, t);
      for (int k = 0; k < 3; ++k) result.corner_uvs[3 * t + k] = c.uv[k];
      chart[t] = c.branch;
      base[t] = c.base;
      projected[t] = c.projected;
    }
  });

  BarkUvReport& report = result.report;
  std::vector<char> used(rest.branches.size(), 0);
  for (std::size_t t = 0; t < triangles; ++t) {
    used[chart[t]] = 1;
    report.base_triangles += base[t];
    report.projected_corners += std::size_t(projected[t]);
  }
  report.charts = std::size_t(std::count(used.begin(), used.end(), 1));
  // A seam vertex: its triangles give it more than one UV.
  std::vector<glm::vec2> first(mesh.positions.size());
  std::vector<char> state(mesh.positions.size(), 0);  // 0 unseen, 1 one UV, 2 seam
  for (std::size_t t = 0; t < triangles; ++t)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = mesh.triangles[t][k];
      const glm::vec2 uv = result.corner_uvs[3 * t + k];
      if (state[v] == 0)
        first[v] = uv, state[v] = 1;
      else if (state[v] == 1 && first[v] != uv)
        state[v] = 2;
    }
  report.seam_vertices = std::size_t(std::count(state.begin(), state.end(), 2));
  density_report(mesh, result.corner_uvs, options.texture_size, report);
  return result;
}

}  // namespace treekit
