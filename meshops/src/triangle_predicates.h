#pragma once
// Exact geometric predicates on triangles (CGAL, kept to one translation unit because it
// compiles slowly): what mesh_check needs beyond combinatorics.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "treekit/mesh/mesh.h"
#include "treekit/tree/progress.h"

namespace treekit::detail {

// Pairs among `triangles` (indices into mesh.triangles) that intersect other than in the
// vertices or the edge they share, counted up to `limit`.
// Stops with Cancelled when `progress` asks to (checked every few thousand box pairs).
std::size_t count_intersecting_pairs(const Mesh& mesh, std::span<const std::uint32_t> triangles, std::size_t limit,
                                     const Progress* progress = nullptr);

// The pairs themselves (first < second), up to `limit`, in a deterministic order.
std::vector<std::array<std::uint32_t, 2>> intersecting_pairs(const Mesh& mesh, std::span<const std::uint32_t> triangles,
                                                             std::size_t limit, const Progress* progress = nullptr);

// A repeated vertex index or three exactly collinear corners.
bool is_degenerate_triangle(const Mesh& mesh, std::uint32_t triangle);

}  // namespace treekit::detail
