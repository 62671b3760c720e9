#pragma once
// Fitting an extracted mesh to the implicit surface it came from: every vertex is
// projected onto the zero set (Newton steps along the gradient), then edges whose
// midpoint lies farther than `chord_tolerance` from the surface are split and the new
// vertex projected, pass after pass. Where the voxels are coarse for the curvature (a
// branch a few voxels thick, a round tip cap) this divides the angle between
// neighbouring faces; where they are fine (the trunk) nothing is split. Edge flips
// towards Delaunay then remove the needles that splitting leaves.

#include <cstddef>
#include <functional>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/progress.h"

namespace treekit {

struct RefineOptions {
  // Largest distance between an edge's midpoint and the surface, metres.
  float chord_tolerance = 0.0f;
  int max_passes = 4;
  // Passes of Delaunay edge flips afterwards (never folding the surface).
  int flip_passes = 4;
  // Newton iterations per projection; step for the forward-difference gradient (metres).
  int newton_steps = 3;
  float gradient_step = 0.0f;
  // Vertices never move farther than this from where they started (metres).
  float max_move = 0.0f;
  // Refuse a projection that turns a face around the vertex by more than 60°.
  bool guard_folds = false;
  const Progress* progress = nullptr;
};

struct RefineReport {
  std::size_t projected_vertices = 0;
  std::size_t split_edges = 0;
  std::size_t flipped_edges = 0;
  int passes = 0;
  double max_move = 0.0;  // largest vertex displacement, metres
};

// `distance` must be safe to call from several threads at once.
RefineReport refine_to_surface(TriMesh& mesh, const std::function<float(glm::vec3)>& distance,
                               const RefineOptions& options);

// Projection can jump across a gap narrower than a voxel onto the neighbouring sheet, and
// fold or cross the surface there (a few tiny triangles, where needles from splitting meet
// a crevice). This finds the intersecting triangles (exact predicates) and relaxes the
// vertices within `rings` edges of them towards their neighbours' centroid, one ring wider
// each round, up to `max_rounds` rounds. The report says how many vertices moved, whether the
// mesh is now free of self-intersections and, when not, where the crossings left are (so a
// caller can remake just the part that made them). Putting the vertices back where the
// extraction left them does not work: the step to the fitted surface around the region
// crosses it in turn.
struct UntangleOptions {
  int rings = 2;
  int max_rounds = 4;
  int smoothing_steps = 3;
  const Progress* progress = nullptr;
};
struct UntangleReport {
  std::size_t smoothed = 0;        // vertices moved
  bool clean = false;              // no self-intersection left
  std::vector<glm::vec3> tangled;  // centroids of the triangles still crossing another
};
UntangleReport smooth_where_intersecting(TriMesh& mesh, const UntangleOptions& options = {});

}  // namespace treekit
