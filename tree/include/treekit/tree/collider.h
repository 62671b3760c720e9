#pragma once
// Solid shapes that push branches aside while a tree is posed: a sphere, or a capsule
// (every point within `radius` of the segment a–b; a sphere is a capsule with a == b).

#include <glm/vec3.hpp>

namespace treekit {

struct Collider {
  glm::vec3 a{0.0f};
  glm::vec3 b{0.0f};
  float radius = 0.0f;
};

struct CollisionOptions {
  // A CV counts as outside when its distance to the collider's core is at least
  // collider radius + (its tube radius if include_tube_radius) - tolerance.
  float tolerance = 1e-3f;
  bool include_tube_radius = true;
  // Bend refinements per branch before giving up (the remaining penetration is reported).
  int max_iterations = 24;
};

// Closest point to `p` on the collider's core segment.
glm::vec3 closest_core_point(const Collider& collider, glm::vec3 p);

// Distance from `p` to the collider's surface; negative inside.
float signed_distance(const Collider& collider, glm::vec3 p);

}  // namespace treekit
