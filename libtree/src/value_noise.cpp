#include "treekit/value_noise.h"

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

glm::vec3 value_noise(const NoiseLattice& lat, const std::array<double, 4>& p) {
  std::array<std::int64_t, 4> base{};
  std::array<float, 4> w{};
  for (int a = 0; a < 4; ++a) {
    const double x = p[a] / lat.cell[a];
    const double f = std::floor(x);
    base[a] = static_cast<std::int64_t>(f);
    w[a] = fade(static_cast<float>(x - f));
  }
  // Hash of every corner's wrapped index, then multilinear blend with the faded weights.
  glm::vec3 acc(0.0f);
  for (int corner = 0; corner < 16; ++corner) {
    std::uint64_t h = lat.seed;
    float weight = 1.0f;
    for (int a = 0; a < 4; ++a) {
      const int bit = (corner >> a) & 1;
      std::int64_t i = base[a] + bit;
      if (lat.period[a] > 0) {
        i %= lat.period[a];
        if (i < 0) i += lat.period[a];
      }
      h = mix64(h ^ static_cast<std::uint64_t>(i) * 0xD6E8FEB86659FD93ull ^ std::uint64_t(a + 1) << 60);
      weight *= bit ? w[a] : 1.0f - w[a];
    }
    acc += weight * corner_values(h);
  }
  return acc;
}

}  // namespace treekit
