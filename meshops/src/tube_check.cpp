#include "treekit/meshops/tube_check.h"

#include <cstdint>
#include <vector>

#include "treekit/meshops/mesh_check.h"

namespace treekit {
namespace {

// The branches of the tube piece that holds `triangle`, as ids.
std::string piece_branches(const Tree& tree, const TubeMesh& tubes, std::uint32_t triangle) {
  for (const TubePiece& p : tubes.pieces) {
    if (triangle < p.first_triangle || triangle >= p.first_triangle + p.triangle_count) continue;
    std::string s;
    for (std::size_t i = 0; i < p.branches.size(); ++i) {
      if (i == 4) {
        s += ", ...";
        break;
      }
      s += (i ? ", " : "") + std::to_string(tree.branches[p.branches[i]].id);
    }
    return (p.branches.size() > 1 ? "branches " : "branch ") + s;
  }
  return "unknown branch";
}

}  // namespace

TubeCheckResult check_tubes(const Tree& tree, const TubeMesh& tubes, const TubeCheckOptions& options) {
  MeshCheckOptions check;
  check.check_self_intersections = false;
  check.progress = options.progress;
  const MeshCheckReport report = check_mesh(tubes.mesh, check);
  for (const ComponentReport& c : report.components)
    if (!c.passed()) return {false, piece_branches(tree, tubes, c.triangle_indices.front()), c.problems.front()};

  constexpr float kQuarterTurn = 1.5707964f;
  Mesh turning;
  std::vector<std::uint32_t> turning_triangles;  // index in tubes.mesh of each triangle of `turning`
  for (const TubePiece& p : tubes.pieces) {
    if (!options.search_every_piece && p.turning <= kQuarterTurn) continue;
    turning.triangles.insert(turning.triangles.end(), tubes.mesh.triangles.begin() + p.first_triangle,
                             tubes.mesh.triangles.begin() + p.first_triangle + p.triangle_count);
    for (std::uint32_t t = 0; t < p.triangle_count; ++t) turning_triangles.push_back(p.first_triangle + t);
  }
  if (!turning.triangles.empty()) {
    turning.positions = tubes.mesh.positions;  // shared: indices stay valid
    const MeshCheckReport overlaps = check_mesh(turning, {.check_self_intersections = true});
    for (const ComponentReport& c : overlaps.components)
      if (c.self_intersections > 0)
        return {false, piece_branches(tree, tubes, turning_triangles[c.triangle_indices.front()]), c.problems.back()};
  }
  return {};
}

}  // namespace treekit
