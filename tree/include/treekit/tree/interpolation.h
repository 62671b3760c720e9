#pragma once
// Smooth interpolation of keyed values over time (force keys, collider paths): Catmull–Rom
// (a C1 Hermite curve through every key, tangents from the neighbouring keys, for any key
// spacing) or smoothstep between neighbouring keys (C1, zero velocity at every key).
// Before the first key and after the last the end values hold.

#include <cstddef>

#include <glm/vec3.hpp>

namespace treekit {

enum class Interpolation : unsigned char { CatmullRom, Smoothstep };

// `time_of(i)` must increase strictly with i; count == 0 gives zero.
template <class TimeOf, class ValueOf>
glm::vec3 interpolate_keys(std::size_t count, TimeOf time_of, ValueOf value_of, double t, Interpolation interpolation) {
  if (count == 0) return glm::vec3(0.0f);
  if (count == 1 || t <= time_of(0)) return value_of(0);
  if (t >= time_of(count - 1)) return value_of(count - 1);
  std::size_t i = 0;
  while (i + 2 < count && time_of(i + 1) <= t) ++i;
  const double t0 = time_of(i), t1 = time_of(i + 1), h = t1 - t0;
  const float s = static_cast<float>((t - t0) / h);
  const glm::vec3 v0 = value_of(i), v1 = value_of(i + 1);
  if (interpolation == Interpolation::Smoothstep) return v0 + (s * s * (3.0f - 2.0f * s)) * (v1 - v0);
  // Tangents (per unit time) from the neighbours; one-sided at the ends.
  auto tangent = [&](std::size_t k) {
    const std::size_t a = k == 0 ? 0 : k - 1, b = k + 1 < count ? k + 1 : k;
    return (value_of(b) - value_of(a)) / static_cast<float>(time_of(b) - time_of(a));
  };
  const glm::vec3 m0 = tangent(i) * static_cast<float>(h), m1 = tangent(i + 1) * static_cast<float>(h);
  const float s2 = s * s, s3 = s2 * s;
  return (2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * v1 + (s3 - s2) * m1;
}

}  // namespace treekit
