#pragma once
// Weber & Penn (SIGGRAPH 95) species parameters: the paper's complete set, per-level
// parameters for levels 0..3 (level 3 serves every deeper level), Arbaro's extensions
// (several stems, nBranchDist, LeafBend, LeafStemLen, LeafDistrib, LeafQuality, Smooth), and
// the leaf-instancing parameters of the "Animating Trees" notes. Read from the project's
// JSON presets or from Arbaro XML (`<species name=…><param name='X' value='…'/>…`).
//
// Parameter names in both files are the paper's and Arbaro's: "Shape", "BaseSize", …, and
// per level "<n>Length", "<n>DownAngle", … with n = 0..3. Angles are in degrees, lengths in
// metres. A name outside the table is an error naming the closest valid name.

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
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
  float branches = 0.0f;       // nBranches: maximum number of children; level 0: the number of stems
  // nBranchDist (Arbaro): 1 spreads a segment's children evenly over it, 0 gathers them at
  // its base (whorls). Level 0: the stems stand at up to this distance (metres) from the origin.
  float branch_dist = 1.0f;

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
  // LeafBend (Arbaro): 0 leaves keep the orientation their stem gives them; 1 turns their
  // faces fully outward from the trunk's axis and up toward the light.
  float bend = 0.0f;
  // LeafStemLen (Arbaro): a virtual stalk, in leaf lengths, between the stem's axis and the
  // leaf's base (negative: the leaf reaches back past the axis).
  float stem_length = 0.0f;

  friend bool operator==(const LeafInstancing&, const LeafInstancing&) = default;
};

// Where the paper and Arbaro 1.9 read the same parameters differently, which one growth follows.
enum class SpeciesSemantics : std::uint8_t {
  // The paper: Shape 0 (conical) is 0.2 + 0.8 r; a stem's expected number of children and
  // leaves is rounded stochastically, so counts average the formulas.
  WeberPenn,
  // Arbaro: Shape 0 is r; below the trunk a stem's number of children is truncated, as
  // Arbaro's integer count is; every clone of a split stem bears the leaves of its segments,
  // and a leaf fan puts its leaves on every tip. Arbaro XML is read with these semantics.
  Arbaro,
};

// "weber-penn" or "arbaro", as species JSON names them.
const char* species_semantics_name(SpeciesSemantics semantics);

// Levels 0..3 as the paper leaves them by default, except that there is one stem and it
// stands at the origin.
constexpr std::array<LevelParams, 4> default_level_params() {
  std::array<LevelParams, 4> levels{};
  levels[0].branches = 1.0f;
  levels[0].branch_dist = 0.0f;
  return levels;
}

struct WeberPennParams {
  std::string name;  // species name (informational)
  SpeciesSemantics semantics = SpeciesSemantics::WeberPenn;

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
  // Smooth (Arbaro): stems of level <= Levels · Smooth are smooth-shaded, the rest faceted;
  // at 0.2 or less every level is faceted. 1 (the default here) shades every level smoothly.
  float smooth = 1.0f;

  std::array<LevelParams, 4> level = default_level_params();  // levels 0..3
  LeafInstancing leaf{};

  // Parameters of recursion level n; level 3 serves every deeper level.
  const LevelParams& at_level(int n) const { return level[static_cast<std::size_t>(n < 3 ? n : 3)]; }

  friend bool operator==(const WeberPennParams&, const WeberPennParams&) = default;
};

// Throws InvalidParameter("<source>: param <Name>: value X is outside [a, b]") for the
// first parameter out of its range (NaN included), or a non-integer where one is needed.
void check_species_params(const WeberPennParams& params, std::string_view source = "params");

// Arbaro 1.9's defaults for every parameter it defines (its Params.java), with Arbaro
// semantics: what an Arbaro file leaves out means these. The parameters Arbaro does not have
// (ZScale, the Leaf* instancing extras) keep the defaults above.
WeberPennParams arbaro_default_params();

struct SpeciesReadOptions {
  // An unknown parameter name is a warning (through `warn`, with the closest valid name)
  // instead of an error, and the parameter is skipped.
  bool lenient = false;
  std::function<void(const std::string&)> warn;
};

// {"name": "...", "semantics": "arbaro", "params": {"Shape": 4, "0Length": 1, ...}}; absent
// params keep their defaults (semantics: "weber-penn" and the defaults above; "arbaro" and
// Arbaro's). `source` names the text in messages. Throws FileError for bad JSON, a
// non-number or an unknown name (naming the closest valid one), InvalidParameter for ranges.
WeberPennParams species_params_from_json(std::string_view text, std::string_view source = "<memory>",
                                         const SpeciesReadOptions& options = {});
// Every parameter, in the layout species_params_from_json reads.
std::string species_params_to_json(const WeberPennParams& params);

// Arbaro XML, with Arbaro's defaults and semantics. Arbaro refuses a name it does not
// define, and so does this (naming the closest valid name), except with options.lenient;
// treekit's own extras (ZScale, LeafDownAngle, ...) are accepted. Malformed XML, a missing
// <species> and non-numeric values are FileErrors.
WeberPennParams species_params_from_arbaro_xml(std::string_view text, std::string_view source = "<memory>",
                                               const SpeciesReadOptions& options = {});

// .json or Arbaro .xml by extension; errors name the file.
WeberPennParams load_species_params(const std::filesystem::path& file, const SpeciesReadOptions& options = {});

// The valid parameter name nearest to `name` by edit distance (ignoring case), for messages.
std::string closest_species_param_name(std::string_view name);

// Presets compiled into the library (data/species/*.json), sorted by name.
std::vector<std::string> bundled_species();
// Throws InvalidParameter("unknown species 'x' (known: a, b, ...)").
WeberPennParams bundled_species_params(std::string_view name);

}  // namespace treekit
