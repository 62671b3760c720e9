#include "treekit/mesh_io.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <string>
#include <string_view>
#include <map>
#include <tuple>

#include "treekit/errors.h"
#include "treekit/file_util.h"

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

// ---------------------------------------------------------------- OBJ

// Resolves a 1-based (or negative, relative) OBJ index against `count` entries.
std::uint32_t obj_index(std::string_view s, std::size_t count, const char* what, const std::filesystem::path& path,
                        std::size_t line) {
  long long i = 0;
  if (!parse_number(s, i)) fail(path, line, std::string("bad ") + what + " index '" + std::string(s) + "'");
  const long long resolved = i < 0 ? static_cast<long long>(count) + i : i - 1;
  if (i == 0 || resolved < 0 || resolved >= static_cast<long long>(count))
    fail(path, line, std::string(what) + " index " + std::to_string(i) + " out of range (" + std::to_string(count) + " defined)");
  return static_cast<std::uint32_t>(resolved);
}

void append_text(std::string& out, float v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

void append_text(std::string& out, std::uint32_t v) {
  char buf[16];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

// ---------------------------------------------------------------- PLY

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::Int8: case PlyType::UInt8: return 1;
    case PlyType::Int16: case PlyType::UInt16: return 2;
    case PlyType::Int32: case PlyType::UInt32: case PlyType::Float32: return 4;
    case PlyType::Float64: return 8;
  }
  return 0;
}

bool ply_type(std::string_view s, PlyType& t) {
  static const std::pair<std::string_view, PlyType> names[] = {
      {"char", PlyType::Int8},     {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},
      {"uint8", PlyType::UInt8},   {"short", PlyType::Int16},     {"int16", PlyType::Int16},
      {"ushort", PlyType::UInt16}, {"uint16", PlyType::UInt16},   {"int", PlyType::Int32},
      {"int32", PlyType::Int32},   {"uint", PlyType::UInt32},     {"uint32", PlyType::UInt32},
      {"float", PlyType::Float32}, {"float32", PlyType::Float32}, {"double", PlyType::Float64},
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
      case PlyType::Int8: { std::int8_t v; std::memcpy(&v, b, 1); return v; }
      case PlyType::UInt8: return b[0];
      case PlyType::Int16: { std::int16_t v; std::memcpy(&v, b, 2); return v; }
      case PlyType::UInt16: { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
      case PlyType::Int32: { std::int32_t v; std::memcpy(&v, b, 4); return v; }
      case PlyType::UInt32: { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
      case PlyType::Float32: { float v; std::memcpy(&v, b, 4); return v; }
      case PlyType::Float64: { double v; std::memcpy(&v, b, 8); return v; }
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

CornerUvs corner_uvs(const Mesh& m, const std::vector<std::uint32_t>& poles) {
  std::vector<char> is_pole(m.positions.size(), 0);
  for (std::uint32_t p : poles)
    if (p < is_pole.size()) is_pole[p] = 1;
  CornerUvs c;
  c.uv.resize(3 * m.triangles.size());
  c.changed.assign(3 * m.triangles.size(), 0);
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    float lo = 2.0f, hi = -2.0f;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = m.triangles[t][k];
      c.uv[3 * t + k] = m.uvs[v];
      if (is_pole[v]) continue;
      lo = std::min(lo, m.uvs[v].x);
      hi = std::max(hi, m.uvs[v].x);
    }
    float sum = 0.0f;
    int count = 0;
    for (int k = 0; k < 3; ++k) {
      glm::vec2& uv = c.uv[3 * t + k];
      if (is_pole[m.triangles[t][k]]) continue;
      if (hi - lo > 0.5f && uv.x < 0.5f) {
        uv.x += 1.0f;
        c.changed[3 * t + k] = 1;
      }
      sum += uv.x;
      ++count;
    }
    for (int k = 0; k < 3; ++k)
      if (is_pole[m.triangles[t][k]] && count > 0) {
        c.uv[3 * t + k].x = sum / float(count);
        c.changed[3 * t + k] = c.uv[3 * t + k] != m.uvs[m.triangles[t][k]];
      }
  }
  return c;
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

Mesh read_mesh(const std::filesystem::path& path) {
  switch (mesh_format(path)) {
    case MeshFormat::Obj: return read_obj(path);
    case MeshFormat::Ply: return read_ply(path);
    case MeshFormat::Glb: break;
  }
  throw FileError(path.string() + ": reading GLB is not supported (read OBJ or PLY)");
}

Mesh read_obj(const std::filesystem::path& path) {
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
      uvs.emplace_back(parse_float(t[1], path, line_number), t.size() > 2 ? parse_float(t[2], path, line_number) : 0.0f);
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
        if (corner_t[k] >= 0 && uv_of[v] < 0) uv_of[v] = corner_t[k], any_uv = true;
        if (corner_n[k] >= 0 && normal_of[v] < 0) normal_of[v] = corner_n[k], any_normal = true;
      }
      for (std::size_t k = 1; k + 1 < corner_v.size(); ++k) mesh.triangles.emplace_back(corner_v[0], corner_v[k], corner_v[k + 1]);
    } else if (key == "vp" || key == "o" || key == "g" || key == "s" || key == "usemtl" || key == "mtllib" ||
               key == "l" || key == "p" || key == "cstype" || key == "deg" || key == "curv" || key == "parm" ||
               key == "end") {
      continue;
    } else {
      fail(path, line_number, "unknown OBJ statement '" + std::string(key) + "'");
    }
  }
  if (mesh.positions.empty()) fail(path, 0, "no vertices (not an OBJ mesh)");
  if (any_uv) {
    mesh.uvs.resize(mesh.positions.size(), glm::vec2(0.0f));
    for (std::size_t v = 0; v < mesh.positions.size(); ++v)
      if (uv_of[v] >= 0) mesh.uvs[v] = uvs[static_cast<std::size_t>(uv_of[v])];
  }
  if (any_normal) {
    mesh.normals.resize(mesh.positions.size(), glm::vec3(0, 0, 1));
    for (std::size_t v = 0; v < mesh.positions.size(); ++v)
      if (normal_of[v] >= 0) mesh.normals[v] = normals[static_cast<std::size_t>(normal_of[v])];
  }
  return mesh;
}

Mesh read_ply(const std::filesystem::path& path) {
  const std::string text = read_file_text(path);
  if (text.rfind("ply", 0) != 0 || (text.size() > 3 && text[3] != '\n' && text[3] != '\r'))
    fail(path, 1, "not a PLY file (no 'ply' magic line)");
  const std::size_t header_end = text.find("end_header");
  if (header_end == std::string::npos) fail(path, 0, "PLY header has no end_header");
  std::size_t body_start = text.find('\n', header_end);
  if (body_start == std::string::npos) body_start = text.size();
  else ++body_start;

  PlyFormat format = PlyFormat::Ascii;
  bool has_format = false;
  std::vector<PlyElement> elements;
  std::size_t line_number = 0;
  std::size_t pos = 0;
  while (pos < header_end) {
    std::size_t end = text.find('\n', pos);
    const std::string_view line = trim(std::string_view(text).substr(pos, end - pos));
    pos = end + 1;
    ++line_number;
    const std::vector<std::string_view> t = tokens(line);
    if (t.empty() || t[0] == "ply" || t[0] == "comment" || t[0] == "obj_info") continue;
    if (t[0] == "format") {
      if (t.size() < 3) fail(path, line_number, "format line needs a format and a version");
      if (t[1] == "ascii") format = PlyFormat::Ascii;
      else if (t[1] == "binary_little_endian") format = PlyFormat::BinaryLittle;
      else if (t[1] == "binary_big_endian") format = PlyFormat::BinaryBig;
      else fail(path, line_number, "unknown PLY format '" + std::string(t[1]) + "'");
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
  for (const PlyElement& e : elements) {
    // Refuse counts the data cannot hold before allocating for them.
    std::size_t min_bytes = 0;
    for (const PlyProperty& p : e.properties) min_bytes += p.is_list ? ply_size(p.count_type) : ply_size(p.type);
    const std::size_t per_item = format == PlyFormat::Ascii ? std::max<std::size_t>(1, 2 * e.properties.size()) : min_bytes;
    if (per_item > 0 && e.count > body.remaining_bytes() / per_item + 1)
      fail(path, 0, "element '" + e.name + "' claims " + std::to_string(e.count) + " items, more than the file holds");
    if (e.name == "vertex") {
      int x = -1, y = -1, z = -1, nx = -1, ny = -1, nz = -1, s = -1, tt = -1;
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const std::string& n = e.properties[k].name;
        const int i = static_cast<int>(k);
        if (e.properties[k].is_list) continue;
        if (n == "x") x = i;
        else if (n == "y") y = i;
        else if (n == "z") z = i;
        else if (n == "nx") nx = i;
        else if (n == "ny") ny = i;
        else if (n == "nz") nz = i;
        else if (n == "s" || n == "u" || n == "texture_u") s = i;
        else if (n == "t" || n == "v" || n == "texture_v") tt = i;
      }
      if (x < 0 || y < 0 || z < 0) fail(path, 0, "vertex element lacks x, y or z");
      const bool normals = nx >= 0 && ny >= 0 && nz >= 0, uvs = s >= 0 && tt >= 0;
      mesh.positions.resize(e.count);
      if (normals) mesh.normals.resize(e.count);
      if (uvs) mesh.uvs.resize(e.count);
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
      }
      have_vertices = true;
    } else if (e.name == "face") {
      if (!have_vertices) fail(path, 0, "face element before the vertex element");
      int list = -1;
      for (std::size_t k = 0; k < e.properties.size(); ++k)
        if (e.properties[k].is_list && (e.properties[k].name == "vertex_indices" || e.properties[k].name == "vertex_index"))
          list = static_cast<int>(k);
      if (list < 0) fail(path, 0, "face element has no vertex_indices list");
      mesh.triangles.reserve(e.count);
      std::vector<std::uint32_t> corners;
      for (std::size_t f = 0; f < e.count; ++f) {
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (!p.is_list) {
            body.read(p.type);
            continue;
          }
          const double n = body.read(p.count_type);
          if (static_cast<int>(k) != list) {
            for (double j = 0; j < n; ++j) body.read(p.type);
            continue;
          }
          if (n < 3 || n > 1e6) fail(path, body.line(), "face " + std::to_string(f) + " has " + std::to_string(n) + " vertices");
          corners.clear();
          for (double j = 0; j < n; ++j) {
            const double idx = body.read(p.type);
            if (idx < 0 || idx >= double(mesh.positions.size()))
              fail(path, body.line(), "face " + std::to_string(f) + " uses vertex " + std::to_string(static_cast<long long>(idx)) +
                                          " of " + std::to_string(mesh.positions.size()));
            corners.push_back(static_cast<std::uint32_t>(idx));
          }
          for (std::size_t j = 1; j + 1 < corners.size(); ++j) mesh.triangles.emplace_back(corners[0], corners[j], corners[j + 1]);
        }
      }
    } else {
      for (std::size_t i = 0; i < e.count; ++i)
        for (const PlyProperty& p : e.properties) {
          const double n = p.is_list ? body.read(p.count_type) : 1.0;
          for (double j = 0; j < n; ++j) body.read(p.type);
        }
    }
  }
  if (!have_vertices) fail(path, 0, "PLY file has no vertex element");
  return mesh;
}

Mesh split_uv_seams(const Mesh& mesh, const std::vector<std::uint32_t>& poles) {
  if (mesh.uvs.empty()) return mesh;
  const CornerUvs corners = corner_uvs(mesh, poles);
  Mesh out = mesh;
  std::map<std::tuple<std::uint32_t, float, float>, std::uint32_t> copies;
  for (std::size_t t = 0; t < out.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      if (!corners.changed[3 * t + k]) continue;
      const std::uint32_t v = mesh.triangles[t][k];
      const glm::vec2 uv = corners.uv[3 * t + k];
      auto [it, inserted] = copies.try_emplace({v, uv.x, uv.y}, static_cast<std::uint32_t>(out.positions.size()));
      if (inserted) {
        out.positions.push_back(mesh.positions[v]);
        if (!out.normals.empty()) out.normals.push_back(mesh.normals[v]);
        out.uvs.push_back(uv);
      }
      out.triangles[t][k] = it->second;
    }
  return out;
}

void write_mesh(const std::filesystem::path& path, const Mesh& bark, const MeshWriteOptions& options) {
  MeshScene scene;
  scene.bark = bark;
  write_scene(path, scene, options);
}

void write_scene(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options) {
  switch (mesh_format(path)) {
    case MeshFormat::Obj: write_obj(path, scene, options); return;
    case MeshFormat::Glb: write_glb(path, scene, options); return;
    case MeshFormat::Ply: {
      // append() keeps an attribute only when both sides have it: skip empty parts.
      Mesh all = scene.bark;
      if (!scene.merged_leaves.empty()) append(all, scene.merged_leaves);
      if (!scene.leaf_instances.empty()) append(all, merge_leaves(scene.leaf_prototype, scene.leaf_instances));
      write_ply(path, all, options);
      return;
    }
  }
}

void write_obj(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options) {
  const Mesh instanced = merge_leaves(scene.leaf_prototype, scene.leaf_instances);
  const bool leaves = !scene.merged_leaves.empty() || !instanced.empty();
  std::filesystem::path mtl = path;
  mtl.replace_extension(".mtl");
  std::string out = "# treekit tube mesh, Z up, metres\nmtllib " + mtl.filename().string() + "\n";
  std::uint32_t v_base = 1, vt_base = 1, vn_base = 1;
  auto emit = [&](const char* name, const Mesh& m, const std::vector<std::uint32_t>& poles) {
    if (m.empty()) return;
    const bool normals = options.normals && !m.normals.empty();
    const bool uvs = options.uvs && !m.uvs.empty();
    out += std::string("o ") + name + "\nusemtl " + name + "\n";
    for (const glm::vec3& p : m.positions) {
      out += "v ";
      append_text(out, p.x);
      out += ' ';
      append_text(out, p.y);
      out += ' ';
      append_text(out, p.z);
      out += '\n';
    }
    if (normals)
      for (const glm::vec3& n : m.normals) {
        out += "vn ";
        append_text(out, n.x);
        out += ' ';
        append_text(out, n.y);
        out += ' ';
        append_text(out, n.z);
        out += '\n';
      }
    // Texture coordinates: one per vertex, plus one at u + 1 for each vertex used by a
    // triangle that spans the seam, so positions stay shared and UVs continuous.
    std::vector<glm::vec2> vts;
    std::vector<glm::uvec3> tri_vt;
    if (uvs) {
      vts = m.uvs;
      const CornerUvs corners = corner_uvs(m, poles);
      std::map<std::tuple<std::uint32_t, float, float>, std::uint32_t> extra;
      tri_vt.reserve(m.triangles.size());
      for (std::size_t t = 0; t < m.triangles.size(); ++t) {
        glm::uvec3 tv = m.triangles[t];
        for (int k = 0; k < 3; ++k) {
          if (!corners.changed[3 * t + k]) continue;
          const glm::vec2 uv = corners.uv[3 * t + k];
          auto [it, inserted] = extra.try_emplace({tv[k], uv.x, uv.y}, static_cast<std::uint32_t>(vts.size()));
          if (inserted) vts.push_back(uv);
          tv[k] = it->second;
        }
        tri_vt.push_back(tv);
      }
      for (const glm::vec2& uv : vts) {
        out += "vt ";
        append_text(out, uv.x);
        out += ' ';
        append_text(out, uv.y);
        out += '\n';
      }
    }
    for (std::size_t i = 0; i < m.triangles.size(); ++i) {
      out += 'f';
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_text(out, m.triangles[i][k] + v_base);
        if (uvs || normals) {
          out += '/';
          if (uvs) append_text(out, tri_vt[i][k] + vt_base);
          if (normals) {
            out += '/';
            append_text(out, m.triangles[i][k] + vn_base);
          }
        }
      }
      out += '\n';
    }
    v_base += static_cast<std::uint32_t>(m.positions.size());
    if (normals) vn_base += static_cast<std::uint32_t>(m.normals.size());
    if (uvs) vt_base += static_cast<std::uint32_t>(vts.size());
  };
  emit("bark", scene.bark, scene.bark_uv_poles);
  if (leaves) {
    Mesh all_leaves = scene.merged_leaves;
    if (!instanced.empty()) append(all_leaves, instanced);
    emit("leaves", all_leaves, {});
  }
  auto colour = [](const char* name, glm::vec3 c) {
    std::string s = std::string("newmtl ") + name + "\nKd ";
    append_text(s, c.x);
    s += ' ';
    append_text(s, c.y);
    s += ' ';
    append_text(s, c.z);
    return s + "\nKa 0 0 0\nKs 0 0 0\nillum 1\n";
  };
  // The material file first: a reader that finds the OBJ finds its materials.
  write_file_atomically(mtl, "# treekit materials\n" + colour("bark", scene.bark_color) + colour("leaves", scene.leaf_color));
  write_file_atomically(path, out);
}

void write_ply(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& options) {
  const bool normals = options.normals && !mesh.normals.empty();
  const bool uvs = options.uvs && !mesh.uvs.empty();
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment treekit tube mesh, Z up, metres\nelement vertex " +
                    std::to_string(mesh.positions.size()) + "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (uvs) out += "property float s\nproperty float t\n";
  out += "element face " + std::to_string(mesh.triangles.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  out.reserve(out.size() + mesh.positions.size() * 32 + mesh.triangles.size() * 13);
  for (std::size_t v = 0; v < mesh.positions.size(); ++v) {
    for (int k = 0; k < 3; ++k) put(out, mesh.positions[v][k]);
    if (normals)
      for (int k = 0; k < 3; ++k) put(out, mesh.normals[v][k]);
    if (uvs)
      for (int k = 0; k < 2; ++k) put(out, mesh.uvs[v][k]);
  }
  for (const glm::uvec3& t : mesh.triangles) {
    put(out, std::uint8_t{3});
    for (int k = 0; k < 3; ++k) put(out, static_cast<std::int32_t>(t[k]));
  }
  write_file_atomically(path, out);
}

}  // namespace treekit
