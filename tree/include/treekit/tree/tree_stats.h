#pragma once
// Summary figures of a tree, as `treekit info` reports them.

#include <cstddef>
#include <vector>

#include "treekit/tree/tree.h"

namespace treekit {

struct LevelStats {
  std::size_t branches = 0;
  std::size_t cvs = 0;
  std::size_t leaves = 0;     // leaves whose branch is on this level
  double total_length = 0.0;  // sum of curve arc lengths, metres
};

// One stem (stems.h): a root and everything hanging from it.
struct StemStats {
  std::uint32_t root = 0;  // id of its root branch
  std::size_t branches = 0;
  std::size_t cvs = 0;
  std::size_t leaves = 0;
  float height = 0.0f;       // highest CV of the stem above its root's first CV, metres
  float base_radius = 0.0f;  // radius of the root's first CV
  glm::vec3 base{0.0f};      // position of the root's first CV
};

struct TreeStats {
  std::vector<LevelStats> levels;  // index = level
  // Per stem, roots in storage order: one for a tree on one trunk, several for a clump. A
  // branch whose parents never reach a root (a tree that does not validate) is in none.
  std::vector<StemStats> stems;
  std::size_t branches = 0;
  std::size_t cvs = 0;
  std::size_t leaves = 0;
  float height = 0.0f;             // highest CV above the lowest trunk base, metres
  float trunk_base_radius = 0.0f;  // radius of the first CV of the first trunk
  TreeBounds bounds;
  std::size_t binary_bytes = 0;     // size as .tree
  std::size_t quantized_bytes = 0;  // size as quantised .tree (0 when it cannot be quantised)
};

TreeStats compute_stats(const Tree& tree);

}  // namespace treekit
