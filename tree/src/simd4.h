#pragma once
// Four lanes of 3-vectors and 3×3 matrices in structure-of-arrays form on SSE2 (part of
// every x86-64 processor, so no target flag is needed), for loops that do the same scalar
// glm arithmetic on four independent items at once. Every operation is the one glm does,
// with the same operands in the same order, so a lane's floats are bit for bit those of
// the scalar code: IEEE addition, multiplication, division and square root are exactly
// rounded in SSE as in scalar SSE, and nothing here is contracted into an FMA.
//
// Private to the tree library.

#if defined(__SSE2__)
#define TREEKIT_HAVE_SIMD4 1

#include <emmintrin.h>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

namespace treekit::simd4 {

using F4 = __m128;

inline F4 splat(float v) { return _mm_set1_ps(v); }
// +, -, * and / on F4 are GCC's and Clang's own vector operators (addps, subps, ...).
inline F4 sqrt(F4 a) { return _mm_sqrt_ps(a); }
// Lanes of `a` where `mask` is all ones, of `b` elsewhere.
inline F4 select(F4 mask, F4 a, F4 b) { return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b)); }
inline float lane(F4 v, int l) {
  alignas(16) float f[4];
  _mm_store_ps(f, v);
  return f[l];
}

struct V3 {
  F4 x, y, z;
};

inline V3 operator+(const V3& a, const V3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator*(F4 s, const V3& v) { return {s * v.x, s * v.y, s * v.z}; }
inline V3 operator/(const V3& v, F4 s) { return {v.x / s, v.y / s, v.z / s}; }
inline F4 dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(const V3& a, const V3& b) {
  return {a.y * b.z - b.y * a.z, a.z * b.x - b.z * a.x, a.x * b.y - b.x * a.y};
}
inline V3 select(F4 mask, const V3& a, const V3& b) {
  return {select(mask, a.x, b.x), select(mask, a.y, b.y), select(mask, a.z, b.z)};
}
inline glm::vec3 lane(const V3& v, int l) { return {lane(v.x, l), lane(v.y, l), lane(v.z, l)}; }

// Four vec3, one a lane.
inline V3 gather(const glm::vec3* const p[4]) {
  return {_mm_setr_ps(p[0]->x, p[1]->x, p[2]->x, p[3]->x), _mm_setr_ps(p[0]->y, p[1]->y, p[2]->y, p[3]->y),
          _mm_setr_ps(p[0]->z, p[1]->z, p[2]->z, p[3]->z)};
}

// Four runs of four floats (16 bytes each, read in one load), transposed: out[k] holds
// float k of every lane.
inline void gather4(const float* const p[4], F4 out[4]) {
  F4 a = _mm_loadu_ps(p[0]), b = _mm_loadu_ps(p[1]), c = _mm_loadu_ps(p[2]), d = _mm_loadu_ps(p[3]);
  _MM_TRANSPOSE4_PS(a, b, c, d);
  out[0] = a, out[1] = b, out[2] = c, out[3] = d;
}

// Four vec4, one a lane: x, y, z and w.
inline void gather(const glm::vec4* const p[4], V3& xyz, F4& w) {
  const float* f[4] = {&p[0]->x, &p[1]->x, &p[2]->x, &p[3]->x};
  F4 k[4];
  gather4(f, k);
  xyz = {k[0], k[1], k[2]};
  w = k[3];
}

// Lane l of `v` into *p[l] for the lanes set in `mask_bits` (bit l): 12 bytes each, so
// whatever follows a vec3 (a CV's radius) is left alone.
inline void scatter(const V3& v, glm::vec3* const p[4], int mask_bits) {
  F4 a = v.x, b = v.y, c = v.z, d = v.z;
  _MM_TRANSPOSE4_PS(a, b, c, d);
  const F4 rows[4] = {a, b, c, d};
  for (int l = 0; l < 4; ++l)
    if (mask_bits & (1 << l)) {
      _mm_storel_pi(reinterpret_cast<__m64*>(&p[l]->x), rows[l]);
      _mm_store_ss(&p[l]->z, _mm_movehl_ps(rows[l], rows[l]));
    }
}

// m[column][row], as glm.
struct M3 {
  F4 m[3][3];
};

inline V3 operator*(const M3& a, const V3& v) {
  return {a.m[0][0] * v.x + a.m[1][0] * v.y + a.m[2][0] * v.z, a.m[0][1] * v.x + a.m[1][1] * v.y + a.m[2][1] * v.z,
          a.m[0][2] * v.x + a.m[1][2] * v.y + a.m[2][2] * v.z};
}

inline M3 operator*(const M3& a, const M3& b) {
  M3 r;
  for (int c = 0; c < 3; ++c)
    for (int row = 0; row < 3; ++row)
      r.m[c][row] = a.m[0][row] * b.m[c][0] + a.m[1][row] * b.m[c][1] + a.m[2][row] * b.m[c][2];
  return r;
}

inline M3 select(F4 mask, const M3& a, const M3& b) {
  M3 r;
  for (int c = 0; c < 3; ++c)
    for (int row = 0; row < 3; ++row) r.m[c][row] = select(mask, a.m[c][row], b.m[c][row]);
  return r;
}

// Four mat3 (nine floats each, in glm's column order), one a lane: two 16-byte loads
// transposed and the ninth float alone, so nothing past a matrix is read.
inline M3 gather(const glm::mat3* const p[4]) {
  const float* f[4] = {&(*p[0])[0][0], &(*p[1])[0][0], &(*p[2])[0][0], &(*p[3])[0][0]};
  F4 a0 = _mm_loadu_ps(f[0]), a1 = _mm_loadu_ps(f[1]), a2 = _mm_loadu_ps(f[2]), a3 = _mm_loadu_ps(f[3]);
  _MM_TRANSPOSE4_PS(a0, a1, a2, a3);
  F4 b0 = _mm_loadu_ps(f[0] + 4), b1 = _mm_loadu_ps(f[1] + 4), b2 = _mm_loadu_ps(f[2] + 4), b3 = _mm_loadu_ps(f[3] + 4);
  _MM_TRANSPOSE4_PS(b0, b1, b2, b3);
  M3 r;
  r.m[0][0] = a0, r.m[0][1] = a1, r.m[0][2] = a2, r.m[1][0] = a3;
  r.m[1][1] = b0, r.m[1][2] = b1, r.m[2][0] = b2, r.m[2][1] = b3;
  r.m[2][2] = _mm_setr_ps(f[0][8], f[1][8], f[2][8], f[3][8]);
  return r;
}

inline glm::mat3 lane(const M3& a, int l) {
  glm::mat3 r;
  for (int c = 0; c < 3; ++c)
    for (int row = 0; row < 3; ++row) r[c][row] = lane(a.m[c][row], l);
  return r;
}

// Lane l of `a` into *p[l] for the lanes set in `mask_bits`.
inline void scatter(const M3& a, glm::mat3* const p[4], int mask_bits) {
  F4 a0 = a.m[0][0], a1 = a.m[0][1], a2 = a.m[0][2], a3 = a.m[1][0];
  _MM_TRANSPOSE4_PS(a0, a1, a2, a3);
  F4 b0 = a.m[1][1], b1 = a.m[1][2], b2 = a.m[2][0], b3 = a.m[2][1];
  _MM_TRANSPOSE4_PS(b0, b1, b2, b3);
  const F4 first[4] = {a0, a1, a2, a3}, second[4] = {b0, b1, b2, b3};
  alignas(16) float last[4];
  _mm_store_ps(last, a.m[2][2]);
  for (int l = 0; l < 4; ++l)
    if (mask_bits & (1 << l)) {
      float* f = &(*p[l])[0][0];
      _mm_storeu_ps(f, first[l]);
      _mm_storeu_ps(f + 4, second[l]);
      f[8] = last[l];
    }
}

inline M3 from(const glm::mat3& a) {
  M3 r;
  for (int c = 0; c < 3; ++c)
    for (int row = 0; row < 3; ++row) r.m[c][row] = splat(a[c][row]);
  return r;
}

inline int bits(F4 mask) { return _mm_movemask_ps(mask); }
inline F4 lanes_set(int mask_bits) {
  return _mm_castsi128_ps(
      _mm_setr_epi32(mask_bits & 1 ? -1 : 0, mask_bits & 2 ? -1 : 0, mask_bits & 4 ? -1 : 0, mask_bits & 8 ? -1 : 0));
}

}  // namespace treekit::simd4

#endif
