#pragma once
// The structural half of a tube mesh's proof, in time linear in its size: every piece of a
// TubeMesh is a connected, closed, consistently and outward-oriented 2-manifold of genus 0
// (a sphere), with finite positions and no triangle of zero area, that uses only its own
// vertices. Directed edges are counted per vertex (each must appear once, and its reverse
// once), the triangles around each vertex must form a single fan, and V - E + F = 2.
//
// What it does not search for is self-intersection: neighbouring rings never cross by
// construction, and the exact search (meshops/tube_check.h, CGAL) is what `mesh --verify`
// and the tests run.

#include <cstddef>
#include <string>

#include "treekit/mesh/tubes.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct TubeStructureOptions {
  const Progress* progress = nullptr;  // cancellation
};

struct TubeStructureResult {
  bool passed = true;
  std::size_t piece = 0;  // the first failing piece (index into TubeMesh::pieces)
  std::string problem;    // what is wrong there
};

TubeStructureResult check_tube_structure(const TubeMesh& tubes, const TubeStructureOptions& options = {});

// A piece by its branches' ids, for messages: "branch 12" or "branches 3, 4, 9, ...".
std::string describe_piece(const Tree& tree, const TubePiece& piece);

}  // namespace treekit
