#pragma once
// Weber & Penn (SIGGRAPH 95) species parameters: the paper's complete set, per-level
// parameters for levels 0..3 (level 3 serves every deeper level), and the leaf-instancing
// parameters of the "Animating Trees" notes. Read from the project's JSON presets or from
// Arbaro-style XML (`<species name=…><param name='X' value='…'/>…`).
//
// Parameter names in both files are the paper's: "Shape", "BaseSize", …, and per level
// "<n>Length", "<n>DownAngle", … with n = 0..3. Angles are in degrees, lengths in metres.

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace treekit {

// Parameters of one recursion level (the paper's "n" prefix).
struct LevelParams {
  float length = 1.0f;         // nLength: length relative to the parent (level 0: to Scale)
  float length_v = 0.0f;       // nLengthV
  float taper = 1.0f;          // nTaper: 0..1 cone, 1..2 spherical end, 2..3 periodic spheres
  float seg_splits = 0.0f;     // nSegSplits: clones per segment (fractions accumulate)
  float split_angle = 0.0f;    // nSplitAngle
  float split_angle_v = 0.0f;  // nSplitAngleV
  int curve_res = 3;           // nCurveRes: segments per stem
  float curve = 0.0f;          // nCurve: total curvature
  float curve_back = 0.0f;     // nCurveBack: curvature of the second half (S shapes)
  float curve_v = 0.0f;        // nCurveV: random curvature; negative: a helix of that pitch angle
  float down_angle = 0.0f;     // nDownAngle: angle from the parent's tangent
  float down_angle_v = 0.0f;   // nDownAngleV; negative: varies along the parent
  float rotate = 0.0f;         // nRotate: rotation about the parent; negative: alternate sides
  float rotate_v = 0.0f;       // nRotateV
  float branches = 0.0f;       // nBranches: maximum number of children (unused at level 0)

  friend bool operator==(const LevelParams&, const LevelParams&) = default;
};

// How leaves are instanced, beyond Weber–Penn's Leaves/LeafScale/LeafScaleX: the angle of
// deflection, random and length-related scale, and rotation about the parent branch.
// Unset angles take the DownAngle/Rotate parameters of the level below the leaf-bearing
// stems, as the paper does.
struct LeafInstancing {
  std::optional<float> down_angle;    // LeafDownAngle
  std::optional<float> down_angle_v;  // LeafDownAngleV
  std::optional<float> rotate;        // LeafRotate
  std::optional<float> rotate_v;      // LeafRotateV
  float scale_v = 0.0f;               // LeafScaleV: leaf size varies by ±this fraction
  // LeafScaleLengthPower: leaf size *= (stem length / longest length its parent allows)^power,
  // so short twigs carry smaller leaves; 0 turns it off.
  float scale_length_power = 0.0f;
  float quality = 1.0f;  // LeafQuality (Arbaro): count × q, size / sqrt(q)
  int distribution = 4;  // LeafDistrib (Arbaro): shape ratio used for the leaf count

  friend bool operator==(const LeafInstancing&, const LeafInstancing&) = default;
};

struct WeberPennParams {
  std::string name;  // species name (informational)

  int shape = 0;               // Shape 0..8 (8: the pruning envelope)
  float base_size = 0.3f;      // BaseSize: bare fraction of the trunk
  float scale = 10.0f;         // Scale: tree size, metres
  float scale_v = 0.0f;        // ScaleV
  float z_scale = 1.0f;        // ZScale: vertical stretch of the whole tree
  float z_scale_v = 0.0f;      // ZScaleV
  int levels = 3;              // Levels: recursion depth, 1..9
  float ratio = 0.015f;        // Ratio: trunk radius / trunk length
  float ratio_power = 1.2f;    // RatioPower: child radius falls as (L/L_parent)^power
  int lobes = 0;               // Lobes around the trunk
  float lobe_depth = 0.0f;     // LobeDepth
  float flare = 0.0f;          // Flare: trunk base widening
  int base_splits = 0;         // 0BaseSplits: clones at the trunk base
  float trunk_scale = 1.0f;    // 0Scale: trunk radius scale
  float trunk_scale_v = 0.0f;  // 0ScaleV

  float leaves = 0.0f;         // Leaves per leaf-bearing stem; negative: a fan at the tip
  int leaf_shape = 0;          // LeafShape: 0 blade, 1 quad, 2..9 custom geometry
  float leaf_scale = 0.2f;     // LeafScale: leaf length, metres
  float leaf_scale_x = 1.0f;   // LeafScaleX: width / length
  float attraction_up = 0.0f;  // AttractionUp: pull of stems (level >= 2) toward up (< 0: down)

  float prune_ratio = 0.0f;       // PruneRatio: 0 no pruning .. 1 fully inside the envelope
  float prune_width = 0.5f;       // PruneWidth: envelope half-width / Scale
  float prune_width_peak = 0.5f;  // PruneWidthPeak
  float prune_power_low = 0.5f;   // PrunePowerLow
  float prune_power_high = 0.5f;  // PrunePowerHigh

  std::array<LevelParams, 4> level{};  // levels 0..3
  LeafInstancing leaf{};

  // Parameters of recursion level n; level 3 serves every deeper level.
  const LevelParams& at_level(int n) const { return level[static_cast<std::size_t>(n < 3 ? n : 3)]; }

  friend bool operator==(const WeberPennParams&, const WeberPennParams&) = default;
};

// Throws InvalidParameter("<source>: param <Name>: value X is outside [a, b]") for the
// first parameter out of its range (NaN included), or a non-integer where one is needed.
void check_species_params(const WeberPennParams& params, std::string_view source = "params");

// {"name": "...", "params": {"Shape": 4, "0Length": 1, ...}}; absent params keep their
// defaults, unknown names are errors (they are typos in a project file). `source` names the
// text in messages. Throws FileError for bad JSON or a non-number, InvalidParameter for ranges.
WeberPennParams species_params_from_json(std::string_view text, std::string_view source = "<memory>");
// Every parameter, in the layout species_params_from_json reads.
std::string species_params_to_json(const WeberPennParams& params);

// Arbaro XML. Unknown param names are accepted (Arbaro extras such as Smooth, LeafBend or
// nBranchDist); malformed XML, a missing <species> and non-numeric values are FileErrors.
WeberPennParams species_params_from_arbaro_xml(std::string_view text, std::string_view source = "<memory>");

// .json or Arbaro .xml by extension; errors name the file.
WeberPennParams load_species_params(const std::filesystem::path& file);

// Presets compiled into the library (data/species/*.json), sorted by name.
std::vector<std::string> bundled_species();
// Throws InvalidParameter("unknown species 'x' (known: a, b, ...)").
WeberPennParams bundled_species_params(std::string_view name);

}  // namespace treekit
