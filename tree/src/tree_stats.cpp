#include "treekit/tree/tree_stats.h"

#include <algorithm>
#include <limits>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/tree_io.h"

namespace treekit {

TreeStats compute_stats(const Tree& tree) {
  TreeStats s;
  s.branches = tree.branches.size();
  s.leaves = tree.leaves.size();
  s.bounds = bounds(tree);
  float base_z = std::numeric_limits<float>::max(), top_z = std::numeric_limits<float>::lowest();
  bool have_trunk = false;
  for (const Branch& b : tree.branches) {
    if (s.levels.size() <= b.level) s.levels.resize(b.level + 1u);
    LevelStats& l = s.levels[b.level];
    ++l.branches;
    l.cvs += b.cvs.size();
    s.cvs += b.cvs.size();
    if (b.cvs.size() >= 2) l.total_length += arc_length(make_curve(b.cvs));
    if (b.parent == kNoParent && !b.cvs.empty()) {
      base_z = std::min(base_z, b.cvs.front().position.z);
      if (!have_trunk) s.trunk_base_radius = b.cvs.front().radius;
      have_trunk = true;
    }
    for (const ControlVertex& cv : b.cvs) top_z = std::max(top_z, cv.position.z);
  }
  if (have_trunk) s.height = std::max(0.0f, top_z - base_z);
  for (const Leaf& leaf : tree.leaves) {
    const std::int32_t i = find_branch(tree, leaf.branch);
    if (i >= 0) ++s.levels[tree.branches[i].level].leaves;
  }
  s.binary_bytes = encoded_tree_size(tree);
  try {
    s.quantized_bytes = encoded_tree_size(tree, TreeWriteOptions{.quantize = true});
  } catch (const InvalidParameter&) {
    s.quantized_bytes = 0;  // some segment is shorter than the 16-bit step
  }
  return s;
}

}  // namespace treekit
