#include "treekit/mesh/curve_frames.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <string>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

// The rotation of least angle taking unit `from` onto unit `to`, applied to v (Rodrigues
// in the half-angle form, exact for parallel vectors, stable up to nearly opposite ones).
glm::vec3 minimal_rotation_apply(glm::vec3 from, glm::vec3 to, glm::vec3 v) {
  const float c = glm::dot(from, to);
  if (c >= 1.0f) return v;
  const glm::vec3 axis = glm::cross(from, to);
  if (c <= -1.0f + 1e-6f) {
    // Opposite: any half turn about an axis perpendicular to `from` is minimal.
    const glm::vec3 k = default_normal(from);
    return 2.0f * glm::dot(k, v) * k - v;
  }
  // R v = v c + (axis × v) + axis (axis · v) / (1 + c)
  return v * c + glm::cross(axis, v) + axis * (glm::dot(axis, v) / (1.0f + c));
}

// The rotation that best carries the points `rest` onto `posed` (least squares, after
// removing the centroids; Horn 1987: the quaternion is the eigenvector of the largest
// eigenvalue of a symmetric 4 × 4 matrix, found here by cyclic Jacobi). Returns false when
// the points do not fix a rotation (all on one line, or the largest eigenvalue is double).
bool best_fit_rotation(std::span<const glm::dvec3> rest, std::span<const glm::dvec3> posed, glm::dquat& out) {
  const std::size_t n = rest.size();
  if (n < 3) return false;
  glm::dvec3 cr(0.0), cp(0.0);
  for (std::size_t i = 0; i < n; ++i) {
    cr += rest[i];
    cp += posed[i];
  }
  cr /= double(n);
  cp /= double(n);
  double S[3][3] = {};
  double scale = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const glm::dvec3 a = rest[i] - cr, b = posed[i] - cp;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) S[r][c] += a[r] * b[c];
    scale += glm::dot(a, a);
  }
  if (!(scale > 0.0)) return false;
  const double Sxx = S[0][0], Sxy = S[0][1], Sxz = S[0][2], Syx = S[1][0], Syy = S[1][1], Syz = S[1][2], Szx = S[2][0],
               Szy = S[2][1], Szz = S[2][2];
  double N[4][4] = {{Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx},
                    {Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz},
                    {Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy},
                    {Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz}};
  double V[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
  for (int sweep = 0; sweep < 50; ++sweep) {
    double off = 0.0;
    for (int p = 0; p < 4; ++p)
      for (int q = p + 1; q < 4; ++q) off += N[p][q] * N[p][q];
    if (off < 1e-30 * scale * scale) break;
    for (int p = 0; p < 4; ++p)
      for (int q = p + 1; q < 4; ++q) {
        if (std::abs(N[p][q]) < 1e-300) continue;
        const double theta = 0.5 * (N[q][q] - N[p][p]) / N[p][q];
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (int k = 0; k < 4; ++k) {
          const double nkp = N[k][p], nkq = N[k][q];
          N[k][p] = c * nkp - s * nkq;
          N[k][q] = s * nkp + c * nkq;
        }
        for (int k = 0; k < 4; ++k) {
          const double npk = N[p][k], nqk = N[q][k];
          N[p][k] = c * npk - s * nqk;
          N[q][k] = s * npk + c * nqk;
        }
        for (int k = 0; k < 4; ++k) {
          const double vkp = V[k][p], vkq = V[k][q];
          V[k][p] = c * vkp - s * vkq;
          V[k][q] = s * vkp + c * vkq;
        }
      }
  }
  int best = 0;
  for (int k = 1; k < 4; ++k)
    if (N[k][k] > N[best][best]) best = k;
  double second = -1e300;
  for (int k = 0; k < 4; ++k)
    if (k != best) second = std::max(second, N[k][k]);
  if (N[best][best] - second < 1e-6 * scale) return false;
  out = glm::normalize(glm::dquat(V[0][best], V[1][best], V[2][best], V[3][best]));
  return true;
}

glm::vec3 to_frame(const CurveFrame& f, glm::vec3 v) {
  return {glm::dot(v, f.normal), glm::dot(v, f.binormal), glm::dot(v, f.tangent)};
}
glm::vec3 from_frame(const CurveFrame& f, glm::vec3 c) { return c.x * f.normal + c.y * f.binormal + c.z * f.tangent; }

}  // namespace

SkeletonSampling sample_skeleton(const Tree& rest, const SkeletonSamplingOptions& options) {
  const int steps = std::max(1, options.samples_per_segment);
  SkeletonSampling s;
  s.samples_per_segment = steps;
  s.first_sample.reserve(rest.branches.size() + 1);
  s.first_sample.push_back(0);
  for (std::uint32_t b = 0; b < rest.branches.size(); ++b) {
    const BranchCurve curve = make_curve(rest.branches[b].cvs);
    const std::size_t segments = curve.knots.size() - 1;
    for (std::size_t seg = 0; seg < segments; ++seg)
      for (int j = 0; j < steps; ++j) {
        s.u.push_back(curve.knots[seg] + (curve.knots[seg + 1] - curve.knots[seg]) * (float(j) / float(steps)));
        s.branch.push_back(b);
      }
    s.u.push_back(1.0f);
    s.branch.push_back(b);
    s.first_sample.push_back(static_cast<std::uint32_t>(s.u.size()));
  }
  return s;
}

SampleInterval locate_sample(const SkeletonSampling& sampling, const BranchCurve& rest_curve, std::uint32_t branch,
                             float u) {
  const std::uint32_t first = sampling.first_sample[branch];
  const std::uint32_t last = sampling.first_sample[branch + 1] - 1;
  u = std::clamp(u, 0.0f, 1.0f);
  const std::size_t seg = segment_at(rest_curve, u);
  const float k0 = rest_curve.knots[seg], k1 = rest_curve.knots[seg + 1];
  const int steps = sampling.samples_per_segment;
  const float local = k1 > k0 ? std::clamp((u - k0) / (k1 - k0), 0.0f, 1.0f) * float(steps) : 0.0f;
  const int j = std::min(steps - 1, static_cast<int>(local));
  SampleInterval interval;
  interval.sample =
      first + static_cast<std::uint32_t>(seg) * static_cast<std::uint32_t>(steps) + static_cast<std::uint32_t>(j);
  assert(interval.sample < last);
  const float u0 = sampling.u[interval.sample], u1 = sampling.u[interval.sample + 1];
  interval.fraction = u1 > u0 ? std::clamp((u - u0) / (u1 - u0), 0.0f, 1.0f) : 0.0f;
  if (interval.fraction >= 1.0f && interval.sample + 1 == last) {
    interval.sample = last;
    interval.fraction = 0.0f;
  }
  return interval;
}

SkeletonCurves rest_skeleton(const Tree& rest, const FrameOptions&) {
  SkeletonCurves s;
  s.curves.resize(rest.branches.size());
  tbb::parallel_for(std::size_t{0}, rest.branches.size(),
                    [&](std::size_t b) { s.curves[b] = make_curve(rest.branches[b].cvs); });
  s.initial_normals = branch_initial_normals(rest, s.curves);
  return s;
}

void require_same_branches(const Tree& rest, const Tree& posed, std::string_view source) {
  if (posed.branches.size() != rest.branches.size())
    throw InvalidTree(std::string(source) + ": has " + std::to_string(posed.branches.size()) +
                      " branches, the rest tree " + std::to_string(rest.branches.size()));
  for (std::size_t b = 0; b < rest.branches.size(); ++b) {
    const Branch &r = rest.branches[b], &p = posed.branches[b];
    if (r.id != p.id || r.parent != p.parent || r.cvs.size() != p.cvs.size())
      throw InvalidTree(std::string(source) + ": branch " + std::to_string(b) + " (id " + std::to_string(p.id) +
                        ") differs from the rest tree in id, parent or CV count");
  }
}

SkeletonCurves posed_skeleton(const Tree& rest, const SkeletonCurves& rest_curves, const Tree& posed,
                              const FrameOptions& options) {
  require_same_branches(rest, posed);
  const TreeTopology topo = build_topology(rest);
  const std::size_t n = rest.branches.size();
  SkeletonCurves s;
  s.curves.resize(n);
  s.initial_normals.resize(n);
  // Posing keeps segment lengths, so the posed knots equal the rest ones up to rounding;
  // taking the rest knots exactly keeps every sample on the same point of the frame grid in
  // rest and pose (a query a rounding error away from a grid point would be reached by a
  // double-reflection step over a noise-sized chord, which can twist the frame).
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t b) {
    s.curves[b] = make_curve(posed.branches[b].cvs);
    s.curves[b].knots = rest_curves.curves[b].knots;
  });

  // Parents before children. Each branch computes its children's initial normals from its
  // own rest and posed frames at their parent_u, so the work of one branch only writes its
  // children's slots; generations are processed in topological order.
  for (std::uint32_t b : topo.order) {
    if (topo.parent_index[b] < 0) {
      // A tangent cannot tell a trunk's turn about its own axis: take it from the rotation
      // that best carries the whole tree hanging from it, then correct the tangent exactly.
      std::vector<glm::dvec3> rest_points, posed_points;
      std::vector<std::uint32_t> stack = {b};
      while (!stack.empty()) {
        const std::uint32_t k = stack.back();
        stack.pop_back();
        for (std::size_t i = 0; i < rest.branches[k].cvs.size(); ++i) {
          rest_points.emplace_back(rest.branches[k].cvs[i].position);
          posed_points.emplace_back(posed.branches[k].cvs[i].position);
        }
        for (std::uint32_t c = topo.child_offsets[k]; c < topo.child_offsets[k + 1]; ++c)
          stack.push_back(topo.children[c]);
      }
      glm::vec3 t_rest = evaluate(rest_curves.curves[b], 0.0f).tangent;
      glm::vec3 normal = rest_curves.initial_normals[b];
      glm::dquat fit;
      if (best_fit_rotation(rest_points, posed_points, fit)) {
        const glm::quat q(fit);
        t_rest = glm::normalize(q * t_rest);
        normal = q * normal;
      }
      const glm::vec3 t_posed = evaluate(s.curves[b], 0.0f).tangent;
      s.initial_normals[b] = minimal_rotation_apply(t_rest, t_posed, normal);
    }
    const std::uint32_t c0 = topo.child_offsets[b], c1 = topo.child_offsets[b + 1];
    if (c0 == c1) continue;
    std::vector<float> us;
    us.reserve(c1 - c0);
    for (std::uint32_t k = c0; k < c1; ++k) us.push_back(rest.branches[topo.children[k]].parent_u);
    const auto rest_frames =
        rotation_minimising_frames(rest_curves.curves[b], us, rest_curves.initial_normals[b], options);
    const auto posed_frames = rotation_minimising_frames(s.curves[b], us, s.initial_normals[b], options);
    for (std::uint32_t k = c0; k < c1; ++k) {
      const std::uint32_t c = topo.children[k];
      const CurveFrame &fr = rest_frames[k - c0], &fp = posed_frames[k - c0];
      const glm::vec3 normal = from_frame(fp, to_frame(fr, rest_curves.initial_normals[c]));
      const glm::vec3 tangent = from_frame(fp, to_frame(fr, evaluate(rest_curves.curves[c], 0.0f).tangent));
      const glm::vec3 t_posed = evaluate(s.curves[c], 0.0f).tangent;
      s.initial_normals[c] = minimal_rotation_apply(glm::normalize(tangent), t_posed, normal);
    }
  }
  return s;
}

std::vector<CurveFrame> branch_frames(const SkeletonCurves& skeleton, std::uint32_t branch, std::span<const float> us,
                                      const FrameOptions& options) {
  return rotation_minimising_frames(skeleton.curves[branch], us, skeleton.initial_normals[branch], options);
}

std::vector<CurveFrame> skeleton_frames(const SkeletonCurves& skeleton, const SkeletonSampling& sampling,
                                        const FrameOptions& options) {
  std::vector<CurveFrame> frames(sampling.sample_count());
  const std::size_t n = sampling.first_sample.size() - 1;
  assert(n == skeleton.curves.size());
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t b) {
    const std::uint32_t first = sampling.first_sample[b], last = sampling.first_sample[b + 1];
    const auto f = branch_frames(skeleton, static_cast<std::uint32_t>(b),
                                 std::span<const float>(sampling.u.data() + first, last - first), options);
    std::copy(f.begin(), f.end(), frames.begin() + first);
  });
  return frames;
}

}  // namespace treekit
