#pragma once
// Levels of detail of a tree, each with its triangles and its geometric error measured.
//
// LOD 0 is the tube mesh at `tolerance` with every leaf (the style's leaf shape). A reduced
// level's bark is fixed by a detail size h, metres: tubes at a tolerance of h / 4, branches
// whose largest radius is under h / 16 left out (with what hangs from them); its leaves by a
// cell size c: one card per occupied cubic cell of side c (at the area-weighted centre of
// the cell's leaves, facing their mean normal, along their mean blade, shrunk from their
// extent to their total area). The level's triangle budget is shared as the previous level
// shared its triangles: c is the finest (bisection on a log scale, never finer than the
// previous level's nor than a thousandth of the tree's diagonal) whose cards fit the
// leaves' share, and h the finest whose tubes fit what the cards leave, at least 1.5 times
// the previous level's (LOD 0 counting as h = 4 × tolerance), so every level's tubes are
// coarser than the last. The last level is an impostor: the tree rendered by this library
// from `impostor_views` directions round the vertical axis (orthographic, level, one scale
// for every view) into atlases of colour (unlit albedo, alpha the coverage), normal and
// depth tiles, and, as geometry, two crossed cards through the vertical axis showing the
// tiles of views 0 and a quarter turn.
//
// Error: the largest distance between the level's surface and LOD 0's, the larger of two
// one-sided distances measured on vertices: every LOD 0 vertex (bark and leaves) to the
// level's nearest triangle, and every vertex of the level to LOD 0's nearest triangle (both
// exact point-to-triangle distances, found with Embree's point queries). For the impostor
// only the first is defined (its cards are mostly transparent): how far the tree stands
// from the card planes; its silhouette is the atlas', tested against renders of LOD 0.

#include <cstddef>
#include <vector>

#include "treekit/mesh/lod_glb.h"
#include "treekit/render/camera.h"
#include "treekit/render/image.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct LodOptions {
  float tolerance = 0.002f;  // LOD 0's tube tolerance, metres
  int levels = 4;            // LOD 0, levels - 2 reduced levels, the impostor; at least 2
  // Triangles of each reduced level, in order (as many as there are reduced levels); empty:
  // each about half the previous level's.
  std::vector<std::size_t> triangle_budgets;
  int impostor_views = 8;    // tiles round the vertical axis, at least 2
  int impostor_tile = 256;   // pixels a side
  int impostor_samples = 4;  // camera rays a pixel
  // MSFT_screencoverage: a level gives way to the next when the next level's error would be
  // under one pixel of a screen this many pixels high.
  int screen_height = 1080;
  const Progress* progress = nullptr;
};

enum class LodKind { Tubes, Reduced, Impostor };

struct LodLevelReport {
  LodKind kind = LodKind::Tubes;
  float detail = 0.0f;     // the bark's h, metres (0 for LOD 0 and the impostor)
  float leaf_cell = 0.0f;  // the leaves' h, metres (0: every leaf as it is)
  float tolerance = 0.0f;  // of the tubes
  float min_radius = 0.0f;
  std::size_t budget = 0;  // asked for (0: none)
  std::size_t bark_triangles = 0, leaf_triangles = 0, card_triangles = 0;
  std::size_t branches = 0;  // branches with a tube
  std::size_t leaf_cards = 0;
  double error = 0.0;  // metres, as defined above
  std::size_t triangles() const { return bark_triangles + leaf_triangles + card_triangles; }
};

struct ImpostorAtlas {
  int columns = 0, rows = 0, tile = 0;
  // RGBA each, alpha the coverage: unlit sRGB albedo, 0.5 + 0.5 n in the view's frame
  // (x right, y up, z towards the camera), depth as grey; tile i at (i % columns, i / columns).
  Image color, normal, depth;
  std::vector<Camera> cameras;                // view i, orthographic, square
  float depth_near = 0.0f, depth_far = 1.0f;  // metres along each view's axis: depth 0 and 1
};

struct LodChain {
  LodScene scene;  // the geometry, ready for encode_lod_glb
  std::vector<LodLevelReport> levels;
  ImpostorAtlas atlas;
};

// Throws InvalidParameter naming the option for fewer than 2 levels, a budget list of the
// wrong length or with a zero, fewer than 2 views, a tile outside 8 .. 4096 or samples
// outside 1 .. 4096; Cancelled when progress asks to stop. Precondition: validate(tree).
LodChain make_lod_chain(const Tree& tree, const LodOptions& options = {});

// Largest distance from any of `points` to the nearest triangle of `mesh` (0 for no points;
// infinite for points and no triangle).
double largest_distance(const std::vector<glm::vec3>& points, const Mesh& mesh);

}  // namespace treekit
