#include "treekit/tree/animation_quantize.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

constexpr double kHalfDiagonal = 0.8660254;  // √3/2: rounding three components by half a step
constexpr double kSmallest = 1e-3;           // a gain of at most 1000 per unit of bend
constexpr int kMaxWidening = 12;             // 2^12
constexpr int kMaxNarrowing = 20;            // 2^-20, for bends far outside the bound's assumptions

// Per branch, the most a bend error turns one of its segments, per unit of error, over the
// sampled frames: 1 / |s + b_i| for segment direction s (turned by the posed orientation)
// and its share b_i of the bend, at least 1. A bend leaning back along its branch makes
// the segments sensitive; one across it does not.
std::vector<double> turn_gains(const TreeAnimation& a, std::span<const AnimatedTree> trees,
                               const PoseOptions& pose_options, std::uint32_t stride, const Progress* progress) {
  const std::size_t per_frame = a.total_branches();
  const std::uint32_t samples = (a.frame_count + stride - 1) / stride;
  std::vector<std::vector<double>> per_sample(samples);
  PoseOptions pose = pose_options;
  pose.parallel = false;
  tbb::enumerable_thread_specific<PosedFrame> scratch;
  tbb::parallel_for(std::uint32_t{0}, samples, [&](std::uint32_t sample) {
    throw_if_cancelled(progress);
    const std::uint32_t f = sample * stride;
    PosedFrame& frame = scratch.local();
    std::vector<double>& gains = per_sample[sample];
    gains.assign(per_frame, 1.0);
    std::size_t offset = std::size_t(f) * per_frame, base = 0;
    for (const AnimatedTree& tree : trees) {
      const PoseRig& rig = *tree.rig;
      const std::span<const glm::vec3> bends = std::span(a.bends).subspan(offset, rig.branches.size());
      pose_with_bends(rig, bends, frame, pose);
      for (std::size_t b = 0; b < rig.branches.size(); ++b) {
        const BranchRig& branch = rig.branches[b];
        const float inv = branch.cv_count > 1 ? 1.0f / float(branch.cv_count - 1) : 0.0f;
        for (std::uint32_t i = 1; i < branch.cv_count; ++i) {
          const float w = float(i) * inv;
          const glm::vec3 d = frame.orientation[b] * rig.directions[branch.first_cv + i];
          const glm::vec3 share = (w * w) * bends[b];
          const double axial = glm::dot(share, d);
          double gain = 1.0 / std::max(double(glm::length(d + share)), kSmallest);
          // Past the exact limit the segment turns toward the bend's part across it, by an
          // angle that saturates: the direction of that part then steers it, 1 / |across|.
          const double across = glm::length(share - float(axial) * d);
          if (1.0 + axial <= across * std::tan(double(pose.bend.exact_turn_limit)))
            gain = std::max(gain, 1.0 / std::max(across, kSmallest));
          gains[base + b] = std::max(gains[base + b], gain);
        }
      }
      offset += rig.branches.size();
      base += rig.branches.size();
    }
  });
  std::vector<double> gains(per_frame, 1.0);
  for (const std::vector<double>& g : per_sample)
    for (std::size_t b = 0; b < per_frame; ++b) gains[b] = std::max(gains[b], g[b]);
  return gains;
}

// The guaranteed step of every branch of one rig (see the header), given its turn gains.
void guaranteed_steps(const PoseRig& rig, double max_error, std::span<const double> gains, std::span<double> steps) {
  std::vector<double> reach(rig.branches.size());
  for (std::size_t b = 0; b < rig.branches.size(); ++b) reach[b] = rig.branches[b].length;
  for (auto it = rig.order.rbegin(); it != rig.order.rend(); ++it) {
    const BranchRig& branch = rig.branches[*it];
    if (branch.parent >= 0) {
      const auto p = static_cast<std::size_t>(branch.parent);
      reach[p] = std::max(reach[p], double(rig.branches[p].length) + reach[*it]);
    }
  }
  const double depth = std::max<double>(1.0, double(rig.generation_offsets.size()) - 1.0);
  for (std::size_t b = 0; b < rig.branches.size(); ++b)
    steps[b] = max_error / (gains[b] * kHalfDiagonal * depth * std::max(reach[b], 1.0e-6));
}

struct Measured {
  double max_error = 0.0, mean_error = 0.0;
};

// Bends rounded to `steps` (as float steps, floored so no branch needs more than
// kMaxBendSteps of them).
void round_bends(const TreeAnimation& a, std::span<const float> steps, std::vector<glm::vec3>& out) {
  const std::size_t per_frame = a.total_branches();
  out.resize(a.bends.size());
  for (std::size_t i = 0; i < a.bends.size(); ++i) {
    const float step = steps[i % per_frame];
    for (int c = 0; c < 3; ++c)
      out[i][c] = static_cast<float>(double(std::llround(double(a.bends[i][c]) / double(step))) * double(step));
  }
}

// The posing error of `rounded` against the animation's own bends, over every frame.
Measured measure(const TreeAnimation& a, std::span<const AnimatedTree> trees, const std::vector<glm::vec3>& rounded,
                 const QuantizeOptions& options, std::uint32_t stride = 1) {
  const std::size_t per_frame = a.total_branches();
  std::vector<double> frame_max(a.frame_count), frame_sum(a.frame_count);
  std::vector<std::size_t> frame_cvs(a.frame_count);
  PoseOptions pose = options.pose;
  pose.parallel = false;
  struct Frames {
    PosedFrame exact, quantised;
  };
  tbb::enumerable_thread_specific<Frames> scratch;
  tbb::parallel_for(std::uint32_t{0}, a.frame_count, [&](std::uint32_t f) {
    if (f % stride != 0) return;
    throw_if_cancelled(options.progress);
    Frames& s = scratch.local();
    std::size_t offset = std::size_t(f) * per_frame;
    double worst = 0.0, sum = 0.0;
    std::size_t cvs = 0;
    for (const AnimatedTree& tree : trees) {
      const std::size_t n = tree.rig->branches.size();
      pose_with_bends(*tree.rig, std::span(a.bends).subspan(offset, n), s.exact, pose);
      pose_with_bends(*tree.rig, std::span(rounded).subspan(offset, n), s.quantised, pose);
      for (std::size_t v = 0; v < s.exact.cvs.size(); ++v) {
        const double d = glm::distance(glm::dvec3(s.exact.cvs[v].position), glm::dvec3(s.quantised.cvs[v].position));
        worst = std::max(worst, d);
        sum += d;
      }
      cvs += s.exact.cvs.size();
      offset += n;
    }
    frame_max[f] = worst;
    frame_sum[f] = sum;
    frame_cvs[f] = cvs;
  });
  Measured m;
  double sum = 0.0;
  std::size_t count = 0;
  for (std::uint32_t f = 0; f < a.frame_count; ++f) {
    m.max_error = std::max(m.max_error, frame_max[f]);
    sum += frame_sum[f];
    count += frame_cvs[f];
  }
  m.mean_error = count > 0 ? sum / double(count) : 0.0;
  return m;
}

}  // namespace

QuantizeReport quantize_animation(TreeAnimation& a, std::span<const AnimatedTree> trees,
                                  const QuantizeOptions& options) {
  if (!(options.max_error > 0.0) || !std::isfinite(options.max_error))
    throw InvalidParameter("max_error: must be a positive distance in metres (" + std::to_string(options.max_error) +
                           ")");
  if (a.half_floats) throw InvalidParameter("max_error: a half-float cache cannot be quantised as well");
  if (trees.size() != a.trees.size())
    throw InvalidParameter("quantise: " + std::to_string(trees.size()) + " trees for a cache of " +
                           std::to_string(a.trees.size()));
  for (std::size_t k = 0; k < trees.size(); ++k)
    if (!trees[k].rig || trees[k].rig->branches.size() != a.trees[k].branch_count)
      throw InvalidParameter("quantise: tree " + std::to_string(k) + " does not have the cache's " +
                             std::to_string(a.trees[k].branch_count) + " branches");
  const std::size_t per_frame = a.total_branches();
  // The search measures a sample of about 48 frames; what is kept is measured on all.
  const std::uint32_t stride = std::max<std::uint32_t>(1, a.frame_count / 48);
  report_progress(options.progress, "quantise", 0.0);
  const std::vector<double> gains = turn_gains(a, trees, options.pose, 1, options.progress);
  std::vector<double> base(per_frame);
  std::size_t offset = 0;
  for (const AnimatedTree& tree : trees) {
    const std::size_t n = tree.rig->branches.size();
    guaranteed_steps(*tree.rig, options.max_error, std::span(gains).subspan(offset, n),
                     std::span(base).subspan(offset, n));
    offset += n;
  }
  std::vector<float> largest(per_frame, 0.0f);
  for (std::size_t i = 0; i < a.bends.size(); ++i)
    for (int c = 0; c < 3; ++c) largest[i % per_frame] = std::max(largest[i % per_frame], std::abs(a.bends[i][c]));

  // Each branch's generation (hierarchy depth), whose steps are widened together.
  std::vector<int> generation(per_frame, 0);
  int generations = 1;
  offset = 0;
  for (const AnimatedTree& tree : trees) {
    const PoseRig& rig = *tree.rig;
    for (std::size_t g = 0; g + 1 < rig.generation_offsets.size(); ++g)
      for (std::uint32_t i = rig.generation_offsets[g]; i < rig.generation_offsets[g + 1]; ++i)
        generation[offset + rig.order[i]] = static_cast<int>(g);
    generations = std::max(generations, static_cast<int>(rig.generation_offsets.size()) - 1);
    offset += rig.branches.size();
  }

  std::vector<float> steps(per_frame);
  std::vector<glm::vec3> rounded;
  std::vector<int> exponents(static_cast<std::size_t>(generations), 0);
  auto round_at = [&](const std::vector<int>& e) {
    for (std::size_t b = 0; b < per_frame; ++b)
      steps[b] = std::max(static_cast<float>(std::ldexp(base[b], e[static_cast<std::size_t>(generation[b])])),
                          static_cast<float>(double(largest[b]) / kMaxBendSteps));
    round_bends(a, steps, rounded);
  };
  auto passes = [&](const std::vector<int>& e, std::uint32_t every, Measured& m) {
    round_at(e);
    m = measure(a, trees, rounded, options, every);
    return m.max_error <= options.max_error;
  };
  Measured m;
  // Narrower everywhere should the bound not hold for these bends.
  while (!passes(exponents, stride, m)) {
    for (int& e : exponents) --e;
    if (exponents[0] < -kMaxNarrowing)
      throw InvalidParameter("max_error: " + std::to_string(options.max_error) +
                             " m cannot be kept by quantising these bends (the finest steps still move a CV by " +
                             std::to_string(m.max_error) + " m)");
  }
  // Then each generation as wide as it goes with the others fixed, the deepest (the most
  // branches, and the most local errors) first; a binary search, assuming the error grows
  // with the step.
  for (int g = generations - 1; g >= 0; --g) {
    std::vector<int> trial = exponents;
    int lo = exponents[static_cast<std::size_t>(g)], hi = lo + kMaxWidening + 1;
    while (hi - lo > 1) {
      const int mid = (lo + hi) / 2;
      trial[static_cast<std::size_t>(g)] = mid;
      (passes(trial, stride, m) ? lo : hi) = mid;
    }
    exponents[static_cast<std::size_t>(g)] = lo;
    report_progress(options.progress, "quantise", double(generations - g) / double(generations + 1));
  }
  // Verified on every frame, narrowed until it holds.
  while (!passes(exponents, 1, m)) {
    for (int& e : exponents) --e;
    if (exponents[0] < -kMaxNarrowing)
      throw InvalidParameter("max_error: " + std::to_string(options.max_error) + " m cannot be kept by quantising");
  }
  a.bends = std::move(rounded);
  a.steps = std::move(steps);
  report_progress(options.progress, "quantise", 1.0);
  QuantizeReport report{.max_error = m.max_error, .mean_error = m.mean_error, .widening = {}};
  for (int e : exponents) report.widening.push_back(std::ldexp(1.0, e));
  return report;
}

}  // namespace treekit
