#pragma once
// Closed and broken meshes, and trees with chains, built in code for the meshing tests.

#include <algorithm>
#include <map>
#include <tuple>
#include <utility>
#include <vector>

#include <glm/geometric.hpp>

#include "treekit/mesh/mesh.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/tree.h"

namespace treekit::testing {

// An octahedron subdivided `levels` times and pushed onto the unit sphere, wound outward.
inline Mesh make_sphere(int levels) {
  Mesh m;
  m.positions = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      m.positions.push_back(glm::normalize(m.positions[a] + m.positions[b]));
      return mid[key] = static_cast<std::uint32_t>(m.positions.size() - 1);
    };
    std::vector<glm::uvec3> next;
    for (const glm::uvec3& t : m.triangles) {
      const std::uint32_t ab = midpoint(t.x, t.y), bc = midpoint(t.y, t.z), ca = midpoint(t.z, t.x);
      next.insert(next.end(), {{t.x, ab, ca}, {ab, t.y, bc}, {ca, bc, t.z}, {ab, bc, ca}});
    }
    m.triangles = std::move(next);
  }
  return m;
}

// The surface of the box [origin, origin + size]^3, each face an n x n grid of quads split
// into two triangles, vertices shared, counter-clockwise seen from outside.
inline Mesh make_grid_cube(int n = 2, glm::vec3 origin = glm::vec3(0.0f), float size = 1.0f) {
  Mesh m;
  std::map<std::tuple<int, int, int>, std::uint32_t> ids;
  auto vertex = [&](glm::ivec3 g) {
    const auto key = std::make_tuple(g.x, g.y, g.z);
    auto [it, inserted] = ids.try_emplace(key, static_cast<std::uint32_t>(m.positions.size()));
    if (inserted) m.positions.push_back(origin + size * glm::vec3(g) / float(n));
    return it->second;
  };
  for (int d = 0; d < 3; ++d)
    for (int side = 0; side < 2; ++side) {
      glm::ivec3 a(0), b(0);
      a[(d + 1) % 3] = 1;
      b[(d + 2) % 3] = 1;
      if (side == 0) std::swap(a, b);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          glm::ivec3 p(0);
          p[d] = side * n;
          const glm::ivec3 base = p + a * i + b * j;
          const std::uint32_t v0 = vertex(base), v1 = vertex(base + a), v2 = vertex(base + a + b),
                              v3 = vertex(base + b);
          m.triangles.emplace_back(v0, v1, v2);
          m.triangles.emplace_back(v0, v2, v3);
        }
    }
  return m;
}

// A trunk of `segments` branches, each continuing the previous one end to end (a segment
// split), bending a little at every joint.
inline Tree make_chain_tree(int segments = 3, float radius = 0.2f) {
  Tree tree;
  glm::vec3 base(0.0f);
  glm::vec3 direction = glm::normalize(glm::vec3(0.1f, 0.0f, 1.0f));
  float r = radius;
  for (int s = 0; s < segments; ++s) {
    Branch b;
    b.id = static_cast<std::uint32_t>(s);
    b.parent = s == 0 ? kNoParent : s - 1;
    b.parent_u = s == 0 ? 0.0f : 1.0f;
    b.continues_parent = s > 0;
    for (int i = 0; i < 5; ++i) {
      const float t = float(i) / 4.0f;
      ControlVertex cv;
      cv.position = base + direction * (2.0f * t) + glm::vec3(0.0f, 0.15f, 0.0f) * (t * t);
      cv.radius = r * (1.0f - 0.25f * t);
      b.cvs.push_back(cv);
    }
    if (s > 0) b.cvs.front() = tree.branches.back().cvs.back();
    base = b.cvs.back().position;
    r = b.cvs.back().radius;
    direction = glm::normalize(direction + glm::vec3(0.12f, -0.08f, 0.0f));
    tree.branches.push_back(b);
  }
  return tree;
}

}  // namespace treekit::testing
