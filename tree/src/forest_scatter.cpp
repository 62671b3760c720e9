#include "treekit/tree/forest_scatter.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <numeric>
#include <set>
#include <system_error>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/validate.h"
#include "treekit/tree/weber_penn.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;

// The forest reader refuses placements beyond this (forest.cpp), and so does this.
constexpr double kMaxCoordinate = 1.0e5;
// Random sequential adsorption of discs jams at a covered fraction of about 0.547; near it
// each new tree costs ever more darts, so a request is refused above this fraction.
constexpr double kMaxCoverage = 0.5;
// Unless a spacing says otherwise, trees closer than a metre on average are not a forest.
constexpr double kMaxDensityWithoutSpacing = 1.0;  // per m²

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

[[noreturn]] void refuse(const std::string& field, const std::string& problem) {
  throw InvalidParameter("forest: " + field + ": " + problem);
}

void check_finite(double v, const std::string& field) {
  if (!std::isfinite(v)) refuse(field, num(v) + " is not a finite number");
}

// splitmix64: small, fast, and the same sequence on every platform.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1), 53 bits.
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }

 private:
  std::uint64_t state_;
};

// Positions snap to 1/128 m: every such value within the accepted coordinates is a float,
// so the spacing holds for the floats the forest file stores. Snapping, not a cast to float
// and back: GCC 12 compiles C++ with -fexcess-precision=fast only, and at -O2 its
// vectoriser drops that round trip on a pair of coordinates.
constexpr double kGrid = 128.0;
static_assert(kMaxCoordinate * kGrid < double(1 << 24));
double on_float_grid(double v) { return std::round(v * kGrid) / kGrid; }

double cross(glm::dvec2 a, glm::dvec2 b) { return a.x * b.y - a.y * b.x; }

double polygon_area(const std::vector<glm::dvec2>& p) {
  double twice = 0.0;
  for (std::size_t i = 0, n = p.size(); i < n; ++i) twice += cross(p[i], p[(i + 1) % n]);
  return std::abs(twice) * 0.5;
}

int orientation(glm::dvec2 a, glm::dvec2 b, glm::dvec2 c) {
  const double v = cross(b - a, c - a);
  return v > 0 ? 1 : v < 0 ? -1 : 0;
}

bool on_segment(glm::dvec2 a, glm::dvec2 b, glm::dvec2 p) {
  return std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y &&
         p.y <= std::max(a.y, b.y);
}

bool segments_touch(glm::dvec2 a, glm::dvec2 b, glm::dvec2 c, glm::dvec2 d) {
  const int o1 = orientation(a, b, c), o2 = orientation(a, b, d), o3 = orientation(c, d, a), o4 = orientation(c, d, b);
  if (o1 != o2 && o3 != o4) return true;
  return (o1 == 0 && on_segment(a, b, c)) || (o2 == 0 && on_segment(a, b, d)) || (o3 == 0 && on_segment(c, d, a)) ||
         (o4 == 0 && on_segment(c, d, b));
}

// Edges i and j (i < j) of a closed ring cross or touch anywhere but at the vertex that
// adjacent edges share. Adjacent edges fold back on each other when collinear and opposed.
void check_simple_polygon(const std::vector<glm::dvec2>& p) {
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i)
    if (p[i] == p[(i + 1) % n])
      refuse("polygon", "point " + std::to_string((i + 1) % n) + " repeats point " + std::to_string(i));
  struct Edge {
    double lo, hi;
    std::size_t i;
  };
  std::vector<Edge> edges(n);
  for (std::size_t i = 0; i < n; ++i) {
    const glm::dvec2 a = p[i], b = p[(i + 1) % n];
    edges[i] = {std::min(a.x, b.x), std::max(a.x, b.x), i};
  }
  // A sweep over x: only edges whose x ranges overlap are compared.
  std::sort(edges.begin(), edges.end(),
            [](const Edge& a, const Edge& b) { return a.lo < b.lo || (a.lo == b.lo && a.i < b.i); });
  for (std::size_t e = 0; e < n; ++e) {
    for (std::size_t f = e + 1; f < n && edges[f].lo <= edges[e].hi; ++f) {
      std::size_t i = edges[e].i, j = edges[f].i;
      if (i > j) std::swap(i, j);
      const glm::dvec2 a = p[i], b = p[(i + 1) % n], c = p[j], d = p[(j + 1) % n];
      const bool adjacent = j == i + 1 || (i == 0 && j == n - 1);
      bool bad;
      if (!adjacent) {
        bad = segments_touch(a, b, c, d);
      } else {
        // The shared vertex, and the far ends of both edges.
        const glm::dvec2 shared = j == i + 1 ? b : a, u = j == i + 1 ? a : b, v = j == i + 1 ? d : c;
        bad = orientation(u, shared, v) == 0 && glm::dot(u - shared, v - shared) > 0;
      }
      if (bad)
        refuse("polygon", "edge " + std::to_string(i) + "-" + std::to_string((i + 1) % n) + " crosses edge " +
                              std::to_string(j) + "-" + std::to_string((j + 1) % n) + " (the polygon must be simple)");
    }
  }
}

// Point-in-polygon by crossings, with the edges sorted into horizontal bands so a point
// looks only at the edges that span its height.
class PolygonTest {
 public:
  PolygonTest(const std::vector<glm::dvec2>& p, double y0, double y1) : p_(p), y0_(y0) {
    const std::size_t n = p.size();
    bands_ = std::max<std::size_t>(1, std::min<std::size_t>(n, 1024));
    height_ = (y1 - y0) / double(bands_);
    bucket_.resize(bands_);
    for (std::size_t i = 0; i < n; ++i) {
      const glm::dvec2 a = p[i], b = p[(i + 1) % n];
      const std::size_t lo = band(std::min(a.y, b.y)), hi = band(std::max(a.y, b.y));
      for (std::size_t k = lo; k <= hi; ++k) bucket_[k].push_back(static_cast<std::uint32_t>(i));
    }
  }
  bool inside(glm::dvec2 q) const {
    bool in = false;
    const std::size_t n = p_.size();
    for (std::uint32_t i : bucket_[band(q.y)]) {
      const glm::dvec2 a = p_[i], b = p_[(i + 1) % n];
      if ((a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) * (b.x - a.x) / (b.y - a.y)) in = !in;
    }
    return in;
  }
  // The x of every edge crossing the line at height y, sorted: inside between pairs.
  void crossings(double y, std::vector<double>& xs) const {
    xs.clear();
    const std::size_t n = p_.size();
    for (std::uint32_t i : bucket_[band(y)]) {
      const glm::dvec2 a = p_[i], b = p_[(i + 1) % n];
      if ((a.y > y) != (b.y > y)) xs.push_back(a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y));
    }
    std::sort(xs.begin(), xs.end());
  }

 private:
  std::size_t band(double y) const {
    if (!(height_ > 0)) return 0;
    const double t = std::floor((y - y0_) / height_);
    return static_cast<std::size_t>(std::clamp(t, 0.0, double(bands_ - 1)));
  }
  const std::vector<glm::dvec2>& p_;
  double y0_, height_ = 0.0;
  std::size_t bands_ = 1;
  std::vector<std::vector<std::uint32_t>> bucket_;
};

struct MapLookup {
  const DensityMap* map = nullptr;
  glm::dvec2 min{0.0}, size{1.0};
  float value(glm::dvec2 q) const {
    if (!map) return 1.0f;
    const double c = std::floor((q.x - min.x) / size.x * map->width);
    const double r = std::floor((min.y + size.y - q.y) / size.y * map->height);
    const auto col = static_cast<std::size_t>(std::clamp(c, 0.0, double(map->width - 1)));
    const auto row = static_cast<std::size_t>(std::clamp(r, 0.0, double(map->height - 1)));
    return map->values[row * map->width + col];
  }
};

// Square blocks over the bounding box, row by row from (lo.x, lo.y).
struct Blocks {
  glm::dvec2 lo{0.0};
  double size = 1.0;
  std::size_t nx = 1, ny = 1;
};

// The integral of the map (1 without one) over each block's part of the area. Each block
// row is cut into thin strips; a strip's inside intervals (the polygon's crossings at its
// middle, or the whole width) are integrated exactly along x through prefix sums of the map
// row under it. Exact for a rectangle; for a polygon, to the strips' height.
std::vector<double> integrate_blocks(const Blocks& blocks, glm::dvec2 hi, const PolygonTest* polygon,
                                     const MapLookup& m) {
  std::vector<double> integral(blocks.nx * blocks.ny, 0.0);
  const std::uint32_t map_w = m.map ? m.map->width : 1, map_h = m.map ? m.map->height : 1;
  const double pw = m.size.x / double(map_w);
  const std::size_t strips = std::clamp<std::size_t>(
      (std::max<std::size_t>(1024, 4 * std::size_t{map_h}) + blocks.ny - 1) / blocks.ny, 1, 256);
  std::vector<double> prefix(map_w + 1, 0.0), xs;
  std::size_t prefix_row = std::numeric_limits<std::size_t>::max();
  const float one = 1.0f;
  for (std::size_t by = 0; by < blocks.ny; ++by) {
    const double y0 = blocks.lo.y + double(by) * blocks.size, y1 = std::min(hi.y, y0 + blocks.size);
    if (!(y1 > y0)) continue;
    const double dy = (y1 - y0) / double(strips);
    for (std::size_t k = 0; k < strips; ++k) {
      const double y = y0 + (double(k) + 0.5) * dy;
      const std::size_t map_row =
          m.map ? static_cast<std::size_t>(
                      std::clamp(std::floor((m.min.y + m.size.y - y) / m.size.y * map_h), 0.0, double(map_h - 1)))
                : 0;
      const float* v = m.map ? &m.map->values[map_row * map_w] : &one;
      if (map_row != prefix_row) {
        for (std::size_t c = 0; c < map_w; ++c) prefix[c + 1] = prefix[c] + v[c];
        prefix_row = map_row;
      }
      const auto at = [&](double x) {  // the row's integral from lo.x to x, in pixel widths
        const double t = std::clamp((x - m.min.x) / pw, 0.0, double(map_w));
        const auto c = std::min(static_cast<std::size_t>(t), std::size_t{map_w - 1});
        return prefix[c] + (t - double(c)) * v[c];
      };
      if (polygon) {
        polygon->crossings(y, xs);
      } else {
        xs = {m.min.x, hi.x};
      }
      for (std::size_t e = 0; e + 1 < xs.size(); e += 2) {
        const double xa = xs[e], xb = xs[e + 1];
        const auto c0 = static_cast<std::size_t>(
            std::clamp(std::floor((xa - blocks.lo.x) / blocks.size), 0.0, double(blocks.nx - 1)));
        const auto c1 = static_cast<std::size_t>(
            std::clamp(std::floor((xb - blocks.lo.x) / blocks.size), 0.0, double(blocks.nx - 1)));
        for (std::size_t c = c0; c <= c1; ++c) {
          const double a = c == c0 ? xa : blocks.lo.x + double(c) * blocks.size;
          const double b = c == c1 ? xb : blocks.lo.x + double(c + 1) * blocks.size;
          if (b > a) integral[by * blocks.nx + c] += (at(b) - at(a)) * pw * dy;
        }
      }
    }
  }
  return integral;
}

}  // namespace

// --- density maps ---------------------------------------------------------------------

DensityMap density_map_from_pgm(std::string_view bytes, std::string_view source) {
  const std::string src(source);
  const auto fail = [&](const std::string& field, const std::string& problem) -> void {
    throw FileError(src + ": " + field + ": " + problem);
  };
  if (bytes.size() < 2 || bytes[0] != 'P' || (bytes[1] != '2' && bytes[1] != '5'))
    fail("magic", "not a PGM greymap (expected P2 or P5)");
  const bool binary = bytes[1] == '5';
  std::size_t pos = 2;
  const auto is_space = [](char c) {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
  };
  // A header number: whitespace and # comments before it, digits only.
  const auto header_number = [&](const char* field, std::uint64_t limit) {
    while (pos < bytes.size()) {
      if (is_space(bytes[pos])) {
        ++pos;
      } else if (bytes[pos] == '#') {
        while (pos < bytes.size() && bytes[pos] != '\n' && bytes[pos] != '\r') ++pos;
      } else {
        break;
      }
    }
    std::uint64_t v = 0;
    const char* begin = bytes.data() + pos;
    const auto [end, ec] = std::from_chars(begin, bytes.data() + bytes.size(), v);
    if (ec == std::errc::result_out_of_range || (ec == std::errc() && v > limit))
      fail(field, "over the accepted " + std::to_string(limit));
    if (ec != std::errc() || end == begin) fail(field, "expected a whole number");
    pos = static_cast<std::size_t>(end - bytes.data());
    if (v == 0) fail(field, "must be at least 1");
    return v;
  };
  const std::uint64_t width = header_number("width", kMaxDensityMapSide);
  const std::uint64_t height = header_number("height", kMaxDensityMapSide);
  const std::uint64_t maxval = header_number("maxval", 65'535);
  if (pos >= bytes.size() || !is_space(bytes[pos])) fail("maxval", "expected whitespace after it");
  ++pos;  // exactly one whitespace character before binary samples
  const std::uint64_t count = width * height;
  const std::size_t sample_bytes = maxval < 256 ? 1 : 2;
  // Sizes are checked before anything is allocated: a binary sample takes 1 or 2 bytes, an
  // ASCII one at least 2 (a digit and a separator, the last one's may be the end).
  if (binary && bytes.size() - pos < count * sample_bytes)
    fail("pixels", std::to_string(count) + " pixels need " + std::to_string(count * sample_bytes) + " bytes, " +
                       std::to_string(bytes.size() - pos) + " follow the header");
  if (!binary && (bytes.size() - pos + 1) / 2 < count)
    fail("pixels", std::to_string(count) + " pixels cannot fit in the " + std::to_string(bytes.size() - pos) +
                       " bytes after the header");
  DensityMap map;
  map.width = static_cast<std::uint32_t>(width);
  map.height = static_cast<std::uint32_t>(height);
  map.values.resize(count);
  const double scale = 1.0 / double(maxval);
  for (std::uint64_t i = 0; i < count; ++i) {
    std::uint64_t v = 0;
    if (binary) {
      const auto b = [&](std::size_t k) { return static_cast<unsigned char>(bytes[pos + k]); };
      v = sample_bytes == 1 ? b(0) : (std::uint64_t{b(0)} << 8) | b(1);
      pos += sample_bytes;
    } else {
      while (pos < bytes.size() && is_space(bytes[pos])) ++pos;
      const char* begin = bytes.data() + pos;
      const auto [end, ec] = std::from_chars(begin, bytes.data() + bytes.size(), v);
      if (ec == std::errc::result_out_of_range)
        v = maxval + 1;
      else if (ec != std::errc() || end == begin)
        fail("pixel " + std::to_string(i), "expected a whole number");
      pos = static_cast<std::size_t>(end - bytes.data());
    }
    if (v > maxval) fail("pixel " + std::to_string(i), "over maxval " + std::to_string(maxval));
    map.values[i] = static_cast<float>(double(v) * scale);
  }
  return map;
}

DensityMap read_density_map(const fs::path& path) {
  ReadFileOptions options;
  options.max_bytes = std::size_t{kMaxDensityMapSide} * kMaxDensityMapSide * 2 + 4096;
  options.magic = "P";
  options.magic_error = "magic: not a PGM greymap (expected P2 or P5)";
  const std::vector<std::byte> bytes = read_file_bytes(path, options);
  return density_map_from_pgm(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                              path.string());
}

std::string density_map_to_pgm(const DensityMap& map) {
  std::string out = "P5\n" + std::to_string(map.width) + " " + std::to_string(map.height) + "\n255\n";
  for (float v : map.values)
    out += static_cast<char>(static_cast<unsigned char>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)));
  return out;
}

// --- the scatter ----------------------------------------------------------------------

double min_pair_distance(std::span<const glm::dvec2> points) {
  const std::size_t n = points.size();
  if (n < 2) return std::numeric_limits<double>::infinity();
  glm::dvec2 lo = points[0], hi = points[0];
  for (glm::dvec2 p : points) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  const glm::dvec2 size = glm::max(hi - lo, glm::dvec2(1e-9));
  // At most n / 2 cells: two points share one, so the closest pair is within a cell diagonal,
  // which the search below covers.
  const double c = std::sqrt(size.x * size.y / double(std::max<std::size_t>(1, n / 2)));
  const std::size_t target = std::max<std::size_t>(1, n / 2);
  const auto ny = static_cast<std::size_t>(std::clamp(std::floor(size.y / c), 1.0, double(target)));
  const auto nx = static_cast<std::size_t>(std::clamp(std::floor(size.x / c), 1.0, double(target / ny)));
  const double cw = size.x / double(nx), ch = size.y / double(ny), diagonal = std::hypot(cw, ch);
  const auto kx = static_cast<std::ptrdiff_t>(std::ceil(diagonal / cw));
  const auto ky = static_cast<std::ptrdiff_t>(std::ceil(diagonal / ch));
  const auto cell_of = [&](glm::dvec2 p) {
    const auto x = std::min(nx - 1, static_cast<std::size_t>((p.x - lo.x) / cw));
    const auto y = std::min(ny - 1, static_cast<std::size_t>((p.y - lo.y) / ch));
    return std::pair{static_cast<std::ptrdiff_t>(x), static_cast<std::ptrdiff_t>(y)};
  };
  std::vector<std::int64_t> head(nx * ny, -1), next(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    const auto [x, y] = cell_of(points[i]);
    const std::size_t cell = std::size_t(y) * nx + std::size_t(x);
    next[i] = head[cell];
    head[cell] = std::int64_t(i);
  }
  double best2 = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    const auto [x, y] = cell_of(points[i]);
    for (std::ptrdiff_t yy = std::max<std::ptrdiff_t>(0, y - ky); yy <= std::min<std::ptrdiff_t>(ny - 1, y + ky); ++yy)
      for (std::ptrdiff_t xx = std::max<std::ptrdiff_t>(0, x - kx); xx <= std::min<std::ptrdiff_t>(nx - 1, x + kx);
           ++xx)
        for (std::int64_t j = head[std::size_t(yy) * nx + std::size_t(xx)]; j >= 0; j = next[std::size_t(j)])
          if (std::size_t(j) > i) {
            const glm::dvec2 d = points[std::size_t(j)] - points[i];
            best2 = std::min(best2, d.x * d.x + d.y * d.y);
          }
  }
  return std::sqrt(best2);
}

ScatterResult scatter_trees(const ScatterArea& area, std::span<const double> weights,
                            const ForestScatterOptions& options) {
  // Inputs first, each named.
  const bool use_polygon = !area.polygon.empty();
  glm::dvec2 lo = area.min, hi = area.max;
  if (use_polygon) {
    if (area.polygon.size() < 3)
      refuse("polygon", std::to_string(area.polygon.size()) + " points; a polygon needs at least 3");
    if (area.polygon.size() > kMaxPolygonPoints)
      refuse("polygon",
             std::to_string(area.polygon.size()) + " points, over the accepted " + std::to_string(kMaxPolygonPoints));
    for (std::size_t i = 0; i < area.polygon.size(); ++i)
      for (int k = 0; k < 2; ++k) {
        const std::string field = "polygon point " + std::to_string(i) + (k ? " y" : " x");
        check_finite(area.polygon[i][k], field);
        if (std::abs(area.polygon[i][k]) > kMaxCoordinate)
          refuse(field, num(area.polygon[i][k]) + " m is beyond the accepted +-" + num(kMaxCoordinate) + " m");
      }
    check_simple_polygon(area.polygon);
    lo = hi = area.polygon[0];
    for (glm::dvec2 p : area.polygon) {
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
  } else {
    for (int k = 0; k < 2; ++k) {
      const char* axis = k ? "y" : "x";
      check_finite(area.min[k], std::string("area min ") + axis);
      check_finite(area.max[k], std::string("area max ") + axis);
      for (double v : {area.min[k], area.max[k]})
        if (std::abs(v) > kMaxCoordinate)
          refuse(std::string("area ") + axis, num(v) + " m is beyond the accepted +-" + num(kMaxCoordinate) + " m");
      if (!(area.max[k] > area.min[k]))
        refuse("area", std::string("max ") + axis + " (" + num(area.max[k]) + ") must be greater than min " + axis +
                           " (" + num(area.min[k]) + ")");
    }
  }
  check_finite(options.density_per_hectare, "density");
  if (!(options.density_per_hectare > 0))
    refuse("density", num(options.density_per_hectare) + " trees/ha must be positive");
  double spacing = 0.0;
  const double per_m2 = options.density_per_hectare * 1e-4;
  if (options.min_spacing) {
    spacing = *options.min_spacing;
    check_finite(spacing, "spacing");
    if (spacing < 0) refuse("spacing", num(spacing) + " m must not be negative");
    if (spacing > 2 * kMaxCoordinate)
      refuse("spacing", num(spacing) + " m is beyond the accepted " + num(2 * kMaxCoordinate) + " m");
  } else {
    spacing = 0.67 / std::sqrt(per_m2);
  }
  check_finite(options.scale_jitter, "scale jitter");
  if (options.scale_jitter < 0 || options.scale_jitter > 0.9)
    refuse("scale jitter", num(options.scale_jitter) + " is outside [0, 0.9]");
  if (weights.empty()) refuse("trees", "nothing to scatter");
  for (std::size_t i = 0; i < weights.size(); ++i) {
    check_finite(weights[i], "weight " + std::to_string(i));
    if (!(weights[i] > 0)) refuse("weight " + std::to_string(i), num(weights[i]) + " must be positive");
  }
  const DensityMap* map = options.density_map;
  float max_value = 1.0f;
  if (map) {
    if (map->width == 0 || map->height == 0 || map->values.size() != std::size_t{map->width} * map->height)
      refuse("density map", "has no pixels, or not width x height of them");
    max_value = 0.0f;
    for (float v : map->values) {
      if (!(v >= 0.0f && v <= 1.0f)) refuse("density map", "a value outside [0, 1]");
      max_value = std::max(max_value, v);
    }
    if (!(max_value > 0)) refuse("density map", "is black everywhere: no tree may stand");
  }
  const double peak = per_m2 * max_value;  // the densest the map asks for, per m²
  if (spacing > 0 && options.min_spacing) {
    const double most = kMaxCoverage * 4.0 / (std::numbers::pi * spacing * spacing);
    if (peak > most)
      refuse("density", num(peak * 1e4) + " trees/ha cannot stand " + num(spacing) + " m apart: at most about " +
                            num(most * 1e4) + " trees/ha do (a smaller spacing fits more)");
  } else if (peak > kMaxDensityWithoutSpacing) {
    refuse("density", num(peak * 1e4) + " trees/ha is over " + num(kMaxDensityWithoutSpacing * 1e4) +
                          " trees/ha (one a square metre) unless a spacing is given that allows it");
  }

  ScatterResult result;
  result.min_spacing = spacing;
  const glm::dvec2 size = hi - lo;
  const MapLookup lookup{map, lo, size};
  std::unique_ptr<PolygonTest> polygon;
  if (use_polygon) polygon = std::make_unique<PolygonTest>(area.polygon, lo.y, hi.y);
  result.area_m2 = use_polygon ? polygon_area(area.polygon) : size.x * size.y;
  double integral = result.area_m2;
  if (map) {
    const Blocks whole{lo, std::max(size.x, size.y), 1, 1};
    integral = integrate_blocks(whole, hi, polygon.get(), lookup)[0];
  }
  result.expected = per_m2 * integral;
  if (result.expected > double(options.max_instances))
    refuse("density", "about " + num(result.expected) + " trees over " + num(result.area_m2) +
                          " m², more than the accepted " + std::to_string(options.max_instances));
  result.requested = static_cast<std::size_t>(std::llround(result.expected));
  if (result.requested == 0)
    refuse("area", num(result.area_m2) + " m² is too small for one tree at " + num(options.density_per_hectare) +
                       " trees/ha (" + num(result.expected) + " expected)");
  const std::size_t n = result.requested;
  const double bbox_area = size.x * size.y;

  // Darts thrown one at a time over the whole area fill the dense parts more slowly than the
  // sparse ones (more darts land near a tree there), so the counts would flatten the map.
  // Instead every block of about 16 trees gets its share of the count up front (cumulative
  // rounding: the shares sum to the count) and the blocks take turns, in a new random order
  // each round, placing one tree each: the area fills evenly, as one dart thrower would, and
  // each block ends with its share.
  Blocks blocks;
  blocks.lo = lo;
  blocks.size = std::max({std::sqrt(16.0 / per_m2), std::sqrt(bbox_area / double(4 * n + 1024)), 2.0 * spacing});
  blocks.nx = static_cast<std::size_t>(std::max(1.0, std::ceil(size.x / blocks.size)));
  blocks.ny = static_cast<std::size_t>(std::max(1.0, std::ceil(size.y / blocks.size)));
  std::vector<double> share = integrate_blocks(blocks, hi, polygon.get(), lookup);
  const double share_scale = double(n) / std::max(1e-300, std::accumulate(share.begin(), share.end(), 0.0));
  std::vector<std::uint32_t> quota(share.size());
  {
    double cumulative = 0.0;
    long long before = 0;
    for (std::size_t b = 0; b < share.size(); ++b) {
      cumulative += share[b] * share_scale;
      const long long upto = std::min<long long>(std::llround(cumulative), static_cast<long long>(n));
      quota[b] = static_cast<std::uint32_t>(std::max(0LL, upto - before));
      before += quota[b];
    }
  }

  // The spacing grid: cells at least the spacing wide, so a candidate's neighbours closer
  // than the spacing are in the 3 x 3 cells around it; and not so small that empty cells
  // dominate.
  const double cell = std::max(spacing, std::sqrt(bbox_area / double(std::max<std::size_t>(1024, 2 * n))));
  const auto nx = static_cast<std::size_t>(std::max(1.0, std::ceil(size.x / cell)));
  const auto ny = static_cast<std::size_t>(std::max(1.0, std::ceil(size.y / cell)));
  std::vector<std::int32_t> head(nx * ny, -1), next;
  next.reserve(n);
  std::vector<glm::dvec2> points;
  points.reserve(n);
  const double spacing2 = spacing * spacing;
  const auto cell_xy = [&](glm::dvec2 p) {
    const auto x = std::min(nx - 1, static_cast<std::size_t>(std::max(0.0, (p.x - lo.x) / cell)));
    const auto y = std::min(ny - 1, static_cast<std::size_t>(std::max(0.0, (p.y - lo.y) / cell)));
    return std::pair{x, y};
  };
  const auto free_of_neighbours = [&](glm::dvec2 p) {
    if (spacing2 <= 0) return true;
    const auto [x, y] = cell_xy(p);
    for (std::size_t yy = y > 0 ? y - 1 : 0; yy <= std::min(ny - 1, y + 1); ++yy)
      for (std::size_t xx = x > 0 ? x - 1 : 0; xx <= std::min(nx - 1, x + 1); ++xx)
        for (std::int32_t j = head[yy * nx + xx]; j >= 0; j = next[std::size_t(j)]) {
          const glm::dvec2 d = points[std::size_t(j)] - p;
          if (d.x * d.x + d.y * d.y < spacing2) return false;
        }
    return true;
  };

  struct Active {
    std::uint32_t block, placed = 0;
    std::uint64_t tested = 0, drawn = 0;
  };
  std::vector<Active> active;
  for (std::size_t b = 0; b < quota.size(); ++b)
    if (quota[b] > 0) active.push_back({static_cast<std::uint32_t>(b)});
  Rng rng(options.seed ^ 0x5ca77e2f0e57ull);
  // And all darts together: a polygon that is slivers of blocks everywhere stops in seconds.
  constexpr std::uint64_t kMaxDrawnInAll = 200'000'000;
  std::uint64_t drawn_total = 0;
  while (!active.empty() && drawn_total < kMaxDrawnInAll) {
    throw_if_cancelled(options.progress);
    for (std::size_t k = active.size(); k > 1; --k) std::swap(active[k - 1], active[rng.next() % k]);
    for (Active& a : active) {
      const std::uint32_t q = quota[a.block];
      const glm::dvec2 b0 =
          blocks.lo + blocks.size * glm::dvec2(double(a.block % blocks.nx), double(a.block / blocks.nx));
      const glm::dvec2 b1 = glm::min(b0 + blocks.size, hi);
      // A round's darts, and a block's in all: both bounded, so a share the spacing (or a
      // sliver of polygon) cannot fit ends with what fitted.
      const std::uint64_t max_tested = 64 * std::uint64_t(q) + 256, max_drawn = 4096 * std::uint64_t(q) + 65'536;
      for (int dart = 0; dart < 256 && a.tested < max_tested && a.drawn < max_drawn; ++dart) {
        ++a.drawn;
        if ((++drawn_total & 0xffff) == 0) throw_if_cancelled(options.progress);
        const double u = rng.uniform(), v = rng.uniform();
        const glm::dvec2 p(on_float_grid(b0.x + u * (b1.x - b0.x)), on_float_grid(b0.y + v * (b1.y - b0.y)));
        const double keep = rng.uniform();
        if (p.x < lo.x || p.x > hi.x || p.y < lo.y || p.y > hi.y) continue;
        if (polygon && !polygon->inside(p)) continue;
        if (map && !(keep * max_value < lookup.value(p))) continue;
        ++a.tested;
        if (!free_of_neighbours(p)) continue;
        const auto [x, y] = cell_xy(p);
        next.push_back(head[y * nx + x]);
        head[y * nx + x] = static_cast<std::int32_t>(points.size());
        points.push_back(p);
        ++a.placed;
        break;
      }
    }
    std::erase_if(active, [&](const Active& a) {
      const std::uint32_t q = quota[a.block];
      return a.placed == q || a.tested >= 64 * std::uint64_t(q) + 256 || a.drawn >= 4096 * std::uint64_t(q) + 65'536;
    });
  }

  // Headings, scales and sources from a generator of their own: the same positions whatever
  // the weights or the jitter.
  std::vector<double> cumulative(weights.size());
  double total = 0.0;
  for (std::size_t i = 0; i < weights.size(); ++i) cumulative[i] = total += weights[i];
  Rng attributes(options.seed ^ 0xa77b1b3e5c0dull);
  result.trees.resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    ScatteredTree& t = result.trees[i];
    t.position = points[i];
    const double heading = attributes.uniform(), jitter = attributes.uniform(), pick = attributes.uniform();
    t.heading_degrees = options.random_heading ? static_cast<float>(heading * 360.0) : 0.0f;
    t.scale = static_cast<float>(1.0 + options.scale_jitter * (2.0 * jitter - 1.0));
    const auto it = std::upper_bound(cumulative.begin(), cumulative.end(), pick * total);
    t.source = static_cast<std::uint32_t>(std::min<std::size_t>(it - cumulative.begin(), weights.size() - 1));
  }
  result.min_distance = min_pair_distance(points);
  return result;
}

// --- forests --------------------------------------------------------------------------

namespace {

bool is_species_file(const std::string& species) {
  std::string ext = fs::path(species).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext == ".json" || ext == ".xml";
}

std::string forest_stem(const fs::path& forest_path) {
  std::string name = forest_path.filename().string();
  return name.substr(0, name.size() - std::string_view(".forest.json").size());
}

// The folder a forest file is in, absolute and lexically normal: the loader resolves names
// lexically too (forest.cpp), so both agree on where a relative name points.
fs::path forest_folder(const fs::path& forest_path) {
  return fs::absolute(forest_path).lexically_normal().parent_path();
}

WeberPennParams species_params(const std::string& species) {
  return is_species_file(species) ? load_species_params(species) : bundled_species_params(species);
}

// Removes a folder this run made if the run fails before filling it.
class MadeFolder {
 public:
  explicit MadeFolder(const fs::path& folder) : folder_(folder) {
    std::error_code ec;
    if (fs::is_directory(folder, ec)) return;
    if (fs::exists(fs::symlink_status(folder, ec)))
      throw FileError(folder.string() + ": exists and is not a folder (the forest's variants go there)");
    made_ = fs::create_directory(folder, ec);
    if (ec) throw FileError(folder.string() + ": cannot create the folder for the variants: " + ec.message());
  }
  ~MadeFolder() {
    if (!made_ || kept_) return;
    std::error_code ec;
    fs::remove(folder_, ec);  // only when empty
  }
  MadeFolder(const MadeFolder&) = delete;
  MadeFolder& operator=(const MadeFolder&) = delete;
  void keep() { kept_ = true; }

 private:
  fs::path folder_;
  bool made_ = false;
  bool kept_ = false;
};

}  // namespace

fs::path forest_variant_folder(const fs::path& forest_path) {
  return forest_path.parent_path() / (forest_stem(forest_path) + ".forest.trees");
}

std::vector<ForestSource> forest_sources(std::span<const ForestInput> inputs, const fs::path& forest_path,
                                         std::uint32_t variants) {
  if (!is_forest_path(forest_path))
    throw InvalidParameter("forest: " + forest_path.string() + ": the output must end in .forest.json");
  if (inputs.empty()) refuse("trees", "give at least one tree file or species");
  if (variants < 1 || variants > kMaxForestVariants)
    refuse("variants", std::to_string(variants) + " is outside [1, " + std::to_string(kMaxForestVariants) + "]");
  const fs::path folder = forest_folder(forest_path);
  const std::string variant_folder = forest_stem(forest_path) + ".forest.trees";
  std::vector<ForestSource> sources;
  std::set<std::string> names;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const ForestInput& in = inputs[i];
    const std::string what = in.tree.empty() ? "species " + in.species : in.tree.string();
    if (in.tree.empty() == in.species.empty())
      refuse("input " + std::to_string(i), "give either a tree file or a species");
    check_finite(in.weight, what + ": weight");
    if (!(in.weight > 0)) refuse(what + ": weight", num(in.weight) + " must be positive");
    if (!in.tree.empty()) {
      ForestSource s;
      s.input = i;
      s.file = in.tree;
      if (in.tree.is_absolute()) {
        s.reference = in.tree;
      } else {
        s.reference = fs::absolute(in.tree).lexically_normal().lexically_relative(folder);
        if (s.reference.empty()) s.reference = fs::absolute(in.tree).lexically_normal();
      }
      if (!names.insert("tree:" + s.reference.generic_string()).second)
        refuse(what, "given twice (give it once with the sum of the weights)");
      s.weight = in.weight;
      sources.push_back(std::move(s));
      continue;
    }
    std::string name = in.species;
    if (is_species_file(in.species)) {
      name = fs::path(in.species).stem().string();
    } else {
      const std::vector<std::string> known = bundled_species();
      if (std::find(known.begin(), known.end(), in.species) == known.end())
        (void)bundled_species_params(in.species);  // throws, naming the closest preset
    }
    if (!names.insert("species:" + name).second)
      refuse("species " + name, "given twice (give it once with the sum of the weights)");
    for (std::uint32_t k = 1; k <= variants; ++k) {
      ForestSource s;
      s.input = i;
      s.seed = k;
      s.reference = fs::path(variant_folder) / (name + "_s" + std::to_string(k) + ".tree");
      s.file = forest_path.parent_path() / s.reference;
      s.weight = in.weight / double(variants);
      sources.push_back(std::move(s));
    }
  }
  return sources;
}

ForestBuild build_forest(const ScatterArea& area, std::span<const ForestInput> inputs, const fs::path& forest_path,
                         const ForestBuildOptions& options) {
  ForestBuild build;
  build.sources = forest_sources(inputs, forest_path, options.variants);
  std::error_code ec;
  if (fs::is_directory(forest_path, ec))
    throw FileError(forest_path.string() + ": is a folder, not a place for the forest file");

  // Every input is checked before any work: a tree file is read whole (FileError and
  // InvalidTree name it), a species is loaded.
  std::vector<std::optional<WeberPennParams>> params(inputs.size());
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    throw_if_cancelled(options.progress);
    if (!inputs[i].tree.empty())
      (void)read_tree(inputs[i].tree);
    else
      params[i] = species_params(inputs[i].species);
  }

  std::vector<double> weights;
  for (const ForestSource& s : build.sources) weights.push_back(s.weight);
  ForestScatterOptions scatter = options.scatter;
  if (!scatter.progress) scatter.progress = options.progress;
  build.scatter = scatter_trees(area, weights, scatter);

  for (std::size_t i = 0; i < build.scatter.trees.size(); ++i) {
    const ScatteredTree& t = build.scatter.trees[i];
    ForestInstance inst;
    inst.tree = build.sources[t.source].reference;
    inst.placement.translation = glm::vec3(static_cast<float>(t.position.x), static_cast<float>(t.position.y), 0.0f);
    inst.placement.rotation =
        glm::angleAxis(static_cast<float>(double(t.heading_degrees) * std::numbers::pi / 180.0), glm::vec3(0, 0, 1));
    inst.placement.scale = t.scale;
    inst.seed = static_cast<std::uint32_t>(i);
    build.forest.instances.push_back(std::move(inst));
  }

  std::vector<std::size_t> grow;
  for (std::size_t k = 0; k < build.sources.size(); ++k)
    if (params[build.sources[k].input]) grow.push_back(k);
  std::unique_ptr<MadeFolder> folder;
  if (!grow.empty()) folder = std::make_unique<MadeFolder>(forest_variant_folder(forest_path));
  OutputGroup group;
  // Growth only checks for cancellation: reports must come from one thread.
  Progress cancel_only;
  if (options.progress) cancel_only.cancel = options.progress->cancel;
  // In batches of one a thread, written in order from this thread (the output group is
  // this thread's): as many trees in memory as threads, the same bytes for any count.
  const std::size_t batch =
      options.parallel ? static_cast<std::size_t>(std::max(1, tbb::this_task_arena::max_concurrency())) : 1;
  std::vector<std::vector<std::byte>> encoded(batch);
  for (std::size_t first = 0; first < grow.size(); first += batch) {
    const std::size_t count = std::min(batch, grow.size() - first);
    report_progress(options.progress, "grow variants", double(first) / double(grow.size()));
    const auto one = [&](std::size_t b) {
      const ForestSource& s = build.sources[grow[first + b]];
      GrowOptions g;
      g.seed = s.seed;
      g.levels = options.levels;
      g.leaves = options.leaves;
      g.progress = &cancel_only;
      const Tree tree = grow_tree(*params[s.input], g);
      validate(tree, s.file.string());  // as write_tree does, so the file is the one grow writes
      encoded[b] = encode_tree(tree);
    };
    if (count > 1)
      tbb::parallel_for(std::size_t{0}, count, one);
    else
      one(0);
    throw_if_cancelled(options.progress);
    for (std::size_t b = 0; b < count; ++b) {
      write_file_atomically(build.sources[grow[first + b]].file, encoded[b]);
      encoded[b] = {};
      ++build.grown;
    }
  }
  if (!grow.empty()) report_progress(options.progress, "grow variants", 1.0);
  write_forest(build.forest, forest_path);
  group.commit();
  if (folder) folder->keep();
  return build;
}

}  // namespace treekit
