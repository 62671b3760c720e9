#include "treekit/tree/value_noise.h"

#include <algorithm>
#include <cmath>

namespace treekit {
namespace {

std::uint64_t mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

float fade(float s) { return s * s * s * (s * (s * 6.0f - 15.0f) + 10.0f); }

// Three values in [-1, 1] from 21 bits each of the corner's hash.
glm::vec3 corner_values(std::uint64_t h) {
  constexpr float scale = 2.0f / float((1u << 21) - 1);
  return {float(h & 0x1FFFFF) * scale - 1.0f, float((h >> 21) & 0x1FFFFF) * scale - 1.0f,
          float((h >> 42) & 0x1FFFFF) * scale - 1.0f};
}

}  // namespace

glm::vec3 value_noise(const NoiseLattice& lat, const std::array<double, 4>& p, NoiseCellCache* cache) {
  std::array<std::int64_t, 4> base{};
  std::array<float, 4> w{};
  for (int a = 0; a < 4; ++a) {
    const double x = p[a] / lat.cell[a];
    const double f = std::floor(x);
    base[a] = static_cast<std::int64_t>(f);
    w[a] = fade(static_cast<float>(x - f));
  }
  if (!cache) {
    NoiseCellCache local;  // 2 kB: not cleared on every call that brings its own
    return value_noise(lat, p, &local);
  }
  NoiseCellCache& cache_ref = *cache;
  const NoiseCellCache::Cell* found = nullptr;
  for (int e = 0; e < cache_ref.used && !found; ++e)
    if (cache_ref.cells[e].cell == base) found = &cache_ref.cells[e];
  if (!found) {
    NoiseCellCache::Cell& fill = cache_ref.cells[cache_ref.next];
    cache_ref.next = (cache_ref.next + 1) % NoiseCellCache::kCells;
    cache_ref.used = std::min(cache_ref.used + 1, NoiseCellCache::kCells);
    // One hash per corner of the wrapped lattice indices.
    constexpr std::uint64_t kAxis[4] = {0x9E3779B97F4A7C15ull, 0xC2B2AE3D27D4EB4Full, 0x165667B19E3779F9ull,
                                        0xD6E8FEB86659FD93ull};
    for (int corner = 0; corner < 16; ++corner) {
      std::uint64_t h = lat.seed;
      for (int a = 0; a < 4; ++a) {
        std::int64_t i = base[a] + ((corner >> a) & 1);
        if (lat.period[a] > 0) {
          i %= lat.period[a];
          if (i < 0) i += lat.period[a];
        }
        h += static_cast<std::uint64_t>(i) * kAxis[a];
      }
      const glm::vec3 value = corner_values(mix64(h));
      for (int channel = 0; channel < 3; ++channel) fill.corners[channel][corner] = value[channel];
    }
    fill.cell = base;
    found = &fill;
  }
  const NoiseCellCache::Cell& c = *found;
  // Multilinear blend of the corners with the faded weights, one axis at a time (fixed
  // trip counts, so the compiler unrolls and vectorises each step).
  glm::vec3 out;
  for (int channel = 0; channel < 3; ++channel) {
    const std::array<float, 16>& v = c.corners[channel];
    float v8[8], v4[4], v2[2];
    for (int k = 0; k < 8; ++k) v8[k] = v[2 * k] + w[0] * (v[2 * k + 1] - v[2 * k]);
    for (int k = 0; k < 4; ++k) v4[k] = v8[2 * k] + w[1] * (v8[2 * k + 1] - v8[2 * k]);
    for (int k = 0; k < 2; ++k) v2[k] = v4[2 * k] + w[2] * (v4[2 * k + 1] - v4[2 * k]);
    out[channel] = v2[0] + w[3] * (v2[1] - v2[0]);
  }
  return out;
}

}  // namespace treekit
