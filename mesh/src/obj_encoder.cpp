#include "obj_encoder.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <string_view>
#include <unordered_map>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "append_number.h"

namespace treekit::detail {
namespace {

constexpr int kMaxDecimals = 9;  // a float has no more to give
constexpr int kNormalDecimals = 3;
constexpr int kUvDecimals = 4;
constexpr double kAltitudeShare = 0.25;

// `v` rounded to `decimals` (shortest exact form for -1), without trailing zeros.
void append_decimal(std::string& out, float v, int decimals) {
  if (decimals < 0) {
    append_number(out, v);
    return;
  }
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  std::string_view s(buf, static_cast<std::size_t>(r.ptr - buf));
  if (s.find('.') != std::string_view::npos) {
    while (s.back() == '0') s.remove_suffix(1);
    if (s.back() == '.') s.remove_suffix(1);
  }
  if (s == "-0") s = "0";
  out.append(s);
}

void append_vector(std::string& out, const char* key, glm::vec3 v, int decimals) {
  out += key;
  for (int k = 0; k < 3; ++k) {
    out += ' ';
    append_decimal(out, v[k], decimals);
  }
  out += '\n';
}

glm::vec3 file_axes(glm::vec3 v, bool z_up) { return z_up ? v : glm::vec3(v.x, v.z, -v.y); }

std::uint32_t find_root(std::vector<std::uint32_t>& parent, std::uint32_t v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];
    v = parent[v];
  }
  return v;
}

// Connected pieces: per piece its vertices (ascending) and triangles (in mesh order), the
// pieces ordered by their lowest vertex, so a mesh whose pieces are index ranges keeps its
// vertex order.
struct Pieces {
  std::vector<std::uint32_t> vertex_first, vertices;     // CSR
  std::vector<std::uint32_t> triangle_first, triangles;  // CSR
};

Pieces connected_pieces(const Mesh& m) {
  const auto n = static_cast<std::uint32_t>(m.positions.size());
  std::vector<std::uint32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0u);
  for (const glm::uvec3& t : m.triangles)
    for (int k = 1; k < 3; ++k) {
      const std::uint32_t a = find_root(parent, t[0]), b = find_root(parent, t[k]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);  // the root is the piece's lowest vertex
    }
  std::vector<std::uint32_t> piece_of_root(n, UINT32_MAX), piece_of(n);
  std::uint32_t count = 0;
  for (std::uint32_t v = 0; v < n; ++v) {
    const std::uint32_t r = find_root(parent, v);
    if (piece_of_root[r] == UINT32_MAX) piece_of_root[r] = count++;
    piece_of[v] = piece_of_root[r];
  }
  Pieces p;
  auto bucket = [count](const std::vector<std::uint32_t>& key, std::size_t size, std::vector<std::uint32_t>& first,
                        std::vector<std::uint32_t>& items, auto key_of) {
    first.assign(count + 1, 0);
    for (std::size_t i = 0; i < size; ++i) ++first[key[key_of(i)] + 1];
    for (std::uint32_t c = 0; c < count; ++c) first[c + 1] += first[c];
    items.resize(size);
    std::vector<std::uint32_t> next(first.begin(), first.end() - 1);
    for (std::size_t i = 0; i < size; ++i) items[next[key[key_of(i)]]++] = static_cast<std::uint32_t>(i);
  };
  bucket(piece_of, n, p.vertex_first, p.vertices, [](std::size_t i) { return i; });
  bucket(piece_of, m.triangles.size(), p.triangle_first, p.triangles,
         [&m](std::size_t t) { return static_cast<std::size_t>(m.triangles[t][0]); });
  return p;
}

glm::dvec3 rounded(glm::vec3 p, int decimals) {
  const double scale = std::pow(10.0, decimals);
  return glm::round(glm::dvec3(p) * scale) / scale;
}

// A half unit of the last of `decimals` along each axis: how far rounding moves a point.
double rounding_distance(int decimals) { return 0.5 * std::sqrt(3.0) * std::pow(10.0, -decimals); }

// The smallest altitude of the piece's triangles: rounding that moves vertices by a fair
// part of it can fold a thin tube's faces into each other.
double smallest_altitude(const Mesh& m, std::span<const std::uint32_t> triangles) {
  double smallest = std::numeric_limits<double>::infinity();
  for (std::uint32_t t : triangles) {
    const glm::uvec3& tri = m.triangles[t];
    const glm::dvec3 a(m.positions[tri[0]]), b(m.positions[tri[1]]), c(m.positions[tri[2]]);
    const double longest = std::max({glm::distance(a, b), glm::distance(b, c), glm::distance(c, a)});
    if (longest > 0.0) smallest = std::min(smallest, glm::length(glm::cross(b - a, c - a)) / longest);
  }
  return smallest;
}

// Whether rounding to `decimals` keeps the piece's shape: every triangle faces its way, and
// no vertex moves by more than a quarter of the thinnest triangle's altitude.
bool keeps_shape(const Mesh& m, std::span<const std::uint32_t> triangles, double altitude, int decimals) {
  if (rounding_distance(decimals) > kAltitudeShare * altitude) return false;
  for (std::uint32_t t : triangles) {
    const glm::uvec3& tri = m.triangles[t];
    const glm::dvec3 a(m.positions[tri[0]]), b(m.positions[tri[1]]), c(m.positions[tri[2]]);
    const glm::dvec3 n = glm::cross(b - a, c - a);
    if (glm::dot(n, n) == 0.0) continue;
    const glm::dvec3 qa = rounded(m.positions[tri[0]], decimals), qb = rounded(m.positions[tri[1]], decimals),
                     qc = rounded(m.positions[tri[2]], decimals);
    if (glm::dot(n, glm::cross(qb - qa, qc - qa)) <= 0.0) return false;
  }
  return true;
}

// The two triangles t1, t2 as one quad (q, x, p, y) whose fan from q gives (q, x, p) = t1
// and (q, p, y) = t2: they share the edge p->q of t1 (q->p in t2) with the same attributes
// at p and q, the quad is flat within `flatness` and convex. Returns false otherwise.
struct CornerRef {
  std::uint32_t triangle;
  int corner;
};
bool as_quad(const Mesh& m, std::uint32_t t1, std::uint32_t t2, const std::vector<std::uint32_t>& corner_vt,
             const std::vector<std::uint32_t>& corner_vn, double flatness, CornerRef quad[4]) {
  const glm::uvec3 &a = m.triangles[t1], &b = m.triangles[t2];
  for (int i = 0; i < 3; ++i) {
    const std::uint32_t p = a[i], q = a[(i + 1) % 3];
    for (int j = 0; j < 3; ++j) {
      if (b[j] != q || b[(j + 1) % 3] != p) continue;
      const int ix = (i + 2) % 3, jy = (j + 2) % 3;
      if (b[jy] == a[ix]) return false;
      const auto same = [&](const std::vector<std::uint32_t>& c) {
        return c.empty() || (c[3 * t1 + i] == c[3 * t2 + (j + 1) % 3] && c[3 * t1 + (i + 1) % 3] == c[3 * t2 + j]);
      };
      if (!same(corner_vt) || !same(corner_vn)) return false;
      const glm::dvec3 P(m.positions[p]), Q(m.positions[q]), X(m.positions[a[ix]]), Y(m.positions[b[jy]]);
      const glm::dvec3 n = glm::cross(P - X, Q - X);
      const double len = glm::length(n);
      if (!(len > 0.0)) return false;
      if (std::abs(glm::dot(Y - X, n)) / len > flatness) return false;
      if (glm::dot(glm::cross(P - X, Y - X), n) <= 0.0 || glm::dot(glm::cross(Q - Y, X - Y), n) <= 0.0) return false;
      quad[0] = {t1, (i + 1) % 3};
      quad[1] = {t1, ix};
      quad[2] = {t1, i};
      quad[3] = {t2, jy};
      return true;
    }
  }
  return false;
}

// Whether every triangle of the piece faces along `normal` (within about half a degree).
bool is_flat_along(const Mesh& m, std::span<const std::uint32_t> triangles, glm::vec3 normal) {
  constexpr double kCos = 0.99996;
  const glm::dvec3 n(normal);
  if (!(std::abs(glm::length(n) - 1.0) < 1e-3)) return false;
  for (std::uint32_t t : triangles) {
    const glm::uvec3& tri = m.triangles[t];
    const glm::dvec3 a(m.positions[tri[0]]), b(m.positions[tri[1]]), c(m.positions[tri[2]]);
    const glm::dvec3 face = glm::cross(b - a, c - a);
    const double len = glm::length(face);
    if (!(len > 0.0) || glm::dot(face, n) < kCos * len) return false;
  }
  return true;
}

double longest_edge(const Mesh& m, std::uint32_t t) {
  const glm::uvec3& tri = m.triangles[t];
  double e = 0.0;
  for (int k = 0; k < 3; ++k)
    e = std::max(e, glm::distance(glm::dvec3(m.positions[tri[k]]), glm::dvec3(m.positions[tri[(k + 1) % 3]])));
  return e;
}

}  // namespace

int obj_position_decimals(float precision) {
  if (!(precision > 0.0f)) return -1;
  for (int d = 0; d <= kMaxDecimals; ++d)
    if (rounding_distance(d) <= double(precision)) return d;
  return -1;
}

void append_obj_objects(std::string& out, std::span<const ObjObject> objects, const ObjEncodeOptions& options) {
  const bool compact = options.precision > 0.0f;
  const int position_decimals = obj_position_decimals(options.precision);
  const int normal_decimals = compact ? kNormalDecimals : -1;
  const int uv_decimals = compact ? kUvDecimals : -1;
  std::vector<Pieces> pieces;
  for (const ObjObject& object : objects) pieces.push_back(connected_pieces(*object.mesh));

  // Texture coordinates: each distinct written value is an entry. Entries used by more than
  // one piece (the leaf prototype's) are the pool at the top, the most used first; the
  // others are written in their piece, just before its faces.
  std::vector<std::vector<std::uint32_t>> entry_of(objects.size());  // per object, per uv
  std::vector<std::string> entry_text;
  std::vector<std::uint64_t> entry_uses;
  std::vector<std::uint32_t> entry_pieces, entry_stamp;  // pieces using it; the last piece seen
  {
    std::unordered_map<std::string, std::uint32_t> index;
    std::string text;
    std::uint32_t serial = 0;
    for (std::size_t o = 0; o < objects.size(); ++o) {
      for (const glm::vec2& uv : objects[o].uvs) {
        text.clear();
        append_decimal(text, uv.x, uv_decimals);
        text += ' ';
        append_decimal(text, uv.y, uv_decimals);
        const auto [it, inserted] = index.try_emplace(text, static_cast<std::uint32_t>(entry_text.size()));
        if (inserted) {
          entry_text.push_back(text);
          entry_uses.push_back(0);
          entry_pieces.push_back(0);
          entry_stamp.push_back(UINT32_MAX);
        }
        entry_of[o].push_back(it->second);
      }
      if (objects[o].uvs.empty()) continue;
      const Pieces& p = pieces[o];
      for (std::size_t piece = 0; piece + 1 < p.triangle_first.size(); ++piece, ++serial)
        for (std::uint32_t i = p.triangle_first[piece]; i < p.triangle_first[piece + 1]; ++i)
          for (int k = 0; k < 3; ++k) {
            const std::uint32_t e = entry_of[o][objects[o].triangle_uvs[p.triangles[i]][k]];
            ++entry_uses[e];
            if (entry_stamp[e] != serial) entry_stamp[e] = serial, ++entry_pieces[e];
          }
    }
  }
  std::vector<std::uint32_t> pooled;
  for (std::uint32_t e = 0; e < entry_text.size(); ++e)
    if (entry_pieces[e] > 1) pooled.push_back(e);
  std::stable_sort(pooled.begin(), pooled.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return entry_uses[a] > entry_uses[b]; });
  constexpr std::uint32_t kNotPooled = UINT32_MAX;
  std::vector<std::uint32_t> pool_rank(entry_text.size(), kNotPooled);
  for (std::uint32_t r = 0; r < pooled.size(); ++r) {
    pool_rank[pooled[r]] = r;
    out += "vt " + entry_text[pooled[r]] + "\n";
  }
  std::fill(entry_stamp.begin(), entry_stamp.end(), UINT32_MAX);

  std::uint64_t v_written = 0, vn_written = 0, vt_written = pooled.size();
  std::uint32_t serial = 0;
  std::string text;
  std::vector<std::uint32_t> local_vt(entry_text.size());
  for (std::size_t o = 0; o < objects.size(); ++o) {
    const ObjObject& object = objects[o];
    const Mesh& m = *object.mesh;
    if (m.empty()) continue;
    const bool has_uv = !object.uvs.empty(), has_normal = !object.normals.empty();
    out += "o " + object.name + "\nusemtl " + object.name + "\n";
    std::vector<std::uint32_t> corner_vt, corner_vn;  // per corner: texture entry, piece normal
    if (has_uv) {
      corner_vt.resize(3 * m.triangles.size());
      for (std::size_t t = 0; t < m.triangles.size(); ++t)
        for (int k = 0; k < 3; ++k) corner_vt[3 * t + k] = entry_of[o][object.triangle_uvs[t][k]];
    }
    if (has_normal) corner_vn.resize(3 * m.triangles.size());
    std::vector<std::uint32_t> normal_stamp(object.normals.size(), UINT32_MAX), normal_local(object.normals.size());
    const Pieces& p = pieces[o];
    std::vector<std::uint32_t> local(m.positions.size());
    std::unordered_map<std::string, std::uint32_t> normal_index;
    std::vector<std::string> normal_text;
    std::vector<std::uint32_t> piece_vt;  // entries written in this piece
    for (std::size_t piece = 0; piece + 1 < p.vertex_first.size(); ++piece, ++serial) {
      const std::span<const std::uint32_t> vertices(p.vertices.data() + p.vertex_first[piece],
                                                    p.vertex_first[piece + 1] - p.vertex_first[piece]);
      const std::span<const std::uint32_t> triangles(p.triangles.data() + p.triangle_first[piece],
                                                     p.triangle_first[piece + 1] - p.triangle_first[piece]);
      int decimals = position_decimals;
      const double altitude = decimals >= 0 ? smallest_altitude(m, triangles) : 0.0;
      while (decimals >= 0 && !keeps_shape(m, triangles, altitude, decimals))
        decimals = decimals < kMaxDecimals ? decimals + 1 : -1;
      for (std::uint32_t i = 0; i < vertices.size(); ++i) {
        local[vertices[i]] = i;
        append_vector(out, "v", file_axes(m.positions[vertices[i]], options.z_up), decimals);
      }
      normal_text.clear();
      if (has_normal) {
        normal_index.clear();
        // Each normal the piece uses is formatted once, then shared by its written text.
        for (std::uint32_t t : triangles)
          for (int k = 0; k < 3; ++k) {
            const std::uint32_t n = object.triangle_normals[t][k];
            if (normal_stamp[n] != serial) {
              normal_stamp[n] = serial;
              text.clear();
              append_vector(text, "vn", file_axes(object.normals[n], options.z_up), normal_decimals);
              const auto [it, inserted] =
                  normal_index.try_emplace(text, static_cast<std::uint32_t>(normal_text.size()));
              if (inserted) normal_text.push_back(text);
              normal_local[n] = it->second;
            }
            corner_vn[3 * t + k] = normal_local[n];
          }
        // A flat piece (a leaf card) whose one normal is its faces' own leaves it to the
        // reader, which computes the same from the faces.
        if (normal_text.size() == 1 &&
            is_flat_along(m, triangles, object.normals[object.triangle_normals[triangles[0]][0]]))
          normal_text.clear();
        for (const std::string& line : normal_text) out += line;
      }
      piece_vt.clear();
      if (has_uv) {
        for (std::uint32_t t : triangles)
          for (int k = 0; k < 3; ++k) {
            const std::uint32_t e = corner_vt[3 * t + k];
            if (pool_rank[e] != kNotPooled || entry_stamp[e] == serial) continue;
            entry_stamp[e] = serial;
            local_vt[e] = static_cast<std::uint32_t>(piece_vt.size());
            piece_vt.push_back(e);
          }
        for (std::uint32_t e : piece_vt) out += "vt " + entry_text[e] + "\n";
      }
      const bool normals_written = !normal_text.empty();
      const auto piece_vertices = static_cast<std::int64_t>(vertices.size());
      const auto piece_normals = static_cast<std::int64_t>(normal_text.size());
      const auto piece_uvs = static_cast<std::int64_t>(piece_vt.size());
      const auto index = [&](std::int64_t local_index, std::int64_t piece_size, std::uint64_t written_before) {
        append_number(out, options.relative_indices ? local_index - piece_size
                                                    : static_cast<std::int64_t>(written_before) + local_index + 1);
      };
      const auto corner = [&](CornerRef c) {
        out += ' ';
        index(local[m.triangles[c.triangle][c.corner]], piece_vertices, v_written);
        if (!has_uv && !normals_written) return;
        out += '/';
        if (has_uv) {
          const std::uint32_t e = corner_vt[3 * c.triangle + c.corner];
          if (pool_rank[e] != kNotPooled)
            append_number(out, pool_rank[e] + 1);
          else
            index(local_vt[e], piece_uvs, vt_written);
        }
        if (!normals_written) return;
        out += '/';
        index(corner_vn[3 * c.triangle + c.corner], piece_normals, vn_written);
      };
      const double flatness_floor = compact ? double(options.precision) : 0.0;
      for (std::size_t i = 0; i < triangles.size(); ++i) {
        CornerRef quad[4];
        out += 'f';
        if (i + 1 < triangles.size() && as_quad(m, triangles[i], triangles[i + 1], corner_vt, corner_vn,
                                                std::max(flatness_floor, 1e-5 * longest_edge(m, triangles[i])), quad)) {
          for (const CornerRef& c : quad) corner(c);
          ++i;
        } else {
          for (int k = 0; k < 3; ++k) corner({triangles[i], k});
        }
        out += '\n';
      }
      v_written += vertices.size();
      vn_written += normal_text.size();
      vt_written += piece_vt.size();
    }
  }
}

}  // namespace treekit::detail
