#include "treekit/tree/weber_penn.h"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/prune.h"

namespace treekit {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;
// Stems shorter than this (metres), or than this fraction of the plant's Scale, are not
// grown: they would be invisible, and their CVs would crowd into float rounding. The
// fraction keeps the knots small plants grow their heads from (a rush's 0.8 mm node).
constexpr float kMinStemLength = 1e-3f;
constexpr float kMinStemLengthOfScale = 1e-3f;
// Interior CVs keep at least this fraction of the stem's radius (periodic-sphere taper
// reaches zero between spheres; a tube needs a positive radius there).
constexpr float kMinRadiusFraction = 1e-3f;
// A stem that keeps splitting stops doing so at this many pieces (guards against
// exponential growth from large nSegSplits with many segments).
constexpr std::size_t kMaxPiecesPerStem = 2048;
// The most CVs a periodic-sphere taper adds to one stem.
constexpr int kMaxTaperSamples = 512;

float radians(float degrees) { return degrees * (kPi / 180.0f); }

// The radius at u straight between the CVs around it. Growth caps a child's radius by its
// parent's there, as it always has: the curve's own radius (a C1 cubic, for the meshes)
// would change what the parameters grow.
float linear_radius(const BranchCurve& curve, float u) {
  const std::size_t seg = segment_at(curve, u);
  const float k0 = curve.knots[seg], h = curve.knots[seg + 1] - k0;
  const float s = h > 0.0f ? std::clamp((u - k0) / h, 0.0f, 1.0f) : 0.0f;
  return curve.radii[seg] + s * (curve.radii[seg + 1] - curve.radii[seg]);
}
float degrees(float radians) { return radians * (180.0f / kPi); }

// ---- random numbers -------------------------------------------------------------------------

// SplitMix64: a fixed generator (the standard distributions differ between libraries).
class Random {
 public:
  explicit Random(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1).
  float uniform() { return static_cast<float>(static_cast<double>(next() >> 11) * 0x1.0p-53); }
  // Uniform in [-range, range): the paper's "X ± XV".
  float variation(float range) { return (2.0f * uniform() - 1.0f) * range; }
  // An integer whose expected value is `expected` (>= 0).
  int stochastic_round(float expected) {
    const float u = uniform();
    return expected > 0.0f ? static_cast<int>(std::floor(expected + u)) : 0;
  }

 private:
  std::uint64_t state_;
};

// An independent seed for sub-stream `stream` of `seed`: every stem derives its own seeds,
// so nothing depends on the order stems are grown in.
std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed ^ (stream * 0xD6E8FEB86659FD93ull + 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Seed streams of one stem.
enum Stream : std::uint64_t {
  kTraceStream = 1,
  kChildStream = 2,
  kLeafStream = 3,
  kPieceStream = 100,
  kChildSeedStream = 1u << 20
};

glm::vec3 rotate(glm::vec3 v, glm::vec3 unit_axis, float angle) {
  const float c = std::cos(angle), s = std::sin(angle);
  return v * c + glm::cross(unit_axis, v) * s + unit_axis * (glm::dot(unit_axis, v) * (1.0f - c));
}

// ---- stems ----------------------------------------------------------------------------------

// The turtle's orientation: the heading (local z) and the axis the stem curves about (local x).
struct Turtle {
  glm::vec3 heading{0.0f, 0.0f, 1.0f};
  glm::vec3 bend_axis{1.0f, 0.0f, 0.0f};

  void turn(glm::vec3 unit_axis, float angle) {
    heading = glm::normalize(rotate(heading, unit_axis, angle));
    bend_axis = rotate(bend_axis, unit_axis, angle);
    bend_axis = glm::normalize(bend_axis - glm::dot(bend_axis, heading) * heading);
  }
};

// Everything a parent decides about a child stem before the child is grown.
struct StemSpec {
  int level = 0;
  glm::vec3 origin{0.0f};
  Turtle turtle;
  float length = 0.0f;         // before pruning
  float length_max = 1.0f;     // the child's nLength ± nLengthV draw (branch count, leaf size)
  float offset = 0.0f;         // along the parent stem
  float parent_length = 0.0f;  // 0 for a trunk
  float parent_radius = 0.0f;  // the parent stem's base radius
  float radius_cap = std::numeric_limits<float>::max();  // parent radius at the attachment
  float trunk_radius = 0.0f;                             // level 0 only: r0
  std::uint64_t seed = 0;
  std::int32_t parent_branch = kNoParent;
  float parent_u = 0.0f;
};

float stem_base_radius(const WeberPennParams& p, const StemSpec& spec, float length) {
  if (spec.level == 0) return spec.trunk_radius;
  const float r = spec.parent_radius * std::pow(length / spec.parent_length, p.ratio_power);
  return std::min(r, spec.radius_cap);
}

// One piece of a stem between splits, as the turtle traced it.
struct TracedPiece {
  int parent_piece = -1;          // -1: the stem's own start
  int first_segment = 0;          // its first segment's index along the stem
  std::vector<glm::vec3> points;  // start, then one point per segment end
};

struct TraceState {
  Turtle turtle;
  int segment = 0;
  float split_correction = 0.0f;  // degrees per segment turning a split stem back
  float split_error = 0.0f;       // fractional clones carried to later segments
};

struct HelixShape {
  float pitch_angle = 0.0f;  // angle between the stem and the helix axis, radians
  float phase = 0.0f;
  float step = 0.0f;  // turn per segment, radians
};

// nCurve / nCurveBack, nCurveV, the split correction and AttractionUp, applied at the
// start of every segment after the first.
void turn_for_segment(const WeberPennParams& p, const LevelParams& lp, int level, int segment, TraceState& state,
                      Random& rng) {
  const int n = lp.curve_res;
  float delta = lp.curve_back == 0.0f
                    ? lp.curve / float(n)
                    : (segment < (n + 1) / 2 ? 2.0f * lp.curve / float(n) : 2.0f * lp.curve_back / float(n));
  delta += state.split_correction;
  state.turtle.turn(state.turtle.bend_axis, radians(delta));
  if (lp.curve_v > 0.0f) {
    const float wobble = rng.variation(lp.curve_v) / float(n);
    const float around = rng.uniform() * 2.0f * kPi;
    const glm::vec3 side = glm::cross(state.turtle.heading, state.turtle.bend_axis);
    state.turtle.turn(std::cos(around) * state.turtle.bend_axis + std::sin(around) * side, radians(wobble));
  }
  if (p.attraction_up != 0.0f && level >= 2) {
    const glm::vec3 h = state.turtle.heading;
    const float declination = std::acos(std::clamp(h.z, -1.0f, 1.0f));
    const float up = p.attraction_up * std::abs(declination * std::sin(declination)) / float(n);
    const glm::vec3 horizontal(-h.y, h.x, 0.0f);
    const float len = glm::length(horizontal);
    if (len > 1e-6f) state.turtle.turn(horizontal / len, -up);
  }
}

// Clones made at the end of `segment`: 0BaseSplits at the trunk's first segment, else
// nSegSplits with its fractional part carried along the stem.
int clone_count(const WeberPennParams& p, const LevelParams& lp, int level, int segment, float& error) {
  if (level == 0 && segment == 0 && p.base_splits > 0) return p.base_splits;
  if (lp.seg_splits <= 0.0f) return 0;
  const int clones = std::max(0, static_cast<int>(std::floor(lp.seg_splits + error + 0.5f)));
  error -= float(clones) - lp.seg_splits;
  return clones;
}

// Turns continuation `index` (0 is the original stem) of a split at the end of `segment`.
void split_turtle(const WeberPennParams& p, const LevelParams& lp, int level, int segment, int index, int clones,
                  Random& rng, TraceState& state) {
  const float declination = degrees(std::acos(std::clamp(state.turtle.heading.z, -1.0f, 1.0f)));
  const float split_angle = std::max(0.0f, lp.split_angle + rng.variation(lp.split_angle_v) - declination);
  state.turtle.turn(state.turtle.bend_axis, radians(split_angle));
  const int remaining = lp.curve_res - segment - 1;
  state.split_correction -= split_angle / float(remaining);
  if (index == 0) return;
  float diverge;
  if ((level == 0 && segment == 0 && p.base_splits > 0) || clones > 1) {
    diverge = 360.0f * float(index) / float(clones + 1) + rng.variation(lp.split_angle_v);
  } else {
    const float r = rng.uniform();
    diverge = 20.0f + 0.75f * (30.0f + std::abs(declination - 90.0f)) * r * r;
    if (rng.uniform() < 0.5f) diverge = -diverge;
  }
  state.turtle.turn(glm::vec3(0.0f, 0.0f, 1.0f), radians(diverge));
}

glm::vec3 helix_heading(const Turtle& axis, const HelixShape& helix, int segment) {
  const float phi = helix.phase + helix.step * float(segment);
  const glm::vec3 side = glm::cross(axis.heading, axis.bend_axis);
  return std::cos(helix.pitch_angle) * axis.heading +
         std::sin(helix.pitch_angle) * (std::cos(phi) * axis.bend_axis + std::sin(phi) * side);
}

// The stem's curve: nCurveRes segments of length/nCurveRes, split into pieces at clones.
// Pieces are numbered breadth-first; each piece's random numbers come from its own seed.
std::vector<TracedPiece> trace_stem(const WeberPennParams& p, const StemSpec& spec, float length) {
  const LevelParams& lp = p.at_level(spec.level);
  const int n = lp.curve_res;
  const float segment_length = length / float(n);
  Random stem_rng(mix_seed(spec.seed, kTraceStream));
  HelixShape helix;
  const bool is_helix = lp.curve_v < 0.0f;
  helix.pitch_angle = radians(std::min(-lp.curve_v, 89.0f));
  helix.phase = stem_rng.uniform() * 2.0f * kPi;
  helix.step = 0.5f * kPi * (1.0f + stem_rng.variation(0.2f));

  std::vector<TracedPiece> pieces;
  std::vector<TraceState> states;
  pieces.push_back({-1, 0, {spec.origin}});
  // The split error starts at a random phase so that stems do not all split in step.
  states.push_back({spec.turtle, 0, 0.0f, stem_rng.variation(0.5f)});
  // Arbaro grows a clone, and everything it splits into, before the stem it split from
  // goes on, carrying one split error through all of them: the same order here (a stack)
  // and one error per stem. Otherwise pieces are traced in the order they were made, each
  // carrying the error of the piece it continues.
  const bool depth_first = p.semantics == SpeciesSemantics::Arbaro;
  float shared_error = states[0].split_error;
  std::vector<std::size_t> stack{0};
  std::size_t next_index = 0;
  while (depth_first ? !stack.empty() : next_index < pieces.size()) {
    std::size_t piece = next_index++;
    if (depth_first) {
      piece = stack.back();
      stack.pop_back();
    }
    TraceState state = states[piece];
    float& split_error = depth_first ? shared_error : state.split_error;
    Random rng(mix_seed(spec.seed, kPieceStream + piece));
    glm::vec3 point = pieces[piece].points.back();
    for (int segment = state.segment; segment < n; ++segment) {
      if (segment > 0 && !is_helix) turn_for_segment(p, lp, spec.level, segment, state, rng);
      point += segment_length * (is_helix ? helix_heading(state.turtle, helix, segment) : state.turtle.heading);
      pieces[piece].points.push_back(point);
      if (segment + 1 >= n) break;
      const int clones = clone_count(p, lp, spec.level, segment, split_error);
      if (clones == 0 || pieces.size() + std::size_t(clones) + 1 > kMaxPiecesPerStem) continue;
      // The piece ends at the split; the stem goes on as clones + 1 continuations.
      const std::size_t first_continuation = pieces.size();
      for (int index = 0; index <= clones; ++index) {
        TraceState next = state;
        next.segment = segment + 1;
        split_turtle(p, lp, spec.level, segment, index, clones, rng, next);
        pieces.push_back({int(piece), segment + 1, {point}});
        states.push_back(next);
      }
      if (depth_first) {  // the stem's own continuation last, the first clone next
        stack.push_back(first_continuation);
        for (int index = clones; index >= 1; --index) stack.push_back(first_continuation + std::size_t(index));
      }
      break;
    }
  }
  return pieces;
}

// ---- radius: taper, flare -------------------------------------------------------------------

// The paper's taper at fraction z of the stem: 0..1 cone, 1..2 spherical end, 2..3 periodic spheres.
float taper_radius(float taper, float z, float length, float radius) {
  const float unit_taper = taper < 1.0f ? taper : (taper < 2.0f ? 2.0f - taper : 0.0f);
  const float taper_z = radius * (1.0f - unit_taper * z);
  if (taper < 1.0f) return taper_z;
  const float z2 = (1.0f - z) * length;
  const float depth = (taper < 2.0f || z2 < taper_z) ? 1.0f : taper - 2.0f;
  const float z3 = taper < 2.0f ? z2 : std::abs(z2 - 2.0f * taper_z * std::floor(z2 / (2.0f * taper_z) + 0.5f));
  if (taper < 2.0f && z3 >= taper_z) return taper_z;
  const float d = z3 - taper_z;
  return (1.0f - depth) * taper_z + depth * std::sqrt(std::max(0.0f, taper_z * taper_z - d * d));
}

// Trunk flare: 1 + Flare · (100^y − 1) / 100, y = max(0, 1 − 8z).
float flare_factor(float flare, float z) {
  const float y = std::max(0.0f, 1.0f - 8.0f * z);
  return 1.0f + flare * (std::pow(100.0f, y) - 1.0f) / 100.0f;
}

float stem_radius(const WeberPennParams& p, int level, float z, float length, float radius) {
  float r = taper_radius(p.at_level(level).taper, z, length, radius);
  if (level == 0) r *= flare_factor(p.flare, z);
  return z < 1.0f ? std::max(r, kMinRadiusFraction * radius) : r;
}

// Fractions z along the stem where CVs go: the segment ends, plus extra CVs where the
// radius changes faster than the segments resolve (flare, spherical end, periodic spheres).
std::vector<float> cv_fractions(const WeberPennParams& p, int level, float length, float radius) {
  const LevelParams& lp = p.at_level(level);
  const int n = lp.curve_res;
  std::vector<float> z;
  for (int k = 0; k <= n; ++k) z.push_back(float(k) / float(n));
  if (level == 0 && p.flare > 0.0f)
    for (int k = 1; k <= 8; ++k) z.push_back(float(k) / 64.0f);
  if (lp.taper > 1.0f && lp.taper < 2.0f && length > radius) {
    const float unit_taper = 2.0f - lp.taper;
    const float tip_sphere = radius * (1.0f - unit_taper) / (length - radius * unit_taper);  // fraction
    if (tip_sphere > 1e-3f)
      for (int k = 1; k <= 6; ++k)
        z.push_back(1.0f - std::min(1.0f, tip_sphere) * (1.0f - std::cos(float(k) * kPi / 12.0f)));
  } else if (lp.taper >= 2.0f) {
    const int samples = std::clamp(static_cast<int>(std::ceil(4.0f * length / radius)), n, kMaxTaperSamples);
    for (int k = 1; k < samples; ++k) z.push_back(float(k) / float(samples));
  }
  std::sort(z.begin(), z.end());
  z.erase(std::unique(z.begin(), z.end(), [](float a, float b) { return b - a < 1e-6f; }), z.end());
  z.back() = 1.0f;
  return z;
}

// One piece of a grown stem: its CVs, the stem fraction z of each, and its curve.
struct GrownPiece {
  int parent_piece = -1;
  std::vector<ControlVertex> cvs;
  std::vector<float> z;
  BranchCurve curve;
};

struct GrownStem {
  std::vector<GrownPiece> pieces;
  float length = 0.0f;
  float radius = 0.0f;
};

// CVs of each traced piece at the stem's CV fractions, positions on the traced curve,
// radii from taper and flare. CVs closer than float rounding allows are dropped.
GrownStem grow_cvs(const WeberPennParams& p, const StemSpec& spec, float length) {
  GrownStem stem;
  stem.length = length;
  stem.radius = stem_base_radius(p, spec, length);
  const std::vector<TracedPiece> traced = trace_stem(p, spec, length);
  const std::vector<float> fractions = cv_fractions(p, spec.level, length, stem.radius);
  const int n = p.at_level(spec.level).curve_res;
  std::vector<ControlVertex> coarse;
  stem.pieces.reserve(traced.size());
  for (const TracedPiece& t : traced) {
    GrownPiece piece;
    piece.parent_piece = t.parent_piece;
    const int segments = int(t.points.size()) - 1;
    const float z0 = float(t.first_segment) / float(n), z1 = float(t.first_segment + segments) / float(n);
    coarse.resize(t.points.size());
    for (std::size_t i = 0; i < t.points.size(); ++i) coarse[i] = {t.points[i], 0.0f};
    const BranchCurve coarse_curve = make_curve(coarse);
    for (const float z : fractions) {
      if (z < z0 - 1e-6f || z > z1 + 1e-6f) continue;
      const float segment_pos = (z - z0) * float(n);
      const float rounded = std::round(segment_pos);
      glm::vec3 position;
      if (std::abs(segment_pos - rounded) < 1e-4f)
        position = t.points[std::size_t(rounded)];
      else
        position = evaluate_position(coarse_curve, (z - z0) / (z1 - z0));
      piece.cvs.push_back({position, stem_radius(p, spec.level, z, length, stem.radius)});
      piece.z.push_back(z);
    }
    // Keep CVs apart by more than float rounding at their distance from the origin.
    std::size_t kept = 1;
    for (std::size_t i = 1; i < piece.cvs.size(); ++i) {
      const glm::vec3 q = piece.cvs[i].position;
      const float extent = 1.0f + std::max({std::abs(q.x), std::abs(q.y), std::abs(q.z)});
      const float min_gap = std::max(1e-4f * length, 4e-7f * extent);
      const bool last = i + 1 == piece.cvs.size();
      if (glm::length(q - piece.cvs[kept - 1].position) < min_gap) {
        if (!last || kept == 1) continue;
        --kept;  // the last CV stays (continuations start there); its close neighbour goes
      }
      piece.cvs[kept] = piece.cvs[i];
      piece.z[kept] = piece.z[i];
      ++kept;
    }
    piece.cvs.resize(kept);
    piece.z.resize(kept);
    if (piece.cvs.size() < 2) {  // a degenerate stem: too short to resolve at this distance
      stem.pieces.clear();
      return stem;
    }
    piece.curve = make_curve(piece.cvs);
    stem.pieces.push_back(std::move(piece));
  }
  return stem;
}

// ---- pruning --------------------------------------------------------------------------------

struct GrowContext {
  const WeberPennParams& params;
  int levels = 1;
  bool leaves = true;
  bool prune = true;
  float tree_scale = 1.0f;
  PruningEnvelope envelope;
  std::size_t max_branches = 0;
  std::atomic<std::size_t>* branches_grown = nullptr;  // across threads, for the budget
  const Progress* progress = nullptr;
  float min_stem_length = kMinStemLength;
};

// Every CV but the stem's first (which lies on its parent) is inside the envelope.
bool fits_envelope(const GrowContext& ctx, const GrownStem& stem) {
  if (stem.pieces.empty()) return false;
  for (std::size_t k = 0; k < stem.pieces.size(); ++k) {
    const auto& cvs = stem.pieces[k].cvs;
    for (std::size_t i = (k == 0 ? 1 : 0); i < cvs.size(); ++i)
      if (!inside_envelope(ctx.params, ctx.envelope, cvs[i].position)) return false;
  }
  return true;
}

float stem_length(const GrowContext& ctx, const StemSpec& spec) {
  if (!ctx.prune || ctx.params.prune_ratio <= 0.0f || spec.level == 0) return spec.length;
  return pruned_length(spec.length, ctx.params.prune_ratio, [&](float length) {
    return length >= ctx.min_stem_length && fits_envelope(ctx, grow_cvs(ctx.params, spec, length));
  });
}

// ---- placing children and leaves ------------------------------------------------------------

struct Attachment {
  float offset = 0.0f;
  int piece = 0;
  float u = 0.0f;
};

// The piece carrying stem offset `offset` (a random one where clones overlap) and the
// curve parameter there.
Attachment attach_at(const GrownStem& stem, float offset, Random& rng) {
  const float z = std::clamp(offset / stem.length, 0.0f, 1.0f);
  int candidates[64];
  int count = 0;
  for (std::size_t k = 0; k < stem.pieces.size() && count < 64; ++k) {
    const auto& zs = stem.pieces[k].z;
    if (z >= zs.front() && z <= zs.back() && (z > zs.front() || k == 0)) candidates[count++] = int(k);
  }
  const float pick = rng.uniform();
  if (count == 0) return {offset, 0, 0.0f};
  const int piece = candidates[std::min(count - 1, int(pick * float(count)))];
  const GrownPiece& gp = stem.pieces[std::size_t(piece)];
  const auto it = std::upper_bound(gp.z.begin(), gp.z.end(), z);
  const std::size_t i = std::min<std::size_t>(std::max<std::ptrdiff_t>(it - gp.z.begin(), 1) - 1, gp.z.size() - 2);
  const float t = std::clamp((z - gp.z[i]) / (gp.z[i + 1] - gp.z[i]), 0.0f, 1.0f);
  const float u = gp.curve.knots[i] + t * (gp.curve.knots[i + 1] - gp.curve.knots[i]);
  return {offset, piece, std::clamp(u, 0.0f, 1.0f)};
}

// Rotation-minimising frames at each attachment, computed once per piece, to aim the
// children while the tree grows. They start from default_normal(tangent at u = 0): a
// trunk's frame in the finished tree (branch_initial_normals, curve.h) depends on the
// children these frames place, so growth cannot use it; nothing of these frames is stored.
// Leaf orientations are stored relative to the finished tree's frames, which every
// consumer reproduces from the tree alone.
std::vector<CurveFrame> frames_at(const GrownStem& stem, const std::vector<Attachment>& attachments) {
  std::vector<CurveFrame> frames(attachments.size());
  std::vector<float> us;
  std::vector<std::size_t> which;
  for (std::size_t k = 0; k < stem.pieces.size(); ++k) {
    us.clear();
    which.clear();
    for (std::size_t a = 0; a < attachments.size(); ++a)
      if (attachments[a].piece == int(k)) {
        us.push_back(attachments[a].u);
        which.push_back(a);
      }
    if (us.empty()) continue;
    const BranchCurve& curve = stem.pieces[k].curve;
    const glm::vec3 normal = default_normal(evaluate(curve, 0.0f).tangent);
    const std::vector<CurveFrame> f = rotation_minimising_frames(curve, us, normal);
    for (std::size_t q = 0; q < which.size(); ++q) frames[which[q]] = f[q];
  }
  return frames;
}

// nRotate: successive children turn about the parent by Rotate ± RotateV (from a random
// start, so that the first children of all stems do not face the same way); a negative
// Rotate alternates sides at ±(180 + Rotate ± RotateV).
struct RotationSequence {
  RotationSequence(float rotate_, float rotate_v_, Random& rng)
      : rotate(rotate_), rotate_v(rotate_v_), angle(rng.uniform() * 360.0f) {}
  float rotate = 0.0f, rotate_v = 0.0f;
  float angle = 0.0f;
  float side = 1.0f;
  float next(Random& rng) {
    const float v = rng.variation(rotate_v);
    if (rotate >= 0.0f) {
      angle = std::fmod(angle + rotate + v + 360.0f, 360.0f);
      return angle;
    }
    side = -side;
    return side * (180.0f + rotate + v);
  }
};

// nDownAngle ± nDownAngleV; a negative nDownAngleV varies the angle along the parent.
float down_angle(float down, float down_v, float variation_draw, float along_ratio) {
  if (down_v >= 0.0f) return down + variation_draw * down_v;
  return down + down_v * (1.0f - 2.0f * (0.2f + 0.8f * along_ratio));  // ShapeRatio(0, ·)
}

// The child's direction: turned about the parent's tangent by `rotate`, then tilted away
// from it by `down` (degrees). The stem curves about the tilt axis.
Turtle child_turtle(const CurveFrame& frame, float rotate, float down) {
  const float r = radians(rotate), d = radians(down);
  const glm::vec3 radial = std::cos(r) * frame.normal + std::sin(r) * frame.binormal;
  Turtle t;
  t.heading = glm::normalize(std::cos(d) * frame.tangent + std::sin(d) * radial);
  t.bend_axis = glm::normalize(glm::cross(frame.tangent, radial));
  return t;
}

float bare_base_length(const GrowContext& ctx, const StemSpec& spec, float length) {
  return spec.level == 0 ? std::min(ctx.params.base_size * ctx.tree_scale, length) : 0.0f;
}

// nBranchDist < 1: a child moves toward the start of its parent's segment (the part of it
// children may grow from), by 1 − nBranchDist of the way: 0 gathers a segment's children
// into a whorl at its base, as Arbaro does for conifers.
float gathered_offset(float offset, float start, float length, int segments, float branch_dist) {
  const float segment_length = length / float(segments);
  const float k = std::min(float(segments - 1), std::floor(offset / segment_length));
  const float segment_start = std::max(k * segment_length, start);
  return segment_start + std::max(0.0f, offset - segment_start) * branch_dist;
}

// The paper's number of children of a stem.
float expected_children(const WeberPennParams& p, const StemSpec& spec, float length) {
  const float branches = p.at_level(spec.level + 1).branches;
  if (spec.level == 0) return branches;
  if (spec.level == 1) return branches * (0.2f + 0.8f * (length / spec.parent_length) / spec.length_max);
  return branches * (1.0f - 0.5f * spec.offset / spec.parent_length);
}

std::vector<StemSpec> place_children(const GrowContext& ctx, const StemSpec& spec, const GrownStem& stem) {
  const WeberPennParams& p = ctx.params;
  const int child_level = spec.level + 1;
  if (child_level >= ctx.levels) return {};
  const LevelParams& cp = p.at_level(child_level);
  const float length = stem.length;
  const float base = bare_base_length(ctx, spec, length);
  Random rng(mix_seed(spec.seed, kChildStream));
  const float expected = expected_children(p, spec, length);
  // Arbaro counts the children of a stem below the trunk as an integer, truncating.
  const int count = p.semantics == SpeciesSemantics::Arbaro && spec.level >= 1 ? static_cast<int>(expected)
                                                                               : rng.stochastic_round(expected);
  if (count <= 0 || length - base <= 0.0f) return {};
  // Children of a branch start outside its parent's tube.
  const float start = spec.level == 0 ? base : std::min(spec.radius_cap, 0.5f * length);

  std::vector<Attachment> attachments(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    float offset = start + (length - start) * (float(i) + 0.5f + rng.variation(0.25f)) / float(count);
    if (cp.branch_dist < 1.0f)
      offset = gathered_offset(offset, start, length, p.at_level(spec.level).curve_res, cp.branch_dist);
    attachments[std::size_t(i)] = attach_at(stem, offset, rng);
  }
  const std::vector<CurveFrame> frames = frames_at(stem, attachments);

  RotationSequence rotation(cp.rotate, cp.rotate_v, rng);
  std::vector<StemSpec> children;
  children.reserve(std::size_t(count));
  for (int i = 0; i < count; ++i) {
    const Attachment& a = attachments[std::size_t(i)];
    const CurveFrame& f = frames[std::size_t(i)];
    const float along = std::clamp((length - a.offset) / (length - base), 0.0f, 1.0f);
    const float rotate = rotation.next(rng);
    const float down = down_angle(cp.down_angle, cp.down_angle_v, rng.variation(1.0f), along);
    const float length_max = cp.length + rng.variation(cp.length_v);
    const float child_length = child_level == 1 ? length * length_max * shape_ratio(p.shape, along, p)
                                                : length_max * (length - 0.6f * a.offset);
    if (!(child_length >= ctx.min_stem_length)) continue;
    StemSpec c;
    c.level = child_level;
    c.origin = evaluate_position(stem.pieces[std::size_t(a.piece)].curve, a.u);
    c.turtle = child_turtle(f, rotate, down);
    c.length = child_length;
    c.length_max = length_max;
    c.offset = a.offset;
    c.parent_length = length;
    c.parent_radius = stem.radius;
    c.radius_cap = linear_radius(stem.pieces[std::size_t(a.piece)].curve, a.u);
    c.seed = mix_seed(spec.seed, kChildSeedStream + std::uint64_t(i));
    c.parent_branch = a.piece;  // a piece index until the caller maps it to a branch
    c.parent_u = a.u;
    children.push_back(c);
  }
  return children;
}

// Leaves on the last level of stems: Leaves · ShapeRatio(LeafDistrib, offset / L_parent) ·
// LeafQuality of them, oriented like one more level of stems. A negative Leaves puts them
// in a fan at the stem's tips.
void place_leaves(const GrowContext& ctx, const StemSpec& spec, const GrownStem& stem, std::uint32_t first_branch,
                  std::vector<Leaf>& out) {
  const WeberPennParams& p = ctx.params;
  if (!ctx.leaves || spec.level != ctx.levels - 1 || p.leaves == 0.0f) return;
  const LeafInstancing& li = p.leaf;
  const LevelParams& below = p.at_level(spec.level + 1);
  Random rng(mix_seed(spec.seed, kLeafStream));
  const float ratio = spec.parent_length > 0.0f ? spec.offset / spec.parent_length : 0.0f;
  const float per_stem = std::abs(p.leaves) * shape_ratio(li.distribution, ratio, p) * li.quality;
  const bool arbaro = p.semantics == SpeciesSemantics::Arbaro;
  const float rotate_mean = li.rotate.value_or(below.rotate), rotate_v = li.rotate_v.value_or(below.rotate_v);
  const float down = li.down_angle.value_or(below.down_angle);
  const float down_v = li.down_angle_v.value_or(below.down_angle_v);
  const float relative_length =
      spec.parent_length > 0.0f ? std::clamp(stem.length / (spec.length_max * spec.parent_length), 1e-3f, 1.0f) : 1.0f;
  const float size = p.leaf_scale / std::sqrt(li.quality) * std::pow(relative_length, li.scale_length_power);
  const auto emit = [&](int piece, float u, glm::quat orientation) {
    Leaf leaf;
    leaf.branch = first_branch + std::uint32_t(piece);
    leaf.u = u;
    leaf.orientation = glm::normalize(orientation);
    leaf.scale = size * (1.0f + rng.variation(li.scale_v));
    out.push_back(leaf);
  };

  if (p.leaves < 0.0f) {
    // A fan at each tip, as Arbaro makes it: in one plane through the stem's tangent,
    // spread over nRotate of the level below (an odd count puts one leaf straight ahead),
    // each leaf then tilted out of the plane by nDownAngle.
    std::vector<int> tips;
    for (std::size_t k = 0; k < stem.pieces.size(); ++k)
      if (stem.pieces[k].z.back() >= 1.0f) tips.push_back(int(k));
    const int total = arbaro ? 0 : rng.stochastic_round(per_stem);
    for (std::size_t t = 0; t < tips.size(); ++t) {
      // Arbaro gives every tip its own fan of round(count); otherwise the count is shared.
      const int count = arbaro ? static_cast<int>(per_stem + 0.5f)
                               : total / int(tips.size()) + (int(t) < total % int(tips.size()) ? 1 : 0);
      if (count <= 0) continue;
      const float spread = rotate_mean / float(count), spread_v = rotate_v / float(count);
      if (count % 2 == 1) emit(tips[t], 1.0f, glm::quat(1.0f, 0.0f, 0.0f, 0.0f));
      const float first = count % 2 == 1 ? spread : 0.5f * spread;
      for (int k = 0; k < count / 2; ++k)
        for (const float side : {1.0f, -1.0f}) {
          // In the branch frame (x normal, y binormal, z tangent): fan about y, then tilt about x.
          const float fan_angle = side * (first + float(k) * spread + rng.variation(spread_v));
          const float tilt = down + rng.variation(down_v);
          emit(tips[t], 1.0f,
               glm::angleAxis(radians(fan_angle), glm::vec3(0, 1, 0)) *
                   glm::angleAxis(radians(tilt), glm::vec3(1, 0, 0)));
        }
    }
    return;
  }

  // Arbaro makes leaves segment by segment on every clone of a split stem, so a stem bears
  // its count once for each stem length its pieces add up to.
  float coverage = 1.0f;
  if (arbaro) {
    coverage = 0.0f;
    for (const GrownPiece& piece : stem.pieces) coverage += piece.z.back() - piece.z.front();
  }
  const int count = rng.stochastic_round(per_stem * coverage);
  if (count <= 0) return;
  std::vector<Attachment> attachments(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    const float offset = stem.length * (float(i) + 0.5f + rng.variation(0.25f)) / float(count);
    attachments[std::size_t(i)] = attach_at(stem, offset, rng);
  }
  // Orientations are relative to the branch's rotation-minimising frame at u in the
  // finished tree (branch_initial_normals), so the frames themselves are not needed here.
  RotationSequence rotation(rotate_mean, rotate_v, rng);
  for (int i = 0; i < count; ++i) {
    const Attachment& a = attachments[std::size_t(i)];
    const float rotate = rotation.next(rng);
    const float along = std::clamp(1.0f - a.offset / stem.length, 0.0f, 1.0f);
    const float tilt = down_angle(down, down_v, rng.variation(1.0f), along);
    // In the branch frame (x normal, y binormal, z tangent): turn about z, then tilt z toward x.
    emit(a.piece, a.u,
         glm::angleAxis(radians(rotate), glm::vec3(0, 0, 1)) * glm::angleAxis(radians(tilt), glm::vec3(0, 1, 0)));
  }
}

// ---- assembling the tree --------------------------------------------------------------------

void emit_branches(const WeberPennParams& p, const StemSpec& spec, GrownStem& stem, Tree& tree) {
  const std::uint32_t first = std::uint32_t(tree.branches.size());
  for (std::size_t k = 0; k < stem.pieces.size(); ++k) {
    GrownPiece& piece = stem.pieces[k];
    Branch b;
    b.id = first + std::uint32_t(k);
    b.level = std::uint8_t(spec.level);
    if (piece.parent_piece < 0) {
      b.parent = spec.parent_branch;
      b.parent_u = spec.parent_u;
    } else {
      b.parent = std::int32_t(first) + piece.parent_piece;
      b.parent_u = 1.0f;
      b.continues_parent = true;
    }
    if (spec.level == 0) {
      b.lobes = std::uint8_t(p.lobes);
      b.lobe_depth = p.lobe_depth;
    }
    b.cvs = piece.cvs;
    tree.branches.push_back(std::move(b));
  }
}

void grow_children(const GrowContext& ctx, const StemSpec& spec, const GrownStem& stem, std::uint32_t first_branch,
                   Tree& tree);

// Grows one stem and, recursively, everything on it, appending to `tree`.
void grow_stem(const GrowContext& ctx, const StemSpec& spec, Tree& tree) {
  const float length = stem_length(ctx, spec);
  if (!(length >= ctx.min_stem_length)) return;
  GrownStem stem = grow_cvs(ctx.params, spec, length);
  if (stem.pieces.empty()) return;
  throw_if_cancelled(ctx.progress);
  // The total is the same whatever the order stems are grown in, so whether the budget is
  // exceeded does not depend on threads either.
  if (ctx.branches_grown->fetch_add(stem.pieces.size()) + stem.pieces.size() > ctx.max_branches)
    throw InvalidParameter("grow: the tree exceeds " + std::to_string(ctx.max_branches) +
                           " branches; lower Levels or nBranches (or raise GrowOptions::max_branches)");
  const std::uint32_t first = std::uint32_t(tree.branches.size());
  emit_branches(ctx.params, spec, stem, tree);
  place_leaves(ctx, spec, stem, first, tree.leaves);
  grow_children(ctx, spec, stem, first, tree);
}

void grow_children(const GrowContext& ctx, const StemSpec& spec, const GrownStem& stem, std::uint32_t first_branch,
                   Tree& tree) {
  std::vector<StemSpec> children = place_children(ctx, spec, stem);
  for (StemSpec& child : children) {
    child.parent_branch += std::int32_t(first_branch);
    grow_stem(ctx, child, tree);
  }
}

// Appends a subtree grown on its own (ids from 0; its root's parent already global).
void append_subtree(Tree& subtree, Tree& tree) {
  const std::uint32_t offset = std::uint32_t(tree.branches.size());
  for (std::size_t i = 0; i < subtree.branches.size(); ++i) {
    Branch& b = subtree.branches[i];
    b.id += offset;
    if (i > 0) b.parent += std::int32_t(offset);
    tree.branches.push_back(std::move(b));
  }
  for (Leaf& leaf : subtree.leaves) {
    leaf.branch += offset;
    tree.leaves.push_back(leaf);
  }
}

// The trunk's children: their subtrees are independent (each has its own seeds), so they
// grow in parallel, into separate trees appended in order: the result does not depend on
// the number of threads.
void grow_trunk_children(const GrowContext& ctx, const StemSpec& trunk, const GrownStem& stem,
                         std::uint32_t first_branch, Tree& tree, const Progress* progress, double progress_begin,
                         double progress_end) {
  std::vector<StemSpec> children = place_children(ctx, trunk, stem);
  for (StemSpec& child : children) child.parent_branch += std::int32_t(first_branch);
  {
    // The trunk's children are now known exactly; below them the same lower estimate as
    // before growing (half of nBranches a stem), so a tree that cannot fit is refused here,
    // in milliseconds, instead of after growing millions of branches.
    double stems = double(children.size()), total = 1.0 + stems;
    for (int n = 2; n < ctx.levels; ++n) {
      stems *= 0.5 * double(ctx.params.at_level(n).branches);
      total += stems;
    }
    if (total > double(ctx.max_branches)) {
      char figure[32];
      std::snprintf(figure, sizeof figure, "%.3g", total);
      throw InvalidParameter("grow: the trunk's " + std::to_string(children.size()) + " branches and " +
                             std::to_string(ctx.levels) + " levels make about " + figure + " branches, more than the " +
                             std::to_string(ctx.max_branches) + " accepted; lower Levels or nBranches");
    }
  }
  constexpr std::size_t kBatch = 8;  // progress and cancellation are checked between batches
  std::vector<Tree> subtrees;
  for (std::size_t begin = 0; begin < children.size(); begin += kBatch) {
    throw_if_cancelled(progress);
    report_progress(progress, "grow",
                    progress_begin + (progress_end - progress_begin) * double(begin) / double(children.size()));
    const std::size_t end = std::min(children.size(), begin + kBatch);
    subtrees.assign(end - begin, Tree{});
    tbb::parallel_for(begin, end, [&](std::size_t i) { grow_stem(ctx, children[i], subtrees[i - begin]); });
    std::size_t branches = tree.branches.size(), leaves = tree.leaves.size();
    for (const Tree& subtree : subtrees) {
      branches += subtree.branches.size();
      leaves += subtree.leaves.size();
    }
    // Grow geometrically: reserving the exact size batch after batch reallocated (and moved
    // every branch grown so far) once per batch, quadratic in the number of trunk children.
    if (branches > tree.branches.capacity()) tree.branches.reserve(std::max(branches, 2 * tree.branches.capacity()));
    if (leaves > tree.leaves.capacity()) tree.leaves.reserve(std::max(leaves, 2 * tree.leaves.capacity()));
    for (Tree& subtree : subtrees) append_subtree(subtree, tree);
  }
  report_progress(progress, "grow", progress_end);
}

GrownStem stem_from_trunk(const Branch& trunk) {
  GrownStem stem;
  GrownPiece piece;
  piece.cvs = trunk.cvs;
  piece.curve = make_curve(piece.cvs);
  piece.z = piece.curve.knots;
  stem.length = piece.curve.polyline_length;
  stem.radius = trunk.cvs.front().radius;
  stem.pieces.push_back(std::move(piece));
  return stem;
}

void check_trunk(const Branch& trunk) {
  if (trunk.cvs.size() < 2)
    throw InvalidParameter("trunk: cvs: needs at least 2 control vertices, has " + std::to_string(trunk.cvs.size()));
  for (std::size_t i = 0; i < trunk.cvs.size(); ++i) {
    const ControlVertex& cv = trunk.cvs[i];
    const std::string field = "trunk: cvs[" + std::to_string(i) + "]";
    if (!std::isfinite(cv.position.x) || !std::isfinite(cv.position.y) || !std::isfinite(cv.position.z) ||
        !std::isfinite(cv.radius))
      throw InvalidParameter(field + ": not a finite number");
    if (cv.radius < 0.0f || (cv.radius == 0.0f && i + 1 < trunk.cvs.size()))
      throw InvalidParameter(field + ".radius: must be positive (only the tip may be 0)");
    if (i > 0 && cv.position == trunk.cvs[i - 1].position) throw InvalidParameter(field + ": zero-length segment");
  }
}

// ZScale: stretch the tree vertically about its base, then put every child back on its
// parent (stretching moves the parents' knots, hence the points at parent_u, slightly).
void apply_vertical_scale(Tree& tree, glm::vec3 base, float z_scale) {
  std::vector<BranchCurve> curves(tree.branches.size());
  for (std::size_t i = 0; i < tree.branches.size(); ++i) {
    Branch& b = tree.branches[i];
    for (ControlVertex& cv : b.cvs) cv.position.z = base.z + (cv.position.z - base.z) * z_scale;
    if (b.parent != kNoParent) {
      const CurvePoint on_parent = evaluate(curves[std::size_t(b.parent)], b.parent_u);
      const glm::vec3 shift = on_parent.position - b.cvs.front().position;
      for (ControlVertex& cv : b.cvs) cv.position += shift;
      b.cvs.front().position = on_parent.position;
      b.cvs.front().radius = std::min(b.cvs.front().radius, linear_radius(curves[std::size_t(b.parent)], b.parent_u));
    }
    curves[i] = make_curve(b.cvs);
  }
}

// Arbaro's LeafBend, applied to the finished tree: each leaf is turned about the vertical by
// `bend` of the angle between its face's heading and the heading from the plant's axis to
// the leaf, then about its own width axis by `bend` of its face's angle from the vertical.
void bend_leaves_toward_light(Tree& tree, glm::vec3 origin, float bend) {
  std::vector<BranchCurve> curves(tree.branches.size());
  for (std::size_t i = 0; i < tree.branches.size(); ++i) curves[i] = make_curve(tree.branches[i].cvs);
  const std::vector<glm::vec3> initial = branch_initial_normals(tree, curves);
  std::vector<std::vector<std::size_t>> by_branch(tree.branches.size());
  for (std::size_t k = 0; k < tree.leaves.size(); ++k) by_branch[tree.leaves[k].branch].push_back(k);
  const auto heading = [](glm::vec3 v) { return degrees(std::atan2(v.y, v.x)); };
  std::vector<float> us;
  for (std::size_t b = 0; b < tree.branches.size(); ++b) {
    if (by_branch[b].empty()) continue;
    us.clear();
    for (const std::size_t k : by_branch[b]) us.push_back(tree.leaves[k].u);
    const std::vector<CurveFrame> frames = rotation_minimising_frames(curves[b], us, initial[b]);
    for (std::size_t q = 0; q < us.size(); ++q) {
      const CurveFrame& f = frames[q];
      Leaf& leaf = tree.leaves[by_branch[b][q]];
      const glm::mat3 frame(f.normal, f.binormal, f.tangent);
      glm::mat3 world = frame * glm::mat3_cast(leaf.orientation);
      float turn = heading(f.position - origin) - heading(world[1]);
      turn = std::remainder(turn, 360.0f);  // the short way round
      world = glm::mat3_cast(glm::angleAxis(radians(bend * turn), glm::vec3(0, 0, 1))) * world;
      const glm::vec3 n = world[1];
      const float from_vertical = degrees(std::atan2(std::sqrt(n.x * n.x + n.y * n.y), n.z));
      world = world * glm::mat3_cast(glm::angleAxis(radians(bend * from_vertical), glm::vec3(1, 0, 0)));
      leaf.orientation = glm::normalize(glm::quat_cast(glm::transpose(frame) * world));
    }
  }
}

// Where stem `index` of a plant stands and which way it leans (Arbaro's trunk placement):
// turned about the vertical by 0Rotate ± 0RotateV from the stem before (a negative
// 0Rotate alternates sides), leaning 0DownAngle ± 0DownAngleV, at up to 0BranchDist from
// the origin in a random direction. One generator serves all stems, in order.
struct StemPlacement {
  glm::vec3 offset{0.0f};
  float rotate = 0.0f, down = 0.0f;  // degrees
};

std::vector<StemPlacement> place_stems(const LevelParams& lp, int stems, std::uint64_t seed) {
  Random rng(mix_seed(seed, 2));
  std::vector<StemPlacement> out(static_cast<std::size_t>(stems));
  float angle = 0.0f, side = 1.0f;
  for (StemPlacement& s : out) {
    const float v = rng.variation(lp.rotate_v);
    if (lp.rotate >= 0.0f) {
      angle = std::fmod(angle + lp.rotate + v + 360.0f, 360.0f);
      s.rotate = angle;
    } else {
      side = -side;
      s.rotate = side * (180.0f + lp.rotate + v);
    }
    s.down = lp.down_angle + rng.variation(lp.down_angle_v);
    const float distance = rng.variation(lp.branch_dist);
    const float around = rng.uniform() * 2.0f * kPi;
    s.offset = glm::vec3(distance * std::sin(around), distance * std::cos(around), 0.0f);
  }
  return out;
}

// Arbaro's rotxz(down, rotate) of an upright turtle: heading leaning `down` from the
// vertical, toward the side `rotate` turns to.
Turtle leaning_turtle(float rotate, float down) {
  const float r = radians(rotate), d = radians(down);
  Turtle t;
  t.heading = glm::normalize(glm::vec3(std::sin(r) * std::sin(d), -std::cos(r) * std::sin(d), std::cos(d)));
  t.bend_axis = glm::vec3(std::cos(r), std::sin(r), 0.0f);
  return t;
}

// "X ± XV" for a size. It may reach zero (the paper's oak has Scale 10 ± 10), so a size keeps at
// least a tenth of its nominal value.
float varied_size(Random& rng, float nominal, float variation) {
  return std::max(0.1f * nominal, nominal + rng.variation(variation));
}

// Arbaro's Smooth as the number of levels, from the trunk, that are smooth-shaded (255: all).
std::uint8_t smooth_levels(float smooth, int levels) {
  if (smooth <= 0.2f) return 0;
  const int smooth_up_to = static_cast<int>(float(levels) * smooth);
  return smooth_up_to >= levels - 1 ? std::uint8_t(255) : std::uint8_t(smooth_up_to + 1);
}

LeafShape leaf_style(int leaf_shape) {
  return leaf_shape == 0 ? LeafShape::Blade : (leaf_shape == 1 ? LeafShape::Quad : LeafShape::Custom);
}

}  // namespace

Tree grow_tree(const WeberPennParams& params, const GrowOptions& options) {
  check_species_params(params, params.name.empty() ? "params" : "species '" + params.name + "'");
  const int levels = options.levels < 0 ? params.levels : options.levels;
  if (levels < 1 || levels > 9)
    throw InvalidParameter("grow: levels: value " + std::to_string(levels) + " is outside [1, 9]");
  if (options.trunk) check_trunk(*options.trunk);
  const int stems = static_cast<int>(params.level[0].branches);
  if (options.trunk && stems > 1)
    throw InvalidParameter("grow: a hand-modelled trunk stands for the one stem, but 0Branches asks for " +
                           std::to_string(stems) + " stems");
  {
    // Up front, before any growing: each stem of level n carries up to nBranches children and
    // at least about half as many (Weber-Penn's count falls with the offset along the parent
    // to a half of it), so a tree whose lower estimate already exceeds the limit is refused.
    double per_level = 1.0, total = 1.0 + double(std::max(0, params.base_splits));
    for (int n = 1; n < levels; ++n) {
      per_level *= 0.5 * double(params.at_level(n).branches);
      total += per_level;
    }
    total *= double(stems);
    if (total > double(options.max_branches)) {
      char figure[32];
      std::snprintf(figure, sizeof figure, "%.3g", total);
      throw InvalidParameter("grow: " + std::to_string(levels) + " levels of these nBranches make about " + figure +
                             " branches, more than the " + std::to_string(options.max_branches) +
                             " accepted; lower Levels or nBranches");
    }
  }

  Random tree_rng(mix_seed(options.seed, 0));
  const auto vary_size = [&](float nominal, float variation) { return varied_size(tree_rng, nominal, variation); };
  const float tree_scale = vary_size(params.scale, params.scale_v);
  std::atomic<std::size_t> branches_grown{0};
  GrowContext ctx{params,          levels,          options.leaves, options.prune, tree_scale, {}, options.max_branches,
                  &branches_grown, options.progress};
  ctx.min_stem_length = std::min(kMinStemLength, kMinStemLengthOfScale * tree_scale);
  const float z_scale = vary_size(params.z_scale, params.z_scale_v);
  const LevelParams& trunk_params = params.level[0];
  const float trunk_length =
      std::max(kMinStemLength, vary_size(trunk_params.length, trunk_params.length_v) * ctx.tree_scale);
  const float trunk_radius = trunk_length * params.ratio * vary_size(params.trunk_scale, params.trunk_scale_v);

  StemSpec trunk;
  trunk.level = 0;
  trunk.length = trunk_length;
  trunk.trunk_radius = trunk_radius;
  trunk.seed = mix_seed(options.seed, 1);
  if (options.trunk) trunk.origin = options.trunk->cvs.front().position;
  ctx.envelope = {trunk.origin, ctx.tree_scale};
  const glm::vec3 plant_origin = trunk.origin;  // the trunk's own may move off it (0BranchDist)

  Tree tree;
  tree.style.species = params.name;
  tree.style.leaf_shape = leaf_style(params.leaf_shape);
  tree.style.leaf_aspect = params.leaf_scale_x;
  tree.style.leaf_stalk = params.leaf.stem_length;
  tree.style.smooth_levels = smooth_levels(params.smooth, levels);

  const std::vector<StemPlacement> placements = place_stems(trunk_params, stems, options.seed);
  const auto place = [&](StemSpec& spec, const StemPlacement& at) {
    spec.origin += at.offset;
    if (at.rotate != 0.0f || at.down != 0.0f) spec.turtle = leaning_turtle(at.rotate, at.down);
  };
  GrownStem stem;
  if (options.trunk) {
    stem = stem_from_trunk(*options.trunk);
    trunk.length = stem.length;
    trunk.trunk_radius = stem.radius;
    Branch b = *options.trunk;
    b.id = 0;
    b.parent = kNoParent;
    b.parent_u = 0.0f;
    b.level = 0;
    b.continues_parent = false;
    if (b.lobes == 0) {
      b.lobes = std::uint8_t(params.lobes);
      b.lobe_depth = params.lobe_depth;
    }
    tree.branches.push_back(std::move(b));
  } else {
    place(trunk, placements[0]);
    stem = grow_cvs(params, trunk, trunk_length);
    emit_branches(params, trunk, stem, tree);
  }
  const double share = 1.0 / double(stems);
  place_leaves(ctx, trunk, stem, 0, tree.leaves);
  grow_trunk_children(ctx, trunk, stem, 0, tree, options.progress, 0.0, share);

  // The other stems of a clump: each with its own size draws and seeds.
  for (int i = 1; i < stems; ++i) {
    Random stem_rng(mix_seed(mix_seed(options.seed, 3), std::uint64_t(i)));
    const auto vary = [&](float nominal, float variation) { return varied_size(stem_rng, nominal, variation); };
    StemSpec other;
    other.level = 0;
    other.origin = plant_origin;
    other.length = std::max(kMinStemLength, vary(trunk_params.length, trunk_params.length_v) * ctx.tree_scale);
    other.trunk_radius = other.length * params.ratio * vary(params.trunk_scale, params.trunk_scale_v);
    other.seed = mix_seed(mix_seed(options.seed, 4), std::uint64_t(i));
    place(other, placements[std::size_t(i)]);
    GrownStem grown = grow_cvs(params, other, other.length);
    if (grown.pieces.empty()) continue;
    const std::uint32_t first = std::uint32_t(tree.branches.size());
    emit_branches(params, other, grown, tree);
    place_leaves(ctx, other, grown, first, tree.leaves);
    grow_trunk_children(ctx, other, grown, first, tree, options.progress, double(i) * share, double(i + 1) * share);
  }

  if (z_scale != 1.0f) apply_vertical_scale(tree, plant_origin, z_scale);
  if (params.leaf.bend > 0.0f && !tree.leaves.empty()) bend_leaves_toward_light(tree, plant_origin, params.leaf.bend);
  return tree;
}

}  // namespace treekit
