#include "treekit/tree/prune.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace treekit {

float shape_ratio(int shape, float ratio, const WeberPennParams& params) {
  const float pi = std::numbers::pi_v<float>;
  switch (shape) {
    case 0:  // conical; Arbaro drops the paper's floor so that larches and firs come to a point
      return params.semantics == SpeciesSemantics::Arbaro ? ratio : 0.2f + 0.8f * ratio;
    case 1:
      return 0.2f + 0.8f * std::sin(pi * ratio);  // spherical
    case 2:
      return 0.2f + 0.8f * std::sin(0.5f * pi * ratio);  // hemispherical
    case 3:
      return 1.0f;  // cylindrical
    case 4:
      return 0.5f + 0.5f * ratio;  // tapered cylindrical
    case 5:
      return ratio <= 0.7f ? ratio / 0.7f : (1.0f - ratio) / 0.3f;  // flame
    case 6:
      return 1.0f - 0.8f * ratio;  // inverse conical
    case 7:
      return ratio <= 0.7f ? 0.5f + 0.5f * ratio / 0.7f  // tend flame
                           : 0.5f + 0.5f * (1.0f - ratio) / 0.3f;
    case 8: {  // envelope
      if (ratio < 0.0f || ratio > 1.0f) return 0.0f;
      const float peak = params.prune_width_peak;
      if (ratio < 1.0f - peak) return std::pow(ratio / (1.0f - peak), params.prune_power_high);
      return std::pow((1.0f - ratio) / peak, params.prune_power_low);
    }
    default:
      return 1.0f;
  }
}

bool inside_envelope(const WeberPennParams& params, const PruningEnvelope& envelope, glm::vec3 point) {
  const glm::vec3 d = point - envelope.base;
  const float scale = envelope.tree_scale;
  const float ratio = (scale - d.z) / (scale * (1.0f - params.base_size));
  const float half_width = params.prune_width * scale * shape_ratio(8, ratio, params);
  return std::sqrt(d.x * d.x + d.y * d.y) < half_width;
}

float pruned_length(float full_length, float prune_ratio, const std::function<bool(float)>& fits,
                    const PruneSearchOptions& options) {
  if (prune_ratio <= 0.0f || full_length <= 0.0f || fits(full_length)) return full_length;
  // Invariant: `inside` fits (0 stands for "nothing does"), `outside` does not.
  float inside = 0.0f, outside = full_length;
  for (int i = 0; i < options.iterations; ++i) {
    const float mid = 0.5f * (inside + outside);
    if (fits(mid))
      inside = mid;
    else
      outside = mid;
  }
  if (prune_ratio >= 1.0f) return inside;  // exactly the length that was tested
  return full_length - (full_length - inside) * prune_ratio;
}

}  // namespace treekit
