#pragma once
// The tubes a hero surface leaves out, shared by the uniform grid and the whole-tree hero.

#include <cstdint>
#include <utility>
#include <vector>

#include "treekit/fillet/branch_sdf.h"
#include "treekit/mesh/mesh.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit::detail {

// Closes the loops that `rim` (boundary edges a -> b, as their one triangle runs them)
// chains, each with a fan around the loop's centroid.
void cap_rims(Mesh& mesh, std::vector<std::uint32_t>& vertex_branch,
              const std::vector<std::pair<std::uint32_t, std::uint32_t>>& rim);

// The tube triangles outside the shapes: every branch that is no shape, and of a shape only
// what lies beyond its cut (capped at the cut, inside the shape's round end). vertex_branch
// gets the branch index of every vertex.
Mesh twig_tubes(const Tree& tree, const BranchUnion& shapes, float tolerance, const Progress* progress,
                std::vector<std::uint32_t>& vertex_branch);

}  // namespace treekit::detail
