#pragma once
// Shader-wind data: what a game engine's wind shader reads to sway a tree with no skin.
//
// Every branch is an *element*: a rigid piece that turns about its pivot (its first CV,
// where it sits on its parent), carried by its parent. Per element: the pivot, the unit
// axis from the pivot to the tip, the branch length, the parent element, the hierarchy
// level, and the branch's answer to wind in treekit's breeze (forces.h): its flexibility
// (bend per (m/s)²) and the frequency and phase of its along-wind sway, so a shader can sway
// it in step with `treekit pose`.
//
// A shader that has a bend vector b_e per element (from its own wind, or these numbers)
// poses a vertex v of element e by walking from the root down:
//
//   M_root's parent = identity, P'_root = p_root
//   z = M_parent a_e,   R_e = shortest-arc rotation from z to normalize(z + b_e)
//   P'_e = P'_parent + M_parent (p_e - p_parent),   M_e = R_e M_parent
//   v'  = P'_e + M_e (v - p_e)
//
// which is exactly treekit's pose (pose.h) for branches that are straight and turn less than
// BendOptions::exact_turn_limit, and the usual rigid approximation for curved ones.
//
// The data goes to a GLB as vertex attributes (mesh_io.h, MeshScene::wind) and to two
// Pivot Painter 2 style textures, one texel per element (pivot_painter_textures).

#include <cstdint>
#include <span>
#include <vector>

#include <glm/ext/vector_int2.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "treekit/mesh/exr_image.h"
#include "treekit/mesh/leaves.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct WindElement {
  glm::vec3 pivot{0.0f};             // the branch's first CV, metres
  glm::vec3 axis{0.0f, 0.0f, 1.0f};  // unit, from the pivot to the tip
  float length = 0.0f;               // of the CV polyline, metres
  std::int32_t parent = -1;          // element (= branch storage index), -1 for a trunk
  std::uint32_t level = 0;           // steps from the root
  float flexibility = 0.0f;          // steady bend per (m/s)² of wind at the tip
  float frequency = 0.0f;            // of the along-wind sway, Hz
  float phase = 0.0f;                // of the along-wind sway, cycles in [0, 1)
  friend bool operator==(const WindElement&, const WindElement&) = default;
};

struct WindDataOptions {
  // The breeze whose response and seeds the flexibility, frequency and phase follow (its
  // wind itself is not used); the default is treekit's default field.
  ForceField field;
  SampleOptions sample;  // placement scale and per-tree seed, as given to sample_bends
};

// One element per branch, in tree storage order. Precondition: validate(tree).
std::vector<WindElement> wind_elements(const Tree& tree, const WindDataOptions& options = {});

// What a GLB carries: the elements and, per vertex of each mesh, its element.
struct WindVertexData {
  std::vector<WindElement> elements;
  std::vector<std::uint32_t> bark;       // per bark vertex
  std::vector<std::uint32_t> leaves;     // per merged-leaf vertex
  std::vector<std::uint32_t> instances;  // per leaf instance
  bool empty() const { return elements.empty(); }
};

// The element of each leaf instance (its leaf's branch).
std::vector<std::uint32_t> leaf_instance_elements(const Tree& tree, std::span<const LeafInstance> instances);
// Merged leaves hold the prototype's vertices once per instance, in instance order
// (merge_leaves): the element of each.
std::vector<std::uint32_t> merged_leaf_elements(std::span<const std::uint32_t> instance_elements,
                                                std::size_t prototype_vertices);

// The coordinates textures hold. Gltf: the GLB's own (Y up, metres). Unreal: Unreal
// Engine's (Z up, left-handed: the tree's y negated, centimetres), as Pivot Painter 2's
// material functions expect.
enum class WindTextureSpace { Gltf, Unreal };

struct PivotPainterOptions {
  WindTextureSpace space = WindTextureSpace::Gltf;
};

// Pivot Painter 2's pair, one texel per element (row-major from the top left, the rest of
// the last row zero):
//  - pivot_parent: RGB the pivot, A the parent element as Pivot Painter's "integer as
//    float" (the half whose bits are index + 1024; a trunk names itself);
//  - axis_extent: RGB the unit axis, A the length.
struct PivotPainterTextures {
  HalfImage pivot_parent;
  HalfImage axis_extent;
};
// Throws InvalidParameter for more elements than the index encoding holds
// (kMaxPivotPainterElements).
PivotPainterTextures pivot_painter_textures(std::span<const WindElement> elements,
                                            const PivotPainterOptions& options = {});

inline constexpr std::uint32_t kMaxPivotPainterElements = 0x7BFFu - 1024u;

// The textures' size for `count` elements: width ceil(sqrt(count)), as few rows as hold them.
glm::ivec2 pivot_painter_size(std::size_t count);
// The texel centre of `element` in glTF's UV convention (v down from the top row), as a GLB
// with wind data holds it in TEXCOORD_1.
glm::vec2 pivot_painter_uv(std::uint32_t element, glm::ivec2 size);

// Pivot Painter's encoding of an element index in a half float, and back.
std::uint16_t pivot_painter_index_bits(std::uint32_t index);
std::uint32_t pivot_painter_index(std::uint16_t bits);

}  // namespace treekit
