#include "treekit/tree/validate.h"

#include <cmath>
#include <string>

#include <glm/geometric.hpp>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

std::string num(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", static_cast<double>(v));
  return buf;
}

std::string where(const Branch& b) { return "branch " + std::to_string(b.id); }

}  // namespace

std::vector<std::string> find_problems(const Tree& tree, const ValidateOptions& options) {
  std::vector<std::string> problems;
  if (tree.branches.empty()) {
    problems.push_back("branches: the tree has no branch");
    return problems;
  }

  float extent = 0.0f;
  bool geometry_ok = true;
  for (const Branch& b : tree.branches) {
    if (b.cvs.size() < 2) {
      problems.push_back(where(b) + ": cvs: needs at least 2 control vertices, has " + std::to_string(b.cvs.size()));
      geometry_ok = false;
      continue;
    }
    if (!std::isfinite(b.parent_u) || b.parent_u < 0.0f || b.parent_u > 1.0f)
      problems.push_back(where(b) + ": parent_u: " + num(b.parent_u) + " is outside [0, 1]");
    if (!std::isfinite(b.lobe_depth) || b.lobe_depth < 0.0f || b.lobe_depth >= 1.0f)
      problems.push_back(where(b) + ": lobe_depth: " + num(b.lobe_depth) + " is outside [0, 1)");
    for (std::size_t i = 0; i < b.cvs.size(); ++i) {
      const ControlVertex& cv = b.cvs[i];
      // The field's name is built only for a problem: this loop runs for every CV read.
      const auto field = [&] { return where(b) + ": cvs[" + std::to_string(i) + "]"; };
      static const char* axis[] = {"x", "y", "z"};
      bool finite = true;
      for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(cv.position[a])) {
          problems.push_back(field() + "." + axis[a] + ": not a finite number");
          finite = false;
        } else if (std::abs(cv.position[a]) > options.max_coordinate) {
          problems.push_back(field() + "." + axis[a] + ": " + num(cv.position[a]) +
                             " m is beyond the largest accepted coordinate (" + num(options.max_coordinate) + " m)");
          finite = false;
        } else {
          extent = std::max(extent, std::abs(cv.position[a]));
        }
      }
      if (!std::isfinite(cv.radius)) {
        problems.push_back(field() + ".radius: not a finite number");
        finite = false;
      } else if (cv.radius < 0.0f) {
        problems.push_back(field() + ".radius: negative (" + num(cv.radius) + ")");
      } else if (cv.radius > options.max_coordinate) {
        problems.push_back(field() + ".radius: " + num(cv.radius) + " m is absurdly large");
      }
      geometry_ok = geometry_ok && finite;
      if (finite && i > 0 && b.cvs[i].position == b.cvs[i - 1].position) {
        problems.push_back(field() + ": zero-length segment (same position as cvs[" + std::to_string(i - 1) + "])");
        geometry_ok = false;
      }
    }
  }

  TreeTopology topo;
  try {
    topo = build_topology(tree);
  } catch (const InvalidTree& e) {
    problems.emplace_back(e.what());
    return problems;
  }

  for (std::size_t i = 0; i < tree.branches.size(); ++i) {
    const Branch& b = tree.branches[i];
    const std::int32_t p = topo.parent_index[i];
    if (p < 0) {
      if (b.continues_parent) problems.push_back(where(b) + ": continues_parent: set on a branch without parent");
      continue;
    }
    const Branch& parent = tree.branches[p];
    if (b.level < parent.level)
      problems.push_back(where(b) + ": level: " + std::to_string(b.level) + " is above its parent's level " +
                         std::to_string(parent.level));
    if (b.continues_parent && b.parent_u != 1.0f)
      problems.push_back(where(b) + ": parent_u: a continuation must start at the parent's end (1), not " +
                         num(b.parent_u));
  }

  if (geometry_ok) {
    const float tolerance = options.attachment_tolerance * (1.0f + extent);
    std::vector<BranchCurve> parent_curves(tree.branches.size());  // each parent's made once
    std::vector<char> made(tree.branches.size(), 0);
    for (std::size_t i = 0; i < tree.branches.size(); ++i) {
      const std::int32_t p = topo.parent_index[i];
      if (p < 0) continue;
      const Branch& b = tree.branches[i];
      if (!std::isfinite(b.parent_u)) continue;
      const auto pi = static_cast<std::size_t>(p);
      if (!made[pi]) {
        parent_curves[pi] = make_curve(tree.branches[pi].cvs);
        made[pi] = 1;
      }
      const glm::vec3 on_parent = evaluate_position(parent_curves[pi], b.parent_u);
      const float gap = glm::length(b.cvs.front().position - on_parent);
      if (!(gap <= tolerance))
        problems.push_back(where(b) + ": cvs[0]: does not start on its parent (branch " +
                           std::to_string(tree.branches[p].id) + " at u=" + num(b.parent_u) + "): " + num(gap) +
                           " m away");
    }
  }

  for (std::size_t i = 0; i < tree.leaves.size(); ++i) {
    const Leaf& leaf = tree.leaves[i];
    const auto field = [i] { return "leaf " + std::to_string(i); };
    if (find_branch(tree, leaf.branch) < 0)
      problems.push_back(field() + ": branch: no branch has id " + std::to_string(leaf.branch));
    if (!std::isfinite(leaf.u) || leaf.u < 0.0f || leaf.u > 1.0f)
      problems.push_back(field() + ": u: " + num(leaf.u) + " is outside [0, 1]");
    if (!std::isfinite(leaf.scale) || leaf.scale <= 0.0f)
      problems.push_back(field() + ": scale: " + num(leaf.scale) + " is not a positive size");
    else if (leaf.scale > options.max_coordinate)
      problems.push_back(field() + ": scale: " + num(leaf.scale) + " m is beyond the largest accepted size (" +
                         num(options.max_coordinate) + " m)");
    const float qlen =
        glm::length(glm::vec4(leaf.orientation.w, leaf.orientation.x, leaf.orientation.y, leaf.orientation.z));
    if (!std::isfinite(qlen) || std::abs(qlen - 1.0f) > 1e-3f)
      problems.push_back(field() + ": orientation: not a unit quaternion (length " + num(qlen) + ")");
  }
  return problems;
}

void validate(const Tree& tree, std::string_view source, const ValidateOptions& options) {
  const auto problems = find_problems(tree, options);
  if (!problems.empty()) {
    std::string msg = std::string(source) + ": " + problems.front();
    if (problems.size() > 1) msg += " (and " + std::to_string(problems.size() - 1) + " more)";
    throw InvalidTree(msg);
  }
}

}  // namespace treekit
