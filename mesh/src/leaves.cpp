#include "treekit/mesh/leaves.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include "treekit/mesh/mesh_io.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {

glm::mat4 LeafInstance::matrix() const {
  glm::mat4 m = glm::mat4_cast(rotation) * scale;
  m[3] = glm::vec4(position, 1.0f);
  return m;
}

Mesh make_quad_leaf(const LeafPrototypeOptions& options) {
  const float w = 0.5f * options.aspect;
  Mesh m;
  m.positions = {{-w, 0, 0}, {w, 0, 0}, {w, 0, 1}, {-w, 0, 1}};
  m.normals.assign(4, glm::vec3(0, 1, 0));
  m.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  // Counter-clockwise seen from +y.
  m.triangles = {{0, 2, 1}, {0, 3, 2}};
  return m;
}

Mesh make_blade_leaf(const LeafPrototypeOptions& options) {
  const int rows = std::max(2, options.blade_segments);
  const float half_width = 0.5f * options.aspect;
  Mesh m;
  auto add = [&](glm::vec3 p) {
    m.positions.push_back(p);
    m.normals.emplace_back(0, 1, 0);
    m.uvs.emplace_back(0.5f + (half_width > 0 ? 0.5f * p.x / half_width : 0.0f), p.z);
    return static_cast<std::uint32_t>(m.positions.size() - 1);
  };
  // Midrib vertices at z = i / rows, a left and right outline vertex at each interior row.
  const std::uint32_t stalk = add({0, 0, 0});
  std::uint32_t prev_mid = stalk, prev_left = stalk, prev_right = stalk;
  for (int i = 1; i <= rows; ++i) {
    const float z = float(i) / float(rows);
    if (i == rows) {
      const std::uint32_t tip = add({0, 0, 1});
      m.triangles.push_back({prev_left, prev_mid, tip});
      m.triangles.push_back({prev_mid, prev_right, tip});
      break;
    }
    const float w = half_width * std::pow(std::sin(std::numbers::pi_v<float> * z), 0.8f);
    const std::uint32_t mid = add({0, 0, z}), left = add({w, 0, z}), right = add({-w, 0, z});
    // Seen from +y with z up, +x is on the left; counter-clockwise faces +y.
    if (prev_left == prev_mid) {
      m.triangles.push_back({stalk, mid, left});
      m.triangles.push_back({stalk, right, mid});
    } else {
      m.triangles.push_back({prev_left, prev_mid, mid});
      m.triangles.push_back({prev_left, mid, left});
      m.triangles.push_back({prev_mid, prev_right, right});
      m.triangles.push_back({prev_mid, right, mid});
    }
    prev_mid = mid;
    prev_left = left;
    prev_right = right;
  }
  return m;
}

Mesh make_leaf_prototype(LeafShape shape, const LeafPrototypeOptions& options) {
  switch (shape) {
    case LeafShape::Quad:
      return make_quad_leaf(options);
    case LeafShape::Blade:
      return make_blade_leaf(options);
    case LeafShape::Custom:
      break;
  }
  throw InvalidParameter("leaves: a custom leaf shape needs a prototype file");
}

std::vector<glm::vec3> vertex_normals(const Mesh& mesh) {
  std::vector<glm::vec3> normals(mesh.positions.size(), glm::vec3(0.0f));
  for (const glm::uvec3& t : mesh.triangles) {
    const glm::vec3 n =
        glm::cross(mesh.positions[t[1]] - mesh.positions[t[0]], mesh.positions[t[2]] - mesh.positions[t[0]]);
    for (int k = 0; k < 3; ++k) normals[t[k]] += n;
  }
  for (glm::vec3& n : normals) {
    const float len = glm::length(n);
    n = len > 0.0f ? n / len : glm::vec3(0, 0, 1);
  }
  return normals;
}

Mesh read_leaf_prototype(const std::filesystem::path& path) {
  Mesh m = read_mesh(path);
  if (m.empty()) throw FileError(path.string() + ": leaf prototype has no triangles");
  if (m.normals.empty()) m.normals = vertex_normals(m);
  if (m.uvs.empty()) m.uvs.assign(m.positions.size(), glm::vec2(0.0f));
  return m;
}

std::vector<LeafInstance> leaf_instances(const Tree& tree, const LeafInstanceOptions& options) {
  if (tree.leaves.empty()) return {};
  // Leaves grouped by branch (counting sort, leaf order kept within a branch) so each branch
  // curve and its frames are computed once.
  const std::size_t nb = tree.branches.size();
  std::vector<std::int32_t> branch_of(tree.leaves.size(), -1);
  std::vector<std::uint32_t> first(nb + 1, 0);
  for (std::size_t i = 0; i < tree.leaves.size(); ++i) {
    const std::int32_t b = find_branch(tree, tree.leaves[i].branch);
    if (b < 0) continue;
    if (options.max_level >= 0 && tree.branches[static_cast<std::size_t>(b)].level > options.max_level) continue;
    branch_of[i] = b;
    ++first[static_cast<std::size_t>(b) + 1];
  }
  for (std::size_t b = 0; b < nb; ++b) first[b + 1] += first[b];
  std::vector<std::uint32_t> by_branch(first[nb]);
  {
    std::vector<std::uint32_t> fill(first.begin(), first.end() - 1);
    for (std::size_t i = 0; i < tree.leaves.size(); ++i)
      if (branch_of[i] >= 0) by_branch[fill[static_cast<std::size_t>(branch_of[i])]++] = static_cast<std::uint32_t>(i);
  }
  std::vector<BranchCurve> curves(nb);
  tbb::parallel_for(std::size_t{0}, nb, [&](std::size_t b) { curves[b] = make_curve(tree.branches[b].cvs); });
  std::vector<glm::vec3> computed;
  if (options.initial_normals.empty()) computed = branch_initial_normals(tree, curves);
  const std::span<const glm::vec3> initial_normals =
      options.initial_normals.empty() ? computed : options.initial_normals;
  if (initial_normals.size() != nb)
    throw InvalidParameter("leaves: initial_normals holds " + std::to_string(initial_normals.size()) + " normals for " +
                           std::to_string(nb) + " branches");
  std::vector<LeafInstance> placed(tree.leaves.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb, 64), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<float> us;
    for (std::size_t b = r.begin(); b < r.end(); ++b) {
      if (first[b] == first[b + 1]) continue;
      us.clear();
      for (std::uint32_t k = first[b]; k < first[b + 1]; ++k) us.push_back(tree.leaves[by_branch[k]].u);
      const std::vector<CurveFrame> frames = rotation_minimising_frames(curves[b], us, initial_normals[b]);
      for (std::size_t k = 0; k < frames.size(); ++k) {
        const std::uint32_t i = by_branch[first[b] + k];
        const Leaf& leaf = tree.leaves[i];
        const CurveFrame& f = frames[k];
        const glm::quat frame = glm::quat_cast(glm::mat3(f.normal, f.binormal, f.tangent));
        LeafInstance& inst = placed[i];
        inst.leaf = i;
        inst.rotation = glm::normalize(frame * glm::normalize(leaf.orientation));
        inst.position = leaf_origin(f.position, inst.rotation, leaf.scale, tree.style.leaf_stalk);
        inst.scale = leaf.scale;
      }
    }
  });
  if (by_branch.size() == placed.size()) return placed;
  std::vector<LeafInstance> out;
  out.reserve(by_branch.size());
  for (std::size_t i = 0; i < placed.size(); ++i)
    if (branch_of[i] >= 0) out.push_back(placed[i]);
  return out;
}

Mesh merge_leaves(const Mesh& prototype, const std::vector<LeafInstance>& instances) {
  Mesh out;
  const std::size_t nv = prototype.positions.size();
  out.positions.reserve(nv * instances.size());
  if (!prototype.normals.empty()) out.normals.reserve(nv * instances.size());
  if (!prototype.uvs.empty()) out.uvs.reserve(nv * instances.size());
  out.triangles.reserve(prototype.triangles.size() * instances.size());
  for (const LeafInstance& inst : instances) {
    const auto offset = static_cast<std::uint32_t>(out.positions.size());
    for (const glm::vec3& p : prototype.positions) out.positions.push_back(inst.apply(p));
    for (const glm::vec3& n : prototype.normals) out.normals.push_back(glm::normalize(inst.rotation * n));
    out.uvs.insert(out.uvs.end(), prototype.uvs.begin(), prototype.uvs.end());
    for (const glm::uvec3& t : prototype.triangles) out.triangles.push_back(t + glm::uvec3(offset));
  }
  return out;
}

}  // namespace treekit
