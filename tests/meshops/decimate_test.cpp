#include "treekit/meshops/decimate.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModAspectRatioT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalDeviationT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <glm/geometric.hpp>

namespace treekit {
namespace {

// A UV-free ellipsoid from a subdivided octahedron: curved everywhere, so any collapse has
// a real error.
Mesh ellipsoid(int levels) {
  Mesh m;
  m.positions = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    std::vector<glm::uvec3> next;
    auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      const auto key = std::minmax(a, b);
      if (auto it = mid.find(key); it != mid.end()) return it->second;
      m.positions.push_back(glm::normalize(m.positions[a] + m.positions[b]));
      return mid[key] = static_cast<std::uint32_t>(m.positions.size() - 1);
    };
    for (const glm::uvec3& t : m.triangles) {
      const std::uint32_t ab = midpoint(t.x, t.y), bc = midpoint(t.y, t.z), ca = midpoint(t.z, t.x);
      next.insert(next.end(), {{t.x, ab, ca}, {ab, t.y, bc}, {ca, bc, t.z}, {ab, bc, ca}});
    }
    m.triangles = std::move(next);
  }
  for (glm::vec3& p : m.positions) p *= glm::vec3(2.0f, 1.0f, 0.5f);
  return m;
}

// An n × n grid of squares, two triangles each, without the squares above the diagonal: a
// staircase border. Slightly domed so that no collapse is free.
Mesh staircase_sheet(int n) {
  Mesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const float x = float(i) / float(n), y = float(j) / float(n);
      m.positions.push_back({x, y, 0.05f * (x * (1 - x) + y * (1 - y))});
    }
  auto at = [&](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      if (i + j > n) continue;
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      if (i + j < n) m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return m;
}

// A latitude-longitude sphere: its poles have `around` neighbours each, more than the
// collapse test gathers on the stack.
Mesh uv_sphere(int around, int rows) {
  Mesh m;
  m.positions.push_back({0.0f, 0.0f, 1.0f});
  for (int j = 1; j < rows; ++j)
    for (int i = 0; i < around; ++i) {
      const float theta = float(M_PI) * float(j) / float(rows), phi = 2.0f * float(M_PI) * float(i) / float(around);
      m.positions.push_back({std::sin(theta) * std::cos(phi), 1.3f * std::sin(theta) * std::sin(phi), std::cos(theta)});
    }
  m.positions.push_back({0.0f, 0.0f, -1.0f});
  const auto south = static_cast<std::uint32_t>(m.positions.size() - 1);
  auto at = [&](int i, int j) { return static_cast<std::uint32_t>(1 + (j - 1) * around + (i % around)); };
  for (int i = 0; i < around; ++i) {
    m.triangles.push_back({0, at(i, 1), at(i + 1, 1)});
    m.triangles.push_back({south, at(i + 1, rows - 1), at(i, rows - 1)});
    for (int j = 1; j + 1 < rows; ++j) {
      m.triangles.push_back({at(i, j), at(i, j + 1), at(i + 1, j + 1)});
      m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i + 1, j)});
    }
  }
  return m;
}

// What OpenMesh's Decimater needs of a mesh: status flags and face normals.
void with_decimation_status(TriMesh& mesh) {
  mesh.request_face_status();
  mesh.request_edge_status();
  mesh.request_vertex_status();
  mesh.request_face_normals();
  mesh.update_face_normals();
}

long euler_characteristic(const TriMesh& m) { return long(m.n_vertices()) - long(m.n_edges()) + long(m.n_faces()); }

TEST(Decimate, ReachesTheFaceTargetAndMeasuresItsError) {
  const Mesh original = ellipsoid(5);  // 8192 triangles
  TriMesh mesh = repair_mesh(original).mesh;
  DecimateOptions options;
  options.target_faces = original.triangles.size() / 10;
  const DecimateReport r = decimate(mesh, options);
  EXPECT_EQ(r.faces_before, original.triangles.size());
  EXPECT_LE(r.faces_after, options.target_faces + 2);
  EXPECT_GT(r.faces_after, options.target_faces / 2);
  EXPECT_EQ(euler_characteristic(mesh), 2);
  const SurfaceDistance d = surface_distance(original, to_mesh(mesh));
  EXPECT_NEAR(r.max_error, d.max, 1e-9);
  EXPECT_GT(r.max_error, 0.0);
}

// The decimater's test of a collapse is answered in treekit (Debian's OpenMesh library
// makes its own slow, see decimate.cpp); the collapses must stay OpenMesh's own. Here the
// same decimation as OpenMesh's stock mesh, on an open mesh (a cap cut off, single
// triangles punched out; a gently curved sheet with a staircase edge, whose corners are
// triangles with two boundary edges) and a closed one, taken down far enough that the link condition
// decides many collapses (the boundary rules are implied there by the decimater's own
// test that a boundary vertex is collapsed along its boundary only).
TEST(Decimate, TheCollapsesAreThoseOfOpenMeshsOwnTest) {
  for (int shape : {0, 1, 2, 3}) {
    Mesh original = shape == 2 ? staircase_sheet(48) : shape == 3 ? uv_sphere(48, 24) : ellipsoid(4);
    if (shape == 1) {
      std::vector<glm::uvec3> kept;
      for (std::size_t t = 0; t < original.triangles.size(); ++t) {
        const glm::uvec3 f = original.triangles[t];
        const glm::vec3 c = (original.positions[f.x] + original.positions[f.y] + original.positions[f.z]) / 3.0f;
        if (c.x > 1.5f || t % 97 == 0) continue;
        kept.push_back(f);
      }
      original.triangles = std::move(kept);
    }
    for (std::size_t target : {std::size_t{200}, std::size_t{12}}) {
      TriMesh mesh = repair_mesh(original).mesh;
      DecimateOptions options;
      options.target_faces = target;
      decimate(mesh, options);

      TriMesh stock = repair_mesh(original).mesh;
      with_decimation_status(stock);
      OpenMesh::Decimater::DecimaterT<TriMesh> decimater(stock);
      OpenMesh::Decimater::ModQuadricT<TriMesh>::Handle quadric;
      OpenMesh::Decimater::ModNormalFlippingT<TriMesh>::Handle flipping;
      OpenMesh::Decimater::ModAspectRatioT<TriMesh>::Handle aspect;
      decimater.add(quadric);
      decimater.module(quadric).unset_max_err();
      decimater.add(flipping);
      decimater.module(flipping).set_max_normal_deviation(options.max_normal_deviation_degrees);
      decimater.add(aspect);
      decimater.module(aspect).set_aspect_ratio(options.max_aspect_ratio);
      decimater.module(aspect).set_binary(true);
      decimater.initialize();
      decimater.decimate_to_faces(0, target);
      stock.garbage_collection();

      const Mesh ours = to_mesh(mesh), theirs = to_mesh(stock);
      EXPECT_LT(theirs.triangles.size(), original.triangles.size() / 4) << "shape " << shape << ", target " << target;
      EXPECT_EQ(ours.triangles, theirs.triangles) << "shape " << shape << ", target " << target;
      EXPECT_EQ(ours.positions, theirs.positions) << "shape " << shape << ", target " << target;
    }
  }
}

TEST(Decimate, KeepsTheMeasuredErrorWithinTheBound) {
  const Mesh original = ellipsoid(5);
  for (double bound : {0.002, 0.01}) {
    TriMesh mesh = repair_mesh(original).mesh;
    DecimateOptions options;
    options.max_error = bound;
    const DecimateReport r = decimate(mesh, options);
    EXPECT_LE(r.max_error, bound) << bound;
    EXPECT_LT(r.faces_after, r.faces_before) << bound;
    EXPECT_LE(surface_distance(original, to_mesh(mesh)).max, bound);
  }
}

TEST(Decimate, NothingAskedNothingDone) {
  const Mesh original = ellipsoid(3);
  TriMesh mesh = repair_mesh(original).mesh;
  const DecimateReport r = decimate(mesh);
  EXPECT_EQ(r.faces_after, original.triangles.size());
  EXPECT_EQ(mesh.n_faces(), original.triangles.size());
}

TEST(Decimate, DistancesToSurface) {
  const Mesh ball = ellipsoid(4);
  const std::vector<double> d = distances_to_surface(ball, {{0, 0, 0}, {4, 0, 0}});
  EXPECT_NEAR(d[0], 0.5, 0.01);
  EXPECT_NEAR(d[1], 2.0, 1e-6);
}

// Directed edges used by one triangle only: the boundary loops, as vertex indices.
std::set<std::pair<std::uint32_t, std::uint32_t>> border_edges(const Mesh& m) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const glm::uvec3& t : m.triangles)
    for (int c = 0; c < 3; ++c) ++directed[{t[c], t[(c + 1) % 3]}];
  std::set<std::pair<std::uint32_t, std::uint32_t>> border;
  for (const auto& [edge, n] : directed)
    if (!directed.count({edge.second, edge.first})) border.insert(edge);
  return border;
}

// Largest angle between the normals of two triangles sharing an edge, degrees.
double max_dihedral(const Mesh& m) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, glm::vec3> normal_of_edge;
  double worst = 0.0;
  for (const glm::uvec3& t : m.triangles) {
    const glm::vec3 n =
        glm::normalize(glm::cross(m.positions[t.y] - m.positions[t.x], m.positions[t.z] - m.positions[t.x]));
    for (int c = 0; c < 3; ++c) {
      const auto twin = normal_of_edge.find({t[(c + 1) % 3], t[c]});
      if (twin != normal_of_edge.end())
        worst = std::max(worst, double(std::acos(std::clamp(glm::dot(n, twin->second), -1.0f, 1.0f))) * 180.0 / M_PI);
      normal_of_edge[{t[c], t[(c + 1) % 3]}] = n;
    }
  }
  return worst;
}

// The mesh with only the vertices its triangles use.
Mesh compacted(const Mesh& m) {
  Mesh out;
  std::map<std::uint32_t, std::uint32_t> remap;
  for (glm::uvec3 t : m.triangles) {
    for (int c = 0; c < 3; ++c) {
      auto [it, added] = remap.emplace(t[c], static_cast<std::uint32_t>(out.positions.size()));
      if (added) out.positions.push_back(m.positions[t[c]]);
      t[c] = it->second;
    }
    out.triangles.push_back(t);
  }
  return out;
}

// A piece of a larger surface, as the whole-tree hero's patches are before they are zipped
// to the tubes: the ellipsoid's lower part, open at z = 0.2, and a vertex no triangle uses.
TEST(DecimateKeepingIndices, AnOpenPieceKeepsItsBorderAndEveryVertexIndex) {
  Mesh piece = ellipsoid(6);
  std::erase_if(piece.triangles, [&](const glm::uvec3& t) {
    return std::max({piece.positions[t.x].z, piece.positions[t.y].z, piece.positions[t.z].z}) > 0.2f;
  });
  piece.positions.push_back({9.0f, 9.0f, 9.0f});
  const Mesh before = piece;
  const auto border = border_edges(before);
  ASSERT_GT(border.size(), 50u);
  DecimateOptions options;
  options.max_error = 0.01;
  options.max_normal_cone_degrees = 10.0f;
  options.keep_boundary = true;
  const DecimateReport r = decimate_keeping_indices(piece, options);
  EXPECT_LT(r.faces_after, r.faces_before / 2);
  EXPECT_EQ(r.faces_after, piece.triangles.size());
  EXPECT_EQ(piece.positions, before.positions);  // nothing moved, nothing compacted
  EXPECT_EQ(border_edges(piece), border);
  for (const glm::uvec3& t : piece.triangles) {
    int on_border = 0;
    for (int c = 0; c < 3; ++c) on_border += border.count({t[c], t[(c + 1) % 3]}) ? 1 : 0;
    EXPECT_LE(on_border, 1) << "a corner of the loop as one triangle";
  }
  EXPECT_LE(r.max_error, options.max_error);
  EXPECT_LE(surface_distance(compacted(before), compacted(piece)).max, options.max_error);
  // Still outward: every face normal points away from the centre.
  for (const glm::uvec3& t : piece.triangles) {
    const glm::vec3 a = piece.positions[t.x], b = piece.positions[t.y], c = piece.positions[t.z];
    EXPECT_GT(glm::dot(glm::cross(b - a, c - a), a + b + c), 0.0f);
  }
}

// A distance bound alone lets a collapse tilt a face as far as the error allows, so the
// faces of a curved surface meet at angles that grow as sqrt(error / radius); the cone
// bounds every face's turn from the faces it stands for.
// The normal cone's veto is decided in treekit without the trigonometry of OpenMesh's
// ModNormalDeviationT (decimate.cpp); it must veto exactly what that module vetoes. Here
// the same decimation as the stock module's, cone after cone, on a closed mesh and on an
// open piece whose border is kept.
TEST(DecimateKeepingIndices, TheNormalConeVetoesWhatOpenMeshsModuleVetoes) {
  Mesh open = ellipsoid(5);
  std::erase_if(open.triangles, [&](const glm::uvec3& t) {
    return std::max({open.positions[t.x].z, open.positions[t.y].z, open.positions[t.z].z}) > 0.2f;
  });
  for (const bool keep_boundary : {false, true})
    for (const float degrees : {1.0f, 6.0f, 25.0f, 170.0f}) {
      Mesh ours = keep_boundary ? open : ellipsoid(5);
      const Mesh before = ours;
      DecimateOptions options;
      options.max_error = 10.0;  // the first try is kept
      options.max_normal_cone_degrees = degrees;
      options.keep_boundary = keep_boundary;
      decimate_keeping_indices(ours, options);

      TriMesh stock = to_trimesh(before);
      with_decimation_status(stock);
      if (keep_boundary)
        for (auto v : stock.vertices())
          if (stock.is_boundary(v)) {
            stock.status(v).set_locked(true);
            for (auto n : stock.vv_range(v)) stock.status(n).set_locked(true);
          }
      OpenMesh::Decimater::DecimaterT<TriMesh> decimater(stock);
      OpenMesh::Decimater::ModQuadricT<TriMesh>::Handle quadric;
      OpenMesh::Decimater::ModNormalDeviationT<TriMesh>::Handle cone;
      OpenMesh::Decimater::ModAspectRatioT<TriMesh>::Handle aspect;
      decimater.add(quadric);
      decimater.module(quadric).unset_max_err();
      decimater.add(cone);
      decimater.module(cone).set_normal_deviation(degrees);
      decimater.module(cone).set_binary(true);
      decimater.add(aspect);
      decimater.module(aspect).set_aspect_ratio(options.max_aspect_ratio);
      decimater.module(aspect).set_binary(true);
      decimater.initialize();
      decimater.decimate_to_faces(0, 0);
      std::vector<glm::uvec3> theirs;
      for (auto f : stock.faces()) {
        glm::uvec3 t;
        int i = 0;
        for (auto v : stock.fv_range(f)) t[i++] = static_cast<std::uint32_t>(v.idx());
        theirs.push_back(t);
      }
      EXPECT_LT(theirs.size(), before.triangles.size()) << degrees;
      EXPECT_EQ(ours.triangles, theirs) << (keep_boundary ? "open" : "closed") << ", cone " << degrees << " degrees";
    }
}

TEST(DecimateKeepingIndices, TheNormalConeBoundsTheDihedralAngles) {
  const Mesh original = ellipsoid(6);
  const double before = max_dihedral(original);
  Mesh free = original, coned = original;
  DecimateOptions options;
  options.max_error = 0.05;
  decimate_keeping_indices(free, options);
  options.max_normal_cone_degrees = 5.0f;
  decimate_keeping_indices(coned, options);
  EXPECT_LT(coned.triangles.size(), original.triangles.size() / 2);
  EXPECT_LE(max_dihedral(coned), before + 2.0 * 5.0);
  EXPECT_GT(max_dihedral(free), before + 2.0 * 5.0);
}

TEST(DecimateKeepingIndices, AMeshOpenMeshCannotTakeIsLeftAsItIs) {
  // Three triangles on one edge: not a manifold.
  Mesh fin;
  fin.positions = {{0, 0, 0}, {1, 0, 0}, {0.5f, 1, 0}, {0.5f, -1, 0}, {0.5f, 0, 1}};
  fin.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const Mesh before = fin;
  DecimateOptions options;
  options.max_error = 1.0;
  const DecimateReport r = decimate_keeping_indices(fin, options);
  EXPECT_EQ(r.faces_after, r.faces_before);
  EXPECT_EQ(fin.triangles, before.triangles);
}

// The error a decimation reports is the two-sided surface_distance to the undecimated
// mesh, though the vertices it kept are not queried (they lie on both surfaces).
TEST(DecimateKeepingIndices, TheReportedErrorIsTheSurfaceDistance) {
  for (const double bound : {0.002, 0.01, 0.05}) {
    Mesh mesh = ellipsoid(5);
    const Mesh before = mesh;
    DecimateOptions options;
    options.max_error = bound;
    options.max_normal_cone_degrees = 8.0f;
    const DecimateReport r = decimate_keeping_indices(mesh, options);
    ASSERT_LT(r.faces_after, r.faces_before);
    const SurfaceDistance d = surface_distance(compacted(before), compacted(mesh));
    EXPECT_NEAR(r.max_error, d.max, 1e-9 * d.max) << bound;
    EXPECT_NEAR(r.mean_error, d.mean, 1e-6 * d.mean) << bound;
  }
}

// Every directed edge has its twin, once: a closed, consistently oriented 2-manifold.
bool closed_manifold(const Mesh& m) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const glm::uvec3& t : m.triangles)
    for (int c = 0; c < 3; ++c) ++directed[{t[c], t[(c + 1) % 3]}];
  for (const auto& [edge, n] : directed) {
    const auto twin = directed.find({edge.second, edge.first});
    if (n != 1 || twin == directed.end() || twin->second != 1) return false;
  }
  return true;
}

long euler_characteristic(const Mesh& m) {
  std::set<std::uint32_t> vertices;
  std::set<std::pair<std::uint32_t, std::uint32_t>> edges;
  for (const glm::uvec3& t : m.triangles)
    for (int c = 0; c < 3; ++c) {
      vertices.insert(t[c]);
      edges.insert(std::minmax(t[c], t[(c + 1) % 3]));
    }
  return long(vertices.size()) - long(edges.size()) + long(m.triangles.size());
}

DecimateOptions in_pieces(std::size_t piece_faces) {
  DecimateOptions options;
  options.max_error = 0.01;
  options.max_normal_cone_degrees = 6.0f;
  options.piece_faces = piece_faces;
  return options;
}

// A large mesh decimated piece by piece (4 pieces of the ellipsoid's 131k faces): still
// one closed sphere over the same vertex indices, within the bound, and decimated about as
// far as at once.
TEST(DecimateKeepingIndices, InPiecesAClosedSurfaceStaysAClosedSphereWithinTheBound) {
  const Mesh before = ellipsoid(7);
  Mesh whole = before, pieces = before;
  const DecimateReport at_once = decimate_keeping_indices(whole, in_pieces(0));
  const DecimateReport r = decimate_keeping_indices(pieces, in_pieces(before.triangles.size() / 4));
  EXPECT_EQ(r.faces_before, before.triangles.size());
  EXPECT_EQ(r.faces_after, pieces.triangles.size());
  EXPECT_LT(r.faces_after, before.triangles.size() / 4);
  EXPECT_LT(double(r.faces_after), 1.5 * double(at_once.faces_after));  // the seams stay as they were
  EXPECT_EQ(pieces.positions, before.positions);
  EXPECT_TRUE(closed_manifold(pieces));
  EXPECT_EQ(euler_characteristic(pieces), 2);
  EXPECT_LE(r.max_error, 0.01);
  EXPECT_LE(surface_distance(compacted(before), compacted(pieces)).max, 0.01);
  EXPECT_NE(pieces.triangles, whole.triangles);  // it was cut into pieces
}

// Many small pieces, the surface turned every way so that the seams run every way across
// it: whatever the seams, the pieces still meet in one closed 2-manifold.
TEST(DecimateKeepingIndices, InPiecesSeamsRunningEveryWayStillMeet) {
  const Mesh sphere = ellipsoid(6);
  for (int turn = 0; turn < 12; ++turn) {
    Mesh mesh = sphere;
    const float a = 0.37f * float(turn), b = 0.23f * float(turn * turn);
    for (glm::vec3& p : mesh.positions) {
      p = {std::cos(a) * p.x - std::sin(a) * p.y, std::sin(a) * p.x + std::cos(a) * p.y, p.z};
      p = {p.x, std::cos(b) * p.y - std::sin(b) * p.z, std::sin(b) * p.y + std::cos(b) * p.z};
    }
    DecimateOptions options = in_pieces(sphere.triangles.size() / 48);
    options.max_normal_cone_degrees = 20.0f;
    options.max_error = 0.05;
    const DecimateReport r = decimate_keeping_indices(mesh, options);
    ASSERT_LT(r.faces_after, r.faces_before / 2) << turn;
    EXPECT_TRUE(closed_manifold(mesh)) << "turn " << turn;
    EXPECT_EQ(euler_characteristic(mesh), 2) << "turn " << turn;
  }
}

TEST(DecimateKeepingIndices, InPiecesTheResultDoesNotDependOnTheThreadCount) {
  const Mesh before = ellipsoid(6);
  Mesh one = before, two = before;
  {
    const tbb::global_control single(tbb::global_control::max_allowed_parallelism, 1);
    decimate_keeping_indices(one, in_pieces(before.triangles.size() / 8));
  }
  decimate_keeping_indices(two, in_pieces(before.triangles.size() / 8));
  ASSERT_LT(one.triangles.size(), before.triangles.size() / 2);
  EXPECT_EQ(one.triangles, two.triangles);
}

// Pieces of an open piece: its border is kept as at once (with no triangle on two of its
// edges), and so is every seam between pieces, so the pieces still meet.
TEST(DecimateKeepingIndices, InPiecesAnOpenPieceKeepsItsBorder) {
  Mesh piece = ellipsoid(7);
  std::erase_if(piece.triangles, [&](const glm::uvec3& t) {
    return std::max({piece.positions[t.x].z, piece.positions[t.y].z, piece.positions[t.z].z}) > 0.2f;
  });
  const Mesh before = piece;
  const auto border = border_edges(before);
  DecimateOptions options = in_pieces(before.triangles.size() / 10);
  options.keep_boundary = true;
  const DecimateReport r = decimate_keeping_indices(piece, options);
  EXPECT_LT(r.faces_after, r.faces_before / 3);
  EXPECT_EQ(border_edges(piece), border);
  for (const glm::uvec3& t : piece.triangles) {
    int on_border = 0;
    for (int c = 0; c < 3; ++c) on_border += border.count({t[c], t[(c + 1) % 3]}) ? 1 : 0;
    EXPECT_LE(on_border, 1);
  }
  EXPECT_LE(surface_distance(compacted(before), compacted(piece)).max, options.max_error);
}

}  // namespace
}  // namespace treekit
