#pragma once
// The closest points of two line segments [p0, p1] and [q0, q1] (Ericson, Real-Time
// Collision Detection, 5.1.9): clamped to both segments, degenerate segments (points) and
// parallel ones included.

#include <glm/vec3.hpp>

namespace treekit {

struct SegmentClosestPoints {
  float distance = 0.0f;
  float s = 0.0f;  // the closest point on the first segment: p0 + s (p1 - p0), s in [0, 1]
  float t = 0.0f;  // on the second: q0 + t (q1 - q0), t in [0, 1]
};

SegmentClosestPoints segment_closest_points(glm::vec3 p0, glm::vec3 p1, glm::vec3 q0, glm::vec3 q1);

}  // namespace treekit
