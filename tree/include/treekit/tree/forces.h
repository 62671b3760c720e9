#pragma once
// Force fields, described in one JSON file (docs/forces.md), and their sampling into one
// bend vector per branch at a time t. Everything is a pure function of (field, tree,
// placement, t): nothing is integrated over time, so any frame can be computed alone.
//
// - Wind: a mean velocity, gusts and turbulence as value noise advected with the mean wind
//   (frozen turbulence, slowly evolving), so gust fronts travel across a forest and
//   neighbouring trees are not in lock-step. The drag load |v| v at a branch's tip bends it
//   by its wind flexibility; on top, each branch sways at its own natural frequency
//   (thick, long limbs slowly, twigs fast) with the steady-state response of a damped
//   oscillator, evaluated analytically as a sum of sines.
// - Keyed forces: force keys over time (newtons at the tip) on branches chosen by id or
//   by region, interpolated with Catmull–Rom or smoothstep.
// - Colliders: spheres and capsules moving along keyed paths; posing refines the bends of
//   the branches they touch so CVs stay outside (pose.h).
// - An optional loop period makes every part exactly periodic in t.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>

#include "treekit/tree/bend.h"
#include "treekit/tree/collider.h"
#include "treekit/tree/interpolation.h"
#include "treekit/tree/pose_rig.h"

namespace treekit {

struct WindField {
  glm::vec3 direction{1.0f, 0.0f, 0.0f};  // unit after parsing
  float speed = 0.0f;                     // mean speed, m/s
  float gust_strength = 0.4f;             // gust speed amplitude relative to the mean
  float gust_length = 25.0f;              // along-wind size of a gust, m
  float gust_width = 40.0f;               // cross-wind size of a gust, m
  float gust_time = 8.0f;                 // how long a gust pattern lives while it travels, s
  float turbulence = 0.25f;               // random velocity amplitude relative to the mean
  float turbulence_length = 3.0f;         // m
  float turbulence_time = 1.5f;           // s
  float sway = 0.35f;                     // resonant sway amplitude relative to the steady bend
  float damping_ratio = 0.15f;            // of each branch's oscillator
};

// How a branch of length L and base radius r answers loads.
// Wind: bend = wind_coefficient (L/r)^slenderness_exponent |v| v, sampled at the tip. A bare
// cantilever under a uniform drag load would give the exponent 3 (tip slope
// ∝ ρ C_d v² (L/r)³ / E); leaves and taper shift the load towards the base and stiffen
// slender twigs relative to that, and 1.5 spreads the response over a tree the way trees
// are seen to move (6 m/s: a 20 m trunk about 1°, twigs about 20°).
// Keyed forces: a point load F (newtons) at the tip of a wooden cantilever,
// bend = 2 F L² / (π E r⁴).
// Natural frequency f = frequency_scale / L: the cantilever law f ∝ r / L² for branches
// that taper self-similarly (r ∝ L), with the mass a branch carries folded into the
// constant (a 6 m trunk sways at 0.4 Hz, a 0.5 m twig flutters at 5 Hz), clamped to
// [min_frequency, max_frequency].
// Every flexibility is multiplied by level_scale[level] (the last entry repeats).
struct BranchResponse {
  float wind_coefficient = 2.5e-6f;  // s²/m²
  float slenderness_exponent = 1.5f;
  float wood_modulus = 1.0e10f;  // Pa
  std::vector<float> level_scale{1.0f};
  float frequency_scale = 2.4f;  // Hz m
  float min_frequency = 0.1f;    // Hz
  float max_frequency = 12.0f;   // Hz
  float min_radius = 1.0e-4f;    // radii below this count as this (m)
};

struct BranchSelection {
  std::vector<std::uint32_t> ids;
  bool has_sphere = false;
  glm::vec3 sphere_center{0.0f};
  float sphere_radius = 0.0f;
  bool has_box = false;
  glm::vec3 box_min{0.0f};
  glm::vec3 box_max{0.0f};
};

struct ForceKey {
  double time = 0.0;
  glm::vec3 force{0.0f};  // N
};

struct KeyedForce {
  BranchSelection select;
  std::vector<ForceKey> keys;  // strictly increasing times
  Interpolation interpolation = Interpolation::CatmullRom;
};

struct PathKey {
  double time = 0.0;
  glm::vec3 position{0.0f};
};

// A sphere (segment_a == segment_b) or capsule whose core segment is offset by the path
// position at t.
struct MovingCollider {
  float radius = 0.0f;
  glm::vec3 segment_a{0.0f};
  glm::vec3 segment_b{0.0f};
  std::vector<PathKey> path;  // strictly increasing times
  Interpolation interpolation = Interpolation::CatmullRom;
};

struct ForceField {
  WindField wind;
  BranchResponse response;
  std::vector<KeyedForce> keyed;
  std::vector<MovingCollider> colliders;
  double loop_period = 0.0;  // > 0: everything repeats with this period, s
  std::uint32_t seed = 1;
  BendOptions bend;
  CollisionOptions collision;
};

// Throws FileError "<source>: <field>: <problem>" on unknown fields or types, numbers that
// are not finite, negative speeds or sizes, and keys or paths whose times do not increase.
ForceField forces_from_json(std::string_view text, std::string_view source = "<memory>");
ForceField read_forces(const std::filesystem::path& path);

// Where a tree stands: world = translation + rotation * (scale * local).
struct Placement {
  glm::vec3 translation{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
  float scale = 1.0f;
};

struct SampleOptions {
  Placement placement;
  std::uint32_t seed = 0;  // per tree: decorrelates the sway phases of identical trees
  bool parallel = true;
};

// Wind velocity at a world point and time (m/s).
glm::vec3 wind_velocity(const ForceField& field, glm::vec3 world_point, double time);

float wind_flexibility(const BranchRig& branch, const BranchResponse& response, float scale = 1.0f);
float point_flexibility(const BranchRig& branch, const BranchResponse& response, float scale = 1.0f);
float natural_frequency(const BranchRig& branch, const BranchResponse& response, float scale = 1.0f);

// The along-wind partial of a branch's resonant sway in sample_bends: its bend along the
// wind is the steady flex |v| v plus a term proportional to
// sin(2π (frequency t + phase)). What a wind shader needs to sway a branch in step with
// treekit's own breeze (wind_data.h exports it per branch).
struct SwayPartial {
  float frequency = 0.0f;  // Hz
  float phase = 0.0f;      // cycles, in [0, 1)
};
SwayPartial main_sway(const BranchRig& branch, const ForceField& field, const SampleOptions& options = {});

// One bend vector per branch (storage order), in the tree's own frame, from the field
// sampled at each branch's rest tip. Colliders are not included: see colliders_at.
void sample_bends(const PoseRig& rig, const ForceField& field, double time, std::span<glm::vec3> bends,
                  const SampleOptions& options = {});
std::vector<glm::vec3> sample_bends(const PoseRig& rig, const ForceField& field, double time,
                                    const SampleOptions& options = {});

// The colliders at time t in the tree's own frame (for PoseOptions::colliders).
std::vector<Collider> colliders_at(const ForceField& field, double time, const Placement& placement = {});

}  // namespace treekit
