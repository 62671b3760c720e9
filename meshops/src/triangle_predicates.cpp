#include "triangle_predicates.h"

#include <algorithm>
#include <vector>

#include <tbb/parallel_for.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>

namespace treekit::detail {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Segment = Kernel::Segment_3;
using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::uint32_t, CGAL::Box_intersection_d::ID_EXPLICIT>;

Point point(const Mesh& mesh, std::uint32_t v) {
  const glm::vec3& p = mesh.positions[v];
  return {p.x, p.y, p.z};
}

struct LimitReached {};

// Whether two triangles meet anywhere but in what their shared vertex indices make them share.
bool intersect(const Mesh& mesh, std::uint32_t ta, std::uint32_t tb) {
  const glm::uvec3 a = mesh.triangles[ta], b = mesh.triangles[tb];
  int shared = 0;
  int a_shared[3] = {-1, -1, -1};  // for each corner of a, the matching corner of b
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (a[i] == b[j]) {
        a_shared[i] = j;
        ++shared;
      }
  if (shared == 3) return true;  // the same triangle twice
  if (shared == 0) {
    return CGAL::do_intersect(Triangle(point(mesh, a[0]), point(mesh, a[1]), point(mesh, a[2])),
                              Triangle(point(mesh, b[0]), point(mesh, b[1]), point(mesh, b[2])));
  }
  if (shared == 1) {
    int i = 0;
    while (a_shared[i] < 0) ++i;
    const int j = a_shared[i];
    const Triangle tri_a(point(mesh, a[0]), point(mesh, a[1]), point(mesh, a[2]));
    const Triangle tri_b(point(mesh, b[0]), point(mesh, b[1]), point(mesh, b[2]));
    const Segment opposite_a(point(mesh, a[(i + 1) % 3]), point(mesh, a[(i + 2) % 3]));
    const Segment opposite_b(point(mesh, b[(j + 1) % 3]), point(mesh, b[(j + 2) % 3]));
    return CGAL::do_intersect(opposite_a, tri_b) || CGAL::do_intersect(opposite_b, tri_a);
  }
  // A shared edge: they intersect when coplanar and folded onto the same side of it.
  int free_a = 0, free_b = 0;
  while (a_shared[free_a] >= 0) ++free_a;
  for (int j = 0; j < 3; ++j)
    if (b[j] != a[(free_a + 1) % 3] && b[j] != a[(free_a + 2) % 3]) free_b = j;
  const Point p = point(mesh, a[(free_a + 1) % 3]), q = point(mesh, a[(free_a + 2) % 3]);
  const Point r = point(mesh, a[free_a]), s = point(mesh, b[free_b]);
  if (!CGAL::coplanar(p, q, r, s) || CGAL::collinear(p, q, r) || CGAL::collinear(p, q, s)) return false;
  return CGAL::coplanar_orientation(p, q, r, s) == CGAL::POSITIVE;
}

}  // namespace

std::size_t count_intersecting_pairs(const Mesh& mesh, std::span<const std::uint32_t> triangles, std::size_t limit,
                                     const Progress* progress) {
  return intersecting_pairs(mesh, triangles, limit, progress).size();
}

// The boxes are cut into slabs along their longest axis and each slab searched on its own
// (in parallel): a box goes to every slab it overlaps, and a pair is reported only by the
// slab holding the start of the two boxes' overlap along that axis, which both boxes reach,
// so every pair is found exactly once. The number of slabs depends on the input alone,
// and so do the pairs.
std::vector<std::array<std::uint32_t, 2>> intersecting_pairs(const Mesh& mesh, std::span<const std::uint32_t> triangles,
                                                             std::size_t limit, const Progress* progress) {
  std::vector<Box> boxes;
  boxes.reserve(triangles.size());
  CGAL::Bbox_3 all;
  for (std::uint32_t t : triangles) {
    const glm::uvec3 tri = mesh.triangles[t];
    const CGAL::Bbox_3 box = point(mesh, tri[0]).bbox() + point(mesh, tri[1]).bbox() + point(mesh, tri[2]).bbox();
    all += box;
    boxes.emplace_back(box, t);
  }
  constexpr std::size_t kTrianglesPerSlab = 16384;
  const std::size_t slab_count = std::clamp<std::size_t>(boxes.size() / kTrianglesPerSlab, 1, 64);
  int axis = 0;
  for (int d = 1; d < 3; ++d)
    if (all.max(d) - all.min(d) > all.max(axis) - all.min(axis)) axis = d;
  const double lo = all.min(axis), width = (all.max(axis) - lo) / double(slab_count);
  const auto slab_of = [&](double x) {
    if (!(width > 0.0)) return std::size_t{0};
    return std::min(slab_count - 1, static_cast<std::size_t>(std::max(0.0, (x - lo) / width)));
  };
  std::vector<std::vector<Box>> slabs(slab_count);
  for (const Box& box : boxes)
    for (std::size_t i = slab_of(box.min_coord(axis)), last = slab_of(box.max_coord(axis)); i <= last; ++i)
      slabs[i].push_back(box);
  std::vector<Box>().swap(boxes);

  std::vector<std::vector<std::array<std::uint32_t, 2>>> found(slab_count);
  tbb::parallel_for(std::size_t{0}, slab_count, [&](std::size_t i) {
    auto& pairs = found[i];
    if (cancel_requested(progress)) return;  // thrown after the loop
    std::size_t visited = 0;
    try {
      CGAL::box_self_intersection_d(slabs[i].begin(), slabs[i].end(), [&](const Box& x, const Box& y) {
        if ((++visited & 0xFFF) == 0 && cancel_requested(progress)) throw LimitReached{};
        if (slab_of(std::max(x.min_coord(axis), y.min_coord(axis))) != i) return;
        if (!intersect(mesh, x.info(), y.info())) return;
        pairs.push_back({std::min(x.info(), y.info()), std::max(x.info(), y.info())});
        if (pairs.size() >= limit) throw LimitReached{};
      });
    } catch (const LimitReached&) {
    }
    std::vector<Box>().swap(slabs[i]);
  });
  throw_if_cancelled(progress);
  std::vector<std::array<std::uint32_t, 2>> pairs;
  for (const auto& f : found) pairs.insert(pairs.end(), f.begin(), f.end());
  std::sort(pairs.begin(), pairs.end());
  if (pairs.size() > limit) pairs.resize(limit);
  return pairs;
}

bool is_degenerate_triangle(const Mesh& mesh, std::uint32_t triangle) {
  const glm::uvec3 t = mesh.triangles[triangle];
  if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) return true;
  return CGAL::collinear(point(mesh, t[0]), point(mesh, t[1]), point(mesh, t[2]));
}

}  // namespace treekit::detail
