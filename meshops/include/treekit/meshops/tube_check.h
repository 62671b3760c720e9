#pragma once
// The whole proof of a tube mesh: the structure of every piece (mesh/tube_structure.h: a
// closed, outward-oriented 2-manifold sphere) and the exact search for self-intersections
// (CGAL). Neighbouring rings never cross by construction, so only the pieces that may touch
// themselves (TubePiece::may_touch_itself: their axis turns by more than 90 degrees between
// two bands whose bounding capsules meet) are searched, unless every piece is asked for
// (`mesh --verify`).

#include <string>

#include "treekit/mesh/tubes.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct TubeCheckOptions {
  bool search_every_piece = false;  // self-intersections in every piece, not only those that may touch themselves
  const Progress* progress = nullptr;
};

struct TubeCheckResult {
  bool passed = true;
  std::string piece;    // the failing piece's branches by id, e.g. "branch 12" or "branches 3, 4, 9"
  std::string problem;  // what the check found there
};

TubeCheckResult check_tubes(const Tree& tree, const TubeMesh& tubes, const TubeCheckOptions& options = {});

}  // namespace treekit
