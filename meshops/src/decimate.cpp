#include "treekit/meshops/decimate.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>
#include <vector>

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>
#include <tbb/parallel_for.h>
#include <OpenMesh/Core/Geometry/NormalConeT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModAspectRatioT.hh>
#include <OpenMesh/Tools/Decimater/ModHausdorffT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <glm/common.hpp>

namespace treekit {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Triangle = Kernel::Triangle_3;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, std::vector<Triangle>::const_iterator>;
using AabbTree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

Kernel::Point_3 to_point(glm::vec3 p) { return {p.x, p.y, p.z}; }

std::vector<glm::vec3> samples_of(const Mesh& mesh) {
  std::vector<glm::vec3> s = mesh.positions;
  s.reserve(mesh.positions.size() + mesh.triangles.size());
  for (const glm::uvec3& t : mesh.triangles)
    s.push_back((mesh.positions[t.x] + mesh.positions[t.y] + mesh.positions[t.z]) / 3.0f);
  return s;
}

std::vector<double> distances(const std::vector<glm::vec3>& positions, const std::vector<glm::uvec3>& to,
                              const std::vector<glm::vec3>& samples) {
  std::vector<Triangle> triangles;
  triangles.reserve(to.size());
  for (const glm::uvec3& t : to)
    triangles.emplace_back(to_point(positions[t.x]), to_point(positions[t.y]), to_point(positions[t.z]));
  AabbTree tree(triangles.begin(), triangles.end());
  tree.accelerate_distance_queries();
  std::vector<double> d(samples.size(), 0.0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, samples.size(), 4096), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) d[i] = std::sqrt(tree.squared_distance(to_point(samples[i])));
  });
  return d;
}

std::vector<double> distances(const Mesh& to, const std::vector<glm::vec3>& samples) {
  return distances(to.positions, to.triangles, samples);
}

// Distances from every sample of `from` to the surface of `to`, in pre-sized slots.
std::vector<double> one_sided(const Mesh& from, const Mesh& to) { return distances(to, samples_of(from)); }

// Debian's libOpenMeshCore is built with its assertions on, and each property lookup in
// it (status() among them) then builds and compares type-name strings. The decimater
// tests every candidate collapse, again each time a neighbour changes, with three of its
// functions: a quarter of a whole-tree hero's time (perf, black tupelo at auto). This mesh
// answers them here, where a lookup is an array read, with the same tests (OpenMesh's
// link condition and boundary rules), so the decimation is the same.
class DecimationMesh : public TriMesh {
 public:
  explicit DecimationMesh(const TriMesh& mesh) : TriMesh(mesh) {}

  using TriMesh::valence;
  unsigned int valence(VertexHandle v) const {
    unsigned int n = 0;
    for (auto h = cvoh_iter(v); h.is_valid(); ++h) ++n;
    return n;
  }

  HalfedgeHandle find_halfedge(VertexHandle from, VertexHandle to) const {
    for (auto h = cvoh_iter(from); h.is_valid(); ++h)
      if (to_vertex_handle(*h) == to) return *h;
    return HalfedgeHandle();
  }

  // Whether collapsing v0v1 (v0 into v1) keeps the mesh a manifold: neither end nor the
  // edge deleted; neither triangle beside it has both its other edges on a boundary; the
  // vertices across those triangles (vl, vr) differ; v0 and v1 have no common neighbour
  // but vl and vr; and an edge joining two boundary vertices is itself a boundary edge.
  bool is_collapse_ok(HalfedgeHandle v0v1) {
    if (status(edge_handle(v0v1)).deleted()) return false;
    const HalfedgeHandle v1v0 = opposite_halfedge_handle(v0v1);
    const VertexHandle v0 = to_vertex_handle(v1v0), v1 = to_vertex_handle(v0v1);
    if (status(v0).deleted() || status(v1).deleted()) return false;
    auto across = [&](HalfedgeHandle h, VertexHandle& apex) {
      if (is_boundary(h)) return true;
      const HalfedgeHandle h1 = next_halfedge_handle(h), h2 = next_halfedge_handle(h1);
      apex = to_vertex_handle(h1);
      return !(is_boundary(opposite_halfedge_handle(h1)) && is_boundary(opposite_halfedge_handle(h2)));
    };
    VertexHandle vl, vr;
    if (!across(v0v1, vl) || !across(v1v0, vr)) return false;
    if (vl == vr) return false;
    // v1's neighbours gathered once (a circulator step costs several lookups).
    thread_local std::vector<int> ring;
    ring.clear();
    for (auto b = cvv_iter(v1); b.is_valid(); ++b) ring.push_back(b->idx());
    for (auto a = cvv_iter(v0); a.is_valid(); ++a) {
      if (*a == vl || *a == vr) continue;
      if (std::find(ring.begin(), ring.end(), a->idx()) != ring.end()) return false;
    }
    return !(is_boundary(v0) && is_boundary(v1) && !is_boundary(v0v1) && !is_boundary(v1v0));
  }
};

// ModNormalDeviationT's veto, deciding every collapse as it does, at a fraction of the
// cost. That module keeps per face the cone of the original normals it stands for, and for
// a collapse merges each moved face's new normal into a copy of its cone: an arc cosine,
// three sines and a division per face, a fifth of a whole-tree hero's patch time. Only the
// merged angle matters to a veto, and for a single normal it is (max(a, c) + a) / 2, with a
// the cone's angle and c the angle between its axis and the normal; below the limit h when
// c < 2h - a. So each face also keeps cos(2h - a), and a normal whose cosine with the axis
// is clearly above it (legal) or below it (illegal) is decided at once; only those within
// 1e-5 of it, and the two faces that also take in a collapsed face's cone, are merged as
// the module merges them. The cones themselves are merged exactly as there.
template <class MeshT>
class ModNormalConeT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModNormalConeT, MeshT, NormalCone);
  using Normal = typename Mesh::Normal;
  using Cone = OpenMesh::NormalConeT<Normal>;

  explicit ModNormalConeT(MeshT& mesh) : Base(mesh, true), mesh_(Base::mesh()) {
    mesh_.add_property(cones_);
    mesh_.add_property(room_);
    mesh_.request_face_normals();
  }
  ~ModNormalConeT() override {
    mesh_.remove_property(cones_);
    mesh_.remove_property(room_);
    mesh_.release_face_normals();
  }

  // The largest angle between a face's normal and those of the faces it stands for
  // (degrees), as ModNormalDeviationT::set_normal_deviation.
  void set_normal_deviation(float degrees) {
    limit_ = 0.5f * (degrees / 180.0f * float(M_PI));  // the cones' half-angle, as the module's
  }

  void initialize() override {
    for (auto f : mesh_.faces()) set_cone(f, Cone(mesh_.normal(f)));
  }

  float collapse_priority(const CollapseInfo& ci) override {
    mesh_.set_point(ci.v0, ci.p1);  // as if collapsed
    typename Mesh::FaceHandle fhl, fhr;
    if (ci.v0vl.is_valid()) fhl = mesh_.face_handle(ci.v0vl);
    if (ci.vrv0.is_valid()) fhr = mesh_.face_handle(ci.vrv0);
    bool legal = true;
    for (auto f : mesh_.vf_range(ci.v0)) {
      if (f == ci.fl || f == ci.fr) continue;
      const Normal n = mesh_.calc_face_normal(f);
      const Cone& cone = mesh_.property(cones_, f);
      if (f != fhl && f != fhr) {
        const float c = OpenMesh::dot(cone.center_normal(), n);
        const float room = mesh_.property(room_, f);
        if (cone.angle() < limit_ && std::abs(c) < 0.99999f && std::abs(c - room) > 1e-5f) {
          if (c < room) legal = false;
          if (!legal) break;
          continue;
        }
      }
      Cone merged = cone;
      merged.merge(Cone(n));
      if (f == fhl) merged.merge(mesh_.property(cones_, ci.fl));
      if (f == fhr) merged.merge(mesh_.property(cones_, ci.fr));
      if (!(merged.angle() < limit_)) {
        legal = false;
        break;
      }
    }
    mesh_.set_point(ci.v0, ci.p0);
    return legal ? 0.0f : float(Base::ILLEGAL_COLLAPSE);
  }

  void postprocess_collapse(const CollapseInfo& ci) override {
    for (auto f : mesh_.vf_range(ci.v1)) {
      Cone cone = mesh_.property(cones_, f);
      cone.merge(Cone(mesh_.normal(f)));
      set_cone(f, cone);
    }
    auto take_in = [&](typename Mesh::HalfedgeHandle h, typename Mesh::FaceHandle collapsed) {
      if (!h.is_valid()) return;
      const auto f = mesh_.face_handle(mesh_.opposite_halfedge_handle(h));
      if (!f.is_valid()) return;
      Cone cone = mesh_.property(cones_, f);
      cone.merge(mesh_.property(cones_, collapsed));
      set_cone(f, cone);
    };
    take_in(ci.vlv1, ci.fl);
    take_in(ci.v1vr, ci.fr);
  }

 private:
  void set_cone(typename Mesh::FaceHandle f, const Cone& cone) {
    mesh_.property(cones_, f) = cone;
    mesh_.property(room_, f) = float(std::cos(std::clamp(2.0 * double(limit_) - double(cone.angle()), 0.0, M_PI)));
  }

  Mesh& mesh_;
  float limit_ = 0.5f * float(M_PI);
  OpenMesh::FPropHandleT<Cone> cones_;
  OpenMesh::FPropHandleT<float> room_;
};

// One decimation run. The quadric (area-weighted, so not a distance) orders the
// collapses; normal flipping and aspect ratio veto; with hausdorff_bound > 0,
// ModHausdorffT vetoes collapses that would move the surface farther than that from the
// original points it keeps per face.
void run_decimater(DecimationMesh& mesh, const DecimateOptions& options, double hausdorff_bound,
                   const std::vector<char>* locked = nullptr) {
  using Decimater = OpenMesh::Decimater::DecimaterT<DecimationMesh>;
  Decimater decimater(mesh);
  OpenMesh::Decimater::ModQuadricT<DecimationMesh>::Handle quadric;
  OpenMesh::Decimater::ModNormalFlippingT<DecimationMesh>::Handle flipping;
  ModNormalConeT<DecimationMesh>::Handle cone;
  OpenMesh::Decimater::ModAspectRatioT<DecimationMesh>::Handle aspect;
  OpenMesh::Decimater::ModHausdorffT<DecimationMesh>::Handle hausdorff;
  if (locked)
    for (auto v : mesh.vertices())
      if ((*locked)[std::size_t(v.idx())]) mesh.status(v).set_locked(true);
  if (options.keep_boundary)
    for (auto v : mesh.vertices())
      if (mesh.is_boundary(v)) {
        mesh.status(v).set_locked(true);
        for (auto n : mesh.vv_range(v)) mesh.status(n).set_locked(true);
      }
  decimater.add(quadric);
  decimater.module(quadric).unset_max_err();
  // The binary modules veto in the order they were added: the aspect ratio's test is the
  // cheaper, so the cone is only evaluated for collapses it lets through (the same veto).
  decimater.add(aspect);
  decimater.module(aspect).set_aspect_ratio(options.max_aspect_ratio);
  decimater.module(aspect).set_binary(true);
  if (options.max_normal_cone_degrees > 0.0f) {
    decimater.add(cone);
    decimater.module(cone).set_normal_deviation(options.max_normal_cone_degrees);
    decimater.module(cone).set_binary(true);
  } else {
    decimater.add(flipping);
    decimater.module(flipping).set_max_normal_deviation(options.max_normal_deviation_degrees);
  }
  if (hausdorff_bound > 0.0) {
    decimater.add(hausdorff);
    decimater.module(hausdorff).set_tolerance(static_cast<float>(hausdorff_bound));
  }
  decimater.initialize();
  decimater.decimate_to_faces(0, options.target_faces);
}

void request_status(TriMesh& mesh) {
  if (!mesh.has_face_status()) mesh.request_face_status();
  if (!mesh.has_edge_status()) mesh.request_edge_status();
  if (!mesh.has_vertex_status()) mesh.request_vertex_status();
  if (!mesh.has_face_normals()) mesh.request_face_normals();
  mesh.update_face_normals();
}

// The faces OpenMesh kept of the first `own_faces` (no garbage collection: the faces keep
// their indices, and so do the vertices).
std::vector<glm::uvec3> kept_faces(const TriMesh& mesh, std::size_t own_faces) {
  std::vector<glm::uvec3> out;
  out.reserve(std::min<std::size_t>(mesh.n_faces(), own_faces));
  for (auto f : mesh.faces()) {
    if (std::size_t(f.idx()) >= own_faces) continue;
    glm::uvec3 t;
    int i = 0;
    for (auto v : mesh.fv_range(f)) t[i++] = static_cast<std::uint32_t>(v.idx());
    out.push_back(t);
  }
  return out;
}

// surface_distance of a decimation that kept its vertex indices (both over `positions`): a
// vertex still in the decimated mesh is on both surfaces, so its samples are zeros, not
// queries (most of the decimated mesh's, a third of the original's).
SurfaceDistance kept_surface_distance(const std::vector<glm::vec3>& positions, const std::vector<glm::uvec3>& original,
                                      const std::vector<glm::uvec3>& decimated) {
  SurfaceDistance result;
  if (original.empty() || decimated.empty()) return result;
  std::vector<char> in_original(positions.size(), 0), in_decimated(positions.size(), 0);
  for (const glm::uvec3& t : original) in_original[t.x] = in_original[t.y] = in_original[t.z] = 1;
  for (const glm::uvec3& t : decimated) in_decimated[t.x] = in_decimated[t.y] = in_decimated[t.z] = 1;
  std::size_t zeros = 0;
  std::vector<glm::vec3> from_original;
  for (std::size_t v = 0; v < positions.size(); ++v) {
    zeros += in_decimated[v] + (in_original[v] && in_decimated[v]);
    if (in_original[v] && !in_decimated[v]) from_original.push_back(positions[v]);
  }
  const auto centroids = [&](const std::vector<glm::uvec3>& triangles, std::vector<glm::vec3>& out) {
    for (const glm::uvec3& t : triangles) out.push_back((positions[t.x] + positions[t.y] + positions[t.z]) / 3.0f);
  };
  centroids(original, from_original);
  std::vector<glm::vec3> from_decimated;
  from_decimated.reserve(decimated.size());
  centroids(decimated, from_decimated);
  double sum = 0.0;
  for (const std::vector<double>& side :
       {distances(positions, decimated, from_original), distances(positions, original, from_decimated)})
    for (double d : side) {
      result.max = std::max(result.max, d);
      sum += d;
    }
  result.mean = sum / double(zeros + from_original.size() + from_decimated.size());
  return result;
}

}  // namespace

std::vector<double> distances_to_surface(const Mesh& mesh, const std::vector<glm::vec3>& points) {
  if (mesh.triangles.empty()) return std::vector<double>(points.size(), std::numeric_limits<double>::infinity());
  return distances(mesh, points);
}

SurfaceDistance surface_distance(const Mesh& a, const Mesh& b) {
  SurfaceDistance result;
  if (a.triangles.empty() || b.triangles.empty()) return result;
  const std::vector<double> ab = one_sided(a, b);
  const std::vector<double> ba = one_sided(b, a);
  double sum = 0.0;
  for (double d : ab) {
    result.max = std::max(result.max, d);
    sum += d;
  }
  for (double d : ba) {
    result.max = std::max(result.max, d);
    sum += d;
  }
  result.mean = sum / double(ab.size() + ba.size());
  return result;
}

DecimateReport decimate(TriMesh& mesh, const DecimateOptions& options) {
  DecimateReport report;
  report.faces_before = mesh.n_faces();
  report.faces_after = mesh.n_faces();
  if (options.target_faces == 0 && options.max_error <= 0.0) return report;
  request_status(mesh);

  const Mesh original = to_mesh(mesh);
  const TriMesh pristine = mesh;
  // With a face target, the quadric alone gives the best triangles: try it first and
  // keep it when its measured error is within the bound. Otherwise (or with only a
  // bound) guard every collapse with the Hausdorff module, tightening its tolerance
  // until the measured two-sided error is within the bound.
  const int attempts = std::max(1, options.max_attempts);
  double guard = options.target_faces > 0 ? 0.0 : options.max_error;
  bool accepted = false;
  for (int attempt = 1; attempt <= attempts && !accepted; ++attempt) {
    throw_if_cancelled(options.progress);
    report_progress(options.progress, "decimate", double(attempt - 1) / attempts);
    DecimationMesh work(pristine);
    run_decimater(work, options, guard);
    work.garbage_collection();
    mesh = static_cast<const TriMesh&>(work);
    report.attempts = attempt;
    report.faces_after = mesh.n_faces();
    throw_if_cancelled(options.progress);
    const SurfaceDistance d = surface_distance(original, to_mesh(mesh));
    report.max_error = d.max;
    report.mean_error = d.mean;
    accepted = options.max_error <= 0.0 || d.max <= options.max_error;
    guard = guard > 0.0 ? guard * options.retry_shrink : options.max_error;
  }
  if (!accepted) {
    // Out of attempts: keep the undecimated surface rather than exceed the bound.
    mesh = pristine;
    mesh.garbage_collection();
    report.faces_after = mesh.n_faces();
    report.max_error = 0.0;
    report.mean_error = 0.0;
  }
  report_progress(options.progress, "decimate", 1.0);
  return report;
}

namespace {

// The whole of `mesh` at once; `locked` vertices (by index, or none) are neither removed
// nor moved. Only the first `own_faces` triangles are measured and kept in `mesh`; the
// others are context (a piece's neighbours), whose vertices must be locked.
DecimateReport decimate_whole_keeping_indices(Mesh& mesh, const DecimateOptions& options,
                                              const std::vector<char>* locked, std::size_t own_faces) {
  own_faces = std::min(own_faces, mesh.triangles.size());
  DecimateReport report;
  report.faces_before = report.faces_after = own_faces;
  const auto own_only = [&] { mesh.triangles.resize(own_faces); };
  if (options.target_faces == 0 && options.max_error <= 0.0) return own_only(), report;
  TriMesh pristine = to_trimesh(mesh);
  if (pristine.n_faces() != mesh.triangles.size()) return own_only(), report;  // not a manifold OpenMesh takes
  request_status(pristine);
  const std::vector<glm::uvec3> original = kept_faces(pristine, own_faces);
  const int attempts = std::max(1, options.max_attempts);
  const bool cone = options.max_normal_cone_degrees > 0.0f;
  DecimateOptions attempt_options = options;
  double guard = options.target_faces > 0 || cone ? 0.0 : options.max_error;
  for (int attempt = 1; attempt <= attempts; ++attempt) {
    throw_if_cancelled(options.progress);
    DecimationMesh work(pristine);
    run_decimater(work, attempt_options, guard, locked);
    report.attempts = attempt;
    std::vector<glm::uvec3> decimated = kept_faces(work, own_faces);
    const SurfaceDistance d = kept_surface_distance(mesh.positions, original, decimated);
    if (options.max_error <= 0.0 || d.max <= options.max_error) {
      report.faces_after = decimated.size();
      report.max_error = d.max;
      report.mean_error = d.mean;
      mesh.triangles = std::move(decimated);
      return report;
    }
    if (cone)  // a narrower cone keeps the faces smaller, at no cost per collapse
      attempt_options.max_normal_cone_degrees *= float(options.retry_shrink);
    else
      guard = guard > 0.0 ? guard * options.retry_shrink : options.max_error;
  }
  return report;  // out of attempts: left undecimated rather than over the bound
}

// Faces into pieces of at most `piece_faces`, by halving the longest side of their
// centroids' box at the median (ties by index): a partition that depends on the mesh alone.
std::vector<std::vector<std::uint32_t>> spatial_pieces(const Mesh& mesh, std::size_t piece_faces) {
  std::vector<glm::vec3> centroid(mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const glm::uvec3& f = mesh.triangles[t];
    centroid[t] = (mesh.positions[f.x] + mesh.positions[f.y] + mesh.positions[f.z]) / 3.0f;
  }
  std::vector<std::uint32_t> order(mesh.triangles.size());
  for (std::uint32_t t = 0; t < order.size(); ++t) order[t] = t;
  std::vector<std::vector<std::uint32_t>> pieces;
  std::vector<std::pair<std::size_t, std::size_t>> stack{{0, order.size()}};
  while (!stack.empty()) {
    const auto [begin, end] = stack.back();
    stack.pop_back();
    if (end - begin <= piece_faces) {
      pieces.emplace_back(order.begin() + std::ptrdiff_t(begin), order.begin() + std::ptrdiff_t(end));
      continue;
    }
    glm::vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
    for (std::size_t i = begin; i < end; ++i)
      lo = glm::min(lo, centroid[order[i]]), hi = glm::max(hi, centroid[order[i]]);
    const glm::vec3 size = hi - lo;
    const int axis = size.x >= size.y && size.x >= size.z ? 0 : (size.y >= size.z ? 1 : 2);
    const std::size_t mid = begin + (end - begin) / 2;
    std::nth_element(order.begin() + std::ptrdiff_t(begin), order.begin() + std::ptrdiff_t(mid),
                     order.begin() + std::ptrdiff_t(end), [&](std::uint32_t a, std::uint32_t b) {
                       const float ca = centroid[a][axis], cb = centroid[b][axis];
                       return ca < cb || (ca == cb && a < b);
                     });
    // The far half first onto the stack, so pieces come out in order from the low end.
    stack.emplace_back(mid, end);
    stack.emplace_back(begin, mid);
  }
  return pieces;
}

// Decimates each piece on its own, in parallel. The vertices on the seams between pieces
// are locked, and each piece is decimated with the triangles of its neighbours round them
// (all of their vertices locked, none kept), so that OpenMesh's link condition sees every
// edge at a seam vertex: a collapse then only changes triangles of its own piece, and never
// makes an edge another piece already has. A seam is then one row of vertices as they were.
// Each piece's error is measured against its own undecimated triangles, which bounds the
// whole mesh's.
DecimateReport decimate_in_pieces(Mesh& mesh, const DecimateOptions& options) {
  const std::vector<std::vector<std::uint32_t>> pieces = spatial_pieces(mesh, options.piece_faces);
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max(), kSeam = kNone - 1;
  std::vector<std::uint32_t> piece_of_vertex(mesh.positions.size(), kNone);
  for (std::uint32_t p = 0; p < pieces.size(); ++p)
    for (std::uint32_t t : pieces[p])
      for (int c = 0; c < 3; ++c) {
        std::uint32_t& owner = piece_of_vertex[mesh.triangles[t][c]];
        owner = owner == kNone || owner == p ? p : kSeam;
      }
  const VertexTriangles round = vertex_triangles(mesh);
  std::vector<std::uint32_t> piece_of_face(mesh.triangles.size());
  for (std::uint32_t p = 0; p < pieces.size(); ++p)
    for (std::uint32_t t : pieces[p]) piece_of_face[t] = p;

  struct Result {
    std::vector<glm::uvec3> triangles;
    DecimateReport report;
  };
  std::vector<Result> results(pieces.size());
  std::atomic<bool> cancelled{false};
  tbb::parallel_for(std::size_t{0}, pieces.size(), [&](std::size_t p) {
    if (cancelled || cancel_requested(options.progress)) {
      cancelled = true;
      return;
    }
    // The piece's triangles, then its neighbours' round its seam vertices.
    std::vector<std::uint32_t> faces = pieces[p];
    const std::size_t own = faces.size();
    std::vector<std::uint32_t> context;
    for (std::size_t i = 0; i < own; ++i)
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t v = mesh.triangles[faces[i]][c];
        if (piece_of_vertex[v] != kSeam) continue;
        for (std::uint32_t k = round.offsets[v]; k < round.offsets[v + 1]; ++k)
          if (piece_of_face[round.triangles[k]] != p) context.push_back(round.triangles[k]);
      }
    std::sort(context.begin(), context.end());
    context.erase(std::unique(context.begin(), context.end()), context.end());
    faces.insert(faces.end(), context.begin(), context.end());
    Mesh local;
    std::vector<std::uint32_t> global_of;
    std::vector<char> local_locked;
    std::unordered_map<std::uint32_t, std::uint32_t> local_of;
    local_of.reserve(faces.size());
    local.triangles.reserve(faces.size());
    for (std::size_t i = 0; i < faces.size(); ++i) {
      glm::uvec3 t;
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t v = mesh.triangles[faces[i]][c];
        auto [it, added] = local_of.emplace(v, std::uint32_t(local.positions.size()));
        if (added) {
          local.positions.push_back(mesh.positions[v]);
          global_of.push_back(v);
          local_locked.push_back(piece_of_vertex[v] != p);  // a seam's, or only a neighbour's
        }
        t[c] = it->second;
      }
      local.triangles.push_back(t);
    }
    Result& result = results[p];
    result.report = decimate_whole_keeping_indices(local, options, &local_locked, own);
    result.triangles.reserve(local.triangles.size());
    for (const glm::uvec3& t : local.triangles)
      result.triangles.emplace_back(global_of[t.x], global_of[t.y], global_of[t.z]);
  });
  if (cancelled) throw_if_cancelled(options.progress);

  DecimateReport report;
  report.faces_before = mesh.triangles.size();
  double weighted = 0.0;
  mesh.triangles.clear();
  for (const Result& r : results) {
    mesh.triangles.insert(mesh.triangles.end(), r.triangles.begin(), r.triangles.end());
    report.max_error = std::max(report.max_error, r.report.max_error);
    weighted += r.report.mean_error * double(r.report.faces_before);
    report.attempts = std::max(report.attempts, r.report.attempts);
  }
  report.faces_after = mesh.triangles.size();
  report.mean_error = report.faces_before ? weighted / double(report.faces_before) : 0.0;
  return report;
}

}  // namespace

DecimateReport decimate_keeping_indices(Mesh& mesh, const DecimateOptions& options) {
  if (options.piece_faces > 0 && mesh.triangles.size() > options.piece_faces && options.target_faces == 0)
    return decimate_in_pieces(mesh, options);
  return decimate_whole_keeping_indices(mesh, options, nullptr, mesh.triangles.size());
}

}  // namespace treekit
