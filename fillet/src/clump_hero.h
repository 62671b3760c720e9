#pragma once
// Hero meshes of a clump (a tree with several stems, stems.h), stem by stem.
//
// Why not one surface. The stems of a clump rise side by side from the ground, often touch
// there and may cross higher up. In one union, stems that touch leave a crevice between them
// that narrows to nothing where they part, which the band cannot resolve, and stems that
// cross close a loop (a handle): make_branch_union keeps such a stem a tube (avoid_crossings),
// so every stem but the first would be one, and a stem standing apart would be a second
// component that the cleaning keeps only if it is the largest. Instead each stem gets the
// whole pipeline on its own, on one common grid (the voxel from the thickest stem, or the
// one given; the whole-tree hero's limit from the thickest stem), and the result holds one
// closed surface per stem. Where stems touch or cross they interpenetrate, as lateral tubes
// pierce their parents: every piece is closed and free of self-intersections, which is what
// `treekit check` proves per component, and each piece belongs to one stem, which is what
// binding needs (skin_bind.h). A stem too thin for the grid (or the limit) is all tubes.
// Decimation runs once over every stem's surface, so target_faces is the clump's.
//
// A tree with one stem never comes here: make_hero_mesh and make_whole_tree_hero run the
// single-stem code exactly as before.

#include <cstdint>
#include <vector>

#include "treekit/fillet/branch_sdf.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/fillet/whole_tree_hero.h"
#include "treekit/meshops/mesh_repair.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit::detail {

// Decimates a hero surface to `target_faces` and `max_error` (0: no limit), recording the
// faces left and the error in `summary` (hero_mesh.cpp).
void decimate_hero(TriMesh& mesh, std::size_t target_faces, double max_error, const Progress* progress,
                   HeroMeshSummary& summary);

// The hero of a tree with one stem (hero_mesh.cpp, whole_tree_hero.cpp).
HeroMesh single_stem_hero_mesh(const Tree& tree, const HeroMeshOptions& options);
HeroMesh single_stem_whole_tree_hero(const Tree& tree, const WholeTreeHeroOptions& options);

// The hero of a tree with several stems, stem by stem (clump_hero.cpp).
HeroMesh clump_hero_mesh(const Tree& tree, const HeroMeshOptions& options);
HeroMesh clump_whole_tree_hero(const Tree& tree, const WholeTreeHeroOptions& options);

// Per branch of a clump: >= 0 where clump_hero_mesh with `shape` voxelizes it (its shape's
// index within its stem's union), -1 elsewhere; `hero_stems` counts the stems with a surface.
std::vector<std::int32_t> clump_shape_of_branch(const Tree& tree, const BranchUnionOptions& shape,
                                                std::size_t& hero_stems);

}  // namespace treekit::detail
