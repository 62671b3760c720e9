#pragma once
// What every mesh a reader returns must satisfy; a violation is a reader bug (trap).
#include <cmath>
#include <cstddef>

#include "treekit/mesh/mesh.h"

inline void check_mesh_invariants(const treekit::Mesh& m) {
  const std::size_t v = m.positions.size();
  if (!m.normals.empty() && m.normals.size() != v) __builtin_trap();
  if (!m.uvs.empty() && m.uvs.size() != v) __builtin_trap();
  for (const auto& p : m.positions)
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) __builtin_trap();
  for (const auto& t : m.triangles)
    if (t[0] >= v || t[1] >= v || t[2] >= v) __builtin_trap();
}

inline void check_parts_invariants(const treekit::MeshParts& parts) {
  check_mesh_invariants(parts.bark);
  check_mesh_invariants(parts.leaves);
  if (!parts.bark_holders.branch.empty() && parts.bark_holders.branch.size() != parts.bark.positions.size())
    __builtin_trap();
}
