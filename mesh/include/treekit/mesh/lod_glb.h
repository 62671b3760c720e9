#pragma once
// A chain of levels of detail as one GLB: every level a node with one mesh (bark, leaves,
// impostor cards as its primitives), the first level's node in the default scene with
// MSFT_lod naming the others in order and the extras' MSFT_screencoverage giving, per
// level, the smallest screen coverage (the fraction of the screen's height the tree's
// bounds cover) at which it is drawn. Importers without MSFT_lod show LOD 0; each other
// level is also the only node of a scene of its own ("LOD 1", ...), so every node is used
// and any level can be loaded alone. A chain of one level is a plain GLB with no extension.

#include <cstddef>
#include <string>
#include <vector>

#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

#include "treekit/mesh/mesh.h"

namespace treekit {

struct LodLevelMesh {
  std::string name;  // "LOD 0", ...
  Mesh bark;         // Z up, with normals (UVs are left out: no texture reads them)
  std::vector<std::uint32_t> bark_uv_poles;
  std::vector<char> bark_faceted;
  Mesh leaves;  // merged leaves or leaf cards, Z up, drawn two-sided
  // Impostor cards, Z up: textured by the atlas (UVs with v up from the atlas' bottom row),
  // alpha-masked, two-sided; tangents (xyz, w the handedness) for the normal atlas.
  Mesh cards;
  std::vector<glm::vec4> card_tangents;
  float screen_coverage = 0.0f;  // MSFT_screencoverage of this level
};

struct LodScene {
  std::vector<LodLevelMesh> levels;
  glm::vec3 bark_color{0.36f, 0.27f, 0.20f};  // sRGB
  glm::vec3 leaf_color{0.26f, 0.45f, 0.16f};  // sRGB
  // PNG bytes of the atlas the cards show: colour with alpha, and the tangent-space normals
  // (x right, y up, z out of the card). Empty when no level has cards.
  std::vector<std::byte> atlas_color_png;
  std::vector<std::byte> atlas_normal_png;
};

// The GLB of `scene` (deterministic: the same scene, the same bytes). Throws
// InvalidParameter for a scene with no level, or with cards and no colour atlas.
std::vector<std::byte> encode_lod_glb(const LodScene& scene);

// The scene with only level `index` (for one file per level).
LodScene lod_level_scene(const LodScene& scene, std::size_t index);

}  // namespace treekit
