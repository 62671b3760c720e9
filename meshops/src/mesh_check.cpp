#include "treekit/meshops/mesh_check.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <sstream>

#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "treekit/meshops/disjoint_sets.h"
#include "treekit/tree/errors.h"
#include "triangle_predicates.h"

namespace treekit {
namespace {

constexpr double kDegrees = 180.0 / std::numbers::pi;

struct HalfEdge {
  std::uint64_t key;  // (min vertex << 32) | max vertex
  std::uint32_t triangle;
  bool forward;  // traversed from the smaller to the larger vertex
};

glm::dvec3 dpos(const Mesh& mesh, std::uint32_t v) { return glm::dvec3(mesh.positions[v]); }

double smallest_angle(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  auto angle = [](glm::dvec3 u, glm::dvec3 v) {
    const double lu = glm::length(u), lv = glm::length(v);
    if (lu == 0.0 || lv == 0.0) return 0.0;
    return std::acos(std::clamp(glm::dot(u, v) / (lu * lv), -1.0, 1.0));
  };
  const double A = angle(b - a, c - a), B = angle(a - b, c - b);
  return std::min({A, B, std::numbers::pi - A - B}) * kDegrees;
}

// Every 2^16 elements: each loop below takes 0.1-0.6 s on a 2.5M-triangle hero surface, and
// the fit checks every refined surface before the self-intersection search.
void check_cancel_every(const Progress* progress, std::size_t i) {
  if ((i & 0xFFFFu) == 0) throw_if_cancelled(progress);
}

std::string count_message(std::size_t n, const char* singular, const char* plural) {
  return std::to_string(n) + " " + (n == 1 ? singular : plural);
}

}  // namespace

std::size_t MeshCheckReport::failed_components() const {
  return static_cast<std::size_t>(
      std::count_if(components.begin(), components.end(), [](const ComponentReport& c) { return !c.passed(); }));
}

MeshCheckReport check_mesh(const Mesh& mesh, const MeshCheckOptions& options) {
  const std::size_t nv = mesh.positions.size(), nt = mesh.triangles.size();
  for (std::size_t t = 0; t < nt; ++t)
    for (int k = 0; k < 3; ++k)
      if (mesh.triangles[t][k] >= nv)
        throw InvalidParameter("mesh check: triangle " + std::to_string(t) + " uses vertex " +
                               std::to_string(mesh.triangles[t][k]) + " of " + std::to_string(nv));
  MeshCheckReport report;
  report.vertices = nv;
  report.triangles = nt;
  report.histogram_bin_degrees = options.histogram_bin_degrees > 0.0f ? options.histogram_bin_degrees : 5.0f;
  report.max_components_listed = options.max_components_listed;
  report_progress(options.progress, "check", 0.0);

  // Components: triangles connected through shared vertices.
  DisjointSets vertex_sets(nv);
  std::vector<char> referenced(nv, 0);
  for (const glm::uvec3& t : mesh.triangles) {
    vertex_sets.unite(t[0], t[1]);
    vertex_sets.unite(t[1], t[2]);
    for (int k = 0; k < 3; ++k) referenced[t[k]] = 1;
  }
  std::vector<std::int64_t> component_of_root(nv, -1);
  std::vector<std::uint32_t> triangle_component(nt);
  throw_if_cancelled(options.progress);
  for (std::size_t t = 0; t < nt; ++t) {
    check_cancel_every(options.progress, t);
    const std::uint32_t root = vertex_sets.find(mesh.triangles[t][0]);
    if (component_of_root[root] < 0) {
      component_of_root[root] = static_cast<std::int64_t>(report.components.size());
      ComponentReport& added = report.components.emplace_back();
      added.index = report.components.size() - 1;
    }
    triangle_component[t] = static_cast<std::uint32_t>(component_of_root[root]);
    ComponentReport& c = report.components[triangle_component[t]];
    c.triangle_indices.push_back(static_cast<std::uint32_t>(t));
    ++c.triangles;
  }
  for (std::size_t v = 0; v < nv; ++v) {
    if (!referenced[v]) {
      ++report.isolated_vertices;
      continue;
    }
    ++report.components[static_cast<std::size_t>(component_of_root[vertex_sets.find(static_cast<std::uint32_t>(v))])]
          .vertices;
  }

  // Edges: boundary, non-manifold, orientation; dihedral angles at two-triangle edges.
  std::vector<glm::dvec3> face_normals(nt);
  for (std::size_t t = 0; t < nt; ++t) {
    check_cancel_every(options.progress, t);
    const glm::uvec3 f = mesh.triangles[t];
    const glm::dvec3 n = glm::cross(dpos(mesh, f[1]) - dpos(mesh, f[0]), dpos(mesh, f[2]) - dpos(mesh, f[0]));
    const double len = glm::length(n);
    face_normals[t] = len > 0.0 ? n / len : glm::dvec3(0.0);
  }
  std::vector<HalfEdge> half_edges;
  half_edges.reserve(3 * nt);
  for (std::size_t t = 0; t < nt; ++t) {
    check_cancel_every(options.progress, t);
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = mesh.triangles[t][k], b = mesh.triangles[t][(k + 1) % 3];
      if (a == b) continue;
      const std::uint64_t lo = std::min(a, b), hi = std::max(a, b);
      half_edges.push_back({(lo << 32) | hi, static_cast<std::uint32_t>(t), a < b});
    }
  }
  throw_if_cancelled(options.progress);
  std::sort(half_edges.begin(), half_edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.key != y.key ? x.key < y.key
                          : (x.triangle != y.triangle ? x.triangle < y.triangle : x.forward < y.forward);
  });
  throw_if_cancelled(options.progress);
  std::vector<double> dihedrals;
  for (std::size_t i = 0, groups = 0; i < half_edges.size(); ++groups) {
    check_cancel_every(options.progress, groups);
    std::size_t j = i;
    while (j < half_edges.size() && half_edges[j].key == half_edges[i].key) ++j;
    ComponentReport& c = report.components[triangle_component[half_edges[i].triangle]];
    ++c.edges;
    const std::size_t count = j - i;
    if (count == 1)
      ++c.boundary_edges;
    else if (count > 2)
      ++c.non_manifold_edges;
    else {
      if (half_edges[i].forward == half_edges[i + 1].forward) ++c.inconsistent_edges;
      const glm::dvec3 &n0 = face_normals[half_edges[i].triangle], &n1 = face_normals[half_edges[i + 1].triangle];
      if (glm::dot(n0, n0) > 0.0 && glm::dot(n1, n1) > 0.0)
        dihedrals.push_back(std::acos(std::clamp(glm::dot(n0, n1), -1.0, 1.0)) * kDegrees);
    }
    i = j;
  }
  report_progress(options.progress, "check", 0.3);

  // Vertex manifoldness: the triangles around a vertex, joined across the edges they
  // share there, must form a single fan.
  const VertexTriangles round = vertex_triangles(mesh);
  const std::vector<std::uint32_t>& offsets = round.offsets;
  const std::vector<std::uint32_t>& incident = round.triangles;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> spokes;  // (other vertex, local triangle)
  DisjointSets fan_sets;  // the triangles around one vertex, joined across shared edges
  throw_if_cancelled(options.progress);
  for (std::size_t v = 0; v < nv; ++v) {
    check_cancel_every(options.progress, v);
    const std::uint32_t begin = offsets[v], end = offsets[v + 1];
    if (end - begin < 2) continue;
    spokes.clear();
    fan_sets.reset(end - begin);
    for (std::uint32_t i = begin; i < end; ++i) {
      const glm::uvec3 t = mesh.triangles[incident[i]];
      for (int k = 0; k < 3; ++k)
        if (t[k] != v) spokes.emplace_back(t[k], i - begin);
    }
    std::sort(spokes.begin(), spokes.end());
    for (std::size_t s = 1; s < spokes.size(); ++s)
      if (spokes[s].first == spokes[s - 1].first) fan_sets.unite(spokes[s].second, spokes[s - 1].second);
    std::size_t fans = 0;
    for (std::uint32_t i = 0; i < end - begin; ++i) fans += fan_sets.find(i) == i ? 1 : 0;
    if (fans > 1) ++report.components[triangle_component[incident[begin]]].non_manifold_vertices;
  }
  report_progress(options.progress, "check", 0.5);

  // Volume, degeneracy and shape, per triangle.
  report.min_angle_histogram.assign(static_cast<std::size_t>(std::ceil(60.0 / report.histogram_bin_degrees)), 0);
  double angle_sum = 0.0;
  report.min_angle_min = nt > 0 ? 180.0 : 0.0;
  for (std::size_t t = 0; t < nt; ++t) {
    check_cancel_every(options.progress, t);
    const glm::uvec3 f = mesh.triangles[t];
    const glm::dvec3 a = dpos(mesh, f[0]), b = dpos(mesh, f[1]), c = dpos(mesh, f[2]);
    ComponentReport& comp = report.components[triangle_component[t]];
    comp.volume += glm::dot(a, glm::cross(b, c)) / 6.0;
    if (detail::is_degenerate_triangle(mesh, static_cast<std::uint32_t>(t))) ++comp.degenerate_triangles;
    const double angle = smallest_angle(a, b, c);
    angle_sum += angle;
    report.min_angle_min = std::min(report.min_angle_min, angle);
    const auto bin = static_cast<std::size_t>(angle / report.histogram_bin_degrees);
    ++report.min_angle_histogram[std::min(bin, report.min_angle_histogram.size() - 1)];
  }
  report.min_angle_mean = nt > 0 ? angle_sum / double(nt) : 0.0;
  report.dihedral_edges = dihedrals.size();
  if (!dihedrals.empty()) {
    report.dihedral_mean = std::accumulate(dihedrals.begin(), dihedrals.end(), 0.0) / double(dihedrals.size());
    report.dihedral_max = *std::max_element(dihedrals.begin(), dihedrals.end());
    const auto p99 = static_cast<std::size_t>(std::floor(0.99 * double(dihedrals.size() - 1)));
    std::nth_element(dihedrals.begin(), dihedrals.begin() + static_cast<std::ptrdiff_t>(p99), dihedrals.end());
    report.dihedral_p99 = dihedrals[p99];
  }
  report_progress(options.progress, "check", 0.6);

  report.self_intersections_checked = options.check_self_intersections;
  if (options.check_self_intersections) {
    throw_if_cancelled(options.progress);
    tbb::parallel_for(std::size_t{0}, report.components.size(), [&](std::size_t i) {
      ComponentReport& c = report.components[i];
      c.self_intersections = detail::count_intersecting_pairs(
          mesh, c.triangle_indices, std::max<std::size_t>(1, options.max_intersections_counted), options.progress);
    });
  }
  report_progress(options.progress, "check", 0.95);

  for (ComponentReport& c : report.components) {
    c.closed = c.boundary_edges == 0;
    c.edge_manifold = c.non_manifold_edges == 0;
    c.vertex_manifold = c.non_manifold_vertices == 0;
    c.consistently_oriented = c.inconsistent_edges == 0;
    c.outward_oriented = c.closed && c.edge_manifold && c.consistently_oriented && c.volume > 0.0;
    c.euler_characteristic = std::int64_t(c.vertices) - std::int64_t(c.edges) + std::int64_t(c.triangles);
    const bool surface = c.closed && c.edge_manifold && c.vertex_manifold && c.consistently_oriented;
    c.genus = surface ? (2 - c.euler_characteristic) / 2 : -1;
    report.volume += c.volume;
    if (!c.closed)
      c.problems.push_back(
          count_message(c.boundary_edges, "boundary edge (not closed)", "boundary edges (not closed)"));
    if (!c.edge_manifold)
      c.problems.push_back(count_message(c.non_manifold_edges, "edge with more than two triangles",
                                         "edges with more than two triangles"));
    if (!c.vertex_manifold)
      c.problems.push_back(count_message(c.non_manifold_vertices, "non-manifold vertex", "non-manifold vertices"));
    if (!c.consistently_oriented)
      c.problems.push_back(count_message(c.inconsistent_edges, "edge whose triangles disagree in orientation",
                                         "edges whose triangles disagree in orientation"));
    if (c.closed && c.edge_manifold && c.consistently_oriented && !c.outward_oriented)
      c.problems.push_back("oriented inward (signed volume " + std::to_string(c.volume) + ")");
    if (c.self_intersections > 0)
      c.problems.push_back(
          count_message(c.self_intersections, "pair of intersecting triangles", "pairs of intersecting triangles"));
    if (c.degenerate_triangles > 0)
      c.problems.push_back(count_message(c.degenerate_triangles, "degenerate triangle", "degenerate triangles"));
  }
  report_progress(options.progress, "check", 1.0);
  return report;
}

std::vector<std::array<std::uint32_t, 2>> self_intersecting_pairs(const Mesh& mesh, std::size_t limit,
                                                                  const Progress* progress) {
  std::vector<std::uint32_t> all(mesh.triangles.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::uint32_t>(i);
  return detail::intersecting_pairs(mesh, all, limit, progress);
}

MeshCheckReport check_mesh_parts(const MeshParts& parts, const MeshCheckOptions& options) {
  MeshCheckReport report = check_mesh(parts.bark, options);
  if (!parts.leaves.empty()) {
    MeshCheckOptions cards;
    cards.check_self_intersections = false;
    cards.max_components_listed = 0;
    report.leaf_triangles = parts.leaves.triangles.size();
    report.leaf_cards = check_mesh(parts.leaves, cards).components.size();
  }
  return report;
}

std::string to_json(const MeshCheckReport& report) {
  using nlohmann::json;
  json components = json::array();
  std::vector<const ComponentReport*> listed;
  for (const ComponentReport& c : report.components)
    if (!c.passed()) listed.push_back(&c);
  for (const ComponentReport& c : report.components)
    if (c.passed()) listed.push_back(&c);
  if (listed.size() > report.max_components_listed) listed.resize(report.max_components_listed);
  for (const ComponentReport* c : listed) {
    components.push_back({{"index", c->index},
                          {"vertices", c->vertices},
                          {"edges", c->edges},
                          {"triangles", c->triangles},
                          {"boundary_edges", c->boundary_edges},
                          {"non_manifold_edges", c->non_manifold_edges},
                          {"non_manifold_vertices", c->non_manifold_vertices},
                          {"inconsistent_edges", c->inconsistent_edges},
                          {"self_intersections", c->self_intersections},
                          {"degenerate_triangles", c->degenerate_triangles},
                          {"closed", c->closed},
                          {"edge_manifold", c->edge_manifold},
                          {"vertex_manifold", c->vertex_manifold},
                          {"consistently_oriented", c->consistently_oriented},
                          {"outward_oriented", c->outward_oriented},
                          {"euler_characteristic", c->euler_characteristic},
                          {"genus", c->genus},
                          {"volume", c->volume},
                          {"passed", c->passed()},
                          {"problems", c->problems}});
  }
  const json out = {{"passed", report.passed()},
                    {"vertices", report.vertices},
                    {"triangles", report.triangles},
                    {"isolated_vertices", report.isolated_vertices},
                    {"component_count", report.components.size()},
                    {"failed_components", report.failed_components()},
                    {"volume", report.volume},
                    {"self_intersections_checked", report.self_intersections_checked},
                    {"min_angle",
                     {{"min", report.min_angle_min},
                      {"mean", report.min_angle_mean},
                      {"bin_degrees", report.histogram_bin_degrees},
                      {"histogram", report.min_angle_histogram}}},
                    {"dihedral",
                     {{"mean", report.dihedral_mean},
                      {"p99", report.dihedral_p99},
                      {"max", report.dihedral_max},
                      {"edges", report.dihedral_edges}}},
                    {"leaves", {{"triangles", report.leaf_triangles}, {"cards", report.leaf_cards}}},
                    {"components", components}};
  return out.dump(2) + "\n";
}

std::string to_text(const MeshCheckReport& report) {
  std::ostringstream s;
  s << report.vertices << " vertices, " << report.triangles << " triangles, " << report.components.size()
    << " components, volume " << report.volume << " m^3\n";
  s << "smallest angle " << report.min_angle_min << " deg (mean " << report.min_angle_mean << "), dihedral p99 "
    << report.dihedral_p99 << " deg, max " << report.dihedral_max << " deg\n";
  if (!report.self_intersections_checked) s << "self-intersections not checked\n";
  if (report.leaf_cards > 0)
    s << "leaves: " << report.leaf_cards << " leaf cards (" << report.leaf_triangles
      << " triangles), open by design, not checked\n";
  std::size_t shown = 0;
  for (const ComponentReport& c : report.components) {
    if (c.passed()) continue;
    if (++shown > 20) {
      s << "...\n";
      break;
    }
    s << "component " << c.index << " (" << c.triangles << " triangles):";
    for (std::size_t i = 0; i < c.problems.size(); ++i) s << (i ? "; " : " ") << c.problems[i];
    s << "\n";
  }
  if (report.triangles == 0)
    s << "FAILED: no triangles to check\n";
  else
    s << (report.passed()
              ? "passed: every component is closed, manifold, outward oriented and free of self-intersections\n"
              : "FAILED: " + std::to_string(report.failed_components()) + " of " +
                    std::to_string(report.components.size()) + " components\n");
  return s.str();
}

}  // namespace treekit
