#pragma once
// The hero mesh pipeline: the branch union voxelized with junction fillets (branch_sdf.h,
// fillet.h), extracted with OpenVDB's volumeToMesh at adaptivity 0, cleaned into a valid
// OpenMesh TriMesh (mesh_repair.h), decimated (decimate.h); the branches too thin for the
// voxels stay tubes (tubes.h) whose bases are buried in the hero surface.
//
// Stages, each reported through `progress` and cancellable between and inside them:
// shapes, fillets, voxelize, extract, clean, refine, decimate, twigs.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "treekit/fillet/branch_sdf.h"
#include "treekit/fillet/fillet.h"
#include "treekit/mesh/mesh.h"
#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

// Default of HeroMeshOptions::max_faces (the whole-tree hero's too).
inline constexpr std::size_t kDefaultHeroFaceBudget = 8'000'000;
// Faces a surface extracted and fitted from a narrow band has per estimated band voxel (at
// most: measured 1.0-1.4 on the reference species and a slender clump).
inline constexpr double kHeroFacesPerBandVoxel = 1.4;

struct HeroMeshOptions {
  BranchUnionOptions shape;  // voxel size, min_radius_voxels
  FilletOptions fillet;      // fillet size (× child radius)
  float band_voxels = 3.0f;
  std::uint64_t max_voxels = 0;  // 0: bounded by physical memory
  // Faces the surface may have before decimation, estimated up front from the narrow band
  // (0: kDefaultHeroFaceBudget). Over it, a voxel that comes from the trunk
  // (shape.voxel 0) is coarsened until the estimate fits, and the summary says so; a voxel
  // given in shape.voxel is refused with the figure instead.
  std::size_t max_faces = 0;
  // Decimation: stop at target_faces and/or keep the error within max_error (metres);
  // both 0: no decimation.
  std::size_t target_faces = 0;
  double max_error = 0.0;
  // Fit the extracted surface to the exact filleted union: vertices projected onto it and
  // edges split until every chord is within this many voxels of it (0: raw extraction).
  float chord_tolerance_voxels = 0.01f;
  // Tubes for the branch parts thinner than the voxel limit (false: dropped).
  bool twigs = true;
  float tube_tolerance = 0.002f;  // metres, as TubeOptions::tolerance
  // Keep the narrow band in the result (for write_level_set).
  bool keep_field = false;
  const Progress* progress = nullptr;
};

struct HeroStage {
  std::string name;
  double seconds = 0.0;
  // The process's peak resident memory when the stage ended (budget.h): the stage where it
  // rises is the one that set it.
  std::uint64_t peak_bytes = 0;
};

struct HeroMeshSummary {
  float voxel = 0.0f;
  std::size_t shapes = 0;             // branches voxelized
  std::size_t crossing_branches = 0;  // thick enough but crossing another: tubes
  std::size_t stub_branches = 0;      // thick enough but too short outside the parent: tubes
  std::size_t cut_branches = 0;       // whole-tree hero: cut short before a crossing, the rest tubes
  std::size_t junctions = 0;          // junctions filleted
  std::size_t limited_fillets = 0;    // fillets reduced to keep clear of a neighbour
  std::uint64_t estimated_voxels = 0;
  std::size_t active_voxels = 0;
  std::size_t bricks = 0;
  std::size_t extracted_faces = 0;  // triangles from volumeToMesh (quads split)
  std::size_t faces_before = 0;     // after cleaning
  std::size_t faces_after = 0;      // after decimation
  double decimation_error = 0.0;    // measured, metres
  std::size_t twig_faces = 0;
  RepairReport repair;
  std::size_t refined_splits = 0;  // edges split to fit the surface
  double refine_max_move = 0.0;    // largest vertex projection, metres
  // Refinements that were checked (CGAL) and refused for self-intersecting; after two the
  // surface stays as extracted.
  std::size_t refine_rejected = 0;
  // The whole-tree hero: the fit of some patches left self-intersections that relaxing did
  // not undo, so those patches (the ones round the crossings, or failing that every one) were
  // made again as extracted (within half a voxel of the union).
  std::size_t unfitted_patches = 0;
  bool fit_dropped = false;  // every patch was made again

  // Vertices relaxed towards their neighbours because the fit crossed the surface there
  // (smooth_where_intersecting).
  std::size_t refine_smoothed = 0;
  // The whole-tree hero (whole_tree_hero.h); hero_min_radius 0 for the uniform grid.
  float hero_min_radius = 0.0f;        // base radius limit, metres
  std::size_t eligible_junctions = 0;  // junctions between two branches on the hero surface
  std::size_t hugging_junctions = 0;   // no clear span: the child runs along its parent
  std::size_t base_junctions = 0;      // the span would reach the parent chain's base
  std::size_t thin_junctions = 0;      // the child is too thin for the voxel of its patch
  std::size_t unjoined_junctions = 0;
  std::string unjoined_reasons;  // why those patches did not close, "; "-separated  // their patch did not close onto
                                 // the tube rings
  std::size_t patches = 0;       // junction clusters meshed
  std::size_t window_junctions = 0;  // of the junctions filleted, those meshed in a window of their parent
  float finest_voxel = 0.0f, coarsest_voxel = 0.0f;
  // Junction patches' faces as extracted and fitted, and after decimating each inside its
  // cut loops (WholeTreeHeroOptions::patch_tolerance_voxels), before they are zipped.
  std::size_t patch_faces_extracted = 0, patch_faces = 0;
  std::size_t tube_faces = 0;           // faces of the tube spans on the hero surface
  std::size_t detached_components = 0;  // closed pieces not joined to the trunk (with the twigs)
  std::size_t peak_patch_voxels = 0;    // largest local grid, voxels in its band
  // A clump (several stems, stems.h) is filleted stem by stem, one closed hero surface per
  // stem (clump_hero.h in the sources says why); 0 for a tree on one trunk.
  std::size_t stems = 0;       // stems of the clump
  std::size_t tube_stems = 0;  // of those, too thin for the voxels (or the limit): all tubes
  // The face budget (HeroMeshOptions::max_faces): the estimate up front, and the voxel the
  // trunk gave before it was coarsened to fit (0: not coarsened).
  std::uint64_t estimated_faces = 0;
  float coarsened_from_voxel = 0.0f;
  // The whole-tree hero's limit before it was raised to fit the budget
  // (WholeTreeHeroOptions::coarsen_to_budget; 0: not raised), metres.
  float coarsened_from_min_radius = 0.0f;
  std::vector<HeroStage> stages;
  double total_seconds() const;
};

struct HeroMesh {
  // One closed component (positions, triangles; normals from the surface); for a clump, one
  // per stem that has a hero surface.
  Mesh hero;
  Mesh twigs;  // closed tube pieces; where one continues a voxelized branch, its rim is capped inside the hero surface
  std::vector<std::uint32_t> twig_branch;  // per twig vertex: the branch index of its tube
  HeroMeshSummary summary;
  BranchUnion shapes;
  std::vector<JunctionFillet> fillets;
  SparseDistanceField field;  // when keep_field
};

// Throws InvalidParameter (voxel size, max_voxels), InvalidTree (nothing thick enough),
// Cancelled. A tree with several stems (a clump) is filleted stem by stem on one grid, the
// voxel from the thickest stem: HeroMesh::hero then holds one closed surface per stem thick
// enough, and the other stems are tubes among the twigs.
HeroMesh make_hero_mesh(const Tree& tree, const HeroMeshOptions& options = {});

// "voxels 1.2M (voxel 0.0125 m) · faces 2.41M → 241k · error 0.004 m · shapes 0.1 s …"
std::string summary_line(const HeroMeshSummary& summary);

// Who may carry each vertex of `hero.hero` followed by `hero.twigs` (as the fillet command
// writes them): the hero surface by the voxelized branches, each twig vertex by its tube's
// branch. Written with the mesh (PLY), so `bind` needs no voxel options to bind it safely.
VertexHolders hero_vertex_holders(const Tree& tree, const HeroMesh& hero);

// For a hero mesh from a file that does not say who carries its vertices (OBJ): the
// branches a fillet with `shape` (the options it was made with) voxelizes may carry the
// hero surface, taken to be the mesh's largest component (a clump's: its largest ones, one
// per stem thick enough, each stem's union made on its own as make_hero_mesh makes it); a
// thinner branch, left as a tube, passes through that surface without a collar and must
// not. Every other vertex (the twigs' tubes) may be carried by any branch. For
// BindOptions::may_hold.
std::function<bool(std::uint32_t vertex, std::uint32_t branch)> hero_surface_may_hold(
    const Tree& tree, const Mesh& mesh, const BranchUnionOptions& shape = {});

// Writes the narrow band as an OpenVDB level set grid named "hero" (atomically).
void write_level_set(const SparseDistanceField& field, const std::filesystem::path& path);

// volumeToMesh of the narrow band at adaptivity 0, quads split along their shorter
// diagonal, wound outward (raw: not yet cleaned).
Mesh extract_surface(const SparseDistanceField& field, const Progress* progress = nullptr);

}  // namespace treekit
