#include "treekit/tree/value_noise.h"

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
  NoiseCellCache local;
  NoiseCellCache& c = cache ? *cache : local;
  if (!c.valid || c.cell != base) {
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
      c.corners[corner] = corner_values(mix64(h));
    }
    c.cell = base;
    c.valid = true;
  }
  // Multilinear blend of the corners with the faded weights, one axis at a time.
  std::array<glm::vec3, 16> v = c.corners;
  int n = 16;
  for (int a = 0; a < 4; ++a) {
    n /= 2;
    for (int k = 0; k < n; ++k) v[k] = v[2 * k] + w[a] * (v[2 * k + 1] - v[2 * k]);
  }
  return v[0];
}

}  // namespace treekit
