#pragma once
// Bending one branch: the course notes' bend factor, made length-exact and bounded.
//
// A branch of n CVs c_0 .. c_{n-1} bends under a bend vector b (dimensionless: the tangent
// of the angle its tip segment turns through, in the small-bend limit). CV i receives
// b_i = b * (i / (n-1))^2, and every segment keeps its rest length, only its direction
// changes:
//
//   c'_0 = c_0,   c'_i = c'_{i-1} + L_i * normalize(s_i + b_i),   s_i = (c_i - c_{i-1}) / L_i
//
// which is the notes' `c'_i = c'_{i-1} + |c_i - c_{i-1}| normalize((c_i - c_{i-1}) + b_i)`
// with b_i measured per metre of segment, so how far a branch bends does not depend on how
// many CVs it has. Because each segment's direction is s_i turned towards b_i (never an
// accumulation of turns), the turn angle of segment i is atan2(|b_i⊥|, 1 + b_i·s_i).
// Up to `exact_turn_limit` that angle is used exactly; beyond it the angle saturates
// smoothly (C1) towards `max_turn` < 90°, and a bend that pushes a segment back along
// itself cannot reverse it: no force, however large, folds a branch or produces NaN.

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include "treekit/tree/tree.h"

namespace treekit {

struct BendOptions {
  // Segment turns up to this angle (radians) follow the bend formula exactly.
  float exact_turn_limit = 0.7853982f;  // 45°
  // Asymptote of the smooth saturation beyond exact_turn_limit: a segment never turns
  // further than this from its rest direction.
  float max_turn = 1.4835299f;  // 85°
};

// Largest bend-vector magnitude taken into account; beyond it every segment is saturated
// anyway, and clamping keeps the arithmetic finite for any input (NaN counts as zero).
inline constexpr float kMaxBendMagnitude = 1.0e6f;

// Returns `bend` made finite (NaN or infinity gives zero) and clamped to kMaxBendMagnitude.
inline glm::vec3 sanitize_bend(glm::vec3 bend) {
  const float len2 = bend.x * bend.x + bend.y * bend.y + bend.z * bend.z;
  if (len2 <= kMaxBendMagnitude * kMaxBendMagnitude) return bend;  // also false for NaN
  if (!(len2 < std::numeric_limits<float>::infinity()) || !std::isfinite(bend.x) || !std::isfinite(bend.y) ||
      !std::isfinite(bend.z)) {
    // Infinite or NaN components; a finite vector whose square overflowed still has a direction.
    if (std::isfinite(bend.x) && std::isfinite(bend.y) && std::isfinite(bend.z)) {
      const float m = std::max({std::abs(bend.x), std::abs(bend.y), std::abs(bend.z)});
      const glm::vec3 unit = bend / m;
      return unit * (kMaxBendMagnitude / std::sqrt(unit.x * unit.x + unit.y * unit.y + unit.z * unit.z));
    }
    return glm::vec3(0.0f);
  }
  return bend * (kMaxBendMagnitude / std::sqrt(len2));
}

// The bent direction of one segment: `rest_direction` (unit) turned towards `bend_i`
// (the bend vector already weighted for this CV).
glm::vec3 bent_direction(glm::vec3 rest_direction, glm::vec3 bend_i, const BendOptions& options = {});

// BendOptions with what the inner loop derives from them, computed once per pose.
struct BendKernel {
  BendOptions options;
  float cos2_exact_limit = 0.5f;  // cos²(exact_turn_limit)
};
BendKernel make_bend_kernel(const BendOptions& options = {});

// The length-exact bend of a polyline, in the form the posing loop uses: segment i (1..n-1)
// has unit rest direction `rotation * directions[i]` and length lengths[i]; entries 0 are
// ignored. Writes the positions of out (n = out.size()) starting at `root`, leaving radii
// alone. `bend` must be sanitised.
void bend_polyline(glm::vec3 root, const glm::mat3& rotation, std::span<const glm::vec3> directions,
                   std::span<const float> lengths, glm::vec3 bend, std::span<ControlVertex> out,
                   const BendKernel& kernel);

// Convenience for one branch at rest: returns its CVs bent by `bend` about its first CV
// (radii unchanged).
std::vector<ControlVertex> bend_branch(std::span<const ControlVertex> cvs, glm::vec3 bend,
                                       const BendOptions& options = {});

}  // namespace treekit
