#include "treekit/tree/collider.h"

#include <algorithm>

#include <glm/geometric.hpp>

namespace treekit {

glm::vec3 closest_core_point(const Collider& c, glm::vec3 p) {
  const glm::vec3 ab = c.b - c.a;
  const float len2 = glm::dot(ab, ab);
  if (len2 <= 0.0f) return c.a;
  const float s = std::clamp(glm::dot(p - c.a, ab) / len2, 0.0f, 1.0f);
  return c.a + s * ab;
}

float signed_distance(const Collider& c, glm::vec3 p) { return glm::length(p - closest_core_point(c, p)) - c.radius; }

}  // namespace treekit
