#include "treekit/tree/pose_rig.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <utility>

#include <glm/geometric.hpp>

#include "treekit/tree/curve.h"

namespace treekit {
namespace {

// Weights of the CVs in the curve's position and derivative at u: curve.cpp's Hermite
// spline with Bessel derivatives is linear in the CV positions for fixed knots, so each
// is a fixed combination of at most four neighbouring CVs.
struct Stencil {
  std::vector<float> position;
  std::vector<float> derivative;
};

Stencil curve_stencil(const BranchCurve& curve, float u) {
  const std::size_t n = curve.knots.size();
  const auto& k = curve.knots;
  // Derivative at CV i as dense weights over CVs.
  auto secant = [&](std::size_t j, double scale, std::vector<double>& w) {
    const double h = k[j + 1] - k[j];
    if (h <= 0.0) return;
    w[j + 1] += scale / h;
    w[j] -= scale / h;
  };
  auto derivative = [&](std::size_t i) {
    std::vector<double> w(n, 0.0);
    auto interior = [&](std::size_t m, double scale, std::vector<double>& out) {
      const double h0 = k[m] - k[m - 1], h1 = k[m + 1] - k[m], sum = h0 + h1;
      if (sum <= 0.0) return;
      secant(m - 1, scale * h1 / sum, out);
      secant(m, scale * h0 / sum, out);
    };
    if (n == 2) {
      secant(0, 1.0, w);
    } else if (i == 0) {
      secant(0, 2.0, w);
      interior(1, -1.0, w);
    } else if (i == n - 1) {
      secant(n - 2, 2.0, w);
      interior(n - 2, -1.0, w);
    } else {
      interior(i, 1.0, w);
    }
    return w;
  };

  u = std::clamp(u, 0.0f, 1.0f);
  const std::size_t seg = segment_at(curve, u);
  const float k0 = k[seg], h = k[seg + 1] - k0;
  const float s = h > 0.0f ? std::clamp((u - k0) / h, 0.0f, 1.0f) : 0.0f;
  const double s2 = double(s) * s, s3 = s2 * s;
  const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
  const double d00 = 6 * s2 - 6 * s, d10 = 3 * s2 - 4 * s + 1, d01 = -6 * s2 + 6 * s, d11 = 3 * s2 - 2 * s;
  const std::vector<double> m0 = derivative(seg), m1 = derivative(seg + 1);
  Stencil st{std::vector<float>(n, 0.0f), std::vector<float>(n, 0.0f)};
  for (std::size_t j = 0; j < n; ++j) {
    const double pj0 = j == seg ? 1.0 : 0.0, pj1 = j == seg + 1 ? 1.0 : 0.0;
    st.position[j] = static_cast<float>(h00 * pj0 + h10 * h * m0[j] + h01 * pj1 + h11 * h * m1[j]);
    const double dps = d00 * pj0 + d10 * h * m0[j] + d01 * pj1 + d11 * h * m1[j];
    st.derivative[j] = static_cast<float>(h > 0.0f ? dps / h : (pj1 - pj0));
  }
  return st;
}

// Spreads the low 10 bits of v to every third bit.
std::uint32_t spread_bits(std::uint32_t v) {
  v &= 0x3FFu;
  v = (v | (v << 16)) & 0x030000FFu;
  v = (v | (v << 8)) & 0x0300F00Fu;
  v = (v | (v << 4)) & 0x030C30C3u;
  v = (v | (v << 2)) & 0x09249249u;
  return v;
}

std::vector<std::uint32_t> tip_order(const std::vector<BranchRig>& branches) {
  constexpr float kCell = 0.5f;  // metres; the finest wind noise cell is a few metres
  glm::vec3 lo(std::numeric_limits<float>::max());
  for (const BranchRig& b : branches) lo = glm::min(lo, b.rest_tip);
  std::vector<std::pair<std::uint32_t, std::uint32_t>> keyed(branches.size());
  for (std::size_t b = 0; b < branches.size(); ++b) {
    std::uint32_t key = 0;
    for (int a = 0; a < 3; ++a) {
      const float cell = std::floor((branches[b].rest_tip[a] - lo[a]) / kCell);
      key |= spread_bits(static_cast<std::uint32_t>(std::clamp(cell, 0.0f, 1023.0f))) << a;
    }
    keyed[b] = {key, static_cast<std::uint32_t>(b)};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::uint32_t> order(branches.size());
  for (std::size_t k = 0; k < keyed.size(); ++k) order[k] = keyed[k].second;
  return order;
}

}  // namespace

PoseRig make_pose_rig(const Tree& tree) {
  const TreeTopology topo = build_topology(tree);
  const std::size_t nb = tree.branches.size();
  PoseRig rig;
  rig.branches.resize(nb);
  rig.order = topo.order;
  const std::size_t ncv = total_cvs(tree);
  rig.rest_cvs.reserve(ncv);
  rig.directions.assign(ncv, glm::vec3(0.0f));
  rig.lengths.assign(ncv, 0.0f);

  for (std::size_t b = 0; b < nb; ++b) {
    const Branch& branch = tree.branches[b];
    BranchRig& r = rig.branches[b];
    r.id = branch.id;
    r.level = branch.level;
    r.parent = topo.parent_index[b];
    r.first_cv = static_cast<std::uint32_t>(rig.rest_cvs.size());
    r.cv_count = static_cast<std::uint32_t>(branch.cvs.size());
    rig.rest_cvs.insert(rig.rest_cvs.end(), branch.cvs.begin(), branch.cvs.end());
    for (std::size_t i = 1; i < branch.cvs.size(); ++i) {
      const glm::vec3 seg = branch.cvs[i].position - branch.cvs[i - 1].position;
      const float len = glm::length(seg);
      rig.lengths[r.first_cv + i] = len;
      rig.directions[r.first_cv + i] = len > 0.0f ? seg / len : glm::vec3(0.0f, 0.0f, 1.0f);
      r.length += len;
    }
    if (!branch.cvs.empty()) {
      r.base_radius = branch.cvs.front().radius;
      r.rest_tip = branch.cvs.back().position;
      for (const ControlVertex& cv : branch.cvs) r.max_radius = std::max(r.max_radius, cv.radius);
    }
  }

  for (std::size_t b = 0; b < nb; ++b) {
    BranchRig& r = rig.branches[b];
    if (r.parent < 0) continue;
    const Branch& parent = tree.branches[static_cast<std::size_t>(r.parent)];
    const BranchRig& pr = rig.branches[static_cast<std::size_t>(r.parent)];
    const BranchCurve curve = make_curve(parent.cvs);
    const Stencil st = curve_stencil(curve, tree.branches[b].parent_u);
    std::size_t lo = st.position.size(), hi = 0;
    for (std::size_t j = 0; j < st.position.size(); ++j)
      if (st.position[j] != 0.0f || st.derivative[j] != 0.0f) {
        lo = std::min(lo, j);
        hi = j + 1;
      }
    if (lo >= hi) lo = 0, hi = 1;
    assert(hi - lo <= 4);
    r.attach_first = pr.first_cv + static_cast<std::uint32_t>(lo);
    r.attach_count = static_cast<std::uint32_t>(hi - lo);
    for (std::size_t j = lo; j < hi; ++j) {
      r.attach_position[j - lo] = st.position[j];
      r.attach_tangent[j - lo] = st.derivative[j];
    }
    r.rest_parent_tangent = evaluate(curve, tree.branches[b].parent_u).tangent;
  }

  // Generations: the breadth-first order visits every depth before the next one.
  std::vector<std::uint32_t> depth(nb, 0);
  rig.generation_offsets.push_back(0);
  for (std::size_t k = 0; k < rig.order.size(); ++k) {
    const std::uint32_t b = rig.order[k];
    const std::int32_t p = rig.branches[b].parent;
    depth[b] = p < 0 ? 0 : depth[static_cast<std::size_t>(p)] + 1;
    if (k > 0 && depth[b] != depth[rig.order[k - 1]]) {
      assert(depth[b] == depth[rig.order[k - 1]] + 1);
      rig.generation_offsets.push_back(static_cast<std::uint32_t>(k));
    }
  }
  rig.generation_offsets.push_back(static_cast<std::uint32_t>(rig.order.size()));
  rig.segments.resize(ncv);
  for (std::size_t k = 0; k < ncv; ++k) rig.segments[k] = glm::vec4(rig.directions[k], rig.lengths[k]);
  rig.tip_order = tip_order(rig.branches);
  return rig;
}

}  // namespace treekit
