#include "treekit/skin/skin_gltf.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <queue>
#include <sstream>
#include <string>
#include <unordered_map>

#include <tbb/parallel_for.h>
#include <tiny_gltf.h>
#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat4x4.hpp>

#include "treekit/mesh/mesh_io.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

#include "treekit/mesh/gltf_builder.h"

namespace treekit {
namespace {

// Z-up to glTF's Y-up: -90° about x, (x, y, z) -> (x, z, -y).
const glm::dmat4 kToYUp = glm::rotate(glm::dmat4(1.0), -0.5 * 3.14159265358979323846, glm::dvec3(1, 0, 0));
using gltf::to_y_up;
using Builder = gltf::Builder;

// A frame as a matrix in treekit's axes (Z up), and in glTF's (Y up).
glm::dmat4 frame_matrix(const CurveFrame& f) {
  glm::dmat4 m(1.0);
  m[0] = glm::dvec4(glm::dvec3(f.normal), 0.0);
  m[1] = glm::dvec4(glm::dvec3(f.binormal), 0.0);
  m[2] = glm::dvec4(glm::dvec3(f.tangent), 0.0);
  m[3] = glm::dvec4(glm::dvec3(f.position), 1.0);
  return m;
}
glm::dmat4 frame_transform(const CurveFrame& f) { return kToYUp * frame_matrix(f); }

// Inverse of a rigid transform.
glm::dmat4 rigid_inverse(const glm::dmat4& m) {
  const glm::dmat3 rt = glm::transpose(glm::dmat3(m));
  glm::dmat4 out(rt);
  out[3] = glm::dvec4(-(rt * glm::dvec3(m[3])), 1.0);
  return out;
}

void set_trs(tinygltf::Node& node, const glm::dmat4& local) {
  const glm::dquat q = glm::normalize(glm::quat_cast(glm::dmat3(local)));
  node.translation = {local[3].x, local[3].y, local[3].z};
  node.rotation = {q.x, q.y, q.z, q.w};
}

struct Joint {
  std::uint32_t branch = 0;
  float u = 0.0f;
  int parent = -1;  // joint index, -1: hangs from the skeleton root
};

// The joints around u on a branch (lo, hi, fraction).
struct JointSpan {
  std::uint32_t lo = 0, hi = 0;
  float fraction = 0.0f;
};

// The joint table and, per branch, the CVs its joints sit at (none: the branch rides on
// its parent's joints at parent_u; one, its base: it moves rigidly).
struct Skeleton {
  std::vector<Joint> joints;
  std::vector<std::uint32_t> first_joint;    // per branch: index of its first joint
  std::vector<std::vector<float>> joint_us;  // per branch, increasing; empty: no joint
  std::vector<std::int32_t> parent;          // per branch: parent branch index, -1 for trunks
  std::vector<float> parent_u;               // per branch

  std::size_t size() const { return joints.size(); }

  // The joints around u on `branch`; a branch without joints resolves to its parent's
  // joints at parent_u.
  JointSpan span(std::size_t branch, float u) const {
    while (joint_us[branch].empty()) {
      u = parent_u[branch];
      branch = static_cast<std::size_t>(parent[branch]);
    }
    const auto& us = joint_us[branch];
    const auto at = std::upper_bound(us.begin(), us.end(), u);
    const std::size_t lo = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, at - us.begin() - 1));
    const std::uint32_t base = first_joint[branch];
    if (lo + 1 >= us.size()) return {base + std::uint32_t(lo), base + std::uint32_t(lo), 0.0f};
    return {base + std::uint32_t(lo), base + std::uint32_t(lo + 1),
            std::clamp((u - us[lo]) / (us[lo + 1] - us[lo]), 0.0f, 1.0f)};
  }
};
void check_inputs(const Tree& rest, const SkinnedAnimation& animation, const SkinnedGltfOptions& options) {
  if (animation.poses.size() != animation.times.size())
    throw InvalidParameter("glb: " + std::to_string(animation.poses.size()) + " poses but " +
                           std::to_string(animation.times.size()) + " times");
  for (std::size_t f = 0; f < animation.times.size(); ++f) {
    if (!std::isfinite(animation.times[f]) || (f > 0 && !(animation.times[f] > animation.times[f - 1])))
      throw InvalidParameter("glb: animation times must be finite and increasing (frame " + std::to_string(f) + ")");
  }
  if (options.cvs_per_joint < 1) throw InvalidParameter("glb: cvs_per_joint must be at least 1");
  if (!options.leaves_kept.empty() && options.leaves_kept.size() != rest.leaves.size())
    throw InvalidParameter("glb: leaves_kept has " + std::to_string(options.leaves_kept.size()) + " entries for " +
                           std::to_string(rest.leaves.size()) + " leaves");
}

// Per leaf, the index of its branch, or -1 for a leaf not written (not kept, or on a
// branch the tree lacks).
std::vector<std::int32_t> leaf_branches(const Tree& rest, const SkinnedGltfOptions& options) {
  std::vector<std::int32_t> leaf_branch(rest.leaves.size(), -1);
  std::unordered_map<std::uint32_t, std::int32_t> index_of;
  for (std::size_t b = 0; b < rest.branches.size(); ++b)
    index_of.emplace(rest.branches[b].id, static_cast<std::int32_t>(b));
  for (std::size_t i = 0; i < rest.leaves.size(); ++i) {
    if (!options.leaves_kept.empty() && !options.leaves_kept[i]) continue;
    const auto found = index_of.find(rest.leaves[i].branch);
    leaf_branch[i] = found == index_of.end() ? -1 : found->second;
  }
  return leaf_branch;
}

// Branches that need joints: those holding vertices or leaves, and their ancestors.
std::vector<std::uint8_t> jointed_branches(const SkinBinding& skin, const TreeTopology& topo,
                                           const std::vector<std::int32_t>& leaf_branch) {
  std::vector<std::uint8_t> jointed(topo.parent_index.size(), 0);
  for (const SkinInfluence& in : skin.influences) jointed[in.branch] = 1;
  for (std::int32_t b : leaf_branch)
    if (b >= 0) jointed[static_cast<std::size_t>(b)] = 1;
  for (auto it = topo.order.rbegin(); it != topo.order.rend(); ++it)
    if (jointed[*it] && topo.parent_index[*it] >= 0) jointed[static_cast<std::size_t>(topo.parent_index[*it])] = 1;
  return jointed;
}

// Joints of a branch of `cv_count` CVs with no budget: every stride-th CV and the last.
std::size_t uncapped_joint_count(std::size_t cv_count, int stride) {
  return (cv_count - 2) / static_cast<std::size_t>(stride) + 2;
}

// The CVs `count` joints of a branch sit at: with the uncapped count, every stride-th CV
// and the last; with fewer, spread evenly from the base to the tip (one: the base alone,
// so the branch moves rigidly); none: it rides on its parent's joints.
std::vector<std::uint32_t> joint_cvs(std::size_t cv_count, std::size_t count, int stride) {
  std::vector<std::uint32_t> cvs;
  if (count == 0) return cvs;
  if (count == uncapped_joint_count(cv_count, stride)) {
    for (std::size_t i = 0; i + 1 < cv_count; i += static_cast<std::size_t>(stride))
      cvs.push_back(static_cast<std::uint32_t>(i));
    cvs.push_back(static_cast<std::uint32_t>(cv_count - 1));
    return cvs;
  }
  if (count == 1) return {0};
  // count ≤ cv_count, so the steps are at least one CV and the rounded CVs distinct.
  for (std::size_t j = 0; j < count; ++j)
    cvs.push_back(static_cast<std::uint32_t>(std::lround(double(j) * double(cv_count - 1) / double(count - 1))));
  return cvs;
}

// Per jointed branch, what each joint count costs it over the shot: cost[b][k], for k from
// 0 to its uncapped count, is the largest distance over the frames of its posed CVs from
// where k joints carry them, as a glTF player blends them (linearly between the two joints
// around each CV; one joint: rigidly; none: with its parent's frame at parent_u).
std::vector<std::vector<double>> joint_count_costs(const SkinRig& rig, const TreeTopology& topo,
                                                   const std::vector<std::uint8_t>& jointed,
                                                   const SkinnedAnimation& animation,
                                                   const SkinnedGltfOptions& options) {
  const Tree& rest = rig.rest;
  const std::vector<BranchCurve>& curves = rig.rest_skeleton.curves;
  const std::size_t n = rest.branches.size();
  std::vector<std::vector<double>> cost(n);
  // Per branch, the inverse rest frames at its CVs and at its attachment on its parent.
  std::vector<std::vector<glm::dmat4>> rest_inverse(n);
  // Per branch, the joint CVs of each count (the same every frame).
  std::vector<std::vector<std::vector<std::uint32_t>>> joint_sets(n);
  std::vector<glm::dmat4> rest_attach_inverse(n, glm::dmat4(1.0));
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t b) {
    if (!jointed[b]) return;
    const std::size_t cv_count = rest.branches[b].cvs.size();
    cost[b].assign(uncapped_joint_count(cv_count, options.cvs_per_joint) + 1, 0.0);
    joint_sets[b].resize(cost[b].size());
    for (std::size_t k = 1; k < cost[b].size(); ++k) joint_sets[b][k] = joint_cvs(cv_count, k, options.cvs_per_joint);
    const auto frames =
        branch_frames(rig.rest_skeleton, static_cast<std::uint32_t>(b), curves[b].knots, options.deform.frames);
    for (const CurveFrame& f : frames) rest_inverse[b].push_back(rigid_inverse(frame_matrix(f)));
    if (topo.parent_index[b] >= 0) {
      const float u = rest.branches[b].parent_u;
      rest_attach_inverse[b] =
          rigid_inverse(frame_matrix(branch_frames(rig.rest_skeleton, static_cast<std::uint32_t>(topo.parent_index[b]),
                                                   std::span(&u, 1), options.deform.frames)[0]));
    }
  });
  for (const Tree& posed : animation.poses) {
    throw_if_cancelled(options.progress);
    const SkeletonCurves skeleton = posed_skeleton(rest, rig.rest_skeleton, posed, options.deform.frames);
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t b) {
      if (!jointed[b]) return;
      const auto& rest_cvs = rest.branches[b].cvs;
      const auto& posed_cvs = posed.branches[b].cvs;
      const std::vector<float>& knots = curves[b].knots;
      const std::size_t cv_count = rest_cvs.size();
      const auto frames = branch_frames(skeleton, static_cast<std::uint32_t>(b), knots, options.deform.frames);
      std::vector<glm::dmat4> carry(cv_count);  // rest to posed, by the frame at each CV
      for (std::size_t i = 0; i < cv_count; ++i) carry[i] = frame_matrix(frames[i]) * rest_inverse[b][i];
      auto rest_at = [&](std::size_t i) { return glm::dvec4(glm::dvec3(rest_cvs[i].position), 1.0); };
      auto posed_at = [&](std::size_t i) { return glm::dvec3(posed_cvs[i].position); };
      std::vector<double>& c = cost[b];
      if (topo.parent_index[b] >= 0) {
        const float u = rest.branches[b].parent_u;
        const glm::dmat4 riding = frame_matrix(branch_frames(skeleton, static_cast<std::uint32_t>(topo.parent_index[b]),
                                                             std::span(&u, 1), options.deform.frames)[0]) *
                                  rest_attach_inverse[b];
        for (std::size_t i = 0; i < cv_count; ++i)
          c[0] = std::max(c[0], glm::distance(posed_at(i), glm::dvec3(riding * rest_at(i))));
      }
      for (std::size_t k = 1; k < c.size(); ++k) {
        const std::vector<std::uint32_t>& at = joint_sets[b][k];
        std::size_t seg = 0;
        for (std::size_t i = 0; i < cv_count; ++i) {
          while (seg + 1 < at.size() && at[seg + 1] <= i && seg + 2 < at.size()) ++seg;
          glm::dvec3 shown;
          if (seg + 1 >= at.size()) {
            shown = glm::dvec3(carry[at[seg]] * rest_at(i));
          } else {
            const std::size_t lo = at[seg], hi = at[seg + 1];
            const double t = std::clamp(double(knots[i] - knots[lo]) / double(knots[hi] - knots[lo]), 0.0, 1.0);
            shown = glm::dvec3((1.0 - t) * (carry[lo] * rest_at(i)) + t * (carry[hi] * rest_at(i)));
          }
          c[k] = std::max(c[k], glm::distance(posed_at(i), shown));
        }
      }
    });
  }
  return cost;
}

// Joints per branch within the budget. Every branch that holds vertices or leaves (or
// whose descendants do) starts with its uncapped count; while that is too many, the step
// (one joint fewer on one branch) that costs least over the shot is taken. A step costs
// the largest error it leaves on the branch (its cost at its new count, or at a count it
// already had if that was higher) and on what rides on it: a branch without joints is
// carried where its parent is shown, so along a chain of riders the errors add up. At
// equal cost the thinner branch goes first (a still shot: the twigs), then the lower
// index. Trunks keep one joint. Joints along a branch thin out before the branch goes
// rigid, and go rigid before it rides on its parent, only as far as the shot allows.
std::vector<std::size_t> joint_counts(const Tree& rest, const TreeTopology& topo,
                                      const std::vector<std::uint8_t>& jointed,
                                      const std::vector<std::vector<double>>& costs,
                                      const SkinnedGltfOptions& options) {
  const std::size_t branch_count = rest.branches.size();
  const std::size_t limit = std::min<std::size_t>(options.max_joints, 65535);
  std::vector<std::size_t> count(branch_count, 0);
  std::size_t total = 0, floor = 0;
  for (std::size_t b = 0; b < branch_count; ++b)
    if (jointed[b]) {
      count[b] = uncapped_joint_count(rest.branches[b].cvs.size(), options.cvs_per_joint);
      total += count[b];
      floor += topo.parent_index[b] < 0;
    }
  if (total <= limit) return count;
  if (floor > limit)
    throw InvalidParameter("glb: the tree needs " + std::to_string(floor) + " joints even with one a trunk (limit " +
                           std::to_string(limit) + ")");
  struct Step {
    double cost;
    float radius;
    std::uint32_t branch;
    std::size_t count;  // the branch's count when the step was costed: older entries are stale
    bool operator>(const Step& o) const {
      if (cost != o.cost) return cost > o.cost;
      if (radius != o.radius) return radius > o.radius;
      return branch > o.branch;
    }
  };
  const auto parent = [&](std::uint32_t b) { return static_cast<std::uint32_t>(topo.parent_index[b]); };
  // own: the largest cost of a branch's CVs at the counts it has had (while it has joints).
  // riders: the most that what rides on it (no joints, on it or on its riders) adds to its
  // error: a rider is carried where its parent is shown, so their errors add up.
  std::vector<double> own(branch_count, 0.0), riders(branch_count, 0.0);
  const auto shown = [&](std::uint32_t b) {  // the error of b's CVs as carried now
    double extra = 0.0;
    for (; count[b] == 0; b = parent(b)) extra += costs[b][0];
    return own[b] + extra;
  };
  // The largest error on the branch and on what rides on it once it has one joint fewer.
  const auto step_cost = [&](std::uint32_t b) {
    if (count[b] >= 2) return std::max(own[b], costs[b][count[b] - 1]) + riders[b];
    return shown(parent(b)) + costs[b][0] + riders[b];
  };
  std::priority_queue<Step, std::vector<Step>, std::greater<Step>> steps;
  auto push = [&](std::uint32_t b) {
    const std::size_t lowest = topo.parent_index[b] < 0 ? 1 : 0;
    if (count[b] <= lowest) return;
    steps.push({step_cost(b), rest.branches[b].cvs.front().radius, b, count[b]});
  };
  for (std::uint32_t b = 0; b < branch_count; ++b)
    if (jointed[b]) {
      own[b] = costs[b][count[b]];
      push(b);
    }
  // Lazy: what a step costs only grows as other steps are taken, so an entry whose cost
  // has grown goes back with its new cost, and the cheapest up to date is taken.
  while (total > limit) {
    Step s = steps.top();
    steps.pop();
    if (s.count != count[s.branch]) continue;
    if (const double now = step_cost(s.branch); now > s.cost) {
      s.cost = now;
      steps.push(s);
      continue;
    }
    const std::uint32_t b = s.branch;
    --count[b];
    --total;
    if (count[b] > 0) {
      own[b] = std::max(own[b], costs[b][count[b]]);
    } else {
      double added = costs[b][0] + riders[b];
      for (std::uint32_t p = parent(b);; p = parent(p)) {
        riders[p] = std::max(riders[p], added);
        if (count[p] > 0) break;
        added = costs[p][0] + riders[p];
      }
    }
    push(b);
  }
  return count;
}

// The joints of every jointed branch, parents first, each chained to the one before it on
// its branch and a branch's first joint to its parent's joint at or below parent_u.
Skeleton build_skeleton(const Tree& rest, const std::vector<BranchCurve>& curves, const TreeTopology& topo,
                        const std::vector<std::size_t>& counts, int stride) {
  const std::size_t branch_count = rest.branches.size();
  Skeleton s;
  s.first_joint.assign(branch_count, 0);
  s.joint_us.resize(branch_count);
  s.parent = topo.parent_index;
  s.parent_u.resize(branch_count);
  for (std::size_t b = 0; b < branch_count; ++b) s.parent_u[b] = rest.branches[b].parent_u;
  for (std::uint32_t b : topo.order) {
    if (counts[b] == 0) continue;
    const BranchCurve& curve = curves[b];
    int parent =
        topo.parent_index[b] < 0
            ? -1
            : static_cast<int>(s.span(static_cast<std::size_t>(topo.parent_index[b]), rest.branches[b].parent_u).lo);
    s.first_joint[b] = static_cast<std::uint32_t>(s.joints.size());
    for (std::uint32_t cv : joint_cvs(curve.knots.size(), counts[b], stride)) {
      s.joints.push_back({b, curve.knots[cv], parent});
      s.joint_us[b].push_back(curve.knots[cv]);
      parent = static_cast<int>(s.joints.size() - 1);
    }
  }
  return s;
}

// Global joint transforms (glTF space) from the branch frames of `skeleton` at the joints.
// Every joint's entry is written, so `out` may be reused from frame to frame.
void joint_globals(const Skeleton& s, const SkeletonCurves& skeleton, const FrameOptions& frames_options,
                   std::vector<glm::dmat4>& out) {
  out.resize(s.size());
  tbb::parallel_for(std::size_t{0}, s.joint_us.size(), [&](std::size_t b) {
    if (s.joint_us[b].empty()) return;
    const auto frames = branch_frames(skeleton, static_cast<std::uint32_t>(b), s.joint_us[b], frames_options);
    for (std::size_t k = 0; k < frames.size(); ++k) out[s.first_joint[b] + k] = frame_transform(frames[k]);
  });
}

// Each joint's transform relative to its parent joint (or the skeleton root).
void joint_locals(const Skeleton& s, const std::vector<glm::dmat4>& globals, std::vector<glm::dmat4>& out) {
  out.resize(s.size());
  for (std::size_t j = 0; j < s.size(); ++j)
    out[j] = s.joints[j].parent < 0 ? globals[j]
                                    : rigid_inverse(globals[static_cast<std::size_t>(s.joints[j].parent)]) * globals[j];
}

struct RestTransforms {
  std::vector<glm::dmat4> global, local;
};

RestTransforms rest_transforms(const Skeleton& s, const SkinRig& rig, const SkinnedGltfOptions& options) {
  RestTransforms rest;
  joint_globals(s, rig.rest_skeleton, options.deform.frames, rest.global);
  joint_locals(s, rest.global, rest.local);
  return rest;
}

// Local joint transforms per pose, joint-major (joint j, frame f at j × frames + f); each
// rotation takes the sign nearer the previous frame's, so linear keys do not swing round.
struct JointTracks {
  std::size_t frames = 0;
  std::vector<glm::vec3> translations;
  std::vector<glm::vec4> rotations;
};

JointTracks joint_tracks(const Skeleton& s, const SkinRig& rig, const SkinnedAnimation& animation,
                         const SkinnedGltfOptions& options) {
  const std::size_t joint_count = s.size();
  const std::size_t frame_count = animation.poses.size();
  JointTracks tracks;
  tracks.frames = frame_count;
  tracks.translations.resize(joint_count * frame_count);
  tracks.rotations.resize(joint_count * frame_count);
  std::vector<glm::dmat4> global, local;
  for (std::size_t f = 0; f < frame_count; ++f) {
    throw_if_cancelled(options.progress);
    report_progress(options.progress, "glb", double(f) / double(std::max<std::size_t>(1, frame_count)));
    const SkeletonCurves posed = posed_skeleton(rig.rest, rig.rest_skeleton, animation.poses[f], options.deform.frames);
    joint_globals(s, posed, options.deform.frames, global);
    joint_locals(s, global, local);
    for (std::size_t j = 0; j < joint_count; ++j) {
      glm::dquat q = glm::normalize(glm::quat_cast(glm::dmat3(local[j])));
      if (f > 0) {
        const glm::vec4& prev = tracks.rotations[j * frame_count + f - 1];
        if (q.x * prev.x + q.y * prev.y + q.z * prev.z + q.w * prev.w < 0.0) q = -q;
      }
      tracks.translations[j * frame_count + f] = glm::vec3(local[j][3]);
      tracks.rotations[j * frame_count + f] = glm::vec4(float(q.x), float(q.y), float(q.z), float(q.w));
    }
  }
  return tracks;
}

// Up to four joints and their weights per vertex of the bound mesh.
struct VertexJoints {
  std::vector<std::array<std::uint16_t, 4>> joints;
  std::vector<glm::vec4> weights;
};

// One vertex: each curve influence split between the two joints around its u, the four
// largest joint weights kept and normalised.
void weigh_vertex(const SkinBinding& skin, const Skeleton& s, std::size_t v, std::array<std::uint16_t, 4>& joints,
                  glm::vec4& weights) {
  std::array<std::pair<std::uint32_t, float>, 2 * kMaxSkinInfluences> w{};
  int n = 0;
  auto add = [&](std::uint32_t joint, float weight) {
    if (!(weight > 0.0f)) return;
    for (int i = 0; i < n; ++i)
      if (w[i].first == joint) {
        w[i].second += weight;
        return;
      }
    w[n++] = {joint, weight};
  };
  for (std::uint32_t k = skin.influence_offsets[v]; k < skin.influence_offsets[v + 1]; ++k) {
    const SkinInfluence& in = skin.influences[k];
    const JointSpan span = s.span(in.branch, in.u);
    add(span.lo, in.weight * (1.0f - span.fraction));
    if (span.hi != span.lo) add(span.hi, in.weight * span.fraction);
  }
  // Largest weights first (ties: lower joint); insertion sort over at most eight entries.
  for (int i = 1; i < n; ++i)
    for (int k = i; k > 0; --k) {
      const auto &a = w[k], &prev = w[k - 1];
      if (!(a.second > prev.second || (a.second == prev.second && a.first < prev.first))) break;
      std::swap(w[k], w[k - 1]);
    }
  n = std::min(n, 4);
  float sum = 0.0f;
  for (int i = 0; i < n; ++i) sum += w[i].second;
  std::array<std::uint16_t, 4> j{0, 0, 0, 0};
  glm::vec4 out(0.0f);
  for (int i = 0; i < n; ++i) {
    j[i] = static_cast<std::uint16_t>(w[i].first);
    out[i] = w[i].second / sum;
  }
  joints = j;
  weights = out;
}

VertexJoints vertex_joints(const SkinBinding& skin, const Skeleton& s) {
  const std::size_t vertex_count = skin.vertex_count();
  VertexJoints out{std::vector<std::array<std::uint16_t, 4>>(vertex_count), std::vector<glm::vec4>(vertex_count)};
  tbb::parallel_for(std::size_t{0}, vertex_count,
                    [&](std::size_t v) { weigh_vertex(skin, s, v, out.joints[v], out.weights[v]); });
  return out;
}

// The bark: mesh 0, one primitive with JOINTS_0 and WEIGHTS_0. Vertices split where UVs or
// normals differ per corner (copies keep their original's skinning), unused ones dropped.
void add_bark(Builder& b, const SkinBinding& skin, const VertexJoints& skinning, const SkinnedGltfOptions& options) {
  const RenderMesh render = split_for_render(skin.mesh);
  const Mesh& split = render.mesh;
  const std::vector<std::uint32_t>& original = render.source;
  std::vector<glm::vec3> positions(split.positions.size());
  for (std::size_t v = 0; v < positions.size(); ++v) positions[v] = to_y_up(split.positions[v]);
  std::vector<std::array<std::uint16_t, 4>> joints_attr(positions.size());
  std::vector<glm::vec4> weights_attr(positions.size());
  for (std::size_t v = 0; v < positions.size(); ++v) {
    joints_attr[v] = skinning.joints[original[v]];
    weights_attr[v] = skinning.weights[original[v]];
  }

  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.material = b.material("bark", options.bark_color, 0.9, false);
  prim.attributes["POSITION"] = b.vec3(positions, TINYGLTF_TARGET_ARRAY_BUFFER, true);
  if (!split.normals.empty()) {
    std::vector<glm::vec3> n(split.normals.size());
    for (std::size_t v = 0; v < n.size(); ++v) n[v] = to_y_up(split.normals[v]);
    prim.attributes["NORMAL"] = b.vec3(gltf::unit_normals(n), TINYGLTF_TARGET_ARRAY_BUFFER, false);
  }
  if (!split.uvs.empty()) prim.attributes["TEXCOORD_0"] = b.uvs(split.uvs);
  prim.attributes["JOINTS_0"] =
      b.data(joints_attr, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["WEIGHTS_0"] =
      b.data(weights_attr, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.indices = b.indices(split.triangles);
  tinygltf::Mesh bark;
  bark.name = "bark";
  bark.primitives.push_back(prim);
  b.model().meshes.push_back(bark);
}

// Node index of the skeleton root and of joint 0 (joint j is node first_joint + j).
struct SkeletonNodes {
  int root = 0;
  int first_joint = 0;
};

// The scene: the bark's node (skin 0), then the skeleton root and one node per joint at
// its rest transform, each under its parent joint.
SkeletonNodes add_skeleton_nodes(Builder& b, const Tree& rest, const Skeleton& s, const RestTransforms& at_rest) {
  tinygltf::Node mesh_node;
  mesh_node.name = rest.style.species.empty() ? "tree" : rest.style.species;
  mesh_node.mesh = 0;
  mesh_node.skin = 0;
  const int mesh_node_index = b.node(mesh_node);
  tinygltf::Node root;
  root.name = "skeleton";
  SkeletonNodes nodes;
  nodes.root = b.node(root);
  b.model().scenes[0].nodes = {mesh_node_index, nodes.root};

  nodes.first_joint = static_cast<int>(b.model().nodes.size());
  for (std::size_t j = 0; j < s.size(); ++j) {
    tinygltf::Node n;
    n.name = "branch" + std::to_string(rest.branches[s.joints[j].branch].id) + "_j" +
             std::to_string(j - s.first_joint[s.joints[j].branch]);
    set_trs(n, at_rest.local[j]);
    b.node(n);
  }
  for (std::size_t j = 0; j < s.size(); ++j) {
    const int parent = s.joints[j].parent < 0 ? nodes.root : nodes.first_joint + s.joints[j].parent;
    b.model().nodes[static_cast<std::size_t>(parent)].children.push_back(nodes.first_joint + static_cast<int>(j));
  }
  return nodes;
}

// Skin 0 over the joint nodes, with the inverses of the rest transforms.
void add_skin(Builder& b, const SkeletonNodes& nodes, const RestTransforms& at_rest) {
  const std::size_t joint_count = at_rest.global.size();
  tinygltf::Skin gskin;
  gskin.name = "curves";
  gskin.skeleton = nodes.root;
  std::vector<glm::mat4> inverse_bind(joint_count);
  for (std::size_t j = 0; j < joint_count; ++j) {
    gskin.joints.push_back(nodes.first_joint + static_cast<int>(j));
    inverse_bind[j] = glm::mat4(rigid_inverse(at_rest.global[j]));
  }
  gskin.inverseBindMatrices = b.data(inverse_bind, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_MAT4, 0);
  b.model().skins.push_back(gskin);
}

// "sway": per joint a linear translation and a linear rotation sampler over the shared
// times, reading the joint's stretch of the two track views.
void add_animation(Builder& b, const SkinnedAnimation& animation, const JointTracks& tracks, std::size_t joint_count,
                   const SkeletonNodes& nodes) {
  const std::size_t frame_count = tracks.frames;
  if (frame_count == 0) return;
  std::vector<float> times(frame_count);
  for (std::size_t f = 0; f < frame_count; ++f) times[f] = static_cast<float>(animation.times[f]);
  const int input = b.data(times, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, 0, {double(times.front())},
                           {double(times.back())});
  const int tview = b.view(tracks.translations.data(), tracks.translations.size() * sizeof(glm::vec3), 0);
  const int rview = b.view(tracks.rotations.data(), tracks.rotations.size() * sizeof(glm::vec4), 0);
  tinygltf::Animation anim;
  anim.name = "sway";
  for (std::size_t j = 0; j < joint_count; ++j) {
    const int t = b.accessor(tview, j * frame_count * sizeof(glm::vec3), frame_count, TINYGLTF_COMPONENT_TYPE_FLOAT,
                             TINYGLTF_TYPE_VEC3);
    const int r = b.accessor(rview, j * frame_count * sizeof(glm::vec4), frame_count, TINYGLTF_COMPONENT_TYPE_FLOAT,
                             TINYGLTF_TYPE_VEC4);
    for (const auto& [output, path] : {std::pair{t, "translation"}, std::pair{r, "rotation"}}) {
      tinygltf::AnimationSampler sampler;
      sampler.input = input;
      sampler.output = output;
      sampler.interpolation = "LINEAR";
      anim.samplers.push_back(sampler);
      tinygltf::AnimationChannel channel;
      channel.sampler = static_cast<int>(anim.samplers.size() - 1);
      channel.target_node = nodes.first_joint + static_cast<int>(j);
      channel.target_path = path;
      anim.channels.push_back(channel);
    }
  }
  b.model().animations.push_back(anim);
}

// Per joint, the leaves it carries: those of its branch at or above its u.
std::vector<std::vector<std::uint32_t>> leaves_by_joint(const Tree& rest, const std::vector<std::int32_t>& leaf_branch,
                                                        const Skeleton& s) {
  std::vector<std::vector<std::uint32_t>> by_joint(s.size());
  for (std::uint32_t i = 0; i < rest.leaves.size(); ++i) {
    if (leaf_branch[i] < 0) continue;
    by_joint[s.span(static_cast<std::size_t>(leaf_branch[i]), rest.leaves[i].u).lo].push_back(i);
  }
  return by_joint;
}

// The leaves as a second primitive of the skinned mesh, at rest, every vertex of a leaf
// held by its joint alone (weight 1): plain skinning, which every importer plays, moves each
// leaf rigidly with its joint, as the instances under the joints do.
void add_skinned_leaves(Builder& b, const SkinRig& rig, const Mesh& leaf_prototype,
                        const std::vector<std::int32_t>& leaf_branch, const Skeleton& s,
                        const SkinnedGltfOptions& options) {
  const Tree& rest = rig.rest;
  const SkinPose rest_pose = make_skin_pose(rig, rest, options.deform);
  const std::vector<LeafInstance> placed = posed_leaves(rig, rest_pose, options.deform);
  const std::vector<std::vector<std::uint32_t>> by_joint = leaves_by_joint(rest, leaf_branch, s);
  std::vector<glm::vec3> positions, normals;
  std::vector<glm::vec2> uvs;
  std::vector<std::array<std::uint16_t, 4>> joints;
  std::vector<std::array<std::uint8_t, 4>> weights;  // normalised: 255 is a weight of 1
  std::vector<glm::uvec3> triangles;
  const bool has_normals = !leaf_prototype.normals.empty(), has_uvs = !leaf_prototype.uvs.empty();
  for (std::size_t j = 0; j < s.size(); ++j)
    for (std::uint32_t i : by_joint[j]) {
      const LeafInstance& leaf = placed[i];
      const auto first = static_cast<std::uint32_t>(positions.size());
      for (std::size_t v = 0; v < leaf_prototype.positions.size(); ++v) {
        positions.push_back(to_y_up(leaf.apply(leaf_prototype.positions[v])));
        if (has_normals) normals.push_back(to_y_up(leaf.rotation * leaf_prototype.normals[v]));
        if (has_uvs) uvs.push_back(leaf_prototype.uvs[v]);
        joints.push_back({static_cast<std::uint16_t>(j), 0, 0, 0});
        weights.push_back({255, 0, 0, 0});
      }
      for (const glm::uvec3& t : leaf_prototype.triangles) triangles.push_back(t + glm::uvec3(first));
    }
  if (triangles.empty()) return;
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.material = b.material("leaves", options.leaf_color, 0.7, true);
  prim.attributes["POSITION"] = b.vec3(positions, TINYGLTF_TARGET_ARRAY_BUFFER, true);
  if (has_normals) prim.attributes["NORMAL"] = b.vec3(gltf::unit_normals(normals), TINYGLTF_TARGET_ARRAY_BUFFER, false);
  if (has_uvs) prim.attributes["TEXCOORD_0"] = b.uvs(uvs);
  prim.attributes["JOINTS_0"] =
      b.data(joints, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
  const int weight_accessor =
      b.data(weights, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_VEC4, TINYGLTF_TARGET_ARRAY_BUFFER);
  b.model().accessors[static_cast<std::size_t>(weight_accessor)].normalized = true;
  prim.attributes["WEIGHTS_0"] = weight_accessor;
  prim.indices = b.indices(triangles);
  b.model().meshes[0].primitives.push_back(prim);
}

// Leaves grouped under the joint at or below their u; instance transforms in its space.
void add_leaves(Builder& b, const SkinRig& rig, const Mesh& leaf_prototype,
                const std::vector<std::int32_t>& leaf_branch, const Skeleton& s, const RestTransforms& at_rest,
                const SkeletonNodes& nodes, const SkinnedGltfOptions& options) {
  const Tree& rest = rig.rest;
  const SkinPose rest_pose = make_skin_pose(rig, rest, options.deform);
  const std::vector<LeafInstance> placed = posed_leaves(rig, rest_pose, options.deform);
  const std::vector<std::vector<std::uint32_t>> by_joint = leaves_by_joint(rest, leaf_branch, s);
  const int leaf_mesh_index = b.mesh("leaves", leaf_prototype, b.material("leaves", options.leaf_color, 0.7, true));

  for (std::size_t j = 0; j < s.size(); ++j) {
    if (by_joint[j].empty()) continue;
    const glm::dmat4 to_joint = rigid_inverse(at_rest.global[j]);
    std::vector<glm::vec3> translation, scale;
    std::vector<glm::vec4> rotation;
    for (std::uint32_t i : by_joint[j]) {
      const LeafInstance& leaf = placed[i];
      const glm::dmat4 world = kToYUp * glm::translate(glm::dmat4(1.0), glm::dvec3(leaf.position)) *
                               glm::dmat4(glm::mat4_cast(glm::dquat(leaf.rotation)));
      const glm::dmat4 local = to_joint * world;
      const glm::dquat q = glm::normalize(glm::quat_cast(glm::dmat3(local)));
      translation.emplace_back(local[3]);
      rotation.emplace_back(float(q.x), float(q.y), float(q.z), float(q.w));
      scale.emplace_back(leaf.scale);
    }
    tinygltf::Node n;
    n.name = "leaves_j" + std::to_string(j);
    n.mesh = leaf_mesh_index;
    b.instance(n, translation, rotation, scale);
    const int index = b.node(n);
    b.model().nodes[static_cast<std::size_t>(nodes.first_joint) + j].children.push_back(index);
  }
  b.use_extension("EXT_mesh_gpu_instancing");
}

}  // namespace

// The bark as a player shows each frame (its joints' keyed local transforms composed down
// the hierarchy, times the inverse bind matrices, blended by the weights; floats as
// written) against the deformation of the same pose.
void measure_player_error(const SkinBinding& skin, const SkinRig& rig, const SkinnedAnimation& animation,
                          const Skeleton& s, const RestTransforms& at_rest, const JointTracks& tracks,
                          const VertexJoints& skinning, const SkinnedGltfOptions& options, SkinnedGlbReport& report) {
  const std::size_t joint_count = s.size(), frames = tracks.frames;
  std::vector<glm::mat4> inverse_bind(joint_count);
  for (std::size_t j = 0; j < joint_count; ++j) inverse_bind[j] = glm::mat4(rigid_inverse(at_rest.global[j]));
  const std::size_t vertex_count = skin.vertex_count();
  std::vector<double> frame_max(frames, 0.0), frame_sum(frames, 0.0);
  std::vector<glm::mat4> global(joint_count), joint(joint_count);
  for (std::size_t f = 0; f < frames; ++f) {
    throw_if_cancelled(options.progress);
    for (std::size_t j = 0; j < joint_count; ++j) {
      const glm::vec3 t = tracks.translations[j * frames + f];
      const glm::vec4 q = tracks.rotations[j * frames + f];
      const glm::mat4 local = glm::translate(glm::mat4(1.0f), t) * glm::mat4_cast(glm::quat(q.w, q.x, q.y, q.z));
      const int parent = s.joints[j].parent;  // joints come after their parents
      global[j] = parent < 0 ? local : global[static_cast<std::size_t>(parent)] * local;
      joint[j] = global[j] * inverse_bind[j];
    }
    const Mesh expected =
        deformed_mesh(skin, rig, make_skin_pose(rig, animation.poses[f], options.deform), options.deform);
    // In fixed blocks, so the sum does not depend on how threads split the range.
    constexpr std::size_t kBlock = 4096;
    std::vector<double> block_sum((vertex_count + kBlock - 1) / kBlock, 0.0), block_max(block_sum.size(), 0.0);
    tbb::parallel_for(std::size_t{0}, block_sum.size(), [&](std::size_t blk) {
      for (std::size_t v = blk * kBlock; v < std::min(vertex_count, (blk + 1) * kBlock); ++v) {
        glm::mat4 blend(0.0f);
        for (int k = 0; k < 4; ++k) blend += skinning.weights[v][k] * joint[skinning.joints[v][k]];
        const glm::vec3 shown(blend * glm::vec4(to_y_up(skin.mesh.positions[v]), 1.0f));
        const double d = glm::distance(shown, to_y_up(expected.positions[v]));
        block_sum[blk] += d;
        block_max[blk] = std::max(block_max[blk], d);
      }
    });
    for (double b : block_max) frame_max[f] = std::max(frame_max[f], b);
    for (double b : block_sum) frame_sum[f] += b;
  }
  double sum = 0.0;
  for (std::size_t f = 0; f < frames; ++f) {
    report.max_error = std::max(report.max_error, frame_max[f]);
    sum += frame_sum[f];
  }
  report.mean_error = frames * vertex_count > 0 ? sum / double(frames * vertex_count) : 0.0;
}

SkinnedGlb make_skinned_glb(const SkinBinding& skin, const SkinRig& rig, const SkinnedAnimation& animation,
                            const Mesh& leaf_prototype, const SkinnedGltfOptions& options) {
  const Tree& rest = rig.rest;
  check_inputs(rest, animation, options);
  const bool with_leaves = !leaf_prototype.empty() && !rest.leaves.empty();
  const std::vector<std::int32_t> leaf_branch =
      with_leaves ? leaf_branches(rest, options) : std::vector<std::int32_t>(rest.leaves.size(), -1);

  const TreeTopology topo = build_topology(rest);
  const std::vector<std::uint8_t> jointed = jointed_branches(skin, topo, leaf_branch);
  std::size_t uncapped = 0;
  for (std::size_t b = 0; b < jointed.size(); ++b)
    if (jointed[b]) uncapped += uncapped_joint_count(rest.branches[b].cvs.size(), options.cvs_per_joint);
  // The costs are only needed, and only worth the posing, when the cap bites.
  const std::vector<std::vector<double>> costs = uncapped > std::min<std::size_t>(options.max_joints, 65535)
                                                     ? joint_count_costs(rig, topo, jointed, animation, options)
                                                     : std::vector<std::vector<double>>{};
  const std::vector<std::size_t> counts = joint_counts(rest, topo, jointed, costs, options);
  SkinnedGlbReport report;
  for (std::size_t b = 0; b < counts.size(); ++b) {
    if (!jointed[b]) continue;
    const std::size_t full = uncapped_joint_count(rest.branches[b].cvs.size(), options.cvs_per_joint);
    report.joints_uncapped += full;
    report.thinned_branches += counts[b] > 1 && counts[b] < full;
    report.rigid_branches += counts[b] == 1 && full > 1;
    report.branches_on_parent += counts[b] == 0;
  }
  const Skeleton skeleton = build_skeleton(rest, rig.rest_skeleton.curves, topo, counts, options.cvs_per_joint);
  const RestTransforms at_rest = rest_transforms(skeleton, rig, options);
  const JointTracks tracks = joint_tracks(skeleton, rig, animation, options);
  const VertexJoints skinning = vertex_joints(skin, skeleton);

  Builder b;
  add_bark(b, skin, skinning, options);
  const SkeletonNodes nodes = add_skeleton_nodes(b, rest, skeleton, at_rest);
  add_skin(b, nodes, at_rest);
  add_animation(b, animation, tracks, skeleton.size(), nodes);
  if (with_leaves && options.instanced_leaves)
    add_leaves(b, rig, leaf_prototype, leaf_branch, skeleton, at_rest, nodes, options);
  else if (with_leaves)
    add_skinned_leaves(b, rig, leaf_prototype, leaf_branch, skeleton, options);
  report.joints = skeleton.size();
  measure_player_error(skin, rig, animation, skeleton, at_rest, tracks, skinning, options, report);
  report_progress(options.progress, "glb", 1.0);
  return {b.encode_glb("skinned scene"), report};
}

std::vector<std::byte> encode_skinned_glb(const SkinBinding& skin, const SkinRig& rig,
                                          const SkinnedAnimation& animation, const Mesh& leaf_prototype,
                                          const SkinnedGltfOptions& options) {
  return make_skinned_glb(skin, rig, animation, leaf_prototype, options).bytes;
}

void write_skinned_glb(const std::filesystem::path& path, const SkinBinding& skin, const SkinRig& rig,
                       const SkinnedAnimation& animation, const Mesh& leaf_prototype,
                       const SkinnedGltfOptions& options) {
  write_file_atomically(path, encode_skinned_glb(skin, rig, animation, leaf_prototype, options));
}

}  // namespace treekit
