#include "treekit/tree/bend.h"

#include <algorithm>
#include <cassert>
#include <cmath>

#include <glm/geometric.hpp>

namespace treekit {
namespace {

// The turn angle beyond the exact limit. The seed's angle atan2(|b⊥|, 1 + b·s) never
// exceeds 90° here (the axial part is floored), so [knee, 90°] is mapped onto
// [knee, max_turn] by y = 1 - (1 - x)^k, with k chosen so the slope is 1 at the knee:
// C1 there, monotonic, and flat as the force grows without bound.
float saturate_turn(float angle, const BendOptions& o) {
  constexpr float kRight = 1.5707963f;
  const float knee = o.exact_turn_limit;
  const float in_room = std::max(kRight - knee, 1e-6f), out_room = std::max(o.max_turn - knee, 1e-6f);
  const float x = std::clamp((angle - knee) / in_room, 0.0f, 1.0f);
  return knee + out_room * (1.0f - std::pow(1.0f - x, in_room / out_room));
}

// Smallest value of 1 + b·s used for the turn angle: a bend pushing a segment back along
// itself turns it at most to 90° (then saturation keeps it below max_turn) instead of
// reversing it, and the angle stays continuous as the perpendicular part goes to zero.
constexpr float kMinAxial = 1e-3f;

glm::vec3 slow_direction(glm::vec3 s, glm::vec3 bend_i, float axial, const BendOptions& o) {
  const glm::vec3 perp = bend_i - axial * s;
  const float perp_len = glm::length(perp);
  if (!(perp_len > 1e-30f)) return s;  // purely axial: length-preserving means no turn
  const float angle = std::atan2(perp_len, std::max(1.0f + axial, kMinAxial));
  const float turn = angle <= o.exact_turn_limit ? angle : saturate_turn(angle, o);
  return std::cos(turn) * s + (std::sin(turn) / perp_len) * perp;
}

}  // namespace

glm::vec3 bent_direction(glm::vec3 s, glm::vec3 bend_i, const BendOptions& o) {
  const float axial = glm::dot(bend_i, s);
  const glm::vec3 t = s + bend_i;
  const float len2 = glm::dot(t, t);
  const float c = std::cos(o.exact_turn_limit);
  // Exact formula while the turn stays within the limit: cos(turn) = (1 + axial) / |t|.
  if (1.0f + axial > 0.0f && (1.0f + axial) * (1.0f + axial) >= c * c * len2) return t * (1.0f / std::sqrt(len2));
  return slow_direction(s, bend_i, axial, o);
}

BendKernel make_bend_kernel(const BendOptions& options) {
  const float c = std::cos(options.exact_turn_limit);
  return {options, c * c};
}

void bend_polyline(glm::vec3 root, const glm::mat3& rotation, std::span<const glm::vec3> directions,
                   std::span<const float> lengths, glm::vec3 bend, std::span<ControlVertex> out,
                   const BendKernel& kernel) {
  const BendOptions& o = kernel.options;
  const std::size_t n = out.size();
  assert(directions.size() >= n && lengths.size() >= n);
  if (n == 0) return;
  out[0].position = root;
  const float inv = n > 1 ? 1.0f / float(n - 1) : 0.0f;
  const float c2 = kernel.cos2_exact_limit;
  glm::vec3 p = root;
  for (std::size_t i = 1; i < n; ++i) {
    const float w = float(i) * inv;
    const glm::vec3 s = rotation * directions[i];
    const glm::vec3 b = (w * w) * bend;
    const float axial = glm::dot(b, s);
    const glm::vec3 t = s + b;
    const float len2 = glm::dot(t, t);
    const float one_plus = 1.0f + axial;
    glm::vec3 d;
    if (one_plus > 0.0f && one_plus * one_plus >= c2 * len2)
      d = t * (1.0f / std::sqrt(len2));
    else
      d = slow_direction(s, b, axial, o);
    p += lengths[i] * d;
    out[i].position = p;
  }
}

std::vector<ControlVertex> bend_branch(std::span<const ControlVertex> cvs, glm::vec3 bend, const BendOptions& options) {
  const std::size_t n = cvs.size();
  std::vector<glm::vec3> directions(n, glm::vec3(0.0f));
  std::vector<float> lengths(n, 0.0f);
  for (std::size_t i = 1; i < n; ++i) {
    const glm::vec3 seg = cvs[i].position - cvs[i - 1].position;
    lengths[i] = glm::length(seg);
    directions[i] = lengths[i] > 0.0f ? seg / lengths[i] : glm::vec3(0.0f);
  }
  std::vector<ControlVertex> out(cvs.begin(), cvs.end());
  if (n == 0) return out;
  bend_polyline(cvs[0].position, glm::mat3(1.0f), directions, lengths, sanitize_bend(bend), out,
                make_bend_kernel(options));
  return out;
}

}  // namespace treekit
