#pragma once
// Quantising an animation cache: every bend component becomes a whole number of a step
// chosen per branch, so the file (animation.h, version 3) stores small integers predicted
// from the frames before, deflated, instead of floats. The error it causes is bounded and
// measured in metres of posed curve, not in bend units.
//
// Steps. A bend error δb turns a segment of its branch by at most κ|δb|, κ = 1 / |s + b_i|
// for the segment's direction s and its share b_i of the bend (the exact bend formula), or
// 1 / |b_i across s| past the exact limit, where the part across steers the saturated turn;
// taken per branch as its largest over the frames (at most 1000).
// That moves every CV of the branch and of its subtree by at most κ|δb| times the branch's
// reach: the longest path, in rest length, from its base to a CV it carries. Rounding a
// component moves it by half a step, |δb| ≤ √3/2 · step; errors add up along a chain of at
// most D branches (the hierarchy's depth), so
//     step_b = max_error / (κ_b · √3/2 · D · reach_b)
// keeps every CV of every frame within max_error of the float pose, when the bends stay in
// the range the gain assumes. The bound is then checked, not assumed: posing a sample of
// the frames with the rounded bends, the steps are narrowed (by halves, everywhere) until it
// holds, then each generation's widened by the largest power of two (up to 2^12 more) that
// keeps it, the deepest first; what is kept is verified on every frame.

#include <span>
#include <vector>

#include "treekit/tree/animation.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/progress.h"

namespace treekit {

struct QuantizeOptions {
  // Largest distance, metres, from any posed CV of any frame to its place in the float
  // cache's pose.
  double max_error = 1.0e-3;
  PoseOptions pose;  // how the cache is posed (accumulate and bend settings)
  const Progress* progress = nullptr;
};

struct QuantizeReport {
  double max_error = 0.0;   // measured: the largest CV distance over every frame, metres
  double mean_error = 0.0;  // over every CV of every frame
  // Per generation (hierarchy depth 0, 1, ...): its steps over the guaranteed ones, a power
  // of two.
  std::vector<double> widening;
};

// Quantises `animation` in place (sets its steps and rounds every bend). `trees` are the
// cache's trees, in its order (their rigs pose the frames). Throws InvalidParameter for a
// max_error that is not positive and finite, a half-float cache or trees that do not match;
// Cancelled through the progress.
QuantizeReport quantize_animation(TreeAnimation& animation, std::span<const AnimatedTree> trees,
                                  const QuantizeOptions& options = {});

}  // namespace treekit
