#pragma once
// Scenes and cameras made in code for the renderer's tests.

#include <cmath>
#include <cstddef>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <glm/vec2.hpp>

#include "treekit/mesh/tubes.h"
#include "treekit/render/camera.h"
#include "treekit/render/image.h"
#include "treekit/render/render.h"
#include "treekit/render/tree_scene.h"
#include "treekit/tree/tree.h"

namespace treekit::testing {

// Screen position in [-1, 1]² of p for a perspective or orthographic camera.
inline glm::vec2 project(const Camera& cam, float aspect, glm::vec3 p) {
  const glm::vec3 f = glm::normalize(cam.target - cam.position);
  const glm::vec3 r = glm::normalize(glm::cross(f, cam.up));
  const glm::vec3 u = glm::cross(r, f);
  const glm::vec3 d = p - cam.position;
  if (cam.projection == Projection::Orthographic)
    return {glm::dot(d, r) / (0.5f * cam.ortho_height * aspect), glm::dot(d, u) / (0.5f * cam.ortho_height)};
  const float t = std::tan(glm::radians(0.5f * cam.vertical_fov_degrees));
  const float z = glm::dot(d, f);
  return {glm::dot(d, r) / (z * t * aspect), glm::dot(d, u) / (z * t)};
}

// One straight branch along +Z from the origin: a cylinder of radius r and length L.
inline Tree straight_tube_tree(float radius, float length) {
  Tree tree;
  Branch b;
  b.id = 0;
  for (int i = 0; i < 3; ++i) b.cvs.push_back({glm::vec3(0.0f, 0.0f, length * float(i) / 2.0f), radius});
  tree.branches.push_back(b);
  return tree;
}

// Unit vector from the target towards an orthographic camera at (azimuth, elevation).
inline glm::vec3 view_back(float azimuth_degrees, float elevation_degrees) {
  const float az = glm::radians(azimuth_degrees), el = glm::radians(elevation_degrees);
  return {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
}

// Render options for silhouettes: no sky, no ground, alpha = coverage.
inline RenderOptions mask_options(int width, int height, int samples) {
  RenderOptions o;
  o.width = width;
  o.height = height;
  o.samples = samples;
  o.ground = false;
  o.transparent_background = true;
  o.unlit = true;
  return o;
}

inline double alpha_sum(const Image& image) {
  double sum = 0.0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) sum += double(image.at(x, y)[3]) / 255.0;
  return sum;
}

inline std::size_t differing_pixels(const Image& a, const Image& b) {
  std::size_t n = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      for (int c = 0; c < a.channels; ++c)
        if (a.at(x, y)[c] != b.at(x, y)[c]) {
          ++n;
          break;
        }
  return n;
}

}  // namespace treekit::testing
