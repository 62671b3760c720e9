#pragma once
// The proof a tube mesh owes before it is written: every piece a closed, outward-oriented
// 2-manifold free of self-intersections. Neighbouring rings never cross by construction, so
// only pieces whose axis turns by more than 90 degrees are searched for self-intersections,
// unless every piece is asked for.

#include <string>

#include "treekit/mesh/tubes.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct TubeCheckOptions {
  bool search_every_piece = false;  // self-intersections in every piece, not only turning ones
  const Progress* progress = nullptr;
};

struct TubeCheckResult {
  bool passed = true;
  std::string piece;    // the failing piece's branches by id, e.g. "branch 12" or "branches 3, 4, 9"
  std::string problem;  // what the check found there
};

TubeCheckResult check_tubes(const Tree& tree, const TubeMesh& tubes, const TubeCheckOptions& options = {});

}  // namespace treekit
