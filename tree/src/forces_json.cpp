// Reading force-field descriptions (docs/forces.md). Every object's keys are checked, so a
// misspelt or unknown field is refused instead of silently ignored.

#include <cmath>
#include <initializer_list>
#include <string>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "json_fields.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/forces.h"

namespace treekit {
namespace {

using Json = nlohmann::json;

// JSON has no NaN or infinity, but hand-edited files and other tools' output contain them;
// they are turned into marker strings so the error names the field instead of a byte offset.
constexpr const char* kNonFiniteMarker = "__treekit_non_finite__:";

std::string mark_non_finite_tokens(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      out += c;
      if (c == '\\' && i + 1 < text.size())
        out += text[++i];
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"') {
      in_string = true;
      out += c;
      continue;
    }
    bool replaced = false;
    for (const char* token : {"-Infinity", "Infinity", "-NaN", "NaN", "-inf", "inf", "-nan", "nan"}) {
      const std::string_view tok(token);
      const bool starts_word = i == 0 || !(std::isalnum(static_cast<unsigned char>(text[i - 1])) || text[i - 1] == '_');
      if (starts_word && text.substr(i, tok.size()) == tok &&
          (i + tok.size() == text.size() || !std::isalnum(static_cast<unsigned char>(text[i + tok.size()])))) {
        out += '"';
        out += kNonFiniteMarker;
        out += tok;
        out += '"';
        i += tok.size() - 1;
        replaced = true;
        break;
      }
    }
    if (!replaced) out += c;
  }
  return out;
}

class Reader {
 public:
  explicit Reader(std::string_view source) : source_(source) {}

  [[noreturn]] void fail(const std::string& field, const std::string& problem) const {
    detail::json_fail(source_, field, problem);
  }

  void check_keys(const Json& obj, const std::string& field, std::initializer_list<const char*> allowed) const {
    detail::json_check_keys(obj, source_, field, allowed);
  }

  static std::string join(const std::string& field, const std::string& key) { return detail::json_join(field, key); }

  double number(const Json& v, const std::string& field) const {
    if (v.is_string()) {
      const std::string s = v.get<std::string>();
      if (s.rfind(kNonFiniteMarker, 0) == 0)
        fail(field, "not a finite number (" + s.substr(std::string(kNonFiniteMarker).size()) + ")");
    }
    return detail::json_number(v, source_, field);
  }

  // Fields stored as floats: a double beyond float range would become infinity and then
  // silently act as nothing (NaN bends are dropped), so it is refused here.
  static constexpr double kMaxFloatField = 1.0e30;
  float to_float(double d, const std::string& field) const {
    if (std::abs(d) > kMaxFloatField)
      fail(field, format(d) + " is beyond the accepted magnitude (" + format(kMaxFloatField) + ")");
    return static_cast<float>(d);
  }

  float non_negative(const Json& v, const std::string& field) const {
    const double d = number(v, field);
    if (d < 0.0) fail(field, "negative (" + format(d) + ")");
    return to_float(d, field);
  }

  float positive(const Json& v, const std::string& field) const {
    const double d = number(v, field);
    if (!(d > 0.0)) fail(field, "must be positive (" + format(d) + ")");
    return to_float(d, field);
  }

  glm::vec3 vec3(const Json& v, const std::string& field) const {
    if (!v.is_array() || v.size() != 3) fail(field, "expected an array of 3 numbers");
    glm::vec3 out;
    for (int k = 0; k < 3; ++k) {
      const std::string fk = field + "[" + std::to_string(k) + "]";
      out[k] = to_float(number(v[k], fk), fk);
    }
    return out;
  }

  Interpolation interpolation(const Json& v, const std::string& field) const {
    if (!v.is_string()) fail(field, "expected \"catmull_rom\" or \"smoothstep\"");
    const std::string s = v.get<std::string>();
    if (s == "catmull_rom") return Interpolation::CatmullRom;
    if (s == "smoothstep") return Interpolation::Smoothstep;
    fail(field, "unknown interpolation \"" + s + "\" (expected catmull_rom or smoothstep)");
  }

  static std::string format(double d) {
    std::string s = std::to_string(d);
    while (s.size() > 1 && s.back() == '0') s.pop_back();
    if (!s.empty() && s.back() == '.') s.pop_back();
    return s;
  }

 private:
  std::string_view source_;
};

void read_wind(const Reader& r, const Json& j, WindField& w) {
  const std::string f = "wind";
  r.check_keys(j, f,
               {"direction", "speed", "gust_strength", "gust_length", "gust_width", "gust_time", "turbulence",
                "turbulence_length", "turbulence_time", "sway", "damping_ratio"});
  if (j.contains("direction")) {
    const glm::vec3 d = r.vec3(j["direction"], "wind.direction");
    if (glm::dot(d, d) <= 1e-20f) r.fail("wind.direction", "zero vector");
    w.direction = glm::normalize(d);
  }
  // Bending goes with the square of the speed in float: far beyond any real wind it would
  // overflow to infinity, and a non-finite bend is dropped as if there were no wind.
  constexpr float kMaxWindSpeed = 1000.0f;  // m/s; the strongest gusts measured are near 110
  const auto speed = [&](const char* key) {
    const float v = r.non_negative(j[key], std::string("wind.") + key);
    if (v > kMaxWindSpeed)
      r.fail(std::string("wind.") + key,
             Reader::format(v) + " m/s is beyond the accepted " + Reader::format(kMaxWindSpeed) + " m/s");
    return v;
  };
  if (j.contains("speed")) w.speed = speed("speed");
  if (j.contains("gust_strength")) w.gust_strength = r.non_negative(j["gust_strength"], "wind.gust_strength");
  if (j.contains("gust_length")) w.gust_length = r.positive(j["gust_length"], "wind.gust_length");
  if (j.contains("gust_width")) w.gust_width = r.positive(j["gust_width"], "wind.gust_width");
  if (j.contains("gust_time")) w.gust_time = r.positive(j["gust_time"], "wind.gust_time");
  if (j.contains("turbulence")) w.turbulence = r.non_negative(j["turbulence"], "wind.turbulence");
  if (j.contains("turbulence_length"))
    w.turbulence_length = r.positive(j["turbulence_length"], "wind.turbulence_length");
  if (j.contains("turbulence_time")) w.turbulence_time = r.positive(j["turbulence_time"], "wind.turbulence_time");
  if (j.contains("sway")) w.sway = r.non_negative(j["sway"], "wind.sway");
  if (j.contains("damping_ratio")) w.damping_ratio = r.positive(j["damping_ratio"], "wind.damping_ratio");
}

void read_response(const Reader& r, const Json& j, BranchResponse& resp) {
  r.check_keys(j, "response",
               {"wind_coefficient", "slenderness_exponent", "wood_modulus", "level_scale", "frequency_scale",
                "min_frequency", "max_frequency"});
  if (j.contains("wind_coefficient"))
    resp.wind_coefficient = r.non_negative(j["wind_coefficient"], "response.wind_coefficient");
  if (j.contains("slenderness_exponent"))
    resp.slenderness_exponent = r.non_negative(j["slenderness_exponent"], "response.slenderness_exponent");
  if (j.contains("wood_modulus")) resp.wood_modulus = r.positive(j["wood_modulus"], "response.wood_modulus");
  if (j.contains("level_scale")) {
    const Json& a = j["level_scale"];
    if (!a.is_array() || a.empty()) r.fail("response.level_scale", "expected a non-empty array of numbers");
    resp.level_scale.clear();
    for (std::size_t i = 0; i < a.size(); ++i)
      resp.level_scale.push_back(r.non_negative(a[i], "response.level_scale[" + std::to_string(i) + "]"));
  }
  if (j.contains("frequency_scale"))
    resp.frequency_scale = r.positive(j["frequency_scale"], "response.frequency_scale");
  if (j.contains("min_frequency")) resp.min_frequency = r.positive(j["min_frequency"], "response.min_frequency");
  if (j.contains("max_frequency")) resp.max_frequency = r.positive(j["max_frequency"], "response.max_frequency");
  if (resp.max_frequency < resp.min_frequency)
    r.fail("response.max_frequency", "below min_frequency (" + Reader::format(resp.max_frequency) + ")");
}

template <class Key, class Fill>
std::vector<Key> read_keys(const Reader& r, const Json& a, const std::string& field, Fill fill) {
  if (!a.is_array() || a.empty()) r.fail(field, "expected a non-empty array of keys");
  std::vector<Key> keys;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string kf = field + "[" + std::to_string(i) + "]";
    Key k;
    fill(a[i], kf, k);
    if (!keys.empty() && !(k.time > keys.back().time))
      r.fail(kf + ".time",
             "times must increase (" + Reader::format(k.time) + " after " + Reader::format(keys.back().time) + ")");
    keys.push_back(k);
  }
  return keys;
}

void read_selection(const Reader& r, const Json& j, const std::string& f, BranchSelection& s) {
  r.check_keys(j, f, {"ids", "sphere", "box"});
  if (j.contains("ids")) {
    const Json& a = j["ids"];
    if (!a.is_array()) r.fail(f + ".ids", "expected an array of branch ids");
    for (std::size_t i = 0; i < a.size(); ++i) {
      const std::string kf = f + ".ids[" + std::to_string(i) + "]";
      const double d = r.number(a[i], kf);
      if (d < 0 || d != std::floor(d) || d > 4294967295.0) r.fail(kf, "not a branch id (" + Reader::format(d) + ")");
      s.ids.push_back(static_cast<std::uint32_t>(d));
    }
  }
  if (j.contains("sphere")) {
    const Json& sp = j["sphere"];
    r.check_keys(sp, f + ".sphere", {"center", "radius"});
    if (!sp.contains("center") || !sp.contains("radius")) r.fail(f + ".sphere", "needs center and radius");
    s.has_sphere = true;
    s.sphere_center = r.vec3(sp["center"], f + ".sphere.center");
    s.sphere_radius = r.non_negative(sp["radius"], f + ".sphere.radius");
  }
  if (j.contains("box")) {
    const Json& bx = j["box"];
    r.check_keys(bx, f + ".box", {"min", "max"});
    if (!bx.contains("min") || !bx.contains("max")) r.fail(f + ".box", "needs min and max");
    s.has_box = true;
    s.box_min = r.vec3(bx["min"], f + ".box.min");
    s.box_max = r.vec3(bx["max"], f + ".box.max");
    for (int k = 0; k < 3; ++k)
      if (s.box_max[k] < s.box_min[k]) r.fail(f + ".box.max", "below box.min");
  }
  if (s.ids.empty() && !s.has_sphere && !s.has_box) r.fail(f, "selects nothing (give ids, sphere or box)");
}

}  // namespace

ForceField forces_from_json(std::string_view text, std::string_view source) {
  const Reader r(source);
  Json root;
  try {
    root = Json::parse(mark_non_finite_tokens(text));
  } catch (const Json::exception& e) {  // parse errors, and numbers no double holds (1e999)
    throw FileError(std::string(source) + ": not valid JSON: " + printable(e.what(), 160));
  }
  r.check_keys(
      root, "",
      {"format", "version", "seed", "loop_period", "wind", "response", "bend", "keyed", "colliders", "collision"});
  if (root.contains("format") && root["format"] != "treekit-forces") r.fail("format", "expected \"treekit-forces\"");
  if (root.contains("version") && r.number(root["version"], "version") != 1.0)
    r.fail("version", "unsupported (this build reads version 1)");

  ForceField field;
  if (root.contains("seed")) {
    const double s = r.number(root["seed"], "seed");
    if (s < 0 || s != std::floor(s) || s > 4294967295.0) r.fail("seed", "expected a non-negative integer");
    field.seed = static_cast<std::uint32_t>(s);
  }
  if (root.contains("loop_period")) field.loop_period = r.non_negative(root["loop_period"], "loop_period");
  if (root.contains("wind")) read_wind(r, root["wind"], field.wind);
  if (root.contains("response")) read_response(r, root["response"], field.response);
  if (root.contains("bend")) {
    const Json& b = root["bend"];
    r.check_keys(b, "bend", {"exact_turn_limit_degrees", "max_turn_degrees"});
    constexpr float deg = 0.017453292f;
    if (b.contains("exact_turn_limit_degrees"))
      field.bend.exact_turn_limit =
          deg * r.non_negative(b["exact_turn_limit_degrees"], "bend.exact_turn_limit_degrees");
    if (b.contains("max_turn_degrees"))
      field.bend.max_turn = deg * r.positive(b["max_turn_degrees"], "bend.max_turn_degrees");
    if (!(field.bend.max_turn < 1.5707963f))
      r.fail("bend.max_turn_degrees", "must stay below 90 (a segment would fold back)");
    if (!(field.bend.exact_turn_limit < field.bend.max_turn))
      r.fail("bend.exact_turn_limit_degrees", "must be below max_turn_degrees");
  }
  if (root.contains("collision")) {
    const Json& c = root["collision"];
    r.check_keys(c, "collision", {"tolerance", "include_tube_radius", "max_iterations"});
    if (c.contains("tolerance")) field.collision.tolerance = r.positive(c["tolerance"], "collision.tolerance");
    if (c.contains("include_tube_radius")) {
      if (!c["include_tube_radius"].is_boolean()) r.fail("collision.include_tube_radius", "expected true or false");
      field.collision.include_tube_radius = c["include_tube_radius"].get<bool>();
    }
    if (c.contains("max_iterations")) {
      const double n = r.number(c["max_iterations"], "collision.max_iterations");
      if (n < 1 || n > 1000 || n != std::floor(n)) r.fail("collision.max_iterations", "expected an integer in 1..1000");
      field.collision.max_iterations = static_cast<int>(n);
    }
  }
  if (root.contains("keyed")) {
    const Json& a = root["keyed"];
    if (!a.is_array()) r.fail("keyed", "expected an array");
    for (std::size_t i = 0; i < a.size(); ++i) {
      const std::string f = "keyed[" + std::to_string(i) + "]";
      const Json& k = a[i];
      r.check_keys(k, f, {"select", "keys", "interpolation"});
      if (!k.contains("select")) r.fail(f + ".select", "missing");
      if (!k.contains("keys")) r.fail(f + ".keys", "missing");
      KeyedForce kf;
      read_selection(r, k["select"], f + ".select", kf.select);
      if (k.contains("interpolation")) kf.interpolation = r.interpolation(k["interpolation"], f + ".interpolation");
      kf.keys =
          read_keys<ForceKey>(r, k["keys"], f + ".keys", [&](const Json& j, const std::string& kf_, ForceKey& key) {
            r.check_keys(j, kf_, {"time", "force"});
            if (!j.contains("time") || !j.contains("force")) r.fail(kf_, "needs time and force");
            key.time = r.number(j["time"], kf_ + ".time");
            key.force = r.vec3(j["force"], kf_ + ".force");
          });
      field.keyed.push_back(std::move(kf));
    }
  }
  if (root.contains("colliders")) {
    const Json& a = root["colliders"];
    if (!a.is_array()) r.fail("colliders", "expected an array");
    for (std::size_t i = 0; i < a.size(); ++i) {
      const std::string f = "colliders[" + std::to_string(i) + "]";
      const Json& c = a[i];
      r.check_keys(c, f, {"type", "radius", "segment", "path", "interpolation"});
      if (!c.contains("type") || !c["type"].is_string()) r.fail(f + ".type", "missing (sphere or capsule)");
      const std::string type = c["type"].get<std::string>();
      MovingCollider mc;
      if (type == "capsule") {
        if (!c.contains("segment") || !c["segment"].is_array() || c["segment"].size() != 2)
          r.fail(f + ".segment", "a capsule needs two end points [[x,y,z],[x,y,z]]");
        mc.segment_a = r.vec3(c["segment"][0], f + ".segment[0]");
        mc.segment_b = r.vec3(c["segment"][1], f + ".segment[1]");
      } else if (type == "sphere") {
        if (c.contains("segment")) r.fail(f + ".segment", "only a capsule has a segment");
      } else {
        r.fail(f + ".type", "unknown type \"" + type + "\" (expected sphere or capsule)");
      }
      if (!c.contains("radius")) r.fail(f + ".radius", "missing");
      mc.radius = r.positive(c["radius"], f + ".radius");
      if (c.contains("interpolation")) mc.interpolation = r.interpolation(c["interpolation"], f + ".interpolation");
      if (!c.contains("path")) r.fail(f + ".path", "missing");
      mc.path = read_keys<PathKey>(r, c["path"], f + ".path", [&](const Json& j, const std::string& kf_, PathKey& key) {
        r.check_keys(j, kf_, {"time", "position"});
        if (!j.contains("time") || !j.contains("position")) r.fail(kf_, "needs time and position");
        key.time = r.number(j["time"], kf_ + ".time");
        key.position = r.vec3(j["position"], kf_ + ".position");
      });
      field.colliders.push_back(std::move(mc));
    }
  }
  return field;
}

ForceField read_forces(const std::filesystem::path& path) {
  ReadFileOptions options;
  options.max_bytes = kMaxSettingsFileBytes;
  return forces_from_json(read_file_text(path, options), path.string());
}

}  // namespace treekit
