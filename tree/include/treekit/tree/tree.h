#pragma once
// The Tree: a hierarchy of curves. A branch is a curve of control vertices (CVs),
// each with a radius; every branch but a trunk starts at a parameter on its parent.
// Units are metres, Z is up.

#include <cstdint>
#include <string>
#include <vector>

#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

namespace treekit {

// One control vertex: position and tube radius there. 16 bytes, the on-disk layout too.
struct ControlVertex {
  glm::vec3 position{0.0f};
  float radius = 0.0f;

  friend bool operator==(const ControlVertex&, const ControlVertex&) = default;
};

inline constexpr std::int32_t kNoParent = -1;

struct Branch {
  std::uint32_t id = 0;             // stable across posing and file round trips
  std::int32_t parent = kNoParent;  // the parent's id, kNoParent for a trunk
  float parent_u = 0.0f;            // curve parameter on the parent where this branch starts
  std::uint8_t level = 0;           // 0 trunk, 1 its branches, ...
  // The branch continues its parent end to end (a segment split, a clone, a leader):
  // tube meshing stitches such chains into one piece. Requires parent_u == 1.
  bool continues_parent = false;
  // Lobes around the curve: radius *= 1 + lobe_depth * sin(lobes * angle).
  std::uint8_t lobes = 0;
  float lobe_depth = 0.0f;
  std::vector<ControlVertex> cvs;

  friend bool operator==(const Branch&, const Branch&) = default;
};

// A leaf instance: where it sits on its branch and how it is oriented relative to the
// branch's rotation-minimising frame at u, so it follows the branch when posed.
struct Leaf {
  std::uint32_t branch = 0;           // branch id
  float u = 0.0f;                     // curve parameter on that branch
  glm::quat orientation{1, 0, 0, 0};  // leaf frame in the branch frame (x: normal, y: binormal, z: tangent)
  float scale = 1.0f;                 // length of the leaf blade, metres

  friend bool operator==(const Leaf&, const Leaf&) = default;
};

// Where a leaf's prototype origin goes: on its branch's axis, moved `stalk` leaf lengths
// along the leaf (TreeStyle::leaf_stalk). `rotation` is the leaf's world rotation.
inline glm::vec3 leaf_origin(glm::vec3 on_axis, const glm::quat& rotation, float scale, float stalk) {
  return stalk == 0.0f ? on_axis : on_axis + rotation * glm::vec3(0.0f, 0.0f, stalk * scale);
}

enum class LeafShape : std::uint8_t { Quad = 0, Blade = 1, Custom = 2 };

// "quad", "blade" or "custom", as tree files and the command line name them.
const char* leaf_shape_name(LeafShape shape);

// Species-level appearance carried with the tree for meshing and rendering.
struct TreeStyle {
  std::string species;  // preset or params name, informational
  LeafShape leaf_shape = LeafShape::Blade;
  float leaf_aspect = 0.5f;  // leaf width / length (Weber–Penn LeafScaleX)
  // A virtual stalk between the branch's axis and each leaf's base, in leaf lengths
  // (Arbaro's LeafStemLen): the leaf prototype is moved this far along its own length.
  float leaf_stalk = 0.0f;
  // Stems of level < smooth_levels are smooth-shaded, deeper ones faceted (Arbaro's Smooth).
  std::uint8_t smooth_levels = 255;
  glm::vec3 bark_color{0.36f, 0.27f, 0.20f};
  glm::vec3 leaf_color{0.26f, 0.45f, 0.16f};

  friend bool operator==(const TreeStyle&, const TreeStyle&) = default;
};

struct Tree {
  std::vector<Branch> branches;
  std::vector<Leaf> leaves;
  TreeStyle style;

  friend bool operator==(const Tree&, const Tree&) = default;
};

// Index structure derived from a tree: parent indices and a parent-first order.
// Computing it validates the hierarchy (throws InvalidTree on missing parents or cycles).
struct TreeTopology {
  std::vector<std::int32_t> parent_index;    // per branch index, -1 for trunks
  std::vector<std::uint32_t> order;          // branch indices, every parent before its children
  std::vector<std::uint32_t> child_offsets;  // CSR: children of i are children[child_offsets[i] .. [i+1])
  std::vector<std::uint32_t> children;
};

TreeTopology build_topology(const Tree& tree);

// Index of the branch with this id, or -1.
std::int32_t find_branch(const Tree& tree, std::uint32_t id);

std::size_t total_cvs(const Tree& tree);

struct TreeBounds {
  glm::vec3 min{0.0f};
  glm::vec3 max{0.0f};
};
// Bounds of CV positions, inflated by each CV's radius.
TreeBounds bounds(const Tree& tree);

}  // namespace treekit
