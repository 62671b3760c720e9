#pragma once
// The whole-tree hero surface: a fillet at every junction of the branches thicker than a
// limit, at a resolution that follows each junction, joined to swept tubes into one closed
// surface.
//
// Why not one grid. A uniform grid's voxel must resolve the thinnest branch it fillets, and
// its cost grows with the square of the ratio between the trunk and that branch (24 voxels
// per trunk radius filleted 13 of the black tupelo's 743 branches of 1 cm or more; 96 took
// 5.4 GiB and 461 branches). Here the cost follows the number of junctions instead:
//
// 1. Shapes. Every branch whose base radius is at least `min_radius` (and whose parent is a
//    shape) is swept whole as round cones (branch_sdf.h); one that would touch a branch
//    other than its parent near its base (a handle) stays a tube, as in the uniform grid.
// 2. Tubes. The shapes' chains are meshed as stitched tubes (tubes.h) with at least
//    `tube_sides` sides, the same number on every ring of a chain: exact circles, flat at
//    the trunk's base, with quads between the rings, which stand close together round
//    every junction (window_ring_spacing).
// 3. Junction spans. Around every junction, the start of the child chain up to a ring that
//    stands clear of the parent and of the fillet's reach, and on the parent a window
//    round where the child's axis leaves it: the quads of its tube whose corners the child
//    or its fillet reach, grown by one quad all round. So a junction's cost follows its
//    child, not its parent: a 1 cm limb on a 30 cm trunk is meshed over a patch a few limb
//    radii wide. A window that would turn more than
//    `max_window_turn` round its parent (a fork of near-equal branches) is replaced by a
//    span of whole cross-sections whose end rings stand clear. Spans that overlap or touch
//    on a chain join (windows into a wider window, or whole cross-sections), and their
//    junctions one cluster.
// 4. Patches. Each cluster's shapes (only the pieces near its spans, and of a windowed
//    parent only the bricks near its window) and fillets (fillet.h) are rasterized on a
//    local grid whose voxel is the cluster's thinnest child radius over
//    `voxels_per_radius`, extracted (OpenVDB volumeToMesh), cleaned and fitted to the exact
//    filleted union, then cut by the planes of the spans' end rings and, round a window, by
//    its two ring planes and the two surfaces through its side edges.
// 5. Zips. The tube triangles inside the spans and windows are dropped, and each cut loop
//    is merged with the tube vertices of its ring or window border by their position round
//    it: every vertex of one side is inserted into the other side's boundary edge, so the
//    two share one loop of vertices and the surface is closed without a gap or a
//    T-junction.
//
// Where the fit of a patch crosses another sheet of the surface (limbs crowding a thin
// trunk) and relaxing the vertices round it does not undo that, the patches round the
// crossings left are made again without the fit, as extracted, and, if that is not enough,
// every patch is (HeroMeshSummary::unfitted_patches, fit_dropped): a closed surface half a
// voxel from the union there rather than a closer one that crosses itself.
//
// A junction whose span cannot be found (the child hugs its parent, or the span would reach
// the parent's base) or whose cluster does not close into matching loops keeps its child as
// a tube with a buried base; it is counted, and the hero is the largest closed component.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "treekit/fillet/fillet.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct WholeTreeHeroOptions {
  // Base radius from which a branch is on the hero surface, metres; 0: min_radius_fraction
  // of the trunk's base radius.
  float min_radius = 0.0f;
  float min_radius_fraction = 0.015f;
  // Voxel of a junction patch: the thinnest child radius in it over this.
  float voxels_per_radius = 5.0f;
  // A patch holds whole cross-sections of the chains it spans: its voxel is never finer
  // than its widest ring's radius over max_voxels_per_radius, and a child thinner than
  // min_voxels_per_child_radius of those voxels stays a tube.
  float max_voxels_per_radius = 64.0f;
  float min_voxels_per_child_radius = 2.5f;
  // A junction's patch replaces a window of its parent's tube (the quads its child and
  // fillet reach, and one more all round) while the window turns at most this fraction of
  // the way round the parent; wider, or joined with whole cross-sections, it replaces whole
  // cross-sections. 0: always whole cross-sections.
  float max_window_turn = 0.75f;
  // Tubes have rings at most window_ring_spacing × the child's radius apart round each
  // junction: on the parent where its axis is within its own radius + window_ring_reach ×
  // the child's radius of the child's base, on the child within twice that of where it
  // leaves the parent. A window is whole quads: on a straight trunk the tolerance alone
  // puts the rings so far apart that the windows of limbs one above the other touch, join
  // all round it and become whole cross-sections at the voxel of the thinnest limb (324 of
  // the black tupelo's junctions in one patch from 1 cm); and a child's span ends at its
  // first ring clear of the fillet, which on a straight child may be its tip. 0: the
  // tolerance alone places the rings.
  float window_ring_spacing = 0.5f;
  float window_ring_reach = 4.0f;
  FilletOptions fillet;
  // Tubes between the patches: at least this many sides (the dihedral angle around a tube
  // is 360° / sides), and within tube_tolerance_fraction × min_radius of the circle.
  int tube_sides = 32;
  float tube_tolerance_fraction = 0.05f;
  float band_voxels = 3.0f;
  // Patches are fitted to the exact filleted union: chords within this many voxels.
  float chord_tolerance_voxels = 0.02f;
  // Each patch is then decimated inside its cut loops, which stay as they are, as far as
  // patch_tolerance_voxels of its voxel from the fitted surface and a normal cone of
  // patch_normal_cone_degrees allow (decimate_keeping_indices): a voxel fine enough for a
  // child's collar is far finer than the side of the parent round it needs. The cone keeps
  // the dihedral angles near the tubes' (the tupelo from 2 cm: p99 12.1 degrees, against
  // 21 with a flip test of 8 degrees alone). 0: the patches as extracted and fitted.
  float patch_tolerance_voxels = 0.25f;
  float patch_normal_cone_degrees = 6.0f;
  // A patch of more faces than this is decimated in pieces of at most this many, in
  // parallel, each retried on its own when its error is over the bound (DecimateOptions::
  // piece_faces). At auto the aspen's thin trunk crowded with limbs is one patch of whole
  // cross-sections, 10.6M faces as extracted: decimated whole, on one thread and retried
  // with a narrower cone everywhere when one place was over, it took 426 s and kept 4.6M
  // faces; in pieces the whole patch stage takes 216 s. 0: every patch whole.
  std::size_t patch_piece_faces = 100'000;
  // Faces the hero surface may have before decimation (the patches' own decimation
  // counted), estimated up front; 0: 6M.
  std::size_t max_faces = 0;
  // Over max_faces: false refuses (HeroOverBudget, with the figure); true raises the limit
  // until the estimate fits, each time by the estimate's ratio to the budget to the power
  // 2/3 and at least 10% (the tupelo's faces grow as its limit to the power -1.65, and the
  // estimate runs about 20% high, so one step usually lands under the budget), and the
  // summary says from what (coarsened_from_min_radius). Only the shapes, tubes and spans of
  // a refused limit are made: the budget is checked before the patches.
  bool coarsen_to_budget = false;
  // Decimation after assembly, as HeroMeshOptions.
  std::size_t target_faces = 0;
  double max_error = 0.0;
  // Tubes for the branches thinner than min_radius (false: dropped).
  bool twigs = true;
  float twig_tolerance = 0.002f;
  const Progress* progress = nullptr;
};

// Default of WholeTreeHeroOptions::max_faces.
inline constexpr std::size_t kDefaultHeroMaxFaces = 6'000'000;

// The face budget refused: the message has the figures, and so do the members.
class HeroOverBudget : public InvalidParameter {
 public:
  HeroOverBudget(const std::string& message, double estimate, std::size_t budget)
      : InvalidParameter(message), estimated_faces(estimate), max_faces(budget) {}
  double estimated_faces;
  std::size_t max_faces;
};

// The base radius limit `options` give for `tree`.
float hero_min_radius(const Tree& tree, const WholeTreeHeroOptions& options = {});

// Throws InvalidParameter (limits, budget, with the figure), InvalidTree (no branch at or
// above the limit), Cancelled. HeroMesh::summary counts junctions filleted and eligible.
// A tree with several stems (a clump) is built stem by stem, the limit from the thickest
// stem (min_radius_fraction) and max_faces shared by all: one closed surface per stem whose
// root reaches the limit, the other stems tubes among the twigs.
HeroMesh make_whole_tree_hero(const Tree& tree, const WholeTreeHeroOptions& options = {});

}  // namespace treekit
