#include "treekit/tree/species_params.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <span>
#include <utility>
#include <variant>

#include <nlohmann/json.hpp>
#include <pugixml.hpp>

#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

namespace treekit {

// Defined in the source CMake generates from data/species/*.json: (name, JSON text) pairs.
std::span<const std::pair<std::string_view, std::string_view>> bundled_species_texts();

namespace {

// One named parameter: where it lives in WeberPennParams and its accepted range.
using Field = std::variant<float WeberPennParams::*, int WeberPennParams::*, float LevelParams::*, int LevelParams::*,
                           std::optional<float> LeafInstancing::*, float LeafInstancing::*, int LeafInstancing::*>;

struct ParamSpec {
  std::string name;
  Field field;
  int level = -1;  // for LevelParams fields
  double min = 0.0;
  double max = 0.0;
};

struct LevelSpec {
  std::string_view suffix;
  Field field;
  double min, max;
};

std::vector<ParamSpec> make_param_table() {
  using P = WeberPennParams;
  using L = LeafInstancing;
  std::vector<ParamSpec> t = {
      {"Shape", &P::shape, -1, 0, 8},
      {"BaseSize", &P::base_size, -1, 0, 1},
      {"Scale", &P::scale, -1, 1e-3, 1e4},
      {"ScaleV", &P::scale_v, -1, 0, 1e4},
      {"ZScale", &P::z_scale, -1, 1e-3, 1e3},
      {"ZScaleV", &P::z_scale_v, -1, 0, 1e3},
      {"Levels", &P::levels, -1, 1, 9},
      {"Ratio", &P::ratio, -1, 1e-6, 1},
      {"RatioPower", &P::ratio_power, -1, 0, 10},
      {"Lobes", &P::lobes, -1, 0, 64},
      {"LobeDepth", &P::lobe_depth, -1, 0, 0.99},
      {"Flare", &P::flare, -1, 0, 10},
      {"0BaseSplits", &P::base_splits, -1, 0, 32},
      {"0Scale", &P::trunk_scale, -1, 1e-3, 100},
      {"0ScaleV", &P::trunk_scale_v, -1, 0, 100},
      {"Leaves", &P::leaves, -1, -1000, 10000},
      {"LeafShape", &P::leaf_shape, -1, 0, 9},
      {"LeafScale", &P::leaf_scale, -1, 1e-6, 100},
      {"LeafScaleX", &P::leaf_scale_x, -1, 1e-6, 100},
      {"AttractionUp", &P::attraction_up, -1, -10, 10},
      {"PruneRatio", &P::prune_ratio, -1, 0, 1},
      {"PruneWidth", &P::prune_width, -1, 1e-3, 10},
      {"PruneWidthPeak", &P::prune_width_peak, -1, 0, 1},
      {"PrunePowerLow", &P::prune_power_low, -1, 0, 100},
      {"PrunePowerHigh", &P::prune_power_high, -1, 0, 100},
      {"LeafDownAngle", &L::down_angle, -1, -180, 180},
      {"LeafDownAngleV", &L::down_angle_v, -1, -180, 180},
      {"LeafRotate", &L::rotate, -1, -360, 360},
      {"LeafRotateV", &L::rotate_v, -1, -360, 360},
      {"LeafScaleV", &L::scale_v, -1, 0, 0.99},
      {"LeafScaleLengthPower", &L::scale_length_power, -1, 0, 8},
      {"LeafQuality", &L::quality, -1, 1e-3, 100},
      {"LeafDistrib", &L::distribution, -1, 0, 8},
      {"LeafBend", &L::bend, -1, 0, 1},
      {"LeafStemLen", &L::stem_length, -1, -100, 100},
      {"Smooth", &P::smooth, -1, 0, 1},
  };
  const LevelSpec per_level[] = {
      {"Length", &LevelParams::length, 0, 100},
      {"LengthV", &LevelParams::length_v, 0, 100},
      {"Taper", &LevelParams::taper, 0, 3},
      {"SegSplits", &LevelParams::seg_splits, 0, 10},
      {"SplitAngle", &LevelParams::split_angle, 0, 360},
      {"SplitAngleV", &LevelParams::split_angle_v, 0, 360},
      {"CurveRes", &LevelParams::curve_res, 1, 200},
      {"Curve", &LevelParams::curve, -3600, 3600},
      {"CurveBack", &LevelParams::curve_back, -3600, 3600},
      {"CurveV", &LevelParams::curve_v, -90, 3600},
      {"DownAngle", &LevelParams::down_angle, -180, 180},
      {"DownAngleV", &LevelParams::down_angle_v, -180, 180},
      {"Rotate", &LevelParams::rotate, -360, 360},
      {"RotateV", &LevelParams::rotate_v, -360, 360},
      {"Branches", &LevelParams::branches, 0, 1e5},
      {"BranchDist", &LevelParams::branch_dist, 0, 1},
  };
  for (int n = 0; n < 4; ++n)
    for (const LevelSpec& s : per_level) {
      std::string name(1, static_cast<char>('0' + n));
      name.append(s.suffix);
      // Level 0's Branches is the number of stems: a plant has one at least (Arbaro grows
      // nothing from 0), and each grows a whole tree.
      const bool stems = n == 0 && s.suffix == "Branches";
      t.push_back({std::move(name), s.field, n, stems ? 1.0 : s.min, stems ? 1e4 : s.max});
    }
  return t;
}

const std::vector<ParamSpec>& param_table() {
  static const std::vector<ParamSpec> table = make_param_table();
  return table;
}

const ParamSpec* find_param(std::string_view name) {
  for (const ParamSpec& s : param_table())
    if (s.name == name) return &s;
  return nullptr;
}

char lower(char c) { return c >= 'A' && c <= 'Z' ? char(c - 'A' + 'a') : c; }

// Levenshtein distance, ignoring case.
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// "unknown parameter name (did you mean X?)", as an error or, leniently, a warning.
void unknown_param(std::string_view source, const std::string& name, const SpeciesReadOptions& options) {
  const std::string message = std::string(source) + ": param " + name + ": unknown parameter name (did you mean " +
                              closest_species_param_name(name) + "?)";
  if (!options.lenient) throw FileError(message);
  if (options.warn) options.warn(message + "; skipped");
}

bool is_integer_field(const Field& f) {
  return std::holds_alternative<int WeberPennParams::*>(f) || std::holds_alternative<int LevelParams::*>(f) ||
         std::holds_alternative<int LeafInstancing::*>(f);
}

// The value of a parameter, or nullopt for an unset optional one.
std::optional<double> get_value(const WeberPennParams& p, const ParamSpec& s) {
  const LevelParams& lp = p.level[static_cast<std::size_t>(std::max(0, s.level))];
  return std::visit(
      [&](auto member) -> std::optional<double> {
        using M = decltype(member);
        if constexpr (std::is_same_v<M, float WeberPennParams::*> || std::is_same_v<M, int WeberPennParams::*>)
          return static_cast<double>(p.*member);
        else if constexpr (std::is_same_v<M, float LevelParams::*> || std::is_same_v<M, int LevelParams::*>)
          return static_cast<double>(lp.*member);
        else if constexpr (std::is_same_v<M, std::optional<float> LeafInstancing::*>) {
          const auto& v = p.leaf.*member;
          return v ? std::optional<double>(*v) : std::nullopt;
        } else
          return static_cast<double>(p.leaf.*member);
      },
      s.field);
}

void set_value(WeberPennParams& p, const ParamSpec& s, double value) {
  LevelParams& lp = p.level[static_cast<std::size_t>(std::max(0, s.level))];
  std::visit(
      [&](auto member) {
        using M = decltype(member);
        if constexpr (std::is_same_v<M, float WeberPennParams::*>)
          p.*member = static_cast<float>(value);
        else if constexpr (std::is_same_v<M, int WeberPennParams::*>)
          p.*member = static_cast<int>(std::lround(value));
        else if constexpr (std::is_same_v<M, float LevelParams::*>)
          lp.*member = static_cast<float>(value);
        else if constexpr (std::is_same_v<M, int LevelParams::*>)
          lp.*member = static_cast<int>(std::lround(value));
        else if constexpr (std::is_same_v<M, std::optional<float> LeafInstancing::*>)
          p.leaf.*member = static_cast<float>(value);
        else if constexpr (std::is_same_v<M, float LeafInstancing::*>)
          p.leaf.*member = static_cast<float>(value);
        else
          p.leaf.*member = static_cast<int>(std::lround(value));
      },
      s.field);
}

std::string format_number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

// The shortest decimal that reads back to the same float.
std::string format_float(float v) {
  char buf[40];
  for (int digits = 6; digits <= 9; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, static_cast<double>(v));
    if (std::strtof(buf, nullptr) == v) break;
  }
  return buf;
}

// Inclusive bounds, as a float field holds them: 0.99 read back from a float is 0.99000001,
// which is the documented bound and not beyond it.
bool within(double v, const ParamSpec& s) {
  if (!std::isfinite(v)) return false;
  if (v >= s.min && v <= s.max) return true;
  return static_cast<float>(v) == static_cast<float>(s.min) || static_cast<float>(v) == static_cast<float>(s.max);
}

[[noreturn]] void range_error(std::string_view source, const ParamSpec& s, double value) {
  throw InvalidParameter(std::string(source) + ": param " + s.name + ": value " + format_number(value) +
                         " is outside [" + format_number(s.min) + ", " + format_number(s.max) + "]");
}

// Checks `value` against the spec and stores it; reading and checking share this path so a
// file can never smuggle in what check_species_params would refuse.
void assign_checked(WeberPennParams& p, const ParamSpec& s, double value, std::string_view source) {
  if (!within(value, s)) range_error(source, s, value);
  if (is_integer_field(s.field) && value != std::floor(value))
    throw InvalidParameter(std::string(source) + ": param " + s.name + ": value " + format_number(value) +
                           " is not an integer");
  set_value(p, s, value);
}

// Arbaro writes LeafShape as a name ("disc", "disc2", "square", "sphere", ...).
int leaf_shape_from_name(std::string_view name) {
  if (name.starts_with("disc") || name == "blade" || name == "default") return 0;
  if (name == "square" || name == "quad") return 1;
  return 2;
}

std::optional<double> parse_number(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || text.empty()) return std::nullopt;
  return v;
}

}  // namespace

const char* species_semantics_name(SpeciesSemantics semantics) {
  return semantics == SpeciesSemantics::Arbaro ? "arbaro" : "weber-penn";
}

std::string closest_species_param_name(std::string_view name) {
  const std::string* best = nullptr;
  std::size_t best_distance = std::numeric_limits<std::size_t>::max();
  for (const ParamSpec& s : param_table()) {
    const std::size_t d = edit_distance(name, s.name);
    if (d < best_distance) {
      best_distance = d;
      best = &s.name;
    }
  }
  return best ? *best : std::string();
}

WeberPennParams arbaro_default_params() {
  WeberPennParams p;
  p.semantics = SpeciesSemantics::Arbaro;
  p.shape = 0;
  p.base_size = 0.25f;
  p.scale = 10.0f;
  p.scale_v = 0.0f;
  p.levels = 3;
  p.ratio = 0.05f;
  p.ratio_power = 1.0f;
  p.lobes = 0;
  p.lobe_depth = 0.0f;
  p.flare = 0.5f;
  p.base_splits = 0;
  p.trunk_scale = 1.0f;
  p.trunk_scale_v = 0.0f;
  p.leaves = 0.0f;
  p.leaf_shape = 0;
  p.leaf_scale = 0.2f;
  p.leaf_scale_x = 0.5f;
  p.attraction_up = 0.0f;
  p.prune_ratio = 0.0f;
  p.prune_width = 0.5f;
  p.prune_width_peak = 0.5f;
  p.prune_power_low = 0.5f;
  p.prune_power_high = 0.5f;
  p.smooth = 0.5f;
  p.leaf.quality = 1.0f;
  p.leaf.distribution = 4;
  p.leaf.bend = 0.3f;
  p.leaf.stem_length = 0.5f;
  // Params.java's dbl4Param/int4Param defaults, levels 0..3.
  constexpr float length[] = {1.0f, 0.5f, 0.5f, 0.5f};
  constexpr int curve_res[] = {3, 3, 1, 1};
  constexpr float down_angle[] = {0.0f, 30.0f, 30.0f, 30.0f};
  constexpr float rotate[] = {0.0f, 120.0f, 120.0f, 120.0f};
  constexpr float branches[] = {1.0f, 10.0f, 5.0f, 5.0f};
  constexpr float branch_dist[] = {0.0f, 1.0f, 1.0f, 1.0f};
  for (std::size_t n = 0; n < 4; ++n) {
    LevelParams& l = p.level[n];
    l = LevelParams{};
    l.length = length[n];
    l.length_v = 0.0f;
    l.taper = 1.0f;
    l.curve_res = curve_res[n];
    l.down_angle = down_angle[n];
    l.rotate = rotate[n];
    l.branches = branches[n];
    l.branch_dist = branch_dist[n];
  }
  return p;
}

void check_species_params(const WeberPennParams& params, std::string_view source) {
  for (const ParamSpec& s : param_table()) {
    const std::optional<double> v = get_value(params, s);
    if (!v) continue;
    if (!within(*v, s)) range_error(source, s, *v);
  }
}

WeberPennParams species_params_from_json(std::string_view text, std::string_view source,
                                         const SpeciesReadOptions& options) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    throw FileError(std::string(source) + ": malformed JSON at byte " + std::to_string(e.byte));
  } catch (const nlohmann::json::exception& e) {  // e.g. a number no double holds (1e999)
    throw FileError(std::string(source) + ": malformed JSON: " + e.what());
  }
  if (!j.is_object()) throw FileError(std::string(source) + ": expected a JSON object");
  WeberPennParams p;
  if (auto it = j.find("semantics"); it != j.end()) {
    const std::string name = it->is_string() ? it->get<std::string>() : "";
    if (name == "arbaro")
      p = arbaro_default_params();
    else if (name != "weber-penn")
      throw FileError(std::string(source) + ": semantics: expected \"weber-penn\" or \"arbaro\", got " + it->dump());
  }
  if (auto it = j.find("name"); it != j.end()) {
    if (!it->is_string()) throw FileError(std::string(source) + ": name: expected a string");
    p.name = it->get<std::string>();
  }
  const auto params = j.find("params");
  if (params == j.end() || !params->is_object())
    throw FileError(std::string(source) + ": params: expected an object of Weber-Penn parameters");
  for (const auto& [key, value] : params->items()) {
    const ParamSpec* spec = find_param(key);
    if (!spec) {
      unknown_param(source, key, options);
      continue;
    }
    if (key == "LeafShape" && value.is_string()) {
      p.leaf_shape = leaf_shape_from_name(value.get<std::string>());
      continue;
    }
    if (!value.is_number())
      throw FileError(std::string(source) + ": param " + key + ": expected a number, got " + value.dump());
    assign_checked(p, *spec, value.get<double>(), source);
  }
  check_species_params(p, source);
  return p;
}

std::string species_params_to_json(const WeberPennParams& params) {
  std::string out = "{\n  \"name\": " + nlohmann::json(params.name).dump() + ",\n";
  if (params.semantics != SpeciesSemantics::WeberPenn)
    out += "  \"semantics\": \"" + std::string(species_semantics_name(params.semantics)) + "\",\n";
  out += "  \"params\": {";
  bool first = true;
  for (const ParamSpec& s : param_table()) {
    const std::optional<double> v = get_value(params, s);
    if (!v) continue;
    out += first ? "\n" : ",\n";
    first = false;
    out += "    \"" + s.name +
           "\": " + (is_integer_field(s.field) ? format_number(*v) : format_float(static_cast<float>(*v)));
  }
  out += "\n  }\n}\n";
  return out;
}

WeberPennParams species_params_from_arbaro_xml(std::string_view text, std::string_view source,
                                               const SpeciesReadOptions& options) {
  pugi::xml_document doc;
  const pugi::xml_parse_result parsed = doc.load_buffer(text.data(), text.size());
  if (!parsed)
    throw FileError(std::string(source) + ": malformed XML at byte " + std::to_string(parsed.offset) + ": " +
                    parsed.description());
  pugi::xml_node species = doc.child("arbaro").child("species");
  if (!species) species = doc.child("species");
  if (!species) throw FileError(std::string(source) + ": no <species> element (expected <arbaro><species ...>)");

  WeberPennParams p = arbaro_default_params();
  p.name = species.attribute("name").as_string();
  for (const pugi::xml_node param : species.children("param")) {
    const std::string name = param.attribute("name").as_string();
    const pugi::xml_attribute value_attr = param.attribute("value");
    if (name.empty()) throw FileError(std::string(source) + ": <param> without a name attribute");
    if (!value_attr) throw FileError(std::string(source) + ": param " + name + ": missing value attribute");
    if (name == "Species") {  // Arbaro's own name for the species, also written as an attribute
      p.name = value_attr.as_string();
      continue;
    }
    const ParamSpec* spec = find_param(name);
    if (!spec) {
      unknown_param(source, name, options);
      continue;
    }
    const std::string_view value_text = value_attr.as_string();
    if (name == "LeafShape") {
      if (const auto v = parse_number(value_text))
        assign_checked(p, *spec, *v, source);
      else
        p.leaf_shape = leaf_shape_from_name(value_text);
      continue;
    }
    const std::optional<double> v = parse_number(value_text);
    if (!v)
      throw FileError(std::string(source) + ": param " + name + ": '" + std::string(value_text) + "' is not a number");
    assign_checked(p, *spec, *v, source);
  }
  check_species_params(p, source);
  return p;
}

WeberPennParams load_species_params(const std::filesystem::path& file, const SpeciesReadOptions& read_options) {
  const std::string source = file.string();
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext != ".json" && ext != ".xml")
    throw FileError(source + ": unknown species file type '" + ext + "' (expected .json or Arbaro .xml)");
  ReadFileOptions options;
  options.max_bytes = kMaxSettingsFileBytes;
  const std::string text = read_file_text(file, options);
  return ext == ".json" ? species_params_from_json(text, source, read_options)
                        : species_params_from_arbaro_xml(text, source, read_options);
}

std::vector<std::string> bundled_species() {
  std::vector<std::string> names;
  for (const auto& [name, json] : bundled_species_texts()) names.emplace_back(name);
  std::sort(names.begin(), names.end());
  return names;
}

WeberPennParams bundled_species_params(std::string_view name) {
  for (const auto& [preset, json] : bundled_species_texts())
    if (preset == name) return species_params_from_json(json, "bundled species '" + std::string(name) + "'");
  std::string known, closest;
  std::size_t closest_distance = std::numeric_limits<std::size_t>::max();
  for (const std::string& n : bundled_species()) {
    known += (known.empty() ? "" : ", ") + n;
    const std::size_t d = edit_distance(name, n);
    if (d < closest_distance) {
      closest_distance = d;
      closest = n;
    }
  }
  // Only a near miss is a typo worth naming; "baobab" is nothing like a tupelo.
  const bool typo = closest_distance <= std::max<std::size_t>(2, name.size() / 4);
  throw InvalidParameter("unknown species '" + printable(name, 80) + "' (known: " + known +
                         (typo ? "; did you mean " + closest + "?" : std::string()) + ")");
}

}  // namespace treekit
