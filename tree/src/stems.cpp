#include "treekit/tree/stems.h"

namespace treekit {

std::vector<std::uint32_t> stem_roots(const Tree& tree) {
  std::vector<std::uint32_t> roots;
  for (std::size_t i = 0; i < tree.branches.size(); ++i)
    if (tree.branches[i].parent == kNoParent) roots.push_back(static_cast<std::uint32_t>(i));
  return roots;
}

std::vector<std::uint32_t> stem_of_branch(const Tree& tree, const TreeTopology& topology) {
  std::vector<std::uint32_t> stem(tree.branches.size(), 0);
  std::uint32_t next = 0;
  // Parent-first order: a root takes the next stem number in storage order (build_topology
  // lists the roots first, in storage order), every other branch its parent's.
  for (std::uint32_t b : topology.order) {
    const std::int32_t p = topology.parent_index[b];
    stem[b] = p < 0 ? next++ : stem[static_cast<std::size_t>(p)];
  }
  return stem;
}

std::vector<StemTree> split_stems(const Tree& tree) {
  const TreeTopology topology = build_topology(tree);
  const std::vector<std::uint32_t> stem = stem_of_branch(tree, topology);
  std::vector<StemTree> stems(stem_roots(tree).size());
  for (StemTree& s : stems) s.tree.style = tree.style;
  for (std::uint32_t b = 0; b < tree.branches.size(); ++b) {
    StemTree& s = stems[stem[b]];
    s.tree.branches.push_back(tree.branches[b]);
    s.branches.push_back(b);
  }
  for (const Leaf& leaf : tree.leaves) {
    const std::int32_t b = find_branch(tree, leaf.branch);
    if (b >= 0) stems[stem[static_cast<std::size_t>(b)]].tree.leaves.push_back(leaf);
  }
  return stems;
}

}  // namespace treekit
