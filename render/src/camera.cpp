#include "treekit/render/camera.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

struct ViewBasis {
  glm::vec3 back;  // from target towards the camera
  glm::vec3 right;
  glm::vec3 up;
};

ViewBasis basis_for(glm::vec3 back, glm::vec3 up_hint) {
  ViewBasis b;
  b.back = glm::normalize(back);
  glm::vec3 right = glm::cross(-b.back, up_hint);
  if (glm::dot(right, right) < 1e-12f) right = glm::cross(-b.back, glm::vec3(0, 1, 0));
  b.right = glm::normalize(right);
  b.up = glm::cross(b.right, -b.back);
  return b;
}

glm::vec3 rotate_z(glm::vec3 v, float degrees) {
  const float a = glm::radians(degrees);
  const float c = std::cos(a), s = std::sin(a);
  return {c * v.x - s * v.y, s * v.x + c * v.y, v.z};
}

glm::vec3 up_hint_for(View view, float azimuth_degrees) {
  return view == View::Top ? rotate_z(glm::vec3(0, 1, 0), azimuth_degrees) : glm::vec3(0, 0, 1);
}

std::array<glm::vec3, 8> corners(const Box3& box) {
  std::array<glm::vec3, 8> c;
  for (int i = 0; i < 8; ++i)
    c[static_cast<std::size_t>(i)] = {(i & 1) ? box.max.x : box.min.x, (i & 2) ? box.max.y : box.min.y,
                                      (i & 4) ? box.max.z : box.min.z};
  return c;
}

}  // namespace

View parse_view(std::string_view name) {
  if (name == "front") return View::Front;
  if (name == "side") return View::Side;
  if (name == "top") return View::Top;
  if (name == "three-quarter" || name == "threequarter" || name == "3/4") return View::ThreeQuarter;
  throw InvalidParameter("view '" + std::string(name) + "' is unknown (known: front, side, top, three-quarter)");
}

std::string_view view_name(View view) {
  switch (view) {
    case View::Front:
      return "front";
    case View::Side:
      return "side";
    case View::Top:
      return "top";
    case View::ThreeQuarter:
      return "three-quarter";
  }
  return "three-quarter";
}

glm::vec3 view_direction(View view, float azimuth_degrees) {
  glm::vec3 d{0.0f, -1.0f, 0.0f};
  switch (view) {
    case View::Front:
      d = {0, -1, 0};
      break;
    case View::Side:
      d = {1, 0, 0};
      break;
    case View::Top:
      d = {0, 0, 1};
      break;
    case View::ThreeQuarter: {
      const float el = glm::radians(20.0f);
      const float s = std::sqrt(0.5f);
      d = {s * std::cos(el), -s * std::cos(el), std::sin(el)};
      break;
    }
  }
  return glm::normalize(rotate_z(d, azimuth_degrees));
}

Camera frame_box(const Box3& box, float aspect, const FramingOptions& options) {
  const ViewBasis b = basis_for(view_direction(options.view, options.azimuth_degrees),
                                up_hint_for(options.view, options.azimuth_degrees));
  const std::array<glm::vec3, 8> pts = corners(box);
  const float usable = std::clamp(1.0f - 2.0f * options.margin, 0.05f, 1.0f);
  const float diagonal = std::max(glm::length(box.size()), 1e-6f);

  Camera cam;
  cam.up = b.up;
  cam.projection = options.projection;
  cam.vertical_fov_degrees = options.vertical_fov_degrees;
  glm::vec3 target = box.center();

  if (options.projection == Projection::Orthographic) {
    float x0 = 1e30f, x1 = -1e30f, y0 = 1e30f, y1 = -1e30f, z1 = -1e30f;
    for (const glm::vec3& p : pts) {
      const glm::vec3 d = p - target;
      x0 = std::min(x0, glm::dot(d, b.right));
      x1 = std::max(x1, glm::dot(d, b.right));
      y0 = std::min(y0, glm::dot(d, b.up));
      y1 = std::max(y1, glm::dot(d, b.up));
      z1 = std::max(z1, glm::dot(d, b.back));
    }
    target += b.right * (0.5f * (x0 + x1)) + b.up * (0.5f * (y0 + y1));
    cam.ortho_height = std::max({y1 - y0, (x1 - x0) / aspect, 1e-6f}) / usable;
    cam.target = target;
    cam.position = target + b.back * (z1 + diagonal);
    return cam;
  }

  // Perspective: the camera distance D that puts every corner inside the frustum, then a
  // sideways shift that centres the projected corners; a few rounds converge.
  const float tan_v = std::tan(glm::radians(0.5f * options.vertical_fov_degrees)) * usable;
  const float tan_h = tan_v * aspect;
  float distance = 0.0f;
  for (int round = 0; round < 6; ++round) {
    distance = 0.0f;
    for (const glm::vec3& p : pts) {
      const glm::vec3 d = p - target;
      const float z = glm::dot(d, b.back);
      distance =
          std::max({distance, z + std::abs(glm::dot(d, b.right)) / tan_h, z + std::abs(glm::dot(d, b.up)) / tan_v});
    }
    float x0 = 1e30f, x1 = -1e30f, y0 = 1e30f, y1 = -1e30f;
    for (const glm::vec3& p : pts) {
      const glm::vec3 d = p - target;
      const float depth = distance - glm::dot(d, b.back);
      x0 = std::min(x0, glm::dot(d, b.right) / depth);
      x1 = std::max(x1, glm::dot(d, b.right) / depth);
      y0 = std::min(y0, glm::dot(d, b.up) / depth);
      y1 = std::max(y1, glm::dot(d, b.up) / depth);
    }
    target += (b.right * (0.5f * (x0 + x1)) + b.up * (0.5f * (y0 + y1))) * distance;
  }
  cam.target = target;
  cam.position = target + b.back * distance;
  return cam;
}

Box3 turntable_bounds(const Box3& box) {
  const glm::vec3 c = box.center();
  const float half_x = 0.5f * (box.max.x - box.min.x), half_y = 0.5f * (box.max.y - box.min.y);
  const float reach = std::sqrt(half_x * half_x + half_y * half_y);
  Box3 out;
  out.extend({c.x - reach, c.y - reach, box.min.z});
  out.extend({c.x + reach, c.y + reach, box.max.z});
  return out;
}

Camera orbit(const Camera& camera, glm::vec3 pivot, float degrees) {
  Camera out = camera;
  out.position = pivot + rotate_z(camera.position - pivot, degrees);
  out.target = pivot + rotate_z(camera.target - pivot, degrees);
  out.up = rotate_z(camera.up, degrees);
  return out;
}

Camera frame_junction(const Tree& tree, std::uint32_t branch_id, float aspect, const JunctionFramingOptions& options) {
  const std::int32_t index = find_branch(tree, branch_id);
  if (index < 0)
    throw InvalidParameter("focus branch " + std::to_string(branch_id) + ": no branch with that id (the tree has " +
                           std::to_string(tree.branches.size()) + " branches)");
  const Branch& child = tree.branches[static_cast<std::size_t>(index)];
  if (child.parent == kNoParent)
    throw InvalidParameter("focus branch " + std::to_string(branch_id) + ": it is a trunk, so it has no junction");
  const std::int32_t parent_index = find_branch(tree, static_cast<std::uint32_t>(child.parent));
  if (parent_index < 0)
    throw InvalidTree("branch " + std::to_string(branch_id) + ": parent " + std::to_string(child.parent) +
                      " does not exist");
  const Branch& parent = tree.branches[static_cast<std::size_t>(parent_index)];

  const BranchCurve parent_curve = make_curve(parent.cvs);
  const BranchCurve child_curve = make_curve(child.cvs);
  const CurvePoint on_parent = evaluate(parent_curve, child.parent_u);
  const CurvePoint child_base = evaluate(child_curve, 0.0f);

  // Look across the plane the two tangents span, from the side the three-quarter camera
  // would see, so both branches and the crotch between them face the viewer.
  glm::vec3 across = glm::cross(on_parent.tangent, child_base.tangent);
  if (glm::dot(across, across) < 1e-8f) across = glm::cross(on_parent.tangent, default_normal(on_parent.tangent));
  across = glm::normalize(across);
  if (glm::dot(across, view_direction(View::ThreeQuarter)) < 0.0f) across = -across;

  const float radius = std::max({on_parent.radius, child_base.radius, 1e-4f});
  const float half_height = 0.5f * options.extent_in_radii * radius;
  const float tan_v = std::tan(glm::radians(0.5f * options.vertical_fov_degrees));
  const float distance = half_height / tan_v;

  Camera cam;
  cam.projection = Projection::Perspective;
  cam.vertical_fov_degrees = options.vertical_fov_degrees;
  // The child starts on its parent's axis; centre on where its axis leaves the parent's
  // surface, the crotch a fillet fills (not beyond half the child's length).
  const float sin_angle = glm::length(glm::cross(on_parent.tangent, child_base.tangent));
  const float exit = std::min(on_parent.radius / std::max(sin_angle, 0.25f), 0.5f * child_curve.polyline_length);
  cam.target = child_base.position + child_base.tangent * exit;
  cam.position = cam.target + across * distance;
  cam.up = on_parent.tangent;
  cam.near_clip = std::max(0.0f, distance - half_height * std::max(1.0f, aspect));
  return cam;
}

}  // namespace treekit
