#include "treekit/skin_deform.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <string>
#include <unordered_map>

#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <tbb/parallel_for.h>

#include "treekit/errors.h"

namespace treekit {
namespace {

glm::dmat3 frame_matrix(const CurveFrame& f) {
  return glm::dmat3(glm::dvec3(f.normal), glm::dvec3(f.binormal), glm::dvec3(f.tangent));
}

// Blended, normalised dual quaternion of a vertex's terms (signs aligned with the first
// term so that q and -q, the same rotation, do not cancel).
inline DualQuaternion blend_terms(const SkinRig::Term* terms, std::uint32_t count, const DualQuaternion* motion) {
  const DualQuaternion& first = motion[terms[0].sample];
  float r0 = 0, r1 = 0, r2 = 0, r3 = 0, d0 = 0, d1 = 0, d2 = 0, d3 = 0;
  for (std::uint32_t k = 0; k < count; ++k) {
    const DualQuaternion& q = motion[terms[k].sample];
    const float dot = q.real[0] * first.real[0] + q.real[1] * first.real[1] + q.real[2] * first.real[2] +
                      q.real[3] * first.real[3];
    const float w = dot < 0.0f ? -terms[k].weight : terms[k].weight;
    r0 += w * q.real[0];
    r1 += w * q.real[1];
    r2 += w * q.real[2];
    r3 += w * q.real[3];
    d0 += w * q.dual[0];
    d1 += w * q.dual[1];
    d2 += w * q.dual[2];
    d3 += w * q.dual[3];
  }
  const float inv = 1.0f / std::sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3);
  DualQuaternion out;
  out.real[0] = r0 * inv;
  out.real[1] = r1 * inv;
  out.real[2] = r2 * inv;
  out.real[3] = r3 * inv;
  out.dual[0] = d0 * inv;
  out.dual[1] = d1 * inv;
  out.dual[2] = d2 * inv;
  out.dual[3] = d3 * inv;
  return out;
}

}  // namespace

DualQuaternion make_dual_quaternion(const glm::dquat& rotation, const glm::dvec3& t) {
  const glm::dquat r = glm::normalize(rotation);
  // dual = 1/2 (t, 0) * r
  const glm::dquat tq(0.0, t.x, t.y, t.z);
  const glm::dquat d = 0.5 * (tq * r);
  DualQuaternion q;
  q.real[0] = float(r.x);
  q.real[1] = float(r.y);
  q.real[2] = float(r.z);
  q.real[3] = float(r.w);
  q.dual[0] = float(d.x);
  q.dual[1] = float(d.y);
  q.dual[2] = float(d.z);
  q.dual[3] = float(d.w);
  return q;
}

glm::vec3 transform_direction(const DualQuaternion& q, glm::vec3 p) {
  const glm::vec3 rv(q.real[0], q.real[1], q.real[2]);
  const float rw = q.real[3];
  return p + 2.0f * glm::cross(rv, glm::cross(rv, p) + rw * p);
}

glm::vec3 transform_point(const DualQuaternion& q, glm::vec3 p) {
  const glm::vec3 rv(q.real[0], q.real[1], q.real[2]);
  const glm::vec3 dv(q.dual[0], q.dual[1], q.dual[2]);
  const float rw = q.real[3], dw = q.dual[3];
  const glm::vec3 translation = 2.0f * (rw * dv - dw * rv + glm::cross(rv, dv));
  return transform_direction(q, p) + translation;
}

SkinRig make_skin_rig(const SkinBinding& skin, const Tree& rest, const SkinDeformOptions& options) {
  const std::uint32_t checksum = skin_tree_checksum(rest);
  if (skin.branch_count != rest.branches.size() || skin.tree_checksum != checksum) {
    char message[256];
    std::snprintf(message, sizeof message,
                  "the skin was bound to another tree (tree checksum %08x, %u branches; this tree: %08x, %zu "
                  "branches)",
                  skin.tree_checksum, skin.branch_count, checksum, rest.branches.size());
    throw InvalidParameter(message);
  }
  const std::size_t vertex_count = skin.vertex_count();
  if (skin.influence_offsets.size() != vertex_count + 1)
    throw InvalidParameter("skin: influence offsets do not match the vertex count");

  SkinRig rig;
  rig.rest = rest;
  rig.sampling = sample_skeleton(rest, options.sampling);
  rig.rest_skeleton = rest_skeleton(rest, options.frames);
  rig.rest_frames = skeleton_frames(rig.rest_skeleton, rig.sampling, options.frames);

  // Two terms per influence (the samples around u), one where u falls on a sample.
  rig.vertices.resize(vertex_count);
  std::vector<std::uint32_t> term_counts(vertex_count);
  std::vector<SkinRig::Term> scratch(skin.influences.size() * 2);
  tbb::parallel_for(std::size_t{0}, vertex_count, [&](std::size_t v) {
    std::uint32_t n = 0;
    SkinRig::Term* out = scratch.data() + 2 * skin.influence_offsets[v];
    for (std::uint32_t k = skin.influence_offsets[v]; k < skin.influence_offsets[v + 1]; ++k) {
      const SkinInfluence& in = skin.influences[k];
      const SampleInterval at = locate_sample(rig.sampling, rig.rest_skeleton.curves[in.branch], in.branch, in.u);
      out[n++] = {at.sample, in.weight * (1.0f - at.fraction)};
      if (at.fraction > 0.0f) out[n++] = {at.sample + 1, in.weight * at.fraction};
    }
    term_counts[v] = n;
  });
  std::uint32_t total = 0;
  for (std::size_t v = 0; v < vertex_count; ++v) {
    rig.vertices[v].first_term = total;
    rig.vertices[v].term_count = term_counts[v];
    rig.vertices[v].position = skin.mesh.positions[v];
    rig.vertices[v].normal = skin.mesh.normals.empty() ? glm::vec3(0.0f) : skin.mesh.normals[v];
    total += term_counts[v];
  }
  rig.terms.resize(total);
  tbb::parallel_for(std::size_t{0}, vertex_count, [&](std::size_t v) {
    std::copy_n(scratch.data() + 2 * skin.influence_offsets[v], term_counts[v],
                rig.terms.data() + rig.vertices[v].first_term);
  });
  return rig;
}

SkinPose make_skin_pose(const SkinRig& rig, const Tree& posed, const SkinDeformOptions& options) {
  SkinPose pose;
  pose.skeleton = posed_skeleton(rig.rest, rig.rest_skeleton, posed, options.frames);
  const std::vector<CurveFrame> frames = skeleton_frames(pose.skeleton, rig.sampling, options.frames);
  pose.sample_motion.resize(frames.size());
  tbb::parallel_for(std::size_t{0}, frames.size(), [&](std::size_t s) {
    const CurveFrame &r = rig.rest_frames[s], &p = frames[s];
    const glm::dmat3 rotation = frame_matrix(p) * glm::transpose(frame_matrix(r));
    const glm::dvec3 translation = glm::dvec3(p.position) - rotation * glm::dvec3(r.position);
    pose.sample_motion[s] = make_dual_quaternion(glm::quat_cast(rotation), translation);
  });
  return pose;
}

DualQuaternion vertex_motion(const SkinRig& rig, const SkinPose& pose, std::size_t vertex) {
  const SkinRig::Vertex& v = rig.vertices[vertex];
  return blend_terms(rig.terms.data() + v.first_term, v.term_count, pose.sample_motion.data());
}

void deform_skin(const SkinRig& rig, const SkinPose& pose, std::span<glm::vec3> positions,
                 std::span<glm::vec3> normals, const SkinDeformOptions& options) {
  const std::size_t n = rig.vertices.size();
  if (positions.size() != n || (!normals.empty() && normals.size() != n))
    throw InvalidParameter("deform: output spans must have one entry per vertex");
  if (pose.sample_motion.size() != rig.sampling.sample_count())
    throw InvalidParameter("deform: the pose was made for another rig");
  const SkinRig::Vertex* vertices = rig.vertices.data();
  const SkinRig::Term* terms = rig.terms.data();
  const DualQuaternion* motion = pose.sample_motion.data();
  const bool with_normals = !normals.empty();
  // Blocks of vertices: the gather and blend per vertex, then everything else over
  // structure-of-arrays that the compiler turns into packed arithmetic (the same IEEE
  // operations per vertex either way, so results do not depend on blocking or threads).
  auto run = [&](std::size_t begin, std::size_t end) {
    constexpr std::size_t kBlock = 64;
    alignas(32) float r[4][kBlock], d[4][kBlock], p[3][kBlock], nrm[3][kBlock];
    for (std::size_t block = begin; block < end; block += kBlock) {
      const std::size_t count = std::min(kBlock, end - block);
      for (std::size_t k = 0; k < count; ++k) {
        const SkinRig::Vertex& v = vertices[block + k];
        const SkinRig::Term* t = terms + v.first_term;
        const DualQuaternion& first = motion[t[0].sample];
        float b[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        for (std::uint32_t j = 0; j < v.term_count; ++j) {
          const DualQuaternion& q = motion[t[j].sample];
          const float dot = q.real[0] * first.real[0] + q.real[1] * first.real[1] + q.real[2] * first.real[2] +
                            q.real[3] * first.real[3];
          const float w = dot < 0.0f ? -t[j].weight : t[j].weight;
          for (int c = 0; c < 4; ++c) {
            b[c] += w * q.real[c];
            b[4 + c] += w * q.dual[c];
          }
        }
        for (int c = 0; c < 4; ++c) {
          r[c][k] = b[c];
          d[c][k] = b[4 + c];
        }
        for (int c = 0; c < 3; ++c) {
          p[c][k] = v.position[c];
          nrm[c][k] = v.normal[c];
        }
      }
      for (std::size_t k = 0; k < count; ++k) {
        const float inv = 1.0f / std::sqrt(r[0][k] * r[0][k] + r[1][k] * r[1][k] + r[2][k] * r[2][k] + r[3][k] * r[3][k]);
        const float x = r[0][k] * inv, y = r[1][k] * inv, z = r[2][k] * inv, w = r[3][k] * inv;
        const float dx = d[0][k] * inv, dy = d[1][k] * inv, dz = d[2][k] * inv, dw = d[3][k] * inv;
        const float xx = x * x, yy = y * y, zz = z * z, xy = x * y, xz = x * z, yz = y * z, wx = w * x, wy = w * y,
                    wz = w * z;
        const float m0 = 1.0f - 2.0f * (yy + zz), m1 = 2.0f * (xy - wz), m2 = 2.0f * (xz + wy);
        const float m3 = 2.0f * (xy + wz), m4 = 1.0f - 2.0f * (xx + zz), m5 = 2.0f * (yz - wx);
        const float m6 = 2.0f * (xz - wy), m7 = 2.0f * (yz + wx), m8 = 1.0f - 2.0f * (xx + yy);
        const float tx = 2.0f * (w * dx - dw * x + (y * dz - z * dy));
        const float ty = 2.0f * (w * dy - dw * y + (z * dx - x * dz));
        const float tz = 2.0f * (w * dz - dw * z + (x * dy - y * dx));
        const float px = p[0][k], py = p[1][k], pz = p[2][k];
        const float nx = nrm[0][k], ny = nrm[1][k], nz = nrm[2][k];
        p[0][k] = m0 * px + m1 * py + m2 * pz + tx;
        p[1][k] = m3 * px + m4 * py + m5 * pz + ty;
        p[2][k] = m6 * px + m7 * py + m8 * pz + tz;
        nrm[0][k] = m0 * nx + m1 * ny + m2 * nz;
        nrm[1][k] = m3 * nx + m4 * ny + m5 * nz;
        nrm[2][k] = m6 * nx + m7 * ny + m8 * nz;
      }
      for (std::size_t k = 0; k < count; ++k) positions[block + k] = {p[0][k], p[1][k], p[2][k]};
      if (with_normals)
        for (std::size_t k = 0; k < count; ++k) normals[block + k] = {nrm[0][k], nrm[1][k], nrm[2][k]};
    }
  };
  if (options.parallel) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) { run(range.begin(), range.end()); });
  } else {
    run(0, n);
  }
}

Mesh deformed_mesh(const SkinBinding& skin, const SkinRig& rig, const SkinPose& pose, const SkinDeformOptions& options) {
  Mesh mesh;
  mesh.triangles = skin.mesh.triangles;
  mesh.uvs = skin.mesh.uvs;
  mesh.positions.resize(skin.mesh.positions.size());
  if (!skin.mesh.normals.empty()) mesh.normals.resize(skin.mesh.normals.size());
  deform_skin(rig, pose, mesh.positions, mesh.normals, options);
  return mesh;
}

std::vector<LeafInstance> posed_leaves(const SkinRig& rig, const SkinPose& pose, const SkinDeformOptions& options) {
  const Tree& rest = rig.rest;
  std::vector<LeafInstance> out(rest.leaves.size());
  // Leaves grouped by branch: one frame evaluation per branch.
  std::vector<std::vector<std::uint32_t>> by_branch(rest.branches.size());
  std::unordered_map<std::uint32_t, std::size_t> index_of;
  for (std::size_t b = 0; b < rest.branches.size(); ++b) index_of.emplace(rest.branches[b].id, b);
  for (std::uint32_t i = 0; i < rest.leaves.size(); ++i) {
    const auto found = index_of.find(rest.leaves[i].branch);
    if (found == index_of.end())
      throw InvalidTree("leaf " + std::to_string(i) + ": branch id " + std::to_string(rest.leaves[i].branch) +
                        " does not exist");
    by_branch[found->second].push_back(i);
  }
  tbb::parallel_for(std::size_t{0}, by_branch.size(), [&](std::size_t b) {
    const auto& leaves = by_branch[b];
    if (leaves.empty()) return;
    std::vector<float> us(leaves.size());
    for (std::size_t k = 0; k < leaves.size(); ++k) us[k] = rest.leaves[leaves[k]].u;
    const auto frames = branch_frames(pose.skeleton, static_cast<std::uint32_t>(b), us, options.frames);
    for (std::size_t k = 0; k < leaves.size(); ++k) {
      const CurveFrame& f = frames[k];
      const Leaf& leaf = rest.leaves[leaves[k]];
      const glm::quat frame = glm::quat_cast(glm::mat3(f.normal, f.binormal, f.tangent));
      out[leaves[k]] = {leaves[k], f.position, glm::normalize(frame * leaf.orientation), leaf.scale};
    }
  });
  return out;
}

}  // namespace treekit
