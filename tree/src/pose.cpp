#include "treekit/tree/pose.h"

#include <algorithm>
#include <cassert>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>

#include "simd4.h"

namespace treekit {
namespace {

// Shortest-arc rotation taking unit vector `from` onto unit vector `to`.
glm::quat rotation_between(glm::vec3 from, glm::vec3 to) {
  const float d = glm::dot(from, to);
  if (d >= 1.0f - 1e-7f) return glm::quat(1.0f, 0.0f, 0.0f, 0.0f);
  if (d <= -1.0f + 1e-6f) {
    const glm::vec3 axis = default_normal(from);
    return glm::quat(0.0f, axis.x, axis.y, axis.z);
  }
  const glm::vec3 c = glm::cross(from, to);
  return glm::normalize(glm::quat(1.0f + d, c.x, c.y, c.z));
}

bool is_identity(const glm::quat& q) { return q.w == 1.0f && q.x == 0.0f && q.y == 0.0f && q.z == 0.0f; }

// The shortest-arc rotation taking unit `a` onto unit `b` as a matrix, without square roots:
// R = c I + [v]x + v v^T / (1 + c), v = a x b, c = a . b.
glm::mat3 rotation_matrix_between(glm::vec3 a, glm::vec3 b) {
  const float c = glm::dot(a, b);
  if (c < -0.99f) return glm::mat3_cast(rotation_between(a, b));
  const glm::vec3 v = glm::cross(a, b);
  const float k = 1.0f / (1.0f + c);
  return glm::mat3(glm::vec3(c + k * v.x * v.x, k * v.x * v.y + v.z, k * v.x * v.z - v.y),
                   glm::vec3(k * v.x * v.y - v.z, c + k * v.y * v.y, k * v.y * v.z + v.x),
                   glm::vec3(k * v.x * v.z + v.y, k * v.y * v.z - v.x, c + k * v.z * v.z));
}

glm::vec3 safe_unit(glm::vec3 v, glm::vec3 fallback) {
  const float len2 = glm::dot(v, v);
  return len2 > 1e-30f ? v / std::sqrt(len2) : fallback;
}

struct CollisionProbe {
  float penetration = 0.0f;  // of the deepest CV, metres (<= 0: none)
  std::uint32_t cv = 0;      // its index within the branch
  glm::vec3 outward{0.0f};
};

CollisionProbe deepest_penetration(std::span<const ControlVertex> cvs, std::span<const Collider> colliders,
                                   const CollisionOptions& o) {
  CollisionProbe probe;
  for (std::uint32_t i = 1; i < cvs.size(); ++i) {
    const glm::vec3 p = cvs[i].position;
    const float margin = o.include_tube_radius ? cvs[i].radius : 0.0f;
    for (const Collider& c : colliders) {
      const glm::vec3 core = closest_core_point(c, p);
      const glm::vec3 off = p - core;
      const float dist = glm::length(off);
      const float pen = c.radius + margin - dist;
      if (pen > probe.penetration) {
        probe.penetration = pen;
        probe.cv = i;
        probe.outward = dist > 1e-12f ? off / dist : default_normal(c.b - c.a + glm::vec3(0, 0, 1e-3f));
      }
    }
  }
  return probe;
}

// Could any collider reach this branch? (bounding sphere about its posed root)
bool may_touch(const BranchRig& b, glm::vec3 root, std::span<const Collider> colliders) {
  for (const Collider& c : colliders) {
    const float reach = c.radius + b.length + b.max_radius;
    const glm::vec3 core = closest_core_point(c, root);
    const glm::vec3 off = root - core;
    if (glm::dot(off, off) <= reach * reach) return true;
  }
  return false;
}

void pose_branch(const PoseRig& rig, std::uint32_t bi, std::span<const glm::vec3> bends, PosedFrame& f,
                 const PoseOptions& o, const BendKernel& kernel, float& residual) {
  const BranchRig& b = rig.branches[bi];
  const std::span<ControlVertex> out(f.cvs.data() + b.first_cv, b.cv_count);
  glm::vec3 bend = sanitize_bend(bends[bi]);

  glm::vec3 root;
  glm::mat3 J(1.0f);
  bool rotated = false;  // J is not exactly the identity
  bool parent_moved = false;
  if (b.parent < 0) {
    root = rig.rest_cvs[b.first_cv].position;
    rotated = !is_identity(o.base_rotation);
    if (rotated) J = glm::mat3_cast(o.base_rotation);
  } else if (f.moved[static_cast<std::size_t>(b.parent)] == 0) {
    // The parent is exactly at rest, so is the attachment.
    root = rig.rest_cvs[b.first_cv].position;
  } else {
    const std::size_t p = static_cast<std::size_t>(b.parent);
    parent_moved = true;
    glm::vec3 position(0.0f), derivative(0.0f);
    for (std::uint32_t k = 0; k < b.attach_count; ++k) {
      const glm::vec3 c = f.cvs[b.attach_first + k].position;
      position += b.attach_position[k] * c;
      derivative += b.attach_tangent[k] * c;
    }
    root = position;
    if (o.accumulate) {
      const glm::mat3& Jp = f.orientation[p];
      const glm::vec3 z = Jp * b.rest_parent_tangent;
      const glm::vec3 w = safe_unit(derivative, z);
      J = rotation_matrix_between(z, w) * Jp;
      rotated = true;
    }
  }

  // Exactly at rest: copy, so a zero force gives back the rest tree bit for bit.
  bool at_rest = !parent_moved && !rotated && bend == glm::vec3(0.0f);
  const glm::mat3& M = J;
  const std::span<const glm::vec3> dirs(rig.directions.data() + b.first_cv, b.cv_count);
  const std::span<const float> lens(rig.lengths.data() + b.first_cv, b.cv_count);
  if (at_rest)
    std::copy_n(rig.rest_cvs.begin() + b.first_cv, b.cv_count, out.begin());
  else
    bend_polyline(root, M, dirs, lens, bend, out, kernel);

  if (!o.colliders.empty() && b.cv_count > 1 && may_touch(b, root, o.colliders)) {
    // Refine the bend: push the deepest CV outward by its penetration, through the
    // (linearised) response of CV k to the bend vector, sum_j L_j (j/(n-1))^2. The last
    // bend tried is the one posed, so re-posing with the stored bend reproduces the CVs.
    const float inv = 1.0f / float(b.cv_count - 1);
    for (int iter = 0; iter < o.collision.max_iterations; ++iter) {
      const CollisionProbe probe = deepest_penetration(out, o.colliders, o.collision);
      if (probe.penetration <= o.collision.tolerance) break;
      if (iter + 1 == o.collision.max_iterations) {
        residual = std::max(residual, probe.penetration);
        break;
      }
      float gain = 0.0f;
      for (std::uint32_t j = 1; j <= probe.cv; ++j) gain += lens[j] * (float(j) * inv) * (float(j) * inv);
      gain = std::max(gain, 1e-6f);
      bend = sanitize_bend(bend + probe.outward * ((probe.penetration + 0.5f * o.collision.tolerance) / gain));
      bend_polyline(root, M, dirs, lens, bend, out, kernel);
      at_rest = false;
    }
  }
  f.orientation[bi] = J;
  f.bends[bi] = bend;
  f.moved[bi] = at_rest ? 0 : 1;
}

// pose_branch without colliders, for up to kLanes branches of one generation at once. Each
// lane does pose_branch's operations on the same floats (bit-identical results), but step
// by step across the lanes: the chain of dependent operations of a branch (stencil, square
// root, rotation, matrix product, then CV after CV) is long and most branches have two or
// three CVs, so one branch at a time leaves the processor waiting; four chains side by
// side it overlaps.
constexpr int kLanes = 4;

#if !defined(TREEKIT_HAVE_SIMD4)
void pose_lanes(const PoseRig& rig, const std::uint32_t* branch, int lanes, std::span<const glm::vec3> bends,
                PosedFrame& f, const PoseOptions& o, const BendKernel& kernel) {
  const BranchRig* b[kLanes];
  glm::vec3 bend[kLanes], root[kLanes], derivative[kLanes], z[kLanes], w[kLanes];
  glm::mat3 J[kLanes];
  bool rotated[kLanes], parent_moved[kLanes], at_rest[kLanes];
  for (int l = 0; l < lanes; ++l) {
    b[l] = &rig.branches[branch[l]];
    bend[l] = sanitize_bend(bends[branch[l]]);
    J[l] = glm::mat3(1.0f);
    rotated[l] = parent_moved[l] = false;
    const BranchRig& r = *b[l];
    if (r.parent < 0) {
      root[l] = rig.rest_cvs[r.first_cv].position;
      rotated[l] = !is_identity(o.base_rotation);
      if (rotated[l]) J[l] = glm::mat3_cast(o.base_rotation);
    } else if (f.moved[static_cast<std::size_t>(r.parent)] == 0) {
      root[l] = rig.rest_cvs[r.first_cv].position;
    } else {
      parent_moved[l] = true;
      glm::vec3 position(0.0f), d(0.0f);
      for (std::uint32_t k = 0; k < r.attach_count; ++k) {
        const glm::vec3 c = f.cvs[r.attach_first + k].position;
        position += r.attach_position[k] * c;
        d += r.attach_tangent[k] * c;
      }
      root[l] = position;
      derivative[l] = d;
    }
  }
  if (o.accumulate) {
    for (int l = 0; l < lanes; ++l)
      if (parent_moved[l]) z[l] = f.orientation[static_cast<std::size_t>(b[l]->parent)] * b[l]->rest_parent_tangent;
    for (int l = 0; l < lanes; ++l)
      if (parent_moved[l]) w[l] = safe_unit(derivative[l], z[l]);
    for (int l = 0; l < lanes; ++l)
      if (parent_moved[l]) {
        J[l] = rotation_matrix_between(z[l], w[l]) * f.orientation[static_cast<std::size_t>(b[l]->parent)];
        rotated[l] = true;
      }
  }

  // bend_polyline, CV i of every lane before CV i + 1 of any.
  const float c2 = kernel.cos2_exact_limit;
  ControlVertex* out[kLanes];
  glm::vec3 p[kLanes];
  float inv[kLanes];
  std::uint32_t longest = 0;
  for (int l = 0; l < lanes; ++l) {
    const BranchRig& r = *b[l];
    out[l] = f.cvs.data() + r.first_cv;
    at_rest[l] = !parent_moved[l] && !rotated[l] && bend[l] == glm::vec3(0.0f);
    if (at_rest[l]) {
      std::copy_n(rig.rest_cvs.begin() + r.first_cv, r.cv_count, out[l]);
      continue;
    }
    if (r.cv_count == 0) continue;
    out[l][0].position = root[l];
    p[l] = root[l];
    inv[l] = r.cv_count > 1 ? 1.0f / float(r.cv_count - 1) : 0.0f;
    longest = std::max(longest, r.cv_count);
  }
  for (std::uint32_t i = 1; i < longest; ++i)
    for (int l = 0; l < lanes; ++l) {
      const BranchRig& r = *b[l];
      if (at_rest[l] || i >= r.cv_count) continue;
      const float wi = float(i) * inv[l];
      const glm::vec3 s = J[l] * rig.directions[r.first_cv + i];
      const glm::vec3 bi = (wi * wi) * bend[l];
      const float axial = glm::dot(bi, s);
      const glm::vec3 t = s + bi;
      const float len2 = glm::dot(t, t);
      const float one_plus = 1.0f + axial;
      const glm::vec3 d = one_plus > 0.0f && one_plus * one_plus >= c2 * len2 ? t * (1.0f / std::sqrt(len2))
                                                                              : bent_direction(s, bi, kernel.options);
      p[l] += rig.lengths[r.first_cv + i] * d;
      out[l][i].position = p[l];
    }
  for (int l = 0; l < lanes; ++l) {
    f.orientation[branch[l]] = J[l];
    f.bends[branch[l]] = bend[l];
    f.moved[branch[l]] = at_rest[l] ? 0 : 1;
  }
}

#endif

#if defined(TREEKIT_HAVE_SIMD4)
// pose_lanes on SSE2: the lanes side by side in registers, each doing the scalar code's
// operations on the same floats in the same order (simd4.h), so the results are the same
// bits as pose_branch's. The rare lanes that leave the fast formulas (a rotation of more
// than about 172°, a segment turned past the exact limit) take the scalar function.
void pose_lanes(const PoseRig& rig, const std::uint32_t* branch, int lanes, std::span<const glm::vec3> bends,
                PosedFrame& f, const PoseOptions& o, const BendKernel& kernel) {
  using namespace simd4;
  static const glm::mat3 kIdentity(1.0f);
  static const glm::vec4 kNoSegment(0.0f, 0.0f, 1.0f, 0.0f);
  const BranchRig* b[kLanes];
  alignas(16) float bend_x[kLanes] = {}, bend_y[kLanes] = {}, bend_z[kLanes] = {};
  alignas(16) float segments[kLanes] = {};  // CVs - 1
  const glm::mat3* parent_J[kLanes];
  glm::vec3 bend_of[kLanes];
  int parent_moved = 0, base_turned = 0, lane_bits = 0;
  const glm::mat3 base = is_identity(o.base_rotation) ? kIdentity : glm::mat3_cast(o.base_rotation);
  for (int l = 0; l < kLanes; ++l) parent_J[l] = &kIdentity;
  for (int l = 0; l < lanes; ++l) {
    lane_bits |= 1 << l;
    const BranchRig& r = rig.branches[branch[l]];
    b[l] = &r;
    bend_of[l] = sanitize_bend(bends[branch[l]]);
    bend_x[l] = bend_of[l].x, bend_y[l] = bend_of[l].y, bend_z[l] = bend_of[l].z;
    if (r.parent < 0) {
      if (!is_identity(o.base_rotation)) base_turned |= 1 << l;
    } else if (f.moved[static_cast<std::size_t>(r.parent)] != 0) {
      parent_moved |= 1 << l;
      parent_J[l] = &f.orientation[static_cast<std::size_t>(r.parent)];
    }
    segments[l] = r.cv_count > 1 ? float(r.cv_count - 1) : 0.0f;
  }
  for (int l = lanes; l < kLanes; ++l) b[l] = b[0];

  // The attachment, point and derivative of the parent curve at parent_u, as the sum of
  // its (at most four) CVs by their weights. A lane past its count, or whose parent is at
  // rest, adds zero times zero, which leaves its sums as they are.
  static const float kZero4[4] = {};
  V3 root, derivative{splat(0.0f), splat(0.0f), splat(0.0f)};
  {
    const float* rest[kLanes];
    for (int l = 0; l < kLanes; ++l) rest[l] = &rig.rest_cvs[b[l]->first_cv].position.x;
    F4 k[4];
    gather4(rest, k);
    root = {k[0], k[1], k[2]};
  }
  if (parent_moved) {
    const float* wp[kLanes];
    const float* wt[kLanes];
    std::uint32_t most = 0;
    for (int l = 0; l < kLanes; ++l) {
      const bool on = parent_moved & (1 << l);
      wp[l] = on ? b[l]->attach_position.data() : kZero4;
      wt[l] = on ? b[l]->attach_tangent.data() : kZero4;
      if (on) most = std::max(most, b[l]->attach_count);
    }
    F4 weight[4], slope[4];
    gather4(wp, weight);
    gather4(wt, slope);
    V3 position{splat(0.0f), splat(0.0f), splat(0.0f)};
    for (std::uint32_t j = 0; j < most; ++j) {
      const float* cv[kLanes];
      for (int l = 0; l < kLanes; ++l)
        cv[l] =
            (parent_moved & (1 << l)) && j < b[l]->attach_count ? &f.cvs[b[l]->attach_first + j].position.x : kZero4;
      F4 c[4];
      gather4(cv, c);
      const V3 point{c[0], c[1], c[2]};
      position = position + weight[j] * point;
      derivative = derivative + slope[j] * point;
    }
    root = parent_moved == 0xf ? position : select(lanes_set(parent_moved), position, root);
  }

  // J: the base rotation for a trunk, R(z, w) Jp for a child of a moved parent (with
  // accumulation), the identity otherwise.
  M3 J = from(kIdentity);
  if (base_turned) J = select(lanes_set(base_turned), from(base), J);
  const int accumulated = o.accumulate ? parent_moved : 0;
  if (accumulated) {
    const M3 Jp = gather(parent_J);
    const glm::vec3* t[kLanes];
    for (int l = 0; l < kLanes; ++l) t[l] = &b[l]->rest_parent_tangent;
    const V3 z = Jp * gather(t);
    const F4 len2 = dot(derivative, derivative);
    const V3 w = select(_mm_cmpgt_ps(len2, splat(1e-30f)), derivative / sqrt(len2), z);
    // rotation_matrix_between(z, w)
    const F4 c = dot(z, w);
    const V3 v = cross(z, w);
    const F4 k = splat(1.0f) / (splat(1.0f) + c);
    const F4 kx = k * v.x, ky = k * v.y, kz = k * v.z;
    M3 R;
    R.m[0][0] = c + kx * v.x, R.m[0][1] = kx * v.y + v.z, R.m[0][2] = kx * v.z - v.y;
    R.m[1][0] = kx * v.y - v.z, R.m[1][1] = c + ky * v.y, R.m[1][2] = ky * v.z + v.x;
    R.m[2][0] = kx * v.z + v.y, R.m[2][1] = ky * v.z - v.x, R.m[2][2] = c + kz * v.z;
    M3 turned = R * Jp;
    const int far = bits(_mm_cmplt_ps(c, splat(-0.99f))) & accumulated;
    if (far) {
      glm::mat3 fixed[kLanes];
      for (int l = 0; l < kLanes; ++l) fixed[l] = lane(turned, l);
      for (int l = 0; l < kLanes; ++l)
        if (far & (1 << l)) fixed[l] = rotation_matrix_between(lane(z, l), lane(w, l)) * *parent_J[l];
      const glm::mat3* read[kLanes] = {&fixed[0], &fixed[1], &fixed[2], &fixed[3]};
      turned = gather(read);
    }
    J = accumulated == 0xf ? turned : select(lanes_set(accumulated), turned, J);
  }
  const int rotated = base_turned | accumulated;

  // bend_polyline, CV i of every lane at once.
  int moving = 0;
  std::uint32_t longest = 0;
  ControlVertex* out[kLanes];
  for (int l = 0; l < lanes; ++l) {
    const BranchRig& r = *b[l];
    out[l] = f.cvs.data() + r.first_cv;
    const bool at_rest = !(parent_moved & (1 << l)) && !(rotated & (1 << l)) && bend_of[l] == glm::vec3(0.0f);
    if (at_rest) {
      std::copy_n(rig.rest_cvs.begin() + r.first_cv, r.cv_count, out[l]);
      continue;
    }
    moving |= 1 << l;
    if (r.cv_count == 0) continue;
    out[l][0].position = lane(root, l);
    longest = std::max(longest, r.cv_count);
  }
  if (moving) {
    const V3 bend{_mm_load_ps(bend_x), _mm_load_ps(bend_y), _mm_load_ps(bend_z)};
    const F4 one = splat(1.0f), zero = splat(0.0f), c2 = splat(kernel.cos2_exact_limit);
    const F4 count = _mm_load_ps(segments);  // 1 / (CVs - 1), 0 for a single CV: one division for four
    const F4 inverse = select(_mm_cmpgt_ps(count, zero), one / count, zero);
    V3 p = root;
    const glm::vec4* segment[kLanes];
    glm::vec3* position[kLanes];
    for (std::uint32_t i = 1; i < longest; ++i) {
      int active = 0;
      for (int l = 0; l < kLanes; ++l) {
        const bool on = (moving & (1 << l)) && i < b[l]->cv_count;
        active |= on ? 1 << l : 0;
        segment[l] = on ? &rig.segments[b[l]->first_cv + i] : &kNoSegment;
        position[l] = on ? &out[l][i].position : nullptr;
      }
      V3 dir;
      F4 length;
      gather(segment, dir, length);
      const F4 wi = splat(float(i)) * inverse;
      const V3 s = J * dir;
      const V3 bi = (wi * wi) * bend;
      const F4 axial = dot(bi, s);
      const V3 t = s + bi;
      const F4 len2 = dot(t, t);
      const F4 one_plus = one + axial;
      const F4 fast = _mm_and_ps(_mm_cmpgt_ps(one_plus, zero), _mm_cmpge_ps(one_plus * one_plus, c2 * len2));
      V3 d = (one / sqrt(len2)) * t;
      const int slow = ~bits(fast) & active;
      if (slow) {
        alignas(16) float dx[kLanes], dy[kLanes], dz[kLanes];
        _mm_store_ps(dx, d.x), _mm_store_ps(dy, d.y), _mm_store_ps(dz, d.z);
        for (int l = 0; l < kLanes; ++l)
          if (slow & (1 << l)) {
            const glm::vec3 e = bent_direction(lane(s, l), lane(bi, l), kernel.options);
            dx[l] = e.x, dy[l] = e.y, dz[l] = e.z;
          }
        d = {_mm_load_ps(dx), _mm_load_ps(dy), _mm_load_ps(dz)};
      }
      p = p + length * d;
      scatter(p, position, active);
    }
  }
  glm::mat3* orientation[kLanes];
  for (int l = 0; l < kLanes; ++l) orientation[l] = l < lanes ? &f.orientation[branch[l]] : nullptr;
  scatter(J, orientation, lane_bits);
  for (int l = 0; l < lanes; ++l) {
    f.bends[branch[l]] = bend_of[l];
    f.moved[branch[l]] = (moving & (1 << l)) ? 1 : 0;
  }
}
#endif

}  // namespace

void pose_with_bends(const PoseRig& rig, std::span<const glm::vec3> bends, PosedFrame& f, const PoseOptions& o) {
  const std::size_t nb = rig.branches.size();
  assert(bends.size() == nb);
  if (f.cvs.size() != rig.rest_cvs.size()) f.cvs = rig.rest_cvs;  // radii never change
  f.orientation.resize(nb);
  f.bends.resize(nb);
  f.moved.resize(nb);
  std::vector<float> residuals(o.colliders.empty() ? 0 : nb, 0.0f);
  float unused = 0.0f;
  const BendKernel kernel = make_bend_kernel(o.bend);

  for (std::size_t g = 0; g + 1 < rig.generation_offsets.size(); ++g) {
    const std::uint32_t begin = rig.generation_offsets[g], end = rig.generation_offsets[g + 1];
    auto run = [&](std::uint32_t k0, std::uint32_t k1) {
      if (o.colliders.empty()) {
        for (std::uint32_t k = k0; k < k1; k += kLanes)
          pose_lanes(rig, rig.order.data() + k, int(std::min<std::uint32_t>(kLanes, k1 - k)), bends, f, o, kernel);
        return;
      }
      for (std::uint32_t k = k0; k < k1; ++k) {
        const std::uint32_t bi = rig.order[k];
        pose_branch(rig, bi, bends, f, o, kernel, residuals.empty() ? unused : residuals[bi]);
      }
    };
    if (o.parallel && end - begin > 64) {
      tbb::parallel_for(tbb::blocked_range<std::uint32_t>(begin, end, 32),
                        [&](const tbb::blocked_range<std::uint32_t>& r) { run(r.begin(), r.end()); });
    } else {
      run(begin, end);
    }
  }
  f.collision_residual = 0.0f;
  for (float r : residuals) f.collision_residual = std::max(f.collision_residual, r);
}

std::vector<glm::quat> orientations(const PosedFrame& frame) {
  std::vector<glm::quat> q(frame.orientation.size());
  for (std::size_t b = 0; b < q.size(); ++b) q[b] = glm::normalize(glm::quat_cast(frame.orientation[b]));
  return q;
}

Tree posed_tree(const Tree& rest, const PoseRig& rig, const PosedFrame& frame) {
  assert(rest.branches.size() == rig.branches.size());
  Tree posed = rest;
  for (std::size_t b = 0; b < posed.branches.size(); ++b) {
    const BranchRig& r = rig.branches[b];
    auto& cvs = posed.branches[b].cvs;
    for (std::uint32_t i = 0; i < r.cv_count; ++i) cvs[i].position = frame.cvs[r.first_cv + i].position;
  }
  return posed;
}

PoseResult pose(const Tree& tree, const ForceField& forces, double time, const PoseOptions& options,
                const SampleOptions& sample) {
  const PoseRig rig = make_pose_rig(tree);
  const std::vector<glm::vec3> bends = sample_bends(rig, forces, time, sample);
  const std::vector<Collider> colliders = colliders_at(forces, time, sample.placement);
  PoseOptions o = options;
  if (!colliders.empty()) {
    o.colliders = colliders;
    o.collision = forces.collision;
  }
  o.bend = forces.bend;
  PosedFrame frame;
  pose_with_bends(rig, bends, frame, o);
  return {posed_tree(tree, rig, frame), orientations(frame), std::move(frame.bends), frame.collision_residual};
}

std::vector<LeafTransform> posed_leaf_transforms(const Tree& rest, const Tree& posed,
                                                 std::span<const glm::quat> orientation,
                                                 const LeafTransformOptions& options) {
  assert(rest.branches.size() == posed.branches.size());
  std::vector<LeafTransform> out(posed.leaves.size());
  // Leaves grouped by branch so each branch's frames are computed once.
  std::vector<std::vector<std::size_t>> by_branch(posed.branches.size());
  for (std::size_t l = 0; l < posed.leaves.size(); ++l) {
    const std::int32_t b = find_branch(posed, posed.leaves[l].branch);
    if (b >= 0) by_branch[static_cast<std::size_t>(b)].push_back(l);
  }
  if (posed.leaves.empty()) return out;
  const std::vector<glm::vec3> rest_normals = branch_initial_normals(rest);
  tbb::parallel_for(std::size_t{0}, by_branch.size(), [&](std::size_t b) {
    const auto& leaves = by_branch[b];
    if (leaves.empty() || posed.branches[b].cvs.size() < 2) return;
    const glm::quat J = b < orientation.size() ? orientation[b] : glm::quat(1.0f, 0.0f, 0.0f, 0.0f);
    const glm::vec3 normal = J * rest_normals[b];
    std::vector<float> us(leaves.size());
    for (std::size_t k = 0; k < leaves.size(); ++k) us[k] = posed.leaves[leaves[k]].u;
    const auto frames = rotation_minimising_frames(make_curve(posed.branches[b].cvs), us, normal, options.frames);
    for (std::size_t k = 0; k < leaves.size(); ++k) {
      const CurveFrame& fr = frames[k];
      const Leaf& leaf = posed.leaves[leaves[k]];
      const glm::quat frame_q = glm::quat_cast(glm::mat3(fr.normal, fr.binormal, fr.tangent));
      const glm::quat rotation = glm::normalize(frame_q * leaf.orientation);
      out[leaves[k]] = {leaf_origin(fr.position, rotation, leaf.scale, rest.style.leaf_stalk), rotation, leaf.scale};
    }
  });
  return out;
}

}  // namespace treekit
