#pragma once
// Checks of the Tree's invariants, with one precise message per problem.

#include <string>
#include <string_view>
#include <vector>

#include "treekit/tree/tree.h"

namespace treekit {

struct ValidateOptions {
  // A child's first CV must lie within attachment_tolerance * (1 + largest |coordinate|)
  // metres of its parent's curve at parent_u: float rounding grows with distance from the
  // origin, a genuinely detached branch is off by its own radius or more.
  float attachment_tolerance = 1e-5f;
  // Longest tree a file may describe; beyond it a value is taken as corrupt.
  float max_coordinate = 1.0e5f;
};

// Every problem found, each a one-line message naming the branch/leaf and field.
std::vector<std::string> find_problems(const Tree& tree, const ValidateOptions& options = {});

// Throws InvalidTree("<source>: <first problem>") when the tree is not valid.
void validate(const Tree& tree, std::string_view source = "tree", const ValidateOptions& options = {});

}  // namespace treekit
