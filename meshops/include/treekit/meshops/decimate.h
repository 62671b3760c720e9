#pragma once
// Quadric-error decimation with OpenMesh's Decimater, guarded against normal flips and
// slivers (and, for an error bound, by ModHausdorffT), with the surface error to the
// undecimated mesh measured, not assumed.

#include <cstddef>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/progress.h"

namespace treekit {

struct DecimateOptions {
  // Stop at this many faces (0: no face target).
  std::size_t target_faces = 0;
  // Keep the two-sided distance to the undecimated surface within this bound (metres,
  // 0: unbounded). With both set, decimation stops at whichever comes first.
  double max_error = 0.0;
  // ModNormalFlippingT: largest rotation of a face normal by one collapse.
  float max_normal_deviation_degrees = 30.0f;
  // ModAspectRatioT: largest ratio of a triangle's longest edge to its height.
  float max_aspect_ratio = 5.0f;
  // With max_error, collapses are guarded by ModHausdorffT; when the measured error still
  // exceeds max_error, redo with its tolerance scaled by this factor, at most
  // `max_attempts` times (then the mesh is left undecimated).
  double retry_shrink = 0.6;
  int max_attempts = 6;
  // ModNormalDeviationT: largest angle between a face's normal and those of the original
  // faces it stands for (0: unbounded). It bounds the dihedral angles decimation makes on
  // a curved surface (a distance bound alone lets them grow as sqrt(error / radius)), and
  // takes the place of the flip test, which it implies.
  float max_normal_cone_degrees = 0.0f;
  // No boundary vertex is removed, nor any vertex next to one (all locked): every boundary
  // loop stays as it is, and no triangle comes to have two of its edges (a corner of a loop
  // as one triangle, which a seam along the loop cannot be fanned into).
  bool keep_boundary = false;
  // decimate_keeping_indices without a face target: a mesh of more faces than this is
  // decimated in spatial pieces of at most this many, in parallel, each retried on its own:
  // the vertices on the seams between pieces stay (one row of vertices as they were), and
  // each piece's error is measured against its own undecimated faces (a bound on the whole
  // mesh's). The pieces follow from the mesh alone: the result does not depend on the
  // thread count. 0: the whole mesh at once.
  std::size_t piece_faces = 0;
  const Progress* progress = nullptr;
};

struct DecimateReport {
  std::size_t faces_before = 0;
  std::size_t faces_after = 0;
  // Two-sided distance between the surfaces, sampled at vertices and face centroids of
  // each (metres).
  double max_error = 0.0;
  double mean_error = 0.0;
  int attempts = 0;
};

// Decimates `mesh` in place (garbage collected afterwards).
DecimateReport decimate(TriMesh& mesh, const DecimateOptions& options = {});

// Decimates the triangles of `mesh` in place, keeping the index of every vertex: collapses
// only take vertices out of the triangles, and positions are neither moved nor compacted,
// so data kept per vertex beside the mesh stays valid. With a normal cone, ModHausdorffT
// (by far the costliest module) is not used: the cone keeps a smooth surface close, the
// measured error decides whether a try is kept, and each retry narrows the cone by
// retry_shrink. A mesh OpenMesh cannot take as a manifold is left as it is.
DecimateReport decimate_keeping_indices(Mesh& mesh, const DecimateOptions& options = {});

struct SurfaceDistance {
  double max = 0.0;
  double mean = 0.0;
};
// Two-sided distance between two triangle meshes, sampled at vertices and face centroids.
SurfaceDistance surface_distance(const Mesh& a, const Mesh& b);

// Unsigned distance from each point to the surface of `mesh` (one AABB tree for all).
std::vector<double> distances_to_surface(const Mesh& mesh, const std::vector<glm::vec3>& points);

}  // namespace treekit
