#pragma once
// Branch curves: a C1 cubic Hermite spline through every CV. Knots follow chord length
// (u_i = length of the CV polyline up to CV i, divided by its total), so u is close to the
// fraction of arc length, and a pose that keeps every segment length keeps every knot:
// a child's parent_u names the same material point in the rest pose and in every frame.
// Radius is a monotone cubic between CVs: C1 along the curve, never beyond its two CVs' and
// never negative.

#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/tree/tree.h"

namespace treekit {

// The Hermite form of one branch curve, precomputed for repeated evaluation.
struct BranchCurve {
  std::vector<glm::vec3> points;       // CV positions
  std::vector<glm::vec3> derivatives;  // dp/du at each CV
  std::vector<float> knots;            // u at each CV: 0 .. 1, strictly increasing
  std::vector<float> radii;
  // dr/du at each CV: the radius is a monotone cubic between CVs (Fritsch–Carlson), C1
  // along the curve, so a root flare has no crease ring at its CVs and no radius overshoots
  // its two CVs' (a straight taper stays straight).
  std::vector<float> radius_slopes;
  float polyline_length = 0.0f;  // sum of CV segment lengths
};

// Precondition: at least two CVs and no zero-length segment (validate() checks both).
BranchCurve make_curve(std::span<const ControlVertex> cvs);

struct CurvePoint {
  glm::vec3 position{0.0f};
  glm::vec3 tangent{0.0f, 0.0f, 1.0f};  // unit
  float radius = 0.0f;
};

// u is clamped to [0, 1].
CurvePoint evaluate(const BranchCurve& curve, float u);
glm::vec3 evaluate_position(const BranchCurve& curve, float u);
// Index of the CV segment that contains u.
std::size_t segment_at(const BranchCurve& curve, float u);

// Arc length of the curve between parameters u0 <= u1 (Gauss–Legendre per segment).
float arc_length(const BranchCurve& curve, float u0 = 0.0f, float u1 = 1.0f);

// A rotation-minimising frame at u: tangent, normal and binormal are orthonormal and
// right-handed (normal × binormal = tangent).
struct CurveFrame {
  glm::vec3 position{0.0f};
  glm::vec3 tangent{0.0f, 0.0f, 1.0f};
  glm::vec3 normal{1.0f, 0.0f, 0.0f};
  glm::vec3 binormal{0.0f, 1.0f, 0.0f};
  float radius = 0.0f;
  float u = 0.0f;
};

struct FrameOptions {
  // The frame is propagated by double reflection (Wang et al. 2008) over a fixed grid of
  // this many steps per CV segment, so the frame at u depends on u alone, never on which
  // other parameters were asked for.
  int steps_per_segment = 16;
};

// A deterministic unit vector perpendicular to `tangent`, tied to the world axes (used
// only when nothing in the tree fixes the frame at a trunk's base, see below).
glm::vec3 default_normal(glm::vec3 tangent);

// Frames at each of `us` (any order). The frame at u = 0 has `initial_normal`, projected
// perpendicular to the tangent there.
std::vector<CurveFrame> rotation_minimising_frames(const BranchCurve& curve, std::span<const float> us,
                                                   glm::vec3 initial_normal, const FrameOptions& options = {});

// The initial normal of every branch's rotation-minimising frame (tree storage order):
// the one convention every consumer of branch frames shares (Weber–Penn leaf orientations,
// tubes and their lobes, leaves, skin binding and deformation, posed frames, the fillet's
// lobes). It is a function of the tree's geometry alone, so turning and moving the tree
// turns every frame with it:
//  - A child: its parent's frame normal at parent_u (the parent's frame from its own
//    initial normal, default FrameOptions), projected onto the plane normal to the child's
//    tangent at u = 0. A continuation therefore carries its parent's frame on without a
//    twist. Where the child leaves along that normal (the projection shorter than 1e-3),
//    the normal is carried by the smallest rotation from the parent's tangent onto the
//    child's instead.
//  - A trunk: towards the first branch that leaves it, i.e. the start tangent of the first
//    branch turned at least asin(0.1) from the trunk's tangent at u = 0 (children before
//    grandchildren, lower parent_u first, then storage order), projected onto the plane
//    normal to that tangent; without one, towards the side the trunk's CVs bend to; only a
//    lone straight trunk, where nothing in the tree can tell, takes default_normal.
// Cost: one frame sweep per branch with children. Precondition: build_topology(tree)
// succeeds and every branch has at least two CVs; `curves` are make_curve of each branch.
std::vector<glm::vec3> branch_initial_normals(const Tree& tree, std::span<const BranchCurve> curves);
std::vector<glm::vec3> branch_initial_normals(const Tree& tree);

}  // namespace treekit
