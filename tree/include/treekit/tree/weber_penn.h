#pragma once
// The Weber & Penn (SIGGRAPH 95) generator: recursive stems of curved segments with taper,
// flare, lobes, splits (clones), down angle and rotation, attraction up, the branch
// distribution formulas, pruning to an envelope, and leaf instances.
//
// Each stem becomes one Branch per piece between splits: a stem that splits ends at the
// split, and its continuations are branches with continues_parent = true, parent_u = 1 and
// the same level. Branches come out parent-first with id == index. The same parameters and
// seed give the same Tree on every platform (explicit PRNG, per-stem seeds).

#include <cstddef>
#include <cstdint>

#include "treekit/tree/progress.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/tree.h"

namespace treekit {

struct GrowOptions {
  std::uint64_t seed = 1;
  int levels = -1;                // recursion depth; -1 takes the species' Levels
  const Branch* trunk = nullptr;  // hand-modelled trunk (>= 2 CVs) replacing the level-0 stem
  bool leaves = true;
  bool prune = true;  // apply PruneRatio (false: grow as if PruneRatio were 0)
  // Growing stops with InvalidParameter beyond this many branches (deep Levels multiply
  // the counts: nine levels of a preset would not fit in memory).
  std::size_t max_branches = 5'000'000;
  const Progress* progress = nullptr;  // reports "grow"; cancellation throws Cancelled
};

// Throws InvalidParameter for out-of-range params, levels or a malformed trunk.
Tree grow_tree(const WeberPennParams& params, const GrowOptions& options = {});

}  // namespace treekit
