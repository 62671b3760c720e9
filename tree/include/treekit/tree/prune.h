#pragma once
// Weber–Penn pruning: the tree must fit an envelope of revolution about the trunk's base,
// of half-width `PruneWidth · Scale · ShapeRatio(8, ratio)` at height z, with
// ratio = (Scale − z) / (Scale · (1 − BaseSize)). A stem that leaves it is shortened.

#include <functional>

#include <glm/vec3.hpp>

#include "treekit/tree/species_params.h"

namespace treekit {

// The paper's ShapeRatio(shape, ratio) for shapes 0..8, ratio in [0, 1] (8 is the pruning
// envelope, shaped by PruneWidthPeak, PrunePowerLow and PrunePowerHigh). Shape 0 is r under
// Arbaro semantics (params.semantics).
float shape_ratio(int shape, float ratio, const WeberPennParams& params);

struct PruningEnvelope {
  glm::vec3 base{0.0f};     // the trunk's base point
  float tree_scale = 1.0f;  // the tree's actual Scale (Scale ± ScaleV) for this seed
};

// True when `point` lies strictly inside the envelope.
bool inside_envelope(const WeberPennParams& params, const PruningEnvelope& envelope, glm::vec3 point);

struct PruneSearchOptions {
  int iterations = 14;  // bisection steps: the length is found to full_length / 2^iterations
};

// The length a stem keeps: bisection finds the longest length (within the search's
// resolution) for which `fits(length)` holds, and the result is blended with the full
// length by PruneRatio: full − (full − fitted) · PruneRatio. Returns 0 when no positive
// length fits and PruneRatio is 1 (the stem is removed).
float pruned_length(float full_length, float prune_ratio, const std::function<bool(float)>& fits,
                    const PruneSearchOptions& options = {});

}  // namespace treekit
