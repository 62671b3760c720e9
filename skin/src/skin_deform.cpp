#include "treekit/skin/skin_deform.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <string>
#include <unordered_map>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

glm::dmat3 frame_matrix(const CurveFrame& f) {
  return glm::dmat3(glm::dvec3(f.normal), glm::dvec3(f.binormal), glm::dvec3(f.tangent));
}

// Four and eight floats as one value (GCC/Clang vector extensions: SSE2 on any x86-64,
// NEON on ARM, plain code elsewhere; no target flags). Eight lanes run as AVX only in the
// functions marked TREEKIT_SKIN_AVX, chosen at run time where the CPU has it.
using f4 = float __attribute__((vector_size(16)));
using i4 = std::int32_t __attribute__((vector_size(16)));
using f8 = float __attribute__((vector_size(32)));
using i8 = std::int32_t __attribute__((vector_size(32)));

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define TREEKIT_SKIN_HAS_AVX 1
#define TREEKIT_SKIN_AVX __attribute__((target("avx")))
#else
#define TREEKIT_SKIN_HAS_AVX 0
#endif

#define TREEKIT_INLINE inline __attribute__((always_inline))

static_assert(sizeof(SkinRig::VertexGroup) == 320 && alignof(SkinRig::VertexGroup) == 32);
static_assert(sizeof(DualQuaternion) == 32 && alignof(DualQuaternion) == 32 && offsetof(DualQuaternion, dual) == 16);

// From aligned memory (transform tables and vertex groups are), so that loads can fold
// into the arithmetic.
TREEKIT_INLINE f4 load4(const void* p) {
  f4 v;
  std::memcpy(&v, __builtin_assume_aligned(p, 16), sizeof v);
  return v;
}
TREEKIT_INLINE void store4(void* p, f4 v) { std::memcpy(p, &v, sizeof v); }

// Rows to columns: (a, b, c, d) = four vectors of four lanes.
TREEKIT_INLINE void transpose(f4& a, f4& b, f4& c, f4& d) {
  const f4 t0 = __builtin_shufflevector(a, b, 0, 4, 1, 5);
  const f4 t1 = __builtin_shufflevector(a, b, 2, 6, 3, 7);
  const f4 t2 = __builtin_shufflevector(c, d, 0, 4, 1, 5);
  const f4 t3 = __builtin_shufflevector(c, d, 2, 6, 3, 7);
  a = __builtin_shufflevector(t0, t2, 0, 1, 4, 5);
  b = __builtin_shufflevector(t0, t2, 2, 3, 6, 7);
  c = __builtin_shufflevector(t1, t3, 0, 1, 4, 5);
  d = __builtin_shufflevector(t1, t3, 2, 3, 6, 7);
}

// Four lanes of x, y, z to four packed vec3 (48 bytes).
TREEKIT_INLINE void store_packed(glm::vec3* out, f4 x, f4 y, f4 z) {
  const f4 xy01 = __builtin_shufflevector(x, y, 0, 4, 1, 5);
  const f4 yz12 = __builtin_shufflevector(y, z, 1, 5, 2, 6);
  const f4 xy33 = __builtin_shufflevector(x, y, 3, 7, 3, 7);
  float* p = &out->x;
  store4(p, __builtin_shufflevector(xy01, z, 0, 1, 4, 2));
  store4(p + 4, __builtin_shufflevector(yz12, x, 0, 1, 6, 2));
  store4(p + 8, __builtin_shufflevector(z, xy33, 2, 4, 5, 3));
}

template <class V>
struct Deformed {
  V px{}, py{}, pz{}, nx{}, ny{}, nz{};
};

// The blended motion of each lane (real x y z w, dual x y z w) applied to its rest position
// and normal. Both widths run exactly these operations per lane, in this order, so the
// result is the same bytes for either width and any lane, group or thread. (Arguments by
// reference and no loads of its own: it is inlined into the AVX kernel too, and
// eight-float values pass in registers only between AVX functions.)
template <class V>
TREEKIT_INLINE void apply_motion(const V& x, const V& y, const V& z, const V& w, const V& dx, const V& dy, const V& dz,
                                 const V& dw, const V (&position)[3], const V (&normal)[3], bool with_normals,
                                 Deformed<V>& out) {
  // The rotation matrix and translation of the normalised blend q / |q|, with the
  // normalisation folded into one factor 2 / |q|^2 (every term is a product of two
  // components), so no square root.
  const V s = 2.0f / (x * x + y * y + z * z + w * w);
  const V xs = s * x, ys = s * y, zs = s * z, ws = s * w;
  const V xx = x * xs, yy = y * ys, zz = z * zs, xy = x * ys, xz = x * zs, yz = y * zs, wx = w * xs, wy = w * ys,
          wz = w * zs;
  const V m0 = 1.0f - (yy + zz), m1 = xy - wz, m2 = xz + wy;
  const V m3 = xy + wz, m4 = 1.0f - (xx + zz), m5 = yz - wx;
  const V m6 = xz - wy, m7 = yz + wx, m8 = 1.0f - (xx + yy);
  const V tx = ws * dx - dw * xs + (ys * dz - zs * dy);
  const V ty = ws * dy - dw * ys + (zs * dx - xs * dz);
  const V tz = ws * dz - dw * zs + (xs * dy - ys * dx);
  const V &px = position[0], &py = position[1], &pz = position[2];
  out.px = m0 * px + m1 * py + m2 * pz + tx;
  out.py = m3 * px + m4 * py + m5 * pz + ty;
  out.pz = m6 * px + m7 * py + m8 * pz + tz;
  if (with_normals) {
    const V &nx = normal[0], &ny = normal[1], &nz = normal[2];
    out.nx = m0 * nx + m1 * ny + m2 * nz;
    out.ny = m3 * nx + m4 * ny + m5 * nz;
    out.nz = m6 * nx + m7 * ny + m8 * nz;
  }
}

// The unnormalised blend of the vertex in lane `k` of a group over its influences, in
// their fixed order: w0 q[s] + w1 q[s + 1] for each. The two samples of an influence share
// a hemisphere (make_skin_pose), and every further influence is turned into the hemisphere
// of the first (by the sign of the dot of the real parts), so that q and -q, the same
// motion, do not cancel. The only branch is the loop over further influences (most
// vertices have none).
TREEKIT_INLINE void blend_lane(const SkinRig::VertexGroup& group, std::size_t k, const SkinRig::Influence* extra,
                               const DualQuaternion* motion, f4& real, f4& dual) {
  const DualQuaternion* q = motion + group.sample[k];
  const float w0 = group.weight0[k], w1 = group.weight1[k];
  real = w0 * load4(q[0].real) + w1 * load4(q[1].real);
  dual = w0 * load4(q[0].dual) + w1 * load4(q[1].dual);
  const std::uint32_t more = group.more[k];
  const SkinRig::Influence* in = extra + (more >> 2);
  const f4 first = real;
  for (std::uint32_t j = 0; j < (more & 3u); ++j) {
    const DualQuaternion* p = motion + in[j].sample;
    const float v0 = in[j].weight0, v1 = in[j].weight1;
    const f4 r = v0 * load4(p[0].real) + v1 * load4(p[1].real);
    const f4 d = v0 * load4(p[0].dual) + v1 * load4(p[1].dual);
    // The dot with the first in every lane (the same sum in each: addition commutes).
    f4 t = r * first;
    t += __builtin_shufflevector(t, t, 1, 0, 3, 2);
    t += __builtin_shufflevector(t, t, 2, 3, 0, 1);
    const i4 flip = (t < f4{}) & INT32_MIN;
    real += reinterpret_cast<f4>(reinterpret_cast<i4>(r) ^ flip);
    dual += reinterpret_cast<f4>(reinterpret_cast<i4>(d) ^ flip);
  }
}

struct DeformTarget {
  const SkinRig::VertexGroup* groups;
  const SkinRig::Influence* extra;
  const DualQuaternion* motion;
  glm::vec3* positions;
  glm::vec3* normals;  // null: no normals
  std::size_t vertex_count;
};

template <class V>
TREEKIT_INLINE void store_lanes(const DeformTarget& t, std::size_t first, const Deformed<V>& out, std::size_t lanes) {
  for (std::size_t k = 0; k < lanes && first + k < t.vertex_count; ++k) {
    t.positions[first + k] = {out.px[k], out.py[k], out.pz[k]};
    if (t.normals) t.normals[first + k] = {out.nx[k], out.ny[k], out.nz[k]};
  }
}

// Groups [begin, end), four lanes at a time.
void deform_groups_4(const DeformTarget& t, std::size_t begin, std::size_t end) {
  for (std::size_t g = begin; g < end; ++g) {
    const SkinRig::VertexGroup& group = t.groups[g];
    for (std::size_t half = 0; half < 2; ++half) {
      const std::size_t lane = 4 * half, first = SkinRig::kGroupSize * g + lane;
      f4 x, y, z, w, dx, dy, dz, dw;
      blend_lane(group, lane, t.extra, t.motion, x, dx);
      blend_lane(group, lane + 1, t.extra, t.motion, y, dy);
      blend_lane(group, lane + 2, t.extra, t.motion, z, dz);
      blend_lane(group, lane + 3, t.extra, t.motion, w, dw);
      transpose(x, y, z, w);
      transpose(dx, dy, dz, dw);
      const f4 position[3] = {load4(group.position[0] + lane), load4(group.position[1] + lane),
                              load4(group.position[2] + lane)};
      const f4 normal[3] = {load4(group.normal[0] + lane), load4(group.normal[1] + lane),
                            load4(group.normal[2] + lane)};
      Deformed<f4> out;
      apply_motion<f4>(x, y, z, w, dx, dy, dz, dw, position, normal, t.normals != nullptr, out);
      if (first + 4 <= t.vertex_count) {
        store_packed(t.positions + first, out.px, out.py, out.pz);
        if (t.normals) store_packed(t.normals + first, out.nx, out.ny, out.nz);
      } else {
        store_lanes(t, first, out, 4);
      }
    }
  }
}

#if TREEKIT_SKIN_HAS_AVX
// The same on eight lanes: a vertex's whole blended motion (real, dual) is one eight-float
// value, and an 8 x 8 transpose turns eight of them into components.
TREEKIT_SKIN_AVX TREEKIT_INLINE f8 load8(const void* p) {
  f8 v;
  std::memcpy(&v, __builtin_assume_aligned(p, 32), sizeof v);
  return v;
}
TREEKIT_SKIN_AVX TREEKIT_INLINE f4 low_half(f8 v) { return __builtin_shufflevector(v, v, 0, 1, 2, 3); }
TREEKIT_SKIN_AVX TREEKIT_INLINE f4 high_half(f8 v) { return __builtin_shufflevector(v, v, 4, 5, 6, 7); }

// blend_lane for one vertex as one eight-float value (real, dual): the same operations on
// each component.
TREEKIT_SKIN_AVX TREEKIT_INLINE f8 blend_lane_8(const SkinRig::VertexGroup& group, std::size_t k,
                                                const SkinRig::Influence* extra, const DualQuaternion* motion) {
  const DualQuaternion* q = motion + group.sample[k];
  f8 blend = group.weight0[k] * load8(q) + group.weight1[k] * load8(q + 1);
  const std::uint32_t more = group.more[k];
  const SkinRig::Influence* in = extra + (more >> 2);
  const f8 first = blend;
  for (std::uint32_t j = 0; j < (more & 3u); ++j) {
    const DualQuaternion* p = motion + in[j].sample;
    const f8 b = in[j].weight0 * load8(p) + in[j].weight1 * load8(p + 1);
    f8 t = b * first;
    t += __builtin_shufflevector(t, t, 1, 0, 3, 2, 5, 4, 7, 6);
    t += __builtin_shufflevector(t, t, 2, 3, 0, 1, 6, 7, 4, 5);
    const f8 dot = __builtin_shufflevector(t, t, 0, 1, 2, 3, 0, 1, 2, 3);  // the real part's
    const i8 flip = (dot < f8{}) & INT32_MIN;
    blend += reinterpret_cast<f8>(reinterpret_cast<i8>(b) ^ flip);
  }
  return blend;
}

TREEKIT_SKIN_AVX void deform_groups_8(const DeformTarget& t, std::size_t begin, std::size_t end) {
  for (std::size_t g = begin; g < end; ++g) {
    const SkinRig::VertexGroup& group = t.groups[g];
    const f8 v0 = blend_lane_8(group, 0, t.extra, t.motion), v1 = blend_lane_8(group, 1, t.extra, t.motion),
             v2 = blend_lane_8(group, 2, t.extra, t.motion), v3 = blend_lane_8(group, 3, t.extra, t.motion),
             v4 = blend_lane_8(group, 4, t.extra, t.motion), v5 = blend_lane_8(group, 5, t.extra, t.motion),
             v6 = blend_lane_8(group, 6, t.extra, t.motion), v7 = blend_lane_8(group, 7, t.extra, t.motion);
    // Transpose: lane k of component c = component c of vertex k.
    const f8 t0 = __builtin_shufflevector(v0, v1, 0, 8, 1, 9, 4, 12, 5, 13);
    const f8 t1 = __builtin_shufflevector(v0, v1, 2, 10, 3, 11, 6, 14, 7, 15);
    const f8 t2 = __builtin_shufflevector(v2, v3, 0, 8, 1, 9, 4, 12, 5, 13);
    const f8 t3 = __builtin_shufflevector(v2, v3, 2, 10, 3, 11, 6, 14, 7, 15);
    const f8 t4 = __builtin_shufflevector(v4, v5, 0, 8, 1, 9, 4, 12, 5, 13);
    const f8 t5 = __builtin_shufflevector(v4, v5, 2, 10, 3, 11, 6, 14, 7, 15);
    const f8 t6 = __builtin_shufflevector(v6, v7, 0, 8, 1, 9, 4, 12, 5, 13);
    const f8 t7 = __builtin_shufflevector(v6, v7, 2, 10, 3, 11, 6, 14, 7, 15);
    const f8 u0 = __builtin_shufflevector(t0, t2, 0, 1, 8, 9, 4, 5, 12, 13);
    const f8 u1 = __builtin_shufflevector(t0, t2, 2, 3, 10, 11, 6, 7, 14, 15);
    const f8 u2 = __builtin_shufflevector(t1, t3, 0, 1, 8, 9, 4, 5, 12, 13);
    const f8 u3 = __builtin_shufflevector(t1, t3, 2, 3, 10, 11, 6, 7, 14, 15);
    const f8 u4 = __builtin_shufflevector(t4, t6, 0, 1, 8, 9, 4, 5, 12, 13);
    const f8 u5 = __builtin_shufflevector(t4, t6, 2, 3, 10, 11, 6, 7, 14, 15);
    const f8 u6 = __builtin_shufflevector(t5, t7, 0, 1, 8, 9, 4, 5, 12, 13);
    const f8 u7 = __builtin_shufflevector(t5, t7, 2, 3, 10, 11, 6, 7, 14, 15);
    const f8 x = __builtin_shufflevector(u0, u4, 0, 1, 2, 3, 8, 9, 10, 11);
    const f8 dx = __builtin_shufflevector(u0, u4, 4, 5, 6, 7, 12, 13, 14, 15);
    const f8 y = __builtin_shufflevector(u1, u5, 0, 1, 2, 3, 8, 9, 10, 11);
    const f8 dy = __builtin_shufflevector(u1, u5, 4, 5, 6, 7, 12, 13, 14, 15);
    const f8 z = __builtin_shufflevector(u2, u6, 0, 1, 2, 3, 8, 9, 10, 11);
    const f8 dz = __builtin_shufflevector(u2, u6, 4, 5, 6, 7, 12, 13, 14, 15);
    const f8 w = __builtin_shufflevector(u3, u7, 0, 1, 2, 3, 8, 9, 10, 11);
    const f8 dw = __builtin_shufflevector(u3, u7, 4, 5, 6, 7, 12, 13, 14, 15);
    const f8 position[3] = {load8(group.position[0]), load8(group.position[1]), load8(group.position[2])};
    const f8 normal[3] = {load8(group.normal[0]), load8(group.normal[1]), load8(group.normal[2])};
    Deformed<f8> out;
    apply_motion<f8>(x, y, z, w, dx, dy, dz, dw, position, normal, t.normals != nullptr, out);
    const std::size_t first = SkinRig::kGroupSize * g;
    if (first + SkinRig::kGroupSize <= t.vertex_count) {
      store_packed(t.positions + first, low_half(out.px), low_half(out.py), low_half(out.pz));
      store_packed(t.positions + first + 4, high_half(out.px), high_half(out.py), high_half(out.pz));
      if (t.normals) {
        store_packed(t.normals + first, low_half(out.nx), low_half(out.ny), low_half(out.nz));
        store_packed(t.normals + first + 4, high_half(out.nx), high_half(out.ny), high_half(out.nz));
      }
    } else {
      store_lanes(t, first, out, SkinRig::kGroupSize);
    }
  }
}
#endif

}  // namespace

DualQuaternion make_dual_quaternion(const glm::dquat& rotation, const glm::dvec3& t) {
  const glm::dquat r = glm::normalize(rotation);
  // dual = 1/2 (t, 0) * r
  const glm::dquat tq(0.0, t.x, t.y, t.z);
  const glm::dquat d = 0.5 * (tq * r);
  DualQuaternion q;
  q.real[0] = float(r.x);
  q.real[1] = float(r.y);
  q.real[2] = float(r.z);
  q.real[3] = float(r.w);
  q.dual[0] = float(d.x);
  q.dual[1] = float(d.y);
  q.dual[2] = float(d.z);
  q.dual[3] = float(d.w);
  return q;
}

glm::vec3 transform_direction(const DualQuaternion& q, glm::vec3 p) {
  const glm::vec3 rv(q.real[0], q.real[1], q.real[2]);
  const float rw = q.real[3];
  return p + 2.0f * glm::cross(rv, glm::cross(rv, p) + rw * p);
}

glm::vec3 transform_point(const DualQuaternion& q, glm::vec3 p) {
  const glm::vec3 rv(q.real[0], q.real[1], q.real[2]);
  const glm::vec3 dv(q.dual[0], q.dual[1], q.dual[2]);
  const float rw = q.real[3], dw = q.dual[3];
  const glm::vec3 translation = 2.0f * (rw * dv - dw * rv + glm::cross(rv, dv));
  return transform_direction(q, p) + translation;
}

SkinRig make_skin_rig(const SkinBinding& skin, const Tree& rest, const SkinDeformOptions& options) {
  const std::uint32_t checksum = skin_tree_checksum(rest);
  if (skin.branch_count != rest.branches.size() || skin.tree_checksum != checksum) {
    char message[256];
    std::snprintf(message, sizeof message,
                  "the skin was bound to another tree (tree checksum %08x, %u branches; this tree: %08x, %zu "
                  "branches)",
                  skin.tree_checksum, skin.branch_count, checksum, rest.branches.size());
    throw InvalidParameter(message);
  }
  const std::size_t vertex_count = skin.vertex_count();
  if (skin.influence_offsets.size() != vertex_count + 1)
    throw InvalidParameter("skin: influence offsets do not match the vertex count");

  SkinRig rig;
  rig.rest = rest;
  rig.sampling = sample_skeleton(rest, options.sampling);
  rig.rest_skeleton = rest_skeleton(rest, options.frames);
  rig.rest_frames = skeleton_frames(rig.rest_skeleton, rig.sampling, options.frames);

  // One record per influence, over the pair of samples around u. Where u falls on the
  // last sample of its branch, the pair below it with all the weight on its upper end, so
  // that `sample + 1` always lies on the same branch.
  auto influence = [&](const SkinInfluence& in) -> SkinRig::Influence {
    const SampleInterval at = locate_sample(rig.sampling, rig.rest_skeleton.curves[in.branch], in.branch, in.u);
    if (at.sample + 1 < rig.sampling.first_sample[in.branch + 1])
      return {at.sample, in.weight * (1.0f - at.fraction), in.weight * at.fraction};
    return {at.sample - 1, 0.0f, in.weight};
  };
  // Further influences go to extra_influences in vertex order: the index of a vertex's
  // first one is the count of those before it.
  std::vector<std::uint32_t> extra_first(vertex_count + 1, 0);
  for (std::size_t v = 0; v < vertex_count; ++v) {
    const std::uint32_t first = skin.influence_offsets[v], last = skin.influence_offsets[v + 1];
    if (last <= first || last - first > static_cast<std::uint32_t>(kMaxSkinInfluences))
      throw InvalidParameter("skin: vertex " + std::to_string(v) + " has " + std::to_string(last - first) +
                             " influences (1 .. " + std::to_string(kMaxSkinInfluences) + " expected)");
    extra_first[v + 1] = extra_first[v] + (last - first - 1);
  }
  if (extra_first[vertex_count] >= (1u << 30)) throw InvalidParameter("skin: too many influences");
  rig.vertex_count = vertex_count;
  rig.groups.resize((vertex_count + SkinRig::kGroupSize - 1) / SkinRig::kGroupSize);
  rig.extra_influences.resize(extra_first[vertex_count]);
  tbb::parallel_for(std::size_t{0}, rig.groups.size(), [&](std::size_t g) {
    SkinRig::VertexGroup& group = rig.groups[g];
    for (std::size_t k = 0; k < SkinRig::kGroupSize; ++k) {
      const std::size_t v = std::min(SkinRig::kGroupSize * g + k, vertex_count - 1);
      const std::uint32_t first = skin.influence_offsets[v], last = skin.influence_offsets[v + 1];
      const SkinRig::Influence in = influence(skin.influences[first]);
      group.sample[k] = in.sample;
      group.weight0[k] = in.weight0;
      group.weight1[k] = in.weight1;
      group.more[k] = (extra_first[v] << 2) | (last - first - 1);
      for (std::uint32_t j = first + 1; j < last; ++j)
        rig.extra_influences[extra_first[v] + (j - first - 1)] = influence(skin.influences[j]);
      const glm::vec3 normal = skin.mesh.normals.empty() ? glm::vec3(0.0f) : skin.mesh.normals[v];
      for (int c = 0; c < 3; ++c) {
        group.position[c][k] = skin.mesh.positions[v][c];
        group.normal[c][k] = normal[c];
      }
    }
  });
  return rig;
}

SkinPose make_skin_pose(const SkinRig& rig, const Tree& posed, const SkinDeformOptions& options) {
  SkinPose pose;
  pose.skeleton = posed_skeleton(rig.rest, rig.rest_skeleton, posed, options.frames);
  const std::vector<CurveFrame> frames = skeleton_frames(pose.skeleton, rig.sampling, options.frames);
  pose.sample_motion.resize(frames.size());
  tbb::parallel_for(std::size_t{0}, frames.size(), [&](std::size_t s) {
    const CurveFrame &r = rig.rest_frames[s], &p = frames[s];
    const glm::dmat3 rotation = frame_matrix(p) * glm::transpose(frame_matrix(r));
    const glm::dvec3 translation = glm::dvec3(p.position) - rotation * glm::dvec3(r.position);
    pose.sample_motion[s] = make_dual_quaternion(glm::quat_cast(rotation), translation);
  });
  // Neighbours along a branch into one hemisphere (quat_cast picks either sign), so that
  // the pair an influence blends never cancels and needs no test per vertex.
  const std::size_t branch_count = rig.sampling.first_sample.size() - 1;
  tbb::parallel_for(std::size_t{0}, branch_count, [&](std::size_t b) {
    for (std::uint32_t s = rig.sampling.first_sample[b] + 1; s < rig.sampling.first_sample[b + 1]; ++s) {
      DualQuaternion& q = pose.sample_motion[s];
      const DualQuaternion& prev = pose.sample_motion[s - 1];
      const float dot =
          q.real[0] * prev.real[0] + q.real[1] * prev.real[1] + q.real[2] * prev.real[2] + q.real[3] * prev.real[3];
      if (dot < 0.0f)
        for (int c = 0; c < 4; ++c) {
          q.real[c] = -q.real[c];
          q.dual[c] = -q.dual[c];
        }
    }
  });
  return pose;
}

std::vector<SkinRig::Influence> SkinRig::influences(std::size_t vertex) const {
  const VertexGroup& group = groups.at(vertex / kGroupSize);
  const std::size_t k = vertex % kGroupSize;
  std::vector<Influence> out{{group.sample[k], group.weight0[k], group.weight1[k]}};
  const Influence* more = extra_influences.data() + (group.more[k] >> 2);
  out.insert(out.end(), more, more + (group.more[k] & 3u));
  return out;
}

DualQuaternion vertex_motion(const SkinRig& rig, const SkinPose& pose, std::size_t vertex) {
  if (vertex >= rig.vertex_count) throw InvalidParameter("vertex_motion: no such vertex");
  f4 r, d;
  blend_lane(rig.groups[vertex / SkinRig::kGroupSize], vertex % SkinRig::kGroupSize, rig.extra_influences.data(),
             pose.sample_motion.data(), r, d);
  const float inv = 1.0f / std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
  DualQuaternion out;
  for (int c = 0; c < 4; ++c) {
    out.real[c] = r[c] * inv;
    out.dual[c] = d[c] * inv;
  }
  return out;
}

void deform_skin(const SkinRig& rig, const SkinPose& pose, std::span<glm::vec3> positions, std::span<glm::vec3> normals,
                 const SkinDeformOptions& options) {
  const std::size_t n = rig.vertex_count;
  if (positions.size() != n || (!normals.empty() && normals.size() != n))
    throw InvalidParameter("deform: output spans must have one entry per vertex");
  if (pose.sample_motion.size() != rig.sampling.sample_count())
    throw InvalidParameter("deform: the pose was made for another rig");
  const DeformTarget target{rig.groups.data(),
                            rig.extra_influences.data(),
                            pose.sample_motion.data(),
                            positions.data(),
                            normals.empty() ? nullptr : normals.data(),
                            n};
  void (*run)(const DeformTarget&, std::size_t, std::size_t) = deform_groups_4;
#if TREEKIT_SKIN_HAS_AVX
  if (options.wide_simd && __builtin_cpu_supports("avx")) run = deform_groups_8;
#endif
  const std::size_t group_count = rig.groups.size();
  if (options.parallel) {
    // 4096 vertices a task: long enough that a task's start costs nothing, short enough
    // to balance two threads over a million vertices.
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, group_count, 4096 / SkinRig::kGroupSize),
                      [&](const tbb::blocked_range<std::size_t>& range) { run(target, range.begin(), range.end()); });
  } else {
    run(target, 0, group_count);
  }
}

Mesh deformed_mesh(const SkinBinding& skin, const SkinRig& rig, const SkinPose& pose,
                   const SkinDeformOptions& options) {
  Mesh mesh;
  // Posing moves the vertices and leaves the triangles, so the texture stays where it was.
  mesh.triangles = skin.mesh.triangles;
  mesh.uvs = skin.mesh.uvs;
  mesh.corner_uvs = skin.mesh.corner_uvs;
  mesh.positions.resize(skin.mesh.positions.size());
  if (!skin.mesh.normals.empty()) mesh.normals.resize(skin.mesh.normals.size());
  deform_skin(rig, pose, mesh.positions, mesh.normals, options);
  return mesh;
}

std::vector<LeafInstance> posed_leaves(const SkinRig& rig, const SkinPose& pose, const SkinDeformOptions& options) {
  const Tree& rest = rig.rest;
  std::vector<LeafInstance> out(rest.leaves.size());
  // Leaves grouped by branch: one frame evaluation per branch.
  std::vector<std::vector<std::uint32_t>> by_branch(rest.branches.size());
  std::unordered_map<std::uint32_t, std::size_t> index_of;
  for (std::size_t b = 0; b < rest.branches.size(); ++b) index_of.emplace(rest.branches[b].id, b);
  for (std::uint32_t i = 0; i < rest.leaves.size(); ++i) {
    const auto found = index_of.find(rest.leaves[i].branch);
    if (found == index_of.end())
      throw InvalidTree("leaf " + std::to_string(i) + ": branch id " + std::to_string(rest.leaves[i].branch) +
                        " does not exist");
    by_branch[found->second].push_back(i);
  }
  tbb::parallel_for(std::size_t{0}, by_branch.size(), [&](std::size_t b) {
    const auto& leaves = by_branch[b];
    if (leaves.empty()) return;
    std::vector<float> us(leaves.size());
    for (std::size_t k = 0; k < leaves.size(); ++k) us[k] = rest.leaves[leaves[k]].u;
    const auto frames = branch_frames(pose.skeleton, static_cast<std::uint32_t>(b), us, options.frames);
    for (std::size_t k = 0; k < leaves.size(); ++k) {
      const CurveFrame& f = frames[k];
      const Leaf& leaf = rest.leaves[leaves[k]];
      const glm::quat frame = glm::quat_cast(glm::mat3(f.normal, f.binormal, f.tangent));
      const glm::quat rotation = glm::normalize(frame * leaf.orientation);
      out[leaves[k]] = {leaves[k], leaf_origin(f.position, rotation, leaf.scale, rest.style.leaf_stalk), rotation,
                        leaf.scale};
    }
  });
  return out;
}

std::vector<char> carried_leaves(const SkinBinding& skin, const Tree& rest, const CarriedLeavesOptions& options) {
  // How far along each branch its influences reach. Only the far end tells: a child's base
  // is carried by its parent's blend, and a coarse tube has vertices at few parameters.
  std::vector<float> hi(rest.branches.size(), -1.0f);
  for (const SkinInfluence& in : skin.influences) {
    if (in.branch >= rest.branches.size() || !(in.weight > 0.0f)) continue;
    hi[in.branch] = std::max(hi[in.branch], in.u);
  }
  std::unordered_map<std::uint32_t, std::size_t> index_of;
  for (std::size_t b = 0; b < rest.branches.size(); ++b) index_of.emplace(rest.branches[b].id, b);
  std::vector<char> kept(rest.leaves.size(), 0);
  for (std::size_t i = 0; i < rest.leaves.size(); ++i) {
    const auto found = index_of.find(rest.leaves[i].branch);
    if (found == index_of.end()) continue;
    const std::size_t b = found->second;
    const float u = rest.leaves[i].u;
    kept[i] = hi[b] >= 0.0f && u <= hi[b] + options.margin;
  }
  return kept;
}

}  // namespace treekit
