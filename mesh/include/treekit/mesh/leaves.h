#pragma once
// Leaves as instances of a prototype mesh placed by the tree's Leaf records.
//
// Prototype space: the stalk at the origin, the blade along +z to its tip at z = 1, its
// width along x (the tree style's leaf_aspect times the length), facing +y. A leaf
// instance maps it by
//   world = position + rotation * (scale * p),
// with position the branch curve point at the leaf's u (moved style.leaf_stalk × scale along
// the leaf: Arbaro's LeafStemLen, see leaf_origin in tree.h), and rotation the branch's
// rotation-minimising frame at u (columns normal, binormal, tangent; the frame starts from
// the branch's initial normal in branch_initial_normals, curve.h, as tubes, skinning and
// posing do) composed with the leaf's own orientation: rotation = frame * leaf.orientation.
// So a leaf with identity orientation lies along its branch, in the plane of the branch's
// normal and tangent, and the leaves of a turned and moved tree are turned and moved.

#include <filesystem>
#include <span>
#include <vector>

#include <glm/gtc/quaternion.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "treekit/mesh/mesh.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct LeafInstance {
  std::uint32_t leaf = 0;  // index into Tree::leaves
  glm::vec3 position{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};  // unit
  float scale = 1.0f;

  glm::mat4 matrix() const;
  glm::vec3 apply(glm::vec3 p) const { return position + rotation * (scale * p); }
};

struct LeafPrototypeOptions {
  float aspect = 0.5f;     // width / length
  int blade_segments = 6;  // rows of the blade outline between stalk and tip
};

// Two triangles, width `aspect`, length 1, with normals and UVs.
Mesh make_quad_leaf(const LeafPrototypeOptions& options = {});
// A pointed oval blade around a midrib (its outline follows sin(π z)^0.8).
Mesh make_blade_leaf(const LeafPrototypeOptions& options = {});
// The prototype named by the tree style (Quad or Blade; Custom needs a file, see below).
Mesh make_leaf_prototype(LeafShape shape, const LeafPrototypeOptions& options = {});
// A user prototype from OBJ or PLY, in prototype space. An OBJ is read in its format's Y-up
// convention (mesh_io.h), so a blade modelled along +Y in a Y-up tool lies along +z here. Normals are
// computed when the file has none; UVs are zero when it has none.
Mesh read_leaf_prototype(const std::filesystem::path& path);

struct LeafInstanceOptions {
  int max_level = -1;  // leaves on branches above this level are left out; -1: all
  // branch_initial_normals(tree) when the caller has them (tubes use the same); empty:
  // computed here. Kept by the caller for the call.
  std::span<const glm::vec3> initial_normals;
};

// One instance per leaf whose branch exists (Tree::leaves order). Precondition: validate(tree).
std::vector<LeafInstance> leaf_instances(const Tree& tree, const LeafInstanceOptions& options = {});

// Every instance's copy of the prototype in one mesh (normals rotated, UVs kept).
Mesh merge_leaves(const Mesh& prototype, const std::vector<LeafInstance>& instances);

// Per-vertex normals as area-weighted averages of the triangle normals.
std::vector<glm::vec3> vertex_normals(const Mesh& mesh);

}  // namespace treekit
