#include "treekit/tree/tree_stats.h"

#include <algorithm>
#include <limits>
#include <unordered_map>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/tree_io.h"

namespace treekit {
namespace {

constexpr std::int32_t kNoStem = -1;

// Per branch index: the index of its stem among the roots (storage order), or kNoStem. Does
// not throw: encode_tree computes the figures of whatever it is given, so a parent that is
// missing or a cycle leaves its branches out instead of failing here.
std::vector<std::int32_t> stem_index(const Tree& tree, std::size_t& stem_count) {
  const std::size_t n = tree.branches.size();
  constexpr std::int32_t kUnknown = -2;
  std::vector<std::int32_t> stem(n, kUnknown);
  bool ids_are_indices = true;
  for (std::size_t i = 0; i < n && ids_are_indices; ++i) ids_are_indices = tree.branches[i].id == i;
  std::unordered_map<std::uint32_t, std::size_t> index_of;
  if (!ids_are_indices)
    for (std::size_t i = 0; i < n; ++i) index_of.emplace(tree.branches[i].id, i);
  const auto parent_of = [&](std::size_t b) -> std::int64_t {
    const std::int32_t p = tree.branches[b].parent;
    if (p < 0) return -1;
    if (ids_are_indices) return static_cast<std::size_t>(p) < n ? p : -2;
    const auto it = index_of.find(static_cast<std::uint32_t>(p));
    return it == index_of.end() ? -2 : static_cast<std::int64_t>(it->second);
  };
  stem_count = 0;
  for (std::size_t b = 0; b < n; ++b)
    if (tree.branches[b].parent == kNoParent) stem[b] = static_cast<std::int32_t>(stem_count++);
  std::vector<std::size_t> path;
  for (std::size_t b = 0; b < n; ++b) {
    path.clear();
    std::size_t k = b;
    std::int32_t found = kNoStem;
    // At most n steps up: more is a cycle.
    for (std::size_t steps = 0; steps <= n; ++steps) {
      if (stem[k] != kUnknown) {
        found = stem[k];
        break;
      }
      path.push_back(k);
      const std::int64_t p = parent_of(k);
      if (p < 0) break;  // a missing parent (or a negative id other than kNoParent)
      k = static_cast<std::size_t>(p);
    }
    for (std::size_t q : path) stem[q] = found;
  }
  return stem;
}

}  // namespace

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

  std::size_t stem_count = 0;
  const std::vector<std::int32_t> stem = stem_index(tree, stem_count);
  s.stems.resize(stem_count);
  std::vector<float> stem_top(stem_count, std::numeric_limits<float>::lowest());
  for (std::size_t b = 0; b < tree.branches.size(); ++b) {
    const Branch& branch = tree.branches[b];
    if (stem[b] == kNoStem) continue;
    const auto k = static_cast<std::size_t>(stem[b]);
    StemStats& st = s.stems[k];
    ++st.branches;
    st.cvs += branch.cvs.size();
    for (const ControlVertex& cv : branch.cvs) stem_top[k] = std::max(stem_top[k], cv.position.z);
    if (branch.parent == kNoParent) {
      st.root = branch.id;
      if (!branch.cvs.empty()) {
        st.base = branch.cvs.front().position;
        st.base_radius = branch.cvs.front().radius;
      }
    }
  }
  for (std::size_t k = 0; k < stem_count; ++k)
    if (stem_top[k] > std::numeric_limits<float>::lowest())
      s.stems[k].height = std::max(0.0f, stem_top[k] - s.stems[k].base.z);

  for (const Leaf& leaf : tree.leaves) {
    const std::int32_t i = find_branch(tree, leaf.branch);
    if (i < 0) continue;
    ++s.levels[tree.branches[i].level].leaves;
    if (stem[static_cast<std::size_t>(i)] != kNoStem) ++s.stems[static_cast<std::size_t>(stem[i])].leaves;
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
