#pragma once
// Cleaning raw iso-surface output (OpenVDB's volumeToMesh, marching cubes) into a valid
// OpenMesh triangle mesh: coincident vertices welded, degenerate triangles removed by
// edge collapse or flip, every component wound outward.

#include <cstddef>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include "treekit/mesh/mesh.h"
#include "treekit/tree/progress.h"

namespace treekit {

// The halfedge triangle mesh used by cleaning and decimation (float positions).
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<>;

struct RepairOptions {
  // Vertices closer than this (metres) are welded; 0 welds exactly equal positions only.
  float weld_distance = 0.0f;
  // A triangle is degenerate when its smallest height is below this fraction of its
  // longest edge (0 area, or a needle of three almost collinear points).
  float degenerate_height_ratio = 1e-4f;
  // Flip components whose signed volume is negative so that every closed component
  // faces outward.
  bool orient_outward = true;
  // Keep only the component with the most triangles (reported in dropped_*): the specks a
  // sub-voxel feature leaves in an iso-surface.
  bool keep_largest_component = false;
  // Reports "clean" fractions and stops with Cancelled when asked: a fine hero surface of
  // millions of triangles takes over a second here.
  const Progress* progress = nullptr;
};

struct RepairReport {
  std::size_t input_vertices = 0;
  std::size_t input_triangles = 0;
  std::size_t welded_vertices = 0;         // removed by welding
  std::size_t collapsed_triangles = 0;     // triangles with a repeated vertex after welding
  std::size_t non_manifold_triangles = 0;  // refused by the halfedge structure (complex edge)
  std::size_t degenerate_removed = 0;      // zero-area triangles removed by collapse or flip
  std::size_t degenerate_left = 0;         // ones no legal collapse or flip could remove
  std::size_t flipped_components = 0;
  std::size_t dropped_components = 0;  // keep_largest_component
  std::size_t dropped_triangles = 0;
  std::size_t components = 0;
  std::size_t boundary_edges = 0;
  double signed_volume = 0.0;  // after orientation, cubic metres
};

struct RepairResult {
  TriMesh mesh;
  RepairReport report;
};

RepairResult repair_mesh(const Mesh& mesh, const RepairOptions& options = {});

// Positions and triangles of a TriMesh (no garbage: call garbage_collection first).
Mesh to_mesh(const TriMesh& mesh);
// A TriMesh of the positions and triangles, as they are (repair_mesh cleans on the way in).
TriMesh to_trimesh(const Mesh& mesh);

// Signed volume enclosed by the triangles (positive when wound outward); any mesh.
double signed_volume(const Mesh& mesh);

}  // namespace treekit
