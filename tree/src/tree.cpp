#include "treekit/tree/tree.h"

#include <algorithm>
#include <limits>
#include <string>
#include <unordered_map>

#include "treekit/tree/errors.h"

namespace treekit {

const char* leaf_shape_name(LeafShape s) {
  switch (s) {
    case LeafShape::Quad:
      return "quad";
    case LeafShape::Blade:
      return "blade";
    case LeafShape::Custom:
      return "custom";
  }
  return "blade";
}

std::int32_t find_branch(const Tree& tree, std::uint32_t id) {
  // Generated and canonical trees store branch i with id i: try that first.
  if (id < tree.branches.size() && tree.branches[id].id == id) return static_cast<std::int32_t>(id);
  for (std::size_t i = 0; i < tree.branches.size(); ++i)
    if (tree.branches[i].id == id) return static_cast<std::int32_t>(i);
  return -1;
}

TreeTopology build_topology(const Tree& tree) {
  const std::size_t n = tree.branches.size();
  TreeTopology topo;
  topo.parent_index.assign(n, -1);

  bool ids_are_indices = true;
  for (std::size_t i = 0; i < n && ids_are_indices; ++i) ids_are_indices = tree.branches[i].id == i;
  std::unordered_map<std::uint32_t, std::int32_t> index_of;
  if (!ids_are_indices) {
    index_of.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      auto [it, inserted] = index_of.emplace(tree.branches[i].id, static_cast<std::int32_t>(i));
      if (!inserted) throw InvalidTree("branch " + std::to_string(tree.branches[i].id) + ": id: duplicate id");
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Branch& b = tree.branches[i];
    if (b.parent == kNoParent) continue;
    if (b.parent < 0)
      throw InvalidTree("branch " + std::to_string(b.id) + ": parent: negative id " + std::to_string(b.parent));
    std::int32_t p = -1;
    if (ids_are_indices) {
      if (static_cast<std::size_t>(b.parent) < n) p = b.parent;
    } else if (auto it = index_of.find(static_cast<std::uint32_t>(b.parent)); it != index_of.end()) {
      p = it->second;
    }
    if (p < 0)
      throw InvalidTree("branch " + std::to_string(b.id) + ": parent: no branch has id " + std::to_string(b.parent));
    if (static_cast<std::size_t>(p) == i)
      throw InvalidTree("branch " + std::to_string(b.id) + ": parent: cycle (branch is its own parent)");
    topo.parent_index[i] = p;
  }

  // Children lists (CSR), in storage order so traversal is deterministic.
  topo.child_offsets.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    if (topo.parent_index[i] >= 0) ++topo.child_offsets[topo.parent_index[i] + 1];
  for (std::size_t i = 0; i < n; ++i) topo.child_offsets[i + 1] += topo.child_offsets[i];
  topo.children.resize(topo.child_offsets[n]);
  std::vector<std::uint32_t> fill(topo.child_offsets.begin(), topo.child_offsets.end() - 1);
  for (std::size_t i = 0; i < n; ++i)
    if (topo.parent_index[i] >= 0) topo.children[fill[topo.parent_index[i]]++] = static_cast<std::uint32_t>(i);

  // Breadth-first from the roots; whatever is not reached sits on a cycle.
  topo.order.reserve(n);
  for (std::size_t i = 0; i < n; ++i)
    if (topo.parent_index[i] < 0) topo.order.push_back(static_cast<std::uint32_t>(i));
  for (std::size_t k = 0; k < topo.order.size(); ++k) {
    const std::uint32_t b = topo.order[k];
    for (std::uint32_t c = topo.child_offsets[b]; c < topo.child_offsets[b + 1]; ++c)
      topo.order.push_back(topo.children[c]);
  }
  if (topo.order.size() != n) {
    std::vector<bool> reached(n, false);
    for (std::uint32_t b : topo.order) reached[b] = true;
    std::size_t first = 0;
    while (reached[first]) ++first;
    // Walk up from an unreached branch until a branch repeats: that is the cycle.
    std::string chain = std::to_string(tree.branches[first].id);
    std::vector<bool> seen(n, false);
    std::int32_t cur = static_cast<std::int32_t>(first);
    seen[cur] = true;
    for (;;) {
      cur = topo.parent_index[cur];
      chain += " -> " + std::to_string(tree.branches[cur].id);
      if (seen[cur]) break;
      seen[cur] = true;
    }
    throw InvalidTree("branch " + std::to_string(tree.branches[first].id) + ": parent: cycle in the hierarchy (" +
                      chain + ")");
  }
  return topo;
}

std::size_t total_cvs(const Tree& tree) {
  std::size_t n = 0;
  for (const Branch& b : tree.branches) n += b.cvs.size();
  return n;
}

TreeBounds bounds(const Tree& tree) {
  constexpr float inf = std::numeric_limits<float>::infinity();
  TreeBounds box{glm::vec3(inf), glm::vec3(-inf)};
  bool any = false;
  for (const Branch& b : tree.branches)
    for (const ControlVertex& cv : b.cvs) {
      box.min = glm::min(box.min, cv.position - glm::vec3(cv.radius));
      box.max = glm::max(box.max, cv.position + glm::vec3(cv.radius));
      any = true;
    }
  if (!any) return TreeBounds{};
  return box;
}

}  // namespace treekit
