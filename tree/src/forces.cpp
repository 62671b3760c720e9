#include "treekit/tree/forces.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>

#include "treekit/tree/errors.h"
#include "treekit/tree/interpolation.h"
#include "treekit/tree/value_noise.h"

namespace treekit {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::uint64_t mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Uniform in [0, 1) from a hash.
float unit_from(std::uint64_t h) { return static_cast<float>(h >> 40) * (1.0f / 16777216.0f); }

struct WindFrame {
  glm::vec3 along, across, up;
};

WindFrame wind_frame(glm::vec3 direction) {
  WindFrame f;
  f.along = direction;
  const glm::vec3 z(0.0f, 0.0f, 1.0f);
  glm::vec3 across = glm::cross(z, direction);
  if (glm::dot(across, across) < 1e-8f) across = glm::vec3(0.0f, 1.0f, 0.0f);
  f.across = glm::normalize(across);
  f.up = glm::cross(f.along, f.across);
  return f;
}

// Lattice of one noise layer: along-wind coordinate advected with the mean wind, two
// cross-wind coordinates, and time. With a loop period the along-wind and time axes are
// made periodic with whole numbers of cells, so the layer repeats exactly after the period.
NoiseLattice layer_lattice(const WindField& w, double loop, float length, float width, float time_scale,
                           std::uint64_t seed) {
  NoiseLattice lat;
  lat.seed = seed;
  lat.cell = {length, width, width, time_scale};
  if (loop > 0.0) {
    if (w.speed > 0.0f) {
      const double travel = double(w.speed) * loop;
      const std::int64_t cells = std::max<std::int64_t>(1, std::llround(travel / length));
      lat.cell[0] = travel / double(cells);
      lat.period[0] = cells;
    }
    const std::int64_t steps = std::max<std::int64_t>(1, std::llround(loop / time_scale));
    lat.cell[3] = loop / double(steps);
    lat.period[3] = steps;
  }
  return lat;
}

struct WindSampler {
  const ForceField& field;
  WindFrame frame;
  NoiseLattice gusts, turbulence;

  explicit WindSampler(const ForceField& f)
      : field(f),
        frame(wind_frame(f.wind.direction)),
        gusts(layer_lattice(f.wind, f.loop_period, f.wind.gust_length, f.wind.gust_width, f.wind.gust_time,
                            mix64(f.seed * 2ull + 1))),
        turbulence(layer_lattice(f.wind, f.loop_period, f.wind.turbulence_length, f.wind.turbulence_length,
                                 f.wind.turbulence_time, mix64(f.seed * 2ull + 2))) {}

  struct Caches {
    NoiseCellCache gusts, turbulence;
  };

  glm::vec3 velocity(glm::vec3 x, double t, Caches* caches = nullptr) const {
    const WindField& w = field.wind;
    if (w.speed <= 0.0f) return glm::vec3(0.0f);
    const std::array<double, 4> q = {double(glm::dot(x, frame.along)) - double(w.speed) * t,
                                     double(glm::dot(x, frame.across)), double(glm::dot(x, frame.up)), t};
    const glm::vec3 g = value_noise(gusts, q, caches ? &caches->gusts : nullptr);
    const glm::vec3 n = value_noise(turbulence, q, caches ? &caches->turbulence : nullptr);
    const float along = 1.0f + w.gust_strength * g.x + w.turbulence * n.x;
    return w.speed * (along * frame.along + w.turbulence * (n.y * frame.across + 0.5f * n.z * frame.up));
  }
};

float level_scale(const BranchResponse& r, std::uint8_t level) {
  if (r.level_scale.empty()) return 1.0f;
  return r.level_scale[std::min<std::size_t>(level, r.level_scale.size() - 1)];
}

double wrap_time(double t, double period) {
  if (period <= 0.0) return t;
  const double m = std::fmod(t, period);
  return m < 0.0 ? m + period : m;
}

bool selected(const BranchSelection& s, const BranchRig& b, glm::vec3 tip_world) {
  if (std::find(s.ids.begin(), s.ids.end(), b.id) != s.ids.end()) return true;
  if (s.has_sphere) {
    const glm::vec3 d = tip_world - s.sphere_center;
    if (glm::dot(d, d) <= s.sphere_radius * s.sphere_radius) return true;
  }
  if (s.has_box && glm::all(glm::greaterThanEqual(tip_world, s.box_min)) &&
      glm::all(glm::lessThanEqual(tip_world, s.box_max)))
    return true;
  return false;
}

// The steady-state amplitude of a damped oscillator driven at frequency ratio r, relative
// to its peak at resonance.
float relative_response(float r, float zeta) {
  const float a = 1.0f - r * r, b = 2.0f * zeta * r;
  return 2.0f * zeta / std::sqrt(a * a + b * b);
}

}  // namespace

glm::vec3 wind_velocity(const ForceField& field, glm::vec3 world_point, double time) {
  return WindSampler(field).velocity(world_point, wrap_time(time, field.loop_period));
}

float wind_flexibility(const BranchRig& b, const BranchResponse& r, float scale) {
  const float radius = std::max(b.base_radius * scale, r.min_radius);
  const float slenderness = (b.length * scale) / radius;
  return r.wind_coefficient * std::pow(slenderness, r.slenderness_exponent) * level_scale(r, b.level);
}

float point_flexibility(const BranchRig& b, const BranchResponse& r, float scale) {
  const float radius = std::max(b.base_radius * scale, r.min_radius);
  const float length = b.length * scale;
  const float r2 = radius * radius;
  return 2.0f * length * length / (std::numbers::pi_v<float> * r.wood_modulus * r2 * r2) * level_scale(r, b.level);
}

float natural_frequency(const BranchRig& b, const BranchResponse& r, float scale) {
  const float length = std::max(b.length * scale, 1e-4f);
  return std::clamp(r.frequency_scale / length, r.min_frequency, r.max_frequency);
}

namespace {

// The sway's random numbers: per tree (field and placement seeds), per branch (its id),
// per partial.
std::uint64_t sway_tree_seed(const ForceField& field, const SampleOptions& options) {
  return mix64((std::uint64_t(field.seed) << 32) ^ options.seed);
}
std::uint64_t branch_sway_hash(std::uint64_t tree_seed, std::uint32_t id) {
  return mix64(tree_seed ^ (std::uint64_t(id) * 0x100000001B3ull));
}
float sway_base_frequency(const BranchRig& b, const BranchResponse& r, float scale, std::uint64_t h) {
  return natural_frequency(b, r, scale) * (0.9f + 0.2f * unit_from(h));
}
float partial_phase(std::uint64_t h, int k) { return unit_from(mix64(h + std::uint64_t(k) + 1)); }

}  // namespace

SwayPartial main_sway(const BranchRig& branch, const ForceField& field, const SampleOptions& options) {
  const std::uint64_t h = branch_sway_hash(sway_tree_seed(field, options), branch.id);
  double f = sway_base_frequency(branch, field.response, options.placement.scale, h);
  if (field.loop_period > 0.0) f = std::max(1.0, std::round(f * field.loop_period)) / field.loop_period;
  return {static_cast<float>(f), partial_phase(h, 0)};
}

void sample_bends(const PoseRig& rig, const ForceField& field, double time, std::span<glm::vec3> bends,
                  const SampleOptions& options) {
  const std::size_t nb = rig.branches.size();
  const WindSampler wind(field);
  const double t = wrap_time(time, field.loop_period);
  const Placement& pl = options.placement;
  const glm::quat to_local = glm::conjugate(pl.rotation);
  const std::uint64_t tree_seed = sway_tree_seed(field, options);

  // Keyed forces are the same for every branch at t: evaluate them once.
  std::vector<glm::vec3> key_forces(field.keyed.size());
  for (std::size_t k = 0; k < field.keyed.size(); ++k) {
    const KeyedForce& kf = field.keyed[k];
    key_forces[k] = interpolate_keys(
        kf.keys.size(), [&](std::size_t i) { return kf.keys[i].time; }, [&](std::size_t i) { return kf.keys[i].force; },
        t, kf.interpolation);
  }

  const WindField& w = field.wind;
  const float zeta = std::max(w.damping_ratio, 1e-3f);
  // Partials of the sway: along the wind at resonance, across it just below and above.
  constexpr std::array<float, 3> kRatio = {1.0f, 0.83f, 1.21f};
  std::array<float, 3> gain{};
  for (int k = 0; k < 3; ++k) gain[k] = relative_response(kRatio[k], zeta);

  auto one = [&](std::size_t bi, WindSampler::Caches& caches) {
    const BranchRig& b = rig.branches[bi];
    const glm::vec3 tip = pl.translation + pl.rotation * (pl.scale * b.rest_tip);
    glm::vec3 bend(0.0f);
    if (w.speed > 0.0f) {
      const glm::vec3 v = wind.velocity(tip, t, &caches);
      const float speed = glm::length(v);
      const float flex = wind_flexibility(b, field.response, pl.scale);
      bend += flex * speed * v;
      if (w.sway > 0.0f) {
        const std::uint64_t h = branch_sway_hash(tree_seed, b.id);
        const float f0 = sway_base_frequency(b, field.response, pl.scale, h);
        const glm::vec3 dirs[3] = {wind.frame.along, wind.frame.across, wind.frame.up};
        glm::vec3 sway(0.0f);
        for (int k = 0; k < 3; ++k) {
          double f = double(f0) * kRatio[k];
          if (field.loop_period > 0.0) f = std::max(1.0, std::round(f * field.loop_period)) / field.loop_period;
          // The cycle count f t is reduced to its fraction in double, so long times keep
          // their precision; the sine itself is float.
          const double cycles = f * t + double(partial_phase(h, k));
          const float s = std::sin(static_cast<float>(kTwoPi * (cycles - std::floor(cycles))));
          sway += (gain[k] * s) * dirs[k];
        }
        bend += (flex * speed * speed * w.sway) * sway;
      }
    }
    if (!field.keyed.empty()) {
      const float flex = point_flexibility(b, field.response, pl.scale);
      for (std::size_t k = 0; k < field.keyed.size(); ++k)
        if (selected(field.keyed[k].select, b, tip)) bend += flex * key_forces[k];
    }
    bends[bi] = sanitize_bend(to_local * bend);
  };
  // Visited by where their tips are, so the noise's cell cache mostly hits.
  const bool by_tip = rig.tip_order.size() == nb;
  auto branch_at = [&](std::size_t k) { return by_tip ? rig.tip_order[k] : k; };
  if (options.parallel && nb > 256) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb, 128), [&](const tbb::blocked_range<std::size_t>& r) {
      WindSampler::Caches caches;
      for (std::size_t k = r.begin(); k < r.end(); ++k) one(branch_at(k), caches);
    });
  } else {
    WindSampler::Caches caches;
    for (std::size_t k = 0; k < nb; ++k) one(branch_at(k), caches);
  }
}

std::vector<glm::vec3> sample_bends(const PoseRig& rig, const ForceField& field, double time,
                                    const SampleOptions& options) {
  std::vector<glm::vec3> bends(rig.branches.size());
  sample_bends(rig, field, time, bends, options);
  return bends;
}

std::vector<Collider> colliders_at(const ForceField& field, double time, const Placement& pl) {
  const double t = wrap_time(time, field.loop_period);
  const glm::quat to_local = glm::conjugate(pl.rotation);
  const float inv_scale = 1.0f / pl.scale;
  auto local = [&](glm::vec3 p) { return inv_scale * (to_local * (p - pl.translation)); };
  std::vector<Collider> out;
  out.reserve(field.colliders.size());
  for (const MovingCollider& c : field.colliders) {
    const glm::vec3 at = interpolate_keys(
        c.path.size(), [&](std::size_t i) { return c.path[i].time; }, [&](std::size_t i) { return c.path[i].position; },
        t, c.interpolation);
    out.push_back({local(at + c.segment_a), local(at + c.segment_b), c.radius * inv_scale});
  }
  return out;
}

}  // namespace treekit
