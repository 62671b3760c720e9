#include "treekit/mesh/mesh_io.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <stdexcept>
#include <string>
#include <string_view>
#include <tuple>

#include <glm/geometric.hpp>

#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

#include "append_number.h"
#include "obj_encoder.h"
#include "render_split.h"

namespace treekit {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

[[noreturn]] void fail(const std::filesystem::path& path, std::size_t line, const std::string& what) {
  throw FileError(path.string() + (line ? ":" + std::to_string(line) : std::string()) + ": " + what);
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Splits on blanks.
std::vector<std::string_view> tokens(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
    const std::size_t start = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t' && s[i] != '\r') ++i;
    if (i > start) out.push_back(s.substr(start, i - start));
  }
  return out;
}

template <typename T>
bool parse_number(std::string_view s, T& value) {
  const char* end = s.data() + s.size();
  const char* begin = s.data();
  if (begin != end && *begin == '+') ++begin;
  const auto r = std::from_chars(begin, end, value);
  return r.ec == std::errc() && r.ptr == end;
}

float parse_float(std::string_view s, const std::filesystem::path& path, std::size_t line) {
  double v = 0.0;
  if (!parse_number(s, v)) fail(path, line, "'" + std::string(s) + "' is not a number");
  if (!std::isfinite(v) || std::abs(v) > 3.0e38) fail(path, line, "value '" + std::string(s) + "' is not finite");
  return static_cast<float>(v);
}

// A value read as an index, for a message: NaN, infinite or fractional values as they are.
std::string index_text(double v) {
  if (v == std::floor(v) && std::abs(v) < 9.0e15) return std::to_string(static_cast<long long>(v));
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// ---------------------------------------------------------------- OBJ

// Resolves a 1-based (or negative, relative) OBJ index against `count` entries.
std::uint32_t obj_index(std::string_view s, std::size_t count, const char* what, const std::filesystem::path& path,
                        std::size_t line) {
  long long i = 0;
  if (!parse_number(s, i)) fail(path, line, std::string("bad ") + what + " index '" + std::string(s) + "'");
  const long long resolved = i < 0 ? static_cast<long long>(count) + i : i - 1;
  if (i == 0 || resolved < 0 || resolved >= static_cast<long long>(count))
    fail(path, line,
         std::string(what) + " index " + std::to_string(i) + " out of range (" + std::to_string(count) + " defined)");
  return static_cast<std::uint32_t>(resolved);
}

using detail::append_number;

// ---------------------------------------------------------------- PLY

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::Int8:
    case PlyType::UInt8:
      return 1;
    case PlyType::Int16:
    case PlyType::UInt16:
      return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32:
      return 4;
    case PlyType::Float64:
      return 8;
  }
  return 0;
}

bool ply_type(std::string_view s, PlyType& t) {
  static const std::pair<std::string_view, PlyType> names[] = {
      {"char", PlyType::Int8},      {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},
      {"uint8", PlyType::UInt8},    {"short", PlyType::Int16},     {"int16", PlyType::Int16},
      {"ushort", PlyType::UInt16},  {"uint16", PlyType::UInt16},   {"int", PlyType::Int32},
      {"int32", PlyType::Int32},    {"uint", PlyType::UInt32},     {"uint32", PlyType::UInt32},
      {"float", PlyType::Float32},  {"float32", PlyType::Float32}, {"double", PlyType::Float64},
      {"float64", PlyType::Float64}};
  for (const auto& [name, type] : names)
    if (s == name) {
      t = type;
      return true;
    }
  return false;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::Float32;
  bool is_list = false;
  PlyType count_type = PlyType::UInt8;
};

struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { Ascii, BinaryLittle, BinaryBig };

// Reads scalars from the body of a PLY file in any of its formats.
class PlyBody {
 public:
  PlyBody(std::string_view data, PlyFormat format, const std::filesystem::path& path, std::size_t first_line)
      : data_(data), format_(format), path_(path), line_(first_line) {}

  double read(PlyType type) {
    if (format_ == PlyFormat::Ascii) return read_ascii(type);
    const std::size_t n = ply_size(type);
    if (pos_ + n > data_.size()) fail(path_, 0, "binary data ends early (truncated file)");
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, n);
    pos_ += n;
    const bool swap = (format_ == PlyFormat::BinaryBig) == (std::endian::native == std::endian::little);
    if (swap) std::reverse(b, b + n);
    switch (type) {
      case PlyType::Int8: {
        std::int8_t v;
        std::memcpy(&v, b, 1);
        return v;
      }
      case PlyType::UInt8:
        return b[0];
      case PlyType::Int16: {
        std::int16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::UInt16: {
        std::uint16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::Int32: {
        std::int32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::UInt32: {
        std::uint32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::Float32: {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::Float64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0.0;
  }
  std::size_t remaining_bytes() const { return data_.size() - pos_; }
  std::size_t line() const { return format_ == PlyFormat::Ascii ? line_ : 0; }

 private:
  double read_ascii(PlyType type) {
    while (pos_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[pos_]))) {
      if (data_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= data_.size()) fail(path_, line_, "data ends early (truncated file)");
    const std::size_t start = pos_;
    while (pos_ < data_.size() && !std::isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
    const std::string_view token = data_.substr(start, pos_ - start);
    double v = 0.0;
    if (!parse_number(token, v)) fail(path_, line_, "'" + std::string(token) + "' is not a number");
    if (type != PlyType::Float32 && type != PlyType::Float64 && v != std::floor(v))
      fail(path_, line_, "'" + std::string(token) + "' is not an integer");
    return v;
  }
  std::string_view data_;
  PlyFormat format_;
  const std::filesystem::path& path_;
  std::size_t line_;
  std::size_t pos_ = 0;
};

// UVs per triangle corner: across the seam the corners below u = 0.5 move to u + 1, and
// poles (cap centres, apices: no angle around the axis) take the mean u of the other
// corners, so interpolation inside every triangle is continuous. `changed` marks corners
// whose UV differs from their vertex's.
struct CornerUvs {
  std::vector<glm::vec2> uv;  // 3 per triangle
  std::vector<char> changed;
};

std::vector<char> pole_flags(const Mesh& m, const std::vector<std::uint32_t>& poles) {
  std::vector<char> is_pole(m.positions.size(), 0);
  for (std::uint32_t p : poles)
    if (p < is_pole.size()) is_pole[p] = 1;
  return is_pole;
}

// The corner UVs of triangle `t` into uv[3], changed[3].
void triangle_corner_uvs(const Mesh& m, const std::vector<char>& is_pole, std::size_t t, glm::vec2* uv, char* changed) {
  float lo = 2.0f, hi = -2.0f;
  for (int k = 0; k < 3; ++k) {
    const std::uint32_t v = m.triangles[t][k];
    uv[k] = m.uvs[v];
    changed[k] = 0;
    if (is_pole[v]) continue;
    lo = std::min(lo, m.uvs[v].x);
    hi = std::max(hi, m.uvs[v].x);
  }
  float sum = 0.0f;
  int count = 0;
  for (int k = 0; k < 3; ++k) {
    if (is_pole[m.triangles[t][k]]) continue;
    if (hi - lo > 0.5f && uv[k].x < 0.5f) {
      uv[k].x += 1.0f;
      changed[k] = 1;
    }
    sum += uv[k].x;
    ++count;
  }
  for (int k = 0; k < 3; ++k)
    if (is_pole[m.triangles[t][k]] && count > 0) {
      uv[k].x = sum / float(count);
      changed[k] = uv[k] != m.uvs[m.triangles[t][k]];
    }
}

// Per-vertex UVs as corners by the tube rules above (not for a mesh with corner_uvs).
CornerUvs tube_corner_uvs(const Mesh& m, const std::vector<std::uint32_t>& poles) {
  const std::vector<char> is_pole = pole_flags(m, poles);
  CornerUvs c;
  c.uv.resize(3 * m.triangles.size());
  c.changed.assign(3 * m.triangles.size(), 0);
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    triangle_corner_uvs(m, is_pole, t, &c.uv[3 * t], &c.changed[3 * t]);
  return c;
}

// How far a UV read back may be from the value the tube rules give (OBJ writes UVs to 4
// decimals: a stored value and one derived from two others each round by half a unit).
constexpr float kReadUvTolerance = 1.5e-4f;

// Whether corner UVs read from a file say no more than the vertex UVs do: each corner has
// its vertex's UV, or differs in u alone as the tube writers make it differ (a whole turn
// across the u = 0 seam, either way since an OBJ vertex takes its most used corner's; or,
// at a pole, the mean u of the triangle's other corners). A tube file then reads as it
// always has, per-vertex UVs only, and a mesh whose charts meet at seams keeps its corners.
bool corner_uvs_follow_vertex_uvs(const Mesh& m, const std::vector<glm::vec2>& corners) {
  const auto near = [](float a, float b) { return std::abs(a - b) <= kReadUvTolerance; };
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const glm::vec2 c = corners[3 * t + k], w = m.uvs[m.triangles[t][k]];
      if (!near(c.y, w.y)) return false;
      if (near(c.x, w.x) || near(c.x, w.x + 1.0f) || near(c.x, w.x - 1.0f)) continue;
      const float others = 0.5f * (corners[3 * t + (k + 1) % 3].x + corners[3 * t + (k + 2) % 3].x);
      if (!near(c.x, others)) return false;
    }
  return true;
}

// A mesh just read takes the corner UVs of its file unless its vertex UVs say it all.
void keep_corner_uvs_that_tell_more(Mesh& m, std::vector<glm::vec2> corners) {
  if (m.uvs.empty() || !corner_uvs_follow_vertex_uvs(m, corners)) m.corner_uvs = std::move(corners);
}

// Per vertex, the UV of its first corner ((0, 0) where no triangle uses it): the per-vertex
// UVs of a mesh that has only corner UVs, for a format that wants them too.
std::vector<glm::vec2> first_corner_uvs(const Mesh& m) {
  std::vector<glm::vec2> out(m.positions.size(), glm::vec2(0.0f));
  std::vector<char> seen(m.positions.size(), 0);
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = m.triangles[t][k];
      if (seen[v]) continue;
      seen[v] = 1;
      out[v] = m.corner_uvs[3 * t + k];
    }
  return out;
}

// Normals per triangle corner: the vertex normal where it serves the face, else (a tip
// cone's apex, a missing or zero normal) the mean of the triangle's other two vertex
// normals, else the face normal. `changed` marks corners whose normal differs from their
// vertex's.
struct CornerNormals {
  std::vector<glm::vec3> normal;  // 3 per triangle
  std::vector<char> changed;
};

// 70 degrees. Not 60: a three-sided twig tube's vertex normals are 60 degrees off its faces,
// and at 60 rounding split about half of them (172k extra vertices on the black tupelo).
constexpr float kCornerNormalCos = 0.342f;
constexpr float kMeanNormalCos = 0.9f;  // 26 degrees

glm::vec3 unit_or_zero(glm::vec3 v) {
  const float len = glm::length(v);
  return len > 0.0f && std::isfinite(len) ? v / len : glm::vec3(0.0f);
}

// The corner normals of triangle `t` into normal[3], changed[3].
void triangle_corner_normals(const Mesh& m, std::size_t t, glm::vec3* normal, char* changed, bool faceted = false) {
  const glm::uvec3 tri = m.triangles[t];
  const glm::vec3 face =
      unit_or_zero(glm::cross(m.positions[tri[1]] - m.positions[tri[0]], m.positions[tri[2]] - m.positions[tri[0]]));
  if (faceted && face != glm::vec3(0.0f)) {  // flat shading: every corner takes the face's normal
    for (int k = 0; k < 3; ++k) {
      normal[k] = face;
      changed[k] = m.normals[tri[k]] != face ? 1 : 0;
    }
    return;
  }
  glm::vec3 vn[3];
  for (int k = 0; k < 3; ++k) vn[k] = unit_or_zero(m.normals[tri[k]]);
  for (int k = 0; k < 3; ++k) {
    normal[k] = m.normals[tri[k]];
    changed[k] = 0;
    if (face == glm::vec3(0.0f) || glm::dot(vn[k], face) >= kCornerNormalCos) continue;
    // The other corners' mean keeps a cone's tip smooth; where it is far from the face
    // (the rim of a flat cap with smooth side normals), the face itself.
    glm::vec3 n = unit_or_zero(vn[(k + 1) % 3] + vn[(k + 2) % 3]);
    if (glm::dot(n, face) < kMeanNormalCos) n = face;
    normal[k] = n;
    changed[k] = 1;
  }
}

bool is_faceted(const std::vector<char>& faceted, std::size_t t) { return t < faceted.size() && faceted[t] != 0; }

CornerNormals corner_normals(const Mesh& m, const std::vector<char>& faceted = {}) {
  CornerNormals c;
  c.normal.resize(3 * m.triangles.size());
  c.changed.assign(3 * m.triangles.size(), 0);
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    triangle_corner_normals(m, t, &c.normal[3 * t], &c.changed[3 * t], is_faceted(faceted, t));
  return c;
}

// OBJ attribute indices per triangle corner: a corner keeps its vertex's entry unless
// `changed` says it needs its own value, which is appended to `values` once per distinct
// key(vertex, value).
template <class Value, class Key>
std::vector<glm::uvec3> corner_indices(const Mesh& m, const std::vector<char>& changed,
                                       const std::vector<Value>& corner_values, std::vector<Value>& values, Key key) {
  std::map<std::tuple<std::uint32_t, float, float, float>, std::uint32_t> extra;
  std::vector<glm::uvec3> out;
  out.reserve(m.triangles.size());
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    glm::uvec3 corner = m.triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (!changed[3 * t + k]) continue;
      const Value& value = corner_values[3 * t + k];
      auto [it, inserted] = extra.try_emplace(key(corner[k], value), static_cast<std::uint32_t>(values.size()));
      if (inserted) values.push_back(value);
      corner[k] = it->second;
    }
    out.push_back(corner);
  }
  return out;
}

// Y up (OBJ's convention) to Z up (treekit): +90 degrees about x (obj_encoder.cpp goes the other way).
glm::vec3 y_up_to_z_up(glm::vec3 v) { return {v.x, -v.z, v.y}; }

bool is_leaf_name(std::string_view name) {
  const std::string n = lower(std::string(trim(name)));
  return n == "leaves" || n == "leaf";
}

// The triangles of `m` that `keep` selects, with only the vertices they use (in their order).
Mesh select_triangles(const Mesh& m, const std::vector<char>& keep, bool value) {
  std::vector<std::uint32_t> index(m.positions.size(), UINT32_MAX);
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    if (bool(keep[t]) == value)
      for (int k = 0; k < 3; ++k) index[m.triangles[t][k]] = 0;
  Mesh out;
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    if (index[v] == UINT32_MAX) continue;
    index[v] = static_cast<std::uint32_t>(out.positions.size());
    out.positions.push_back(m.positions[v]);
    if (!m.normals.empty()) out.normals.push_back(m.normals[v]);
    if (!m.uvs.empty()) out.uvs.push_back(m.uvs[v]);
  }
  std::vector<glm::vec2> corners;
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    if (bool(keep[t]) == value) {
      out.triangles.emplace_back(index[m.triangles[t][0]], index[m.triangles[t][1]], index[m.triangles[t][2]]);
      if (!m.corner_uvs.empty()) corners.insert(corners.end(), &m.corner_uvs[3 * t], &m.corner_uvs[3 * t] + 3);
    }
  // A part whose own corners agree with its vertex UVs (the leaves of a hero's file) needs none.
  if (!m.corner_uvs.empty()) keep_corner_uvs_that_tell_more(out, std::move(corners));
  return out;
}

template <typename T>
void put(std::string& out, T v) {
  static_assert(std::endian::native == std::endian::little, "PLY writer assumes a little-endian host");
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.append(b, sizeof(T));
}

}  // namespace

MeshFormat mesh_format(const std::filesystem::path& path) {
  const std::string ext = lower(path.extension().string());
  if (ext == ".obj") return MeshFormat::Obj;
  if (ext == ".ply") return MeshFormat::Ply;
  if (ext == ".glb") return MeshFormat::Glb;
  throw FileError(path.string() + ": unknown mesh format '" + ext + "' (expected .obj, .ply or .glb)");
}

namespace {

// An OBJ file in treekit's axes; `leaf`, when given, gets a flag per triangle.
Mesh read_obj_triangles(const std::filesystem::path& path, const MeshReadOptions& options, std::vector<char>* leaf) {
  const std::string text = read_file_text(path);
  if (text.find('\0') != std::string::npos) fail(path, 0, "not a text file (OBJ expected)");
  Mesh mesh;
  std::vector<glm::vec2> uvs;
  std::vector<glm::vec3> normals;
  std::vector<std::int64_t> uv_of, normal_of;  // per position: index into uvs / normals, or -1
  bool any_uv = false, any_normal = false;
  std::size_t line_number = 0;
  std::size_t pos = 0;
  std::vector<std::uint32_t> corner_v;
  std::vector<std::int64_t> corner_t, corner_n;
  bool leaf_object = false, leaf_group = false, leaf_material = false;
  std::vector<std::pair<std::uint32_t, std::int64_t>> uv_corners, normal_corners;  // (vertex, index) per corner
  std::vector<std::int64_t> triangle_uv_index;  // per triangle corner (the fan's): index into uvs, or -1
  const std::string_view first_line = std::string_view(text).substr(0, text.find('\n'));
  const bool z_up =
      options.obj_up == ObjUp::Z || (options.obj_up == ObjUp::Auto && first_line.starts_with("# treekit") &&
                                     first_line.find("Z up") != std::string_view::npos);
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line = trim(std::string_view(text).substr(pos, end - pos));
    pos = end + 1;
    ++line_number;
    if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) line = trim(line.substr(0, hash));
    if (line.empty()) continue;
    const std::vector<std::string_view> t = tokens(line);
    const std::string_view key = t[0];
    if (key == "v") {
      if (t.size() < 4) fail(path, line_number, "vertex needs three coordinates");
      mesh.positions.emplace_back(parse_float(t[1], path, line_number), parse_float(t[2], path, line_number),
                                  parse_float(t[3], path, line_number));
      uv_of.push_back(-1);
      normal_of.push_back(-1);
    } else if (key == "vt") {
      if (t.size() < 2) fail(path, line_number, "texture coordinate needs a value");
      uvs.emplace_back(parse_float(t[1], path, line_number),
                       t.size() > 2 ? parse_float(t[2], path, line_number) : 0.0f);
    } else if (key == "vn") {
      if (t.size() < 4) fail(path, line_number, "normal needs three coordinates");
      normals.emplace_back(parse_float(t[1], path, line_number), parse_float(t[2], path, line_number),
                           parse_float(t[3], path, line_number));
    } else if (key == "f") {
      if (t.size() < 4) fail(path, line_number, "face needs at least three vertices");
      corner_v.clear();
      corner_t.clear();
      corner_n.clear();
      for (std::size_t k = 1; k < t.size(); ++k) {
        const std::string_view c = t[k];
        const std::size_t s1 = c.find('/');
        const std::string_view vs = c.substr(0, s1);
        corner_v.push_back(obj_index(vs, mesh.positions.size(), "vertex", path, line_number));
        std::int64_t ti = -1, ni = -1;
        if (s1 != std::string_view::npos) {
          const std::string_view rest = c.substr(s1 + 1);
          const std::size_t s2 = rest.find('/');
          const std::string_view ts = rest.substr(0, s2);
          if (!ts.empty()) ti = obj_index(ts, uvs.size(), "texture coordinate", path, line_number);
          if (s2 != std::string_view::npos && s2 + 1 < rest.size())
            ni = obj_index(rest.substr(s2 + 1), normals.size(), "normal", path, line_number);
        }
        corner_t.push_back(ti);
        corner_n.push_back(ni);
      }
      for (std::size_t k = 0; k < corner_v.size(); ++k) {
        const std::uint32_t v = corner_v[k];
        if (corner_t[k] >= 0) uv_corners.emplace_back(v, corner_t[k]);
        if (corner_n[k] >= 0) normal_corners.emplace_back(v, corner_n[k]);
      }
      for (std::size_t k = 1; k + 1 < corner_v.size(); ++k) {
        mesh.triangles.emplace_back(corner_v[0], corner_v[k], corner_v[k + 1]);
        triangle_uv_index.insert(triangle_uv_index.end(), {corner_t[0], corner_t[k], corner_t[k + 1]});
        if (leaf) leaf->push_back(leaf_object || leaf_group || leaf_material);
      }
    } else if (key == "o") {
      leaf_object = t.size() > 1 && is_leaf_name(line.substr(1));
      leaf_group = false;
    } else if (key == "g") {
      leaf_group = false;
      for (std::size_t k = 1; k < t.size(); ++k) leaf_group = leaf_group || is_leaf_name(t[k]);
    } else if (key == "usemtl") {
      leaf_material = t.size() > 1 && is_leaf_name(line.substr(6));
    } else if (key == "vp" || key == "s" || key == "mtllib" || key == "l" || key == "p" || key == "cstype" ||
               key == "deg" || key == "curv" || key == "parm" || key == "end") {
      continue;
    } else {
      fail(path, line_number, "unknown OBJ statement '" + std::string(key) + "'");
    }
  }
  if (mesh.positions.empty()) fail(path, 0, "no vertices (not an OBJ mesh)");
  // A vertex takes the UV and normal most of its corners use (ties: the lowest index), so a
  // corner given its own (across a seam, at a cone's apex) does not speak for the vertex.
  auto most_used = [](std::vector<std::pair<std::uint32_t, std::int64_t>>& corners, std::vector<std::int64_t>& of) {
    std::sort(corners.begin(), corners.end());
    std::vector<std::size_t> best_count(of.size(), 0);
    for (std::size_t i = 0; i < corners.size();) {
      std::size_t j = i;
      while (j < corners.size() && corners[j] == corners[i]) ++j;
      const std::uint32_t v = corners[i].first;
      if (j - i > best_count[v]) best_count[v] = j - i, of[v] = corners[i].second;
      i = j;
    }
    return !corners.empty();
  };
  any_uv = most_used(uv_corners, uv_of);
  any_normal = most_used(normal_corners, normal_of);
  if (any_uv) {
    mesh.uvs.resize(mesh.positions.size(), glm::vec2(0.0f));
    for (std::size_t v = 0; v < mesh.positions.size(); ++v)
      if (uv_of[v] >= 0) mesh.uvs[v] = uvs[static_cast<std::size_t>(uv_of[v])];
    // Corners whose UVs the vertices cannot give (a seam between charts) keep their own; a
    // corner with no UV index takes its vertex's.
    std::vector<glm::vec2> corners(triangle_uv_index.size());
    for (std::size_t c = 0; c < corners.size(); ++c)
      corners[c] = triangle_uv_index[c] >= 0 ? uvs[static_cast<std::size_t>(triangle_uv_index[c])]
                                             : mesh.uvs[mesh.triangles[c / 3][c % 3]];
    keep_corner_uvs_that_tell_more(mesh, std::move(corners));
  }
  if (!z_up) {
    for (glm::vec3& p : mesh.positions) p = y_up_to_z_up(p);
    for (glm::vec3& n : normals) n = y_up_to_z_up(n);
  }
  if (any_normal) {
    // A vertex no corner gives a normal (a flat leaf card written without them) takes the
    // area-weighted normal of its faces, as a reader without normals would compute.
    const std::vector<glm::vec3> computed = vertex_normals(mesh);
    mesh.normals.resize(mesh.positions.size());
    for (std::size_t v = 0; v < mesh.positions.size(); ++v)
      mesh.normals[v] = normal_of[v] >= 0 ? normals[static_cast<std::size_t>(normal_of[v])] : computed[v];
  }
  return mesh;
}

}  // namespace

Mesh read_mesh(const std::filesystem::path& path, const MeshReadOptions& options) {
  switch (mesh_format(path)) {
    case MeshFormat::Obj:
      return read_obj(path, options);
    case MeshFormat::Ply:
      return read_ply(path);
    case MeshFormat::Glb:
      break;
  }
  throw FileError(path.string() + ": reading GLB is not supported (read OBJ or PLY)");
}

Mesh read_obj(const std::filesystem::path& path, const MeshReadOptions& options) {
  return read_obj_triangles(path, options, nullptr);
}

namespace {
Mesh read_ply_with_holders(const std::filesystem::path& path, VertexHolders* holders, std::vector<char>* leaf);

// The holders of the vertices `keep` selects (select_triangles keeps vertices in order).
VertexHolders select_holders(const Mesh& m, const VertexHolders& holders, const std::vector<char>& keep, bool value) {
  VertexHolders out;
  out.hero_branches = holders.hero_branches;
  if (holders.empty()) return out;
  std::vector<char> used(m.positions.size(), 0);
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    if (bool(keep[t]) == value)
      for (int k = 0; k < 3; ++k) used[m.triangles[t][k]] = 1;
  for (std::size_t v = 0; v < used.size(); ++v)
    if (used[v]) out.branch.push_back(holders.branch[v]);
  return out;
}
}  // namespace

MeshParts read_mesh_parts(const std::filesystem::path& path, const MeshReadOptions& options) {
  MeshParts parts;
  if (mesh_format(path) == MeshFormat::Ply) {
    VertexHolders holders;
    std::vector<char> leaf;
    Mesh all = read_ply_with_holders(path, &holders, &leaf);
    if (std::find(leaf.begin(), leaf.end(), 1) == leaf.end()) {
      parts.bark = std::move(all);
      parts.bark_holders = std::move(holders);
      return parts;
    }
    parts.bark = select_triangles(all, leaf, false);
    parts.leaves = select_triangles(all, leaf, true);
    parts.bark_holders = select_holders(all, holders, leaf, false);
    return parts;
  }
  if (mesh_format(path) != MeshFormat::Obj) {
    parts.bark = read_mesh(path, options);
    return parts;
  }
  std::vector<char> leaf;
  const Mesh all = read_obj_triangles(path, options, &leaf);
  if (std::find(leaf.begin(), leaf.end(), 1) == leaf.end()) {
    parts.bark = all;
    return parts;
  }
  parts.bark = select_triangles(all, leaf, false);
  parts.leaves = select_triangles(all, leaf, true);
  return parts;
}

namespace {

Mesh read_ply_with_holders(const std::filesystem::path& path, VertexHolders* holders, std::vector<char>* leaf) {
  ReadFileOptions options;  // a foreign file is named before it is read whole
  options.magic = "ply";
  options.magic_error = "not a PLY file (no 'ply' magic line)";
  const std::string text = read_file_text(path, options);
  if (text.rfind("ply", 0) != 0 || (text.size() > 3 && text[3] != '\n' && text[3] != '\r'))
    fail(path, 1, "not a PLY file (no 'ply' magic line)");
  // The header ends at the first line that is exactly "end_header" (a \r before the \n
  // allowed): the words inside a comment, an obj_info or a name must not end it.
  std::size_t header_end = std::string::npos;
  for (std::size_t at = 0; at < text.size();) {
    std::size_t eol = text.find('\n', at);
    if (eol == std::string::npos) eol = text.size();
    std::string_view line = std::string_view(text).substr(at, eol - at);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line == "end_header") {
      header_end = at;
      break;
    }
    at = eol + 1;
  }
  if (header_end == std::string::npos) fail(path, 0, "PLY header has no end_header");
  std::size_t body_start = text.find('\n', header_end);
  if (body_start == std::string::npos)
    body_start = text.size();
  else
    ++body_start;

  PlyFormat format = PlyFormat::Ascii;
  bool has_format = false;
  std::vector<PlyElement> elements;
  std::size_t line_number = 0;
  std::size_t pos = 0;
  while (pos < header_end) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();  // end_header on the last, unterminated line
    const std::string_view line = trim(std::string_view(text).substr(pos, end - pos));
    pos = end + 1;
    ++line_number;
    const std::vector<std::string_view> t = tokens(line);
    if (t.empty() || t[0] == "ply" || t[0] == "comment" || t[0] == "obj_info") continue;
    if (t[0] == "format") {
      if (t.size() < 3) fail(path, line_number, "format line needs a format and a version");
      if (t[1] == "ascii")
        format = PlyFormat::Ascii;
      else if (t[1] == "binary_little_endian")
        format = PlyFormat::BinaryLittle;
      else if (t[1] == "binary_big_endian")
        format = PlyFormat::BinaryBig;
      else
        fail(path, line_number, "unknown PLY format '" + std::string(t[1]) + "'");
      if (t[2] != "1.0") fail(path, line_number, "unsupported PLY version '" + std::string(t[2]) + "'");
      has_format = true;
    } else if (t[0] == "element") {
      if (t.size() != 3) fail(path, line_number, "element line needs a name and a count");
      PlyElement e;
      e.name = t[1];
      unsigned long long count = 0;
      if (!parse_number(t[2], count)) fail(path, line_number, "bad element count '" + std::string(t[2]) + "'");
      e.count = static_cast<std::size_t>(count);
      elements.push_back(std::move(e));
    } else if (t[0] == "property") {
      if (elements.empty()) fail(path, line_number, "property before any element");
      PlyProperty p;
      if (t.size() == 5 && t[1] == "list") {
        p.is_list = true;
        if (!ply_type(t[2], p.count_type) || !ply_type(t[3], p.type))
          fail(path, line_number, "unknown list property types");
        p.name = t[4];
      } else if (t.size() == 3) {
        if (!ply_type(t[1], p.type)) fail(path, line_number, "unknown property type '" + std::string(t[1]) + "'");
        p.name = t[2];
      } else {
        fail(path, line_number, "malformed property line");
      }
      elements.back().properties.push_back(std::move(p));
    } else {
      fail(path, line_number, "unknown header line '" + std::string(t[0]) + "'");
    }
  }
  if (!has_format) fail(path, 0, "PLY header has no format line");

  PlyBody body(std::string_view(text).substr(body_start), format, path, line_number + 2);
  Mesh mesh;
  bool have_vertices = false;
  // Per triangle corner, from the first face element with a texcoord list on (the corners
  // before it, and of faces without texcoord values, take their vertices' UVs).
  bool have_texcoord = false;
  std::vector<glm::vec2> corner_uvs;
  const auto vertex_uv = [&mesh](std::uint32_t v) { return mesh.uvs.empty() ? glm::vec2(0.0f) : mesh.uvs[v]; };
  for (const PlyElement& e : elements) {
    // Refuse counts the data cannot hold before allocating for them.
    std::size_t min_bytes = 0;
    for (const PlyProperty& p : e.properties) min_bytes += p.is_list ? ply_size(p.count_type) : ply_size(p.type);
    const std::size_t per_item =
        format == PlyFormat::Ascii ? std::max<std::size_t>(1, 2 * e.properties.size()) : min_bytes;
    if (per_item > 0 && e.count > body.remaining_bytes() / per_item + 1)
      fail(path, 0, "element '" + e.name + "' claims " + std::to_string(e.count) + " items, more than the file holds");
    if (e.name == "vertex") {
      // One vertex list: a second would replace the positions the faces and holders index.
      if (have_vertices) fail(path, 0, "PLY file has more than one vertex element");
      int x = -1, y = -1, z = -1, nx = -1, ny = -1, nz = -1, s = -1, tt = -1, holder = -1;
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const std::string& n = e.properties[k].name;
        const int i = static_cast<int>(k);
        if (e.properties[k].is_list) continue;
        if (n == "x")
          x = i;
        else if (n == "y")
          y = i;
        else if (n == "z")
          z = i;
        else if (n == "nx")
          nx = i;
        else if (n == "ny")
          ny = i;
        else if (n == "nz")
          nz = i;
        else if (n == "s" || n == "u" || n == "texture_u")
          s = i;
        else if (n == "t" || n == "v" || n == "texture_v")
          tt = i;
        else if (n == "branch")
          holder = i;
      }
      if (x < 0 || y < 0 || z < 0) fail(path, 0, "vertex element lacks x, y or z");
      const bool normals = nx >= 0 && ny >= 0 && nz >= 0, uvs = s >= 0 && tt >= 0;
      mesh.positions.resize(e.count);
      if (normals) mesh.normals.resize(e.count);
      if (uvs) mesh.uvs.resize(e.count);
      if (holders && holder >= 0) holders->branch.resize(e.count);
      std::vector<double> values(e.properties.size());
      for (std::size_t v = 0; v < e.count; ++v) {
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (p.is_list) {
            const double n = body.read(p.count_type);
            for (double j = 0; j < n; ++j) body.read(p.type);
            continue;
          }
          values[k] = body.read(p.type);
          if (!std::isfinite(values[k]) || std::abs(values[k]) > 3.0e38)
            fail(path, body.line(), "vertex " + std::to_string(v) + " has a non-finite " + p.name);
        }
        mesh.positions[v] = glm::vec3(values[x], values[y], values[z]);
        if (normals) mesh.normals[v] = glm::vec3(values[nx], values[ny], values[nz]);
        if (uvs) mesh.uvs[v] = glm::vec2(values[s], values[tt]);
        if (holders && holder >= 0) {
          const double b = values[holder];
          if (b != std::floor(b) || b < double(VertexHolders::kLeaf) || b > 2147483647.0)
            fail(path, body.line(),
                 "vertex " + std::to_string(v) + " has branch " + std::to_string(b) +
                     " (a branch id, -1 for the hero surface or -2 for a leaf expected)");
          holders->branch[v] = static_cast<std::int32_t>(b);
        }
      }
      have_vertices = true;
    } else if (e.name == "face") {
      if (!have_vertices) fail(path, 0, "face element before the vertex element");
      int list = -1;
      for (std::size_t k = 0; k < e.properties.size(); ++k)
        if (e.properties[k].is_list &&
            (e.properties[k].name == "vertex_indices" || e.properties[k].name == "vertex_index"))
          list = static_cast<int>(k);
      if (list < 0) fail(path, 0, "face element has no vertex_indices list");
      int leaf_property = -1;  // treekit's mark of a leaf face
      int texcoord = -1;       // u v per face corner, as MeshLab and treekit write them
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        if (!e.properties[k].is_list && e.properties[k].name == "leaf") leaf_property = static_cast<int>(k);
        if (e.properties[k].is_list && e.properties[k].name == "texcoord") texcoord = static_cast<int>(k);
      }
      mesh.triangles.reserve(e.count);
      if (texcoord >= 0 && !have_texcoord) {
        have_texcoord = true;
        for (const glm::uvec3& t : mesh.triangles)
          corner_uvs.insert(corner_uvs.end(), {vertex_uv(t[0]), vertex_uv(t[1]), vertex_uv(t[2])});
      }
      std::vector<std::uint32_t> corners;
      std::vector<glm::vec2> face_uvs;  // this face's texcoord values
      for (std::size_t f = 0; f < e.count; ++f) {
        const std::size_t first_triangle = mesh.triangles.size();
        bool is_leaf = false;
        face_uvs.clear();
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (!p.is_list) {
            const double value = body.read(p.type);
            if (static_cast<int>(k) == leaf_property) is_leaf = value != 0.0;
            continue;
          }
          const double n = body.read(p.count_type);
          if (static_cast<int>(k) == texcoord) {
            if (!(n >= 0 && n <= 2e6 && n == std::floor(n / 2) * 2))  // NaN too (a float count type)
              fail(path, body.line(), "face " + std::to_string(f) + " has " + index_text(n) + " texcoord values");
            for (double j = 0; j < n; j += 2) {
              const double u = body.read(p.type), v = body.read(p.type);
              if (!std::isfinite(u) || !std::isfinite(v) || std::abs(u) > 3.0e38 || std::abs(v) > 3.0e38)
                fail(path, body.line(), "face " + std::to_string(f) + " has a non-finite texcoord");
              face_uvs.emplace_back(u, v);
            }
            continue;
          }
          if (static_cast<int>(k) != list) {
            for (double j = 0; j < n; ++j) body.read(p.type);
            continue;
          }
          if (!(n >= 3 && n <= 1e6))  // NaN too (a float count type)
            fail(path, body.line(), "face " + std::to_string(f) + " has " + index_text(n) + " vertices");
          corners.clear();
          for (double j = 0; j < n; ++j) {
            const double idx = body.read(p.type);
            // Written so that NaN (a float index type) fails too; fractions are no index either.
            if (!(idx >= 0 && idx < double(mesh.positions.size()) && idx == std::floor(idx)))
              fail(path, body.line(),
                   "face " + std::to_string(f) + " uses vertex " + index_text(idx) + " of " +
                       std::to_string(mesh.positions.size()));
            corners.push_back(static_cast<std::uint32_t>(idx));
          }
          for (std::size_t j = 1; j + 1 < corners.size(); ++j)
            mesh.triangles.emplace_back(corners[0], corners[j], corners[j + 1]);
        }
        if (have_texcoord) {
          // The corners follow the fan.
          if (!face_uvs.empty() && face_uvs.size() != corners.size())
            fail(path, body.line(),
                 "face " + std::to_string(f) + " has " + std::to_string(face_uvs.size()) + " texcoord pairs for " +
                     std::to_string(corners.size()) + " vertices");
          const auto uv = [&](std::size_t j) { return face_uvs.empty() ? vertex_uv(corners[j]) : face_uvs[j]; };
          for (std::size_t j = 1; j + 1 < corners.size(); ++j)
            corner_uvs.insert(corner_uvs.end(), {uv(0), uv(j), uv(j + 1)});
        }
        if (leaf) leaf->resize(mesh.triangles.size(), 0);
        if (leaf && is_leaf) std::fill(leaf->begin() + std::ptrdiff_t(first_triangle), leaf->end(), 1);
      }
    } else if (e.name == "hero_branch" && holders && e.properties.size() == 1 && !e.properties[0].is_list) {
      for (std::size_t i = 0; i < e.count; ++i) {
        const double id = body.read(e.properties[0].type);
        if (id != std::floor(id) || id < 0.0 || id > 4294967295.0)
          fail(path, body.line(), "hero_branch " + std::to_string(i) + " is not a branch id");
        holders->hero_branches.push_back(static_cast<std::uint32_t>(id));
      }
    } else if (!e.properties.empty()) {  // items without properties take no bytes: nothing to skip
      for (std::size_t i = 0; i < e.count; ++i)
        for (const PlyProperty& p : e.properties) {
          const double n = p.is_list ? body.read(p.count_type) : 1.0;
          for (double j = 0; j < n; ++j) body.read(p.type);
        }
    }
  }
  if (!have_vertices) fail(path, 0, "PLY file has no vertex element");
  if (have_texcoord) keep_corner_uvs_that_tell_more(mesh, std::move(corner_uvs));
  return mesh;
}

}  // namespace

Mesh read_ply(const std::filesystem::path& path) { return read_ply_with_holders(path, nullptr, nullptr); }

namespace detail {

RenderSplit plan_render_split(const Mesh& mesh, const std::vector<std::uint32_t>& poles,
                              const std::vector<char>& faceted) {
  check_corner_uvs(mesh, "render split");
  RenderSplit plan;
  const bool own_corner_uvs = !mesh.corner_uvs.empty();
  plan.uvs = !mesh.uvs.empty() || own_corner_uvs;
  plan.normals = !mesh.normals.empty();
  const bool uvs = plan.uvs, normals = plan.normals;
  const std::vector<char> is_pole = uvs && !own_corner_uvs ? pole_flags(mesh, poles) : std::vector<char>{};
  const auto stored_uv = [&mesh](std::uint32_t v) { return mesh.uvs.empty() ? glm::vec2(0.0f) : mesh.uvs[v]; };
  const std::size_t nv = mesh.positions.size();
  // Each vertex keeps its index, with the UV and normal of its first corner; a later corner
  // that needs others gets a copy appended (one per distinct pair). So no vertex is left
  // unused where a triangle used it, and vertex i of the input is vertex i of the output.
  // The copies of a vertex are few (a seam, a cap rim): a list per vertex, searched whole.
  constexpr std::uint32_t kNone = UINT32_MAX, kUnclaimed = UINT32_MAX - 1;
  // Per input vertex: kUnclaimed, kNone (claimed, attributes as stored), or its entry in
  // changed_vertices (claimed, attributes changed).
  std::vector<std::uint32_t> claim(nv, kUnclaimed);
  std::vector<std::uint32_t> first_copy(nv, kNone), next_copy;  // next_copy[copy - nv]
  const auto uv_of = [&](std::uint32_t v) -> glm::vec2 {
    if (v >= nv) return plan.copy_uvs[v - nv];
    return claim[v] == kNone ? stored_uv(v) : plan.changed_uvs[claim[v]];
  };
  const auto normal_of = [&](std::uint32_t v) -> glm::vec3 {
    if (v >= nv) return plan.copy_normals[v - nv];
    return claim[v] == kNone ? mesh.normals[v] : plan.changed_normals[claim[v]];
  };
  std::vector<std::pair<std::uint32_t, std::uint32_t>> changed;  // (vertex, entry), sorted at the end
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    glm::vec2 corner_uv[3]{};
    glm::vec3 corner_n[3]{};
    char flags[3];
    if (own_corner_uvs)
      std::copy_n(&mesh.corner_uvs[3 * t], 3, corner_uv);
    else if (uvs)
      triangle_corner_uvs(mesh, is_pole, t, corner_uv, flags);
    if (normals) triangle_corner_normals(mesh, t, corner_n, flags, is_faceted(faceted, t));
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = mesh.triangles[t][k];
      const glm::vec2 uv = corner_uv[k];
      const glm::vec3 n = corner_n[k];
      const auto same = [&](std::uint32_t c) { return (!uvs || uv_of(c) == uv) && (!normals || normal_of(c) == n); };
      if (claim[v] == kUnclaimed) {
        claim[v] = kNone;
        if (same(v)) continue;
        claim[v] = static_cast<std::uint32_t>(changed.size());
        changed.emplace_back(v, claim[v]);
        if (uvs) plan.changed_uvs.push_back(uv);
        if (normals) plan.changed_normals.push_back(n);
        continue;
      }
      if (same(v)) continue;
      std::uint32_t copy = first_copy[v];
      while (copy != kNone && !same(copy)) copy = next_copy[copy - nv];
      if (copy == kNone) {
        copy = static_cast<std::uint32_t>(nv + plan.copy_source.size());
        plan.copy_source.push_back(v);
        if (uvs) plan.copy_uvs.push_back(uv);
        if (normals) plan.copy_normals.push_back(n);
        next_copy.push_back(first_copy[v]);
        first_copy[v] = copy;
      }
      plan.moved_corners.emplace_back(static_cast<std::uint32_t>(3 * t + k), copy);
    }
  }
  // Changed vertices in vertex order, their attributes with them.
  std::sort(changed.begin(), changed.end());
  std::vector<glm::vec2> sorted_uvs;
  std::vector<glm::vec3> sorted_normals;
  for (const auto& [v, entry] : changed) {
    plan.changed_vertices.push_back(v);
    if (uvs) sorted_uvs.push_back(plan.changed_uvs[entry]);
    if (normals) sorted_normals.push_back(plan.changed_normals[entry]);
  }
  plan.changed_uvs = std::move(sorted_uvs);
  plan.changed_normals = std::move(sorted_normals);
  return plan;
}

void check_corner_uvs(const Mesh& mesh, const char* who) {
  if (!mesh.corner_uvs.empty() && mesh.corner_uvs.size() != 3 * mesh.triangles.size())
    throw std::logic_error(std::string(who) + ": " + std::to_string(mesh.corner_uvs.size()) + " corner UVs for " +
                           std::to_string(mesh.triangles.size()) + " triangles (three a triangle, or none)");
}

std::vector<glm::vec2> seam_corner_uvs(const Mesh& mesh) { return tube_corner_uvs(mesh, {}).uv; }

}  // namespace detail

RenderMesh split_for_render(const Mesh& mesh, const std::vector<std::uint32_t>& poles,
                            const std::vector<char>& faceted) {
  const detail::RenderSplit plan = detail::plan_render_split(mesh, poles, faceted);
  RenderMesh out;
  // Every attribute but the corner UVs, which become the split vertices' UVs.
  out.mesh.positions = mesh.positions;
  out.mesh.normals = mesh.normals;
  out.mesh.uvs = mesh.uvs;
  out.mesh.triangles = mesh.triangles;
  const std::size_t nv = mesh.positions.size();
  if (plan.uvs) out.mesh.uvs.resize(nv, glm::vec2(0.0f));
  for (std::size_t i = 0; i < plan.changed_vertices.size(); ++i) {
    if (plan.uvs) out.mesh.uvs[plan.changed_vertices[i]] = plan.changed_uvs[i];
    if (plan.normals) out.mesh.normals[plan.changed_vertices[i]] = plan.changed_normals[i];
  }
  out.source.resize(nv + plan.copy_source.size());
  std::iota(out.source.begin(), out.source.begin() + static_cast<std::ptrdiff_t>(nv), 0u);
  std::copy(plan.copy_source.begin(), plan.copy_source.end(), out.source.begin() + static_cast<std::ptrdiff_t>(nv));
  for (std::uint32_t v : plan.copy_source) out.mesh.positions.push_back(mesh.positions[v]);
  out.mesh.uvs.insert(out.mesh.uvs.end(), plan.copy_uvs.begin(), plan.copy_uvs.end());
  out.mesh.normals.insert(out.mesh.normals.end(), plan.copy_normals.begin(), plan.copy_normals.end());
  for (const auto& [corner, v] : plan.moved_corners) out.mesh.triangles[corner / 3][corner % 3] = v;
  return out;
}

namespace {
void write_ply_with_poles(const std::filesystem::path& path, const Mesh& mesh, const std::vector<std::uint32_t>& poles,
                          const VertexHolders& holders, const MeshWriteOptions& options, const Mesh& leaves);
}  // namespace

const char* leaf_layout_name(LeafLayout layout) {
  switch (layout) {
    case LeafLayout::Both:
      return "both";
    case LeafLayout::Instanced:
      return "instanced";
    case LeafLayout::Merged:
      return "merged";
  }
  return "both";
}

LeafLayout leaf_layout_from_name(std::string_view name) {
  for (LeafLayout layout : {LeafLayout::Both, LeafLayout::Instanced, LeafLayout::Merged})
    if (name == leaf_layout_name(layout)) return layout;
  throw InvalidParameter("leaves: '" + std::string(name) + "' is not both, instanced or merged");
}

void set_scene_leaves(MeshScene& scene, Mesh prototype, std::vector<LeafInstance> instances, LeafLayout layout,
                      MeshFormat format) {
  scene.merged_leaves = {};
  scene.leaf_prototype = {};
  scene.leaf_instances.clear();
  if (instances.empty()) return;
  const bool glb = format == MeshFormat::Glb;
  if (!glb || layout != LeafLayout::Instanced) scene.merged_leaves = merge_leaves(prototype, instances);
  if (glb && layout != LeafLayout::Merged) {
    scene.leaf_prototype = std::move(prototype);
    scene.leaf_instances = std::move(instances);
  }
}

void write_mesh(const std::filesystem::path& path, const Mesh& bark, const MeshWriteOptions& options) {
  MeshScene scene;
  scene.bark = bark;
  write_scene(path, scene, options);
}

void write_scene(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options) {
  switch (mesh_format(path)) {
    case MeshFormat::Obj:
      write_obj(path, scene, options);
      return;
    case MeshFormat::Glb:
      write_glb(path, scene, options);
      return;
    case MeshFormat::Ply: {
      Mesh leaves = scene.merged_leaves;
      if (!scene.leaf_instances.empty()) append(leaves, merge_leaves(scene.leaf_prototype, scene.leaf_instances));
      write_ply_with_poles(path, scene.bark, scene.bark_uv_poles, scene.bark_holders, options, leaves);
      return;
    }
  }
}

void write_obj(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options) {
  const Mesh instanced = merge_leaves(scene.leaf_prototype, scene.leaf_instances);
  const bool leaves = !scene.merged_leaves.empty() || !instanced.empty();
  std::filesystem::path mtl = path;
  mtl.replace_extension(".mtl");
  const bool z_up = options.obj_up == ObjUp::Z;
  std::string out = "# treekit " + options.description + ", " + (z_up ? "Z" : "Y") + " up, metres\nmtllib " +
                    mtl.filename().string() + "\n";
  // Corner attributes per object: one normal and one UV per vertex, plus one for each corner
  // that needs its own (a tip cone's apex, a flat-shaded face; the u = 0 seam), so positions
  // stay shared, shading is right and UVs are continuous. A mesh's own corner UVs are the
  // corners' texture coordinates as they are (the encoder writes each distinct value once).
  auto object = [&](const char* name, const Mesh& m, const std::vector<std::uint32_t>& poles,
                    const std::vector<char>& faceted) {
    detail::check_corner_uvs(m, "obj");
    detail::ObjObject o;
    o.name = name;
    o.mesh = &m;
    if (options.normals && !m.normals.empty()) {
      o.normals = m.normals;
      const CornerNormals corners = corner_normals(m, faceted);
      o.triangle_normals = corner_indices(m, corners.changed, corners.normal, o.normals,
                                          [](std::uint32_t, glm::vec3 n) { return std::tuple(0u, n.x, n.y, n.z); });
    }
    if (options.uvs && !m.corner_uvs.empty()) {
      o.uvs = m.corner_uvs;
      o.triangle_uvs.resize(m.triangles.size());
      for (std::size_t t = 0; t < m.triangles.size(); ++t) {
        const auto c = static_cast<std::uint32_t>(3 * t);
        o.triangle_uvs[t] = glm::uvec3(c, c + 1, c + 2);
      }
    } else if (options.uvs && !m.uvs.empty()) {
      o.uvs = m.uvs;
      const CornerUvs corners = tube_corner_uvs(m, poles);
      o.triangle_uvs = corner_indices(m, corners.changed, corners.uv, o.uvs,
                                      [](std::uint32_t v, glm::vec2 uv) { return std::tuple(v, uv.x, uv.y, 0.0f); });
    }
    return o;
  };
  Mesh all_leaves;
  std::vector<detail::ObjObject> objects;
  objects.push_back(object("bark", scene.bark, scene.bark_uv_poles, scene.bark_faceted));
  if (leaves) {
    all_leaves = scene.merged_leaves;
    if (!instanced.empty()) append(all_leaves, instanced);
    objects.push_back(object("leaves", all_leaves, {}, {}));
  }
  // About what the compact form takes a vertex and a triangle, so the text grows in place.
  std::size_t expected = out.size();
  for (const detail::ObjObject& o : objects) expected += 28 * o.mesh->positions.size() + 24 * o.mesh->triangles.size();
  out.reserve(expected);
  detail::append_obj_objects(
      out, objects,
      {.z_up = z_up, .precision = options.obj_precision, .relative_indices = options.obj_relative_indices});
  auto colour = [](const char* name, glm::vec3 c) {
    std::string s = std::string("newmtl ") + name + "\nKd ";
    append_number(s, c.x);
    s += ' ';
    append_number(s, c.y);
    s += ' ';
    append_number(s, c.z);
    return s + "\nKa 0 0 0\nKs 0 0 0\nillum 1\n";
  };
  // The material file first: a reader that finds the OBJ finds its materials.
  write_file_atomically(
      mtl, "# treekit materials\n" + colour("bark", scene.bark_color) + colour("leaves", scene.leaf_color));
  write_file_atomically(path, out);
}

namespace {

// Bark, then the leaves (when given) after it: their vertices follow the bark's, and their
// faces carry `leaf` 1 (a property other readers skip; treekit reads the leaves apart, as
// OBJ's object "leaves").
void write_ply_with_poles(const std::filesystem::path& path, const Mesh& mesh, const std::vector<std::uint32_t>& poles,
                          const VertexHolders& holders, const MeshWriteOptions& options, const Mesh& leaves) {
  if (!holders.empty() && holders.branch.size() != mesh.positions.size())
    throw InvalidParameter(path.string() + ": " + std::to_string(holders.branch.size()) + " vertex holders for " +
                           std::to_string(mesh.positions.size()) + " vertices");
  detail::check_corner_uvs(mesh, "ply");
  detail::check_corner_uvs(leaves, "ply");
  const bool has_leaves = !leaves.empty();
  const bool normals = options.normals && !mesh.normals.empty() && (!has_leaves || !leaves.normals.empty());
  const auto has_uvs = [](const Mesh& m) { return !m.uvs.empty() || !m.corner_uvs.empty(); };
  const bool uvs = options.uvs && has_uvs(mesh) && (!has_leaves || has_uvs(leaves));
  const std::size_t vertices = mesh.positions.size() + (has_leaves ? leaves.positions.size() : 0);
  const std::size_t faces = mesh.triangles.size() + (has_leaves ? leaves.triangles.size() : 0);
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment treekit " + options.description +
                    (has_leaves ? " with leaves (faces with leaf 1)" : "") + ", Z up, metres\nelement vertex " +
                    std::to_string(vertices) + "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (uvs) out += "property float s\nproperty float t\n";
  if (!holders.empty()) out += "property int branch\n";
  out += "element face " + std::to_string(faces) + "\nproperty list uchar int vertex_indices\n";
  // Per-vertex UVs jump at the tube seam; each face's corner UVs are continuous.
  if (uvs) out += "property list uchar float texcoord\n";
  if (has_leaves) out += "property uchar leaf\n";
  if (!holders.empty())
    out += "element hero_branch " + std::to_string(holders.hero_branches.size()) + "\nproperty uint id\n";
  out += "end_header\n";
  // The faces' texcoord are the texture coordinates: a mesh's own corner UVs, or its vertex
  // UVs by the tube rules. The vertices' s t, for readers of per-vertex UVs only, are the
  // mesh's UVs, or where it has only corner UVs the first corner's of each vertex.
  const auto vertex_uvs_of = [uvs](const Mesh& m) {
    return uvs && m.uvs.empty() ? first_corner_uvs(m) : std::vector<glm::vec2>{};
  };
  const std::vector<glm::vec2> bark_first_corner = vertex_uvs_of(mesh), leaf_first_corner = vertex_uvs_of(leaves);
  const std::vector<glm::vec2>& bark_vertex_uvs = mesh.uvs.empty() ? bark_first_corner : mesh.uvs;
  const std::vector<glm::vec2>& leaf_vertex_uvs = leaves.uvs.empty() ? leaf_first_corner : leaves.uvs;
  const CornerUvs derived = uvs && mesh.corner_uvs.empty() ? tube_corner_uvs(mesh, poles) : CornerUvs{};
  const std::vector<glm::vec2>& bark_corner_uvs = mesh.corner_uvs.empty() ? derived.uv : mesh.corner_uvs;
  out.reserve(out.size() + vertices * 32 + faces * (uvs ? 39 : 14));
  const auto put_vertices = [&](const Mesh& m, const std::vector<glm::vec2>& vertex_uvs, bool leaf_part) {
    for (std::size_t v = 0; v < m.positions.size(); ++v) {
      for (int k = 0; k < 3; ++k) put(out, m.positions[v][k]);
      if (normals)
        for (int k = 0; k < 3; ++k) put(out, m.normals[v][k]);
      if (uvs)
        for (int k = 0; k < 2; ++k) put(out, vertex_uvs[v][k]);
      if (!holders.empty()) put(out, leaf_part ? VertexHolders::kLeaf : holders.branch[v]);
    }
  };
  put_vertices(mesh, bark_vertex_uvs, false);
  if (has_leaves) put_vertices(leaves, leaf_vertex_uvs, true);
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    put(out, std::uint8_t{3});
    for (int k = 0; k < 3; ++k) put(out, static_cast<std::int32_t>(mesh.triangles[f][k]));
    if (uvs) {
      put(out, std::uint8_t{6});
      for (int k = 0; k < 3; ++k) {
        put(out, bark_corner_uvs[3 * f + k].x);
        put(out, bark_corner_uvs[3 * f + k].y);
      }
    }
    if (has_leaves) put(out, std::uint8_t{0});
  }
  const auto first_leaf = static_cast<std::uint32_t>(mesh.positions.size());
  for (std::size_t f = 0; has_leaves && f < leaves.triangles.size(); ++f) {
    put(out, std::uint8_t{3});
    for (int k = 0; k < 3; ++k) put(out, static_cast<std::int32_t>(first_leaf + leaves.triangles[f][k]));
    if (uvs) {
      put(out, std::uint8_t{6});
      for (int k = 0; k < 3; ++k) {
        const glm::vec2 uv =
            leaves.corner_uvs.empty() ? leaf_vertex_uvs[leaves.triangles[f][k]] : leaves.corner_uvs[3 * f + k];
        put(out, uv.x);
        put(out, uv.y);
      }
    }
    put(out, std::uint8_t{1});
  }
  if (!holders.empty())
    for (std::uint32_t id : holders.hero_branches) put(out, id);
  write_file_atomically(path, out);
}

}  // namespace

void write_ply(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& options) {
  write_ply_with_poles(path, mesh, {}, {}, options, Mesh{});
}

}  // namespace treekit
