#pragma once
// Rest-pose data of a tree precomputed once for posing it many times: flat CV arrays,
// unit rest directions and lengths of every segment, and for every child the stencil that
// gives its parent's curve point and tangent at parent_u as a fixed linear combination of
// at most four parent CVs. The stencil is exact because posing keeps every segment length,
// hence every chord-length knot of the Hermite curve (curve.h), hence the Hermite weights.

#include <array>
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

#include "treekit/tree/tree.h"

namespace treekit {

struct BranchRig {
  std::uint32_t id = 0;
  std::uint8_t level = 0;
  std::int32_t parent = -1;    // branch index, -1 for a trunk
  std::uint32_t first_cv = 0;  // into PoseRig's flat arrays
  std::uint32_t cv_count = 0;
  // Parent curve at parent_u = sum_k w_k * parent CV (attach_first + k), k < attach_count;
  // its derivative likewise with attach_tangent (flat CV indices).
  std::uint32_t attach_first = 0;
  std::uint32_t attach_count = 0;
  std::array<float, 4> attach_position{};
  std::array<float, 4> attach_tangent{};
  glm::vec3 rest_parent_tangent{0.0f, 0.0f, 1.0f};  // unit; z_i of the deformation maths
  glm::vec3 rest_tip{0.0f};
  float length = 0.0f;       // CV polyline length
  float base_radius = 0.0f;  // radius at the first CV
  float max_radius = 0.0f;
};

struct PoseRig {
  std::vector<BranchRig> branches;                // tree storage order
  std::vector<std::uint32_t> order;               // branch indices, parents before children
  std::vector<std::uint32_t> generation_offsets;  // order[g_k .. g_{k+1}) share a hierarchy depth
  // Branch indices by where their rest tips are (Morton order of half-metre cells), so that
  // branches visited one after another mostly share a cell of the wind's noise.
  std::vector<std::uint32_t> tip_order;
  std::vector<ControlVertex> rest_cvs;  // all branches' CVs, concatenated
  std::vector<glm::vec3> directions;    // per CV: unit direction of the segment ending there
  std::vector<float> lengths;           // per CV: length of that segment (0 at a first CV)
  std::vector<glm::vec4> segments;      // per CV: direction (xyz) and length (w) together, for 16-byte loads
};

// Precondition: a valid tree (validate.h). Throws InvalidTree on a broken hierarchy.
PoseRig make_pose_rig(const Tree& tree);

}  // namespace treekit
