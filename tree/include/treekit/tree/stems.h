#pragma once
// Stems: a plant may have several. Every branch without a parent (a level-0 root) starts a
// stem, and a stem is that root with everything hanging from it: a tree grown on one trunk
// has one, a clump (rushes, grasses, a multi-stem shrub) several, rooted side by side and
// possibly touching. Stages that treat the tree as one body (the hero surface, `info`'s
// figures) go stem by stem with these.

#include <cstdint>
#include <vector>

#include "treekit/tree/tree.h"

namespace treekit {

// Branch indices of the roots (parent == kNoParent), in storage order: stem k is the one
// rooted at stem_roots(tree)[k].
std::vector<std::uint32_t> stem_roots(const Tree& tree);

// Per branch index: the index (into stem_roots) of the stem it belongs to. Precondition: the
// hierarchy is valid (build_topology accepts it).
std::vector<std::uint32_t> stem_of_branch(const Tree& tree, const TreeTopology& topology);

// One stem as a tree of its own: its branches in the tree's storage order with their ids
// unchanged (so a parent id still names the parent), its leaves in the tree's order, the
// tree's style; `branches[i]` is the index in the whole tree of the stem tree's branch i.
struct StemTree {
  Tree tree;
  std::vector<std::uint32_t> branches;
};

// Every stem of `tree` (in stem_roots order), each as a tree that validates on its own when
// `tree` does. Precondition: the hierarchy is valid.
std::vector<StemTree> split_stems(const Tree& tree);

}  // namespace treekit
