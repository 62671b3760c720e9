#pragma once
// Checks that prove a triangle mesh is a set of closed, outward-oriented 2-manifolds free
// of self-intersections, component by component, plus triangle-quality figures.
//
// A component is a set of triangles connected through shared vertices (so two pieces
// touching at one vertex are one component, and that vertex is reported non-manifold).
// Topological checks, per component:
//   closed                 every edge has two triangles (no boundary edge)
//   edge_manifold          no edge has more than two triangles
//   vertex_manifold        the triangles around every vertex form one fan
//   consistently_oriented  the two triangles at every edge traverse it in opposite directions
//   outward_oriented       closed, consistent, and the signed volume is positive
//   self_intersections     pairs of triangles of the component that intersect other than
//                          in their shared vertices/edge (exact predicates, CGAL)
//   degenerate_triangles   a repeated vertex index or three collinear corners (exact)
// A component passes when all of these hold. Intersections between different components
// are not counted: lateral branch tubes pierce their parents by design.
//
// A mesh with no triangle fails. Leaf cards (MeshParts::leaves, check_mesh_parts) are open
// by design: they are counted, not checked.
//
// JSON (to_json), the contract other tools read; every key is always present:
// {
//   "passed": bool,                      // at least one triangle, and every component passed
//   "vertices": int, "triangles": int, "isolated_vertices": int,
//   "component_count": int, "failed_components": int,
//   "volume": number,                    // sum of the components' signed volumes, m^3
//   "self_intersections_checked": bool,
//   "min_angle": {"min": deg, "mean": deg, "bin_degrees": deg,
//                 "histogram": [int, ...]}, // triangles per bin of their smallest angle, 0..60°
//   "dihedral": {"mean": deg, "p99": deg, "max": deg, "edges": int},
//                                        // angle between the normals of the two triangles at
//                                        // each two-triangle edge; 0 = flat
//   "leaves": {"triangles": int, "cards": int}, // leaf cards set apart, not checked
//   "components": [{
//     "index": int, "vertices": int, "edges": int, "triangles": int,
//     "boundary_edges": int, "non_manifold_edges": int, "non_manifold_vertices": int,
//     "inconsistent_edges": int, "self_intersections": int, "degenerate_triangles": int,
//     "closed": bool, "edge_manifold": bool, "vertex_manifold": bool,
//     "consistently_oriented": bool, "outward_oriented": bool,
//     "euler_characteristic": int,
//     "genus": int,                      // (2 - χ) / 2 when closed and manifold, else -1
//     "volume": number,                  // signed, m^3 (positive when outward)
//     "passed": bool,
//     "problems": [string, ...]          // one short reason per failed check
//   }, ...]                              // at most max_components_listed entries, failed first
// }

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "treekit/mesh/mesh.h"
#include "treekit/tree/progress.h"

namespace treekit {

struct MeshCheckOptions {
  bool check_self_intersections = true;
  // Stop counting a component's intersecting pairs beyond this many (the check still fails).
  std::size_t max_intersections_counted = 1000;
  float histogram_bin_degrees = 5.0f;
  // Components listed in the JSON; the counts always cover all of them.
  std::size_t max_components_listed = 1000;
  const Progress* progress = nullptr;
};

struct ComponentReport {
  std::size_t index = 0;
  std::size_t vertices = 0, edges = 0, triangles = 0;
  std::size_t boundary_edges = 0, non_manifold_edges = 0, non_manifold_vertices = 0;
  std::size_t inconsistent_edges = 0, self_intersections = 0, degenerate_triangles = 0;
  bool closed = false, edge_manifold = false, vertex_manifold = false;
  bool consistently_oriented = false, outward_oriented = false;
  std::int64_t euler_characteristic = 0;
  std::int64_t genus = -1;
  double volume = 0.0;
  std::vector<std::uint32_t> triangle_indices;  // into the checked mesh; not in the JSON
  std::vector<std::string> problems;

  bool passed() const { return problems.empty(); }
};

struct MeshCheckReport {
  std::size_t vertices = 0, triangles = 0, isolated_vertices = 0;
  std::vector<ComponentReport> components;
  double volume = 0.0;
  bool self_intersections_checked = false;
  double min_angle_min = 0.0, min_angle_mean = 0.0;
  float histogram_bin_degrees = 5.0f;
  std::vector<std::size_t> min_angle_histogram;
  double dihedral_mean = 0.0, dihedral_p99 = 0.0, dihedral_max = 0.0;
  std::size_t dihedral_edges = 0;
  std::size_t max_components_listed = 1000;
  std::size_t leaf_triangles = 0, leaf_cards = 0;  // check_mesh_parts: leaf cards set apart

  std::size_t failed_components() const;
  bool passed() const { return triangles > 0 && failed_components() == 0; }
};

// Throws InvalidParameter when a triangle indexes past the vertices.
MeshCheckReport check_mesh(const Mesh& mesh, const MeshCheckOptions& options = {});
// The bark checked as check_mesh does, the leaves counted as cards (connected pieces).
MeshCheckReport check_mesh_parts(const MeshParts& parts, const MeshCheckOptions& options = {});

// Pairs of triangles (first < second) that intersect other than in the vertices or the
// edge they share, in index order; at most `limit` (exact predicates).
// Throws Cancelled when `progress` asks to.
std::vector<std::array<std::uint32_t, 2>> self_intersecting_pairs(const Mesh& mesh, std::size_t limit = SIZE_MAX,
                                                                  const Progress* progress = nullptr);

std::string to_json(const MeshCheckReport& report);
// A few lines for people: counts, then each failed component's problems.
std::string to_text(const MeshCheckReport& report);

}  // namespace treekit
