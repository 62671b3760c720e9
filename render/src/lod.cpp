// Levels of detail: coarser and pruned tubes with leaf cards, an impostor atlas rendered by
// the ray tracer, and the distances between each level and LOD 0 (lod.h).

#include "treekit/render/lod.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <unordered_map>

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>
#include <glm/geometric.hpp>

#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/render/render.h"
#include "treekit/render/tree_scene.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

// ---- distances -------------------------------------------------------------------------

glm::vec3 closest_on_triangle(glm::vec3 p, glm::vec3 a, glm::vec3 b, glm::vec3 c) {
  // Ericson, Real-Time Collision Detection, 5.1.5: by the Voronoi region of p.
  const glm::vec3 ab = b - a, ac = c - a, ap = p - a;
  const float d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0.0f && d2 <= 0.0f) return a;
  const glm::vec3 bp = p - b;
  const float d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0.0f && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0f && d1 >= 0.0f && d3 <= 0.0f) return a + ab * (d1 / (d1 - d3));
  const glm::vec3 cp = p - c;
  const float d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0.0f && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0f && d2 >= 0.0f && d6 <= 0.0f) return a + ac * (d2 / (d2 - d6));
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0.0f && (d4 - d3) >= 0.0f && (d5 - d6) >= 0.0f) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const float denom = 1.0f / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Nearest-triangle distances to one mesh, through Embree's point queries over its BVH.
class NearestTriangle {
 public:
  explicit NearestTriangle(const Mesh& mesh) : mesh_(mesh) {
    device_ = rtcNewDevice(nullptr);
    scene_ = rtcNewScene(device_);
    if (!mesh.triangles.empty()) {
      RTCGeometry geometry = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
      auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                            3 * sizeof(float), mesh.positions.size()));
      for (std::size_t i = 0; i < mesh.positions.size(); ++i)
        for (int k = 0; k < 3; ++k) v[3 * i + std::size_t(k)] = mesh.positions[i][k];
      auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                               3 * sizeof(unsigned), mesh.triangles.size()));
      for (std::size_t i = 0; i < mesh.triangles.size(); ++i)
        for (int k = 0; k < 3; ++k) t[3 * i + std::size_t(k)] = mesh.triangles[i][k];
      rtcCommitGeometry(geometry);
      rtcAttachGeometry(scene_, geometry);
      rtcReleaseGeometry(geometry);
    }
    rtcCommitScene(scene_);
  }
  ~NearestTriangle() {
    rtcReleaseScene(scene_);
    rtcReleaseDevice(device_);
  }
  NearestTriangle(const NearestTriangle&) = delete;
  NearestTriangle& operator=(const NearestTriangle&) = delete;

  float distance(glm::vec3 p) const {
    if (mesh_.triangles.empty()) return std::numeric_limits<float>::infinity();
    RTCPointQuery query;
    query.x = p.x;
    query.y = p.y;
    query.z = p.z;
    query.radius = std::numeric_limits<float>::infinity();
    query.time = 0.0f;
    RTCPointQueryContext context;
    rtcInitPointQueryContext(&context);
    Query state{this, p, std::numeric_limits<float>::infinity()};
    rtcPointQuery(scene_, &query, &context, &NearestTriangle::visit, &state);
    return state.best;
  }

  // Largest distance over `points`, in parallel (a maximum: the same whatever the split).
  double largest(const std::vector<glm::vec3>& points) const {
    return tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, points.size(), 1024), 0.0,
        [&](const tbb::blocked_range<std::size_t>& r, double m) {
          for (std::size_t i = r.begin(); i != r.end(); ++i) m = std::max(m, double(distance(points[i])));
          return m;
        },
        [](double a, double b) { return std::max(a, b); });
  }

 private:
  struct Query {
    const NearestTriangle* self;
    glm::vec3 p;
    float best;
  };
  static bool visit(RTCPointQueryFunctionArguments* args) {
    auto* q = static_cast<Query*>(args->userPtr);
    const Mesh& m = q->self->mesh_;
    const glm::uvec3 t = m.triangles[args->primID];
    const float d = glm::length(q->p - closest_on_triangle(q->p, m.positions[t.x], m.positions[t.y], m.positions[t.z]));
    if (d < q->best) {
      q->best = d;
      args->query->radius = d;
      return true;
    }
    return false;
  }

  const Mesh& mesh_;
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
};

// ---- geometry ----------------------------------------------------------------------------

Mesh combined(const LodLevelMesh& level) {
  Mesh out;
  for (const Mesh* m : {&level.bark, &level.leaves, &level.cards}) {
    const auto base = static_cast<std::uint32_t>(out.positions.size());
    out.positions.insert(out.positions.end(), m->positions.begin(), m->positions.end());
    for (const glm::uvec3& t : m->triangles) out.triangles.push_back(t + glm::uvec3(base));
  }
  return out;
}

glm::vec3 vertex_centroid(const Mesh& m) {
  glm::vec3 sum(0.0f);
  for (const glm::vec3& p : m.positions) sum += p;
  return sum / float(std::max<std::size_t>(1, m.positions.size()));
}

float triangle_area_sum(const Mesh& m) {
  float area = 0.0f;
  for (const glm::uvec3& t : m.triangles)
    area += 0.5f * glm::length(glm::cross(m.positions[t.y] - m.positions[t.x], m.positions[t.z] - m.positions[t.x]));
  return area;
}

// One card per occupied cubic cell of side `cell`: at the area-weighted centre of its leaves,
// facing their mean normal, along their mean blade direction, shrunk from the leaves'
// extent to their total area.
struct CellHash {
  std::size_t operator()(const glm::i64vec3& k) const {
    return std::hash<std::int64_t>()(k.x * 73856093 ^ k.y * 19349663 ^ k.z * 83492791);
  }
};

struct LeafCards {
  Mesh mesh;
  std::size_t cards = 0;
};
LeafCards leaf_cards(const std::vector<LeafInstance>& instances, const Mesh& prototype, float cell) {
  struct Cluster {
    glm::vec3 centre{0.0f}, normal{0.0f}, axis{0.0f};
    float area = 0.0f;
    std::vector<std::uint32_t> members;
  };
  const glm::vec3 proto_centre = vertex_centroid(prototype);
  const float proto_area = triangle_area_sum(prototype);

  std::unordered_map<glm::i64vec3, std::uint32_t, CellHash> index;
  std::vector<Cluster> clusters;  // in order of first leaf: deterministic
  for (std::uint32_t i = 0; i < instances.size(); ++i) {
    const LeafInstance& leaf = instances[i];
    const glm::vec3 c = leaf.apply(proto_centre);
    const glm::i64vec3 key(glm::floor(c / cell));
    auto [it, added] = index.try_emplace(key, static_cast<std::uint32_t>(clusters.size()));
    if (added) clusters.emplace_back();
    Cluster& k = clusters[it->second];
    const float area = proto_area * leaf.scale * leaf.scale;
    glm::vec3 n = leaf.rotation * glm::vec3(0, 1, 0);
    if (!k.members.empty() && glm::dot(n, k.normal) < 0.0f) n = -n;
    k.centre += c * area;
    k.normal += n * area;
    k.axis += leaf.rotation * glm::vec3(0, 0, 1) * area;
    k.area += area;
    k.members.push_back(i);
  }

  LeafCards out;
  Mesh& cards = out.mesh;
  for (const Cluster& k : clusters) {
    if (!(k.area > 0.0f)) continue;
    const glm::vec3 centre = k.centre / k.area;
    glm::vec3 n = glm::length(k.normal) > 1e-6f * k.area ? glm::normalize(k.normal) : glm::vec3(0, 0, 1);
    glm::vec3 a = k.axis - n * glm::dot(k.axis, n);
    if (glm::length(a) < 1e-6f * k.area)
      a = std::abs(n.z) < 0.9f ? glm::cross(n, glm::vec3(0, 0, 1)) : glm::vec3(1, 0, 0);
    a = glm::normalize(a - n * glm::dot(a, n));
    const glm::vec3 b = glm::cross(n, a);
    float a0 = 1e30f, a1 = -1e30f, b0 = 1e30f, b1 = -1e30f;
    for (const std::uint32_t i : k.members)
      for (const glm::vec3& p : prototype.positions) {
        const glm::vec3 d = instances[i].apply(p) - centre;
        a0 = std::min(a0, glm::dot(d, a));
        a1 = std::max(a1, glm::dot(d, a));
        b0 = std::min(b0, glm::dot(d, b));
        b1 = std::max(b1, glm::dot(d, b));
      }
    const float extent = std::max((a1 - a0) * (b1 - b0), 1e-12f);
    const float shrink = std::min(1.0f, std::sqrt(k.area / extent));
    const glm::vec3 mid = centre + a * (0.5f * (a0 + a1)) + b * (0.5f * (b0 + b1));
    const float ha = 0.5f * (a1 - a0) * shrink, hb = 0.5f * (b1 - b0) * shrink;
    const auto base = static_cast<std::uint32_t>(cards.positions.size());
    const float su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
    for (int c = 0; c < 4; ++c) {
      cards.positions.push_back(mid + a * (su[c] * ha) + b * (sv[c] * hb));
      cards.normals.push_back(n);
      cards.uvs.emplace_back(0.5f + 0.5f * su[c], 0.5f + 0.5f * sv[c]);
    }
    cards.triangles.emplace_back(base, base + 1, base + 2);
    cards.triangles.emplace_back(base, base + 2, base + 3);
    ++out.cards;
  }
  return out;
}

// The triangles leaf_cards would make, from the cells' occupancy alone.
std::size_t leaf_card_triangles(const std::vector<LeafInstance>& instances, const Mesh& prototype, float cell) {
  const glm::vec3 proto_centre = vertex_centroid(prototype);
  std::unordered_map<glm::i64vec3, std::uint32_t, CellHash> members;
  for (const LeafInstance& leaf : instances) ++members[glm::i64vec3(glm::floor(leaf.apply(proto_centre) / cell))];
  return 2 * members.size();
}

// Moves the tubes' bark into `level`; returns how many branches have a tube.
std::size_t take_bark(LodLevelMesh& level, const Tree& tree, TubeMesh& tubes) {
  level.bark_faceted = faceted_triangles(tree, tubes);
  std::vector<char> has(tree.branches.size(), 0);
  for (const std::uint32_t b : tubes.triangle_branch) has[b] = 1;
  level.bark = std::move(tubes.mesh);
  level.bark_uv_poles = std::move(tubes.poles);
  return std::size_t(std::count(has.begin(), has.end(), 1));
}

struct ReducedParams {
  float tolerance, min_radius;
};
ReducedParams reduced_params(float detail, float lod0_tolerance) {
  return {std::max(lod0_tolerance, 0.25f * detail), detail / 16.0f};
}

TubeOptions reduced_tubes(float detail, float lod0_tolerance, std::span<const glm::vec3> normals) {
  const ReducedParams p = reduced_params(detail, lod0_tolerance);
  TubeOptions t;
  t.tolerance = p.tolerance;
  t.min_radius = p.min_radius;
  t.initial_normals = normals;
  return t;
}

// ---- the impostor --------------------------------------------------------------------------

int atlas_columns(int views) {
  const int side = static_cast<int>(std::ceil(std::sqrt(double(views))));
  int columns = 1;
  while (columns < side) columns *= 2;  // power-of-two atlases, for mipmaps
  return std::min(columns, views);
}

void blit(Image& atlas, const Image& tile, int x0, int y0) {
  for (int y = 0; y < tile.height; ++y)
    std::copy_n(tile.at(0, y), std::size_t(tile.width) * std::size_t(tile.channels), atlas.at(x0, y0 + y));
}

// The card showing view `camera`'s tile (column cx, row cy of the atlas): through the
// framed target, across the view axis, UVs v up from the atlas' bottom row.
void add_card(Mesh& cards, std::vector<glm::vec4>& tangents, const Camera& camera, const ImpostorAtlas& atlas, int cx,
              int cy) {
  const glm::vec3 forward = glm::normalize(camera.target - camera.position);
  const glm::vec3 right = glm::normalize(glm::cross(forward, camera.up));
  const glm::vec3 up = glm::cross(right, forward);
  const float half = 0.5f * camera.ortho_height;
  const float w = float(atlas.columns), h = float(atlas.rows);
  const float u0 = float(cx) / w, u1 = float(cx + 1) / w;
  const float v0 = 1.0f - float(cy + 1) / h, v1 = 1.0f - float(cy) / h;
  const auto base = static_cast<std::uint32_t>(cards.positions.size());
  const float su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
  for (int c = 0; c < 4; ++c) {
    cards.positions.push_back(camera.target + right * (su[c] * half) + up * (sv[c] * half));
    cards.normals.push_back(-forward);
    cards.uvs.emplace_back(su[c] < 0 ? u0 : u1, sv[c] < 0 ? v0 : v1);
    tangents.emplace_back(right, 1.0f);
  }
  cards.triangles.emplace_back(base, base + 1, base + 2);
  cards.triangles.emplace_back(base, base + 2, base + 3);
}

ImpostorAtlas render_atlas(const RenderScene& full, const LodOptions& options) {
  const RayScene scene(full);
  ImpostorAtlas atlas;
  atlas.tile = options.impostor_tile;
  atlas.columns = atlas_columns(options.impostor_views);
  atlas.rows = (options.impostor_views + atlas.columns - 1) / atlas.columns;
  const int width = atlas.columns * atlas.tile, height = atlas.rows * atlas.tile;
  atlas.color = make_image(width, height, 4);
  atlas.normal = make_image(width, height, 4);
  atlas.depth = make_image(width, height, 4);
  const Box3 box = turntable_bounds(scene.bounds());
  const float radius = 0.5f * glm::length(box.size());

  RenderOptions render_options;
  render_options.width = render_options.height = atlas.tile;
  render_options.samples = options.impostor_samples;
  render_options.transparent_background = true;
  render_options.ground = false;
  render_options.unlit = true;
  render_options.progress = options.progress;
  FramingOptions framing;
  framing.view = View::Front;
  framing.projection = Projection::Orthographic;
  framing.margin = 0.01f;
  // Framed once and turned: every view has the same scale (the box holds every turn).
  const Camera front = frame_box(box, 1.0f, framing);
  for (int view = 0; view < options.impostor_views; ++view) {
    const Camera camera = orbit(front, box.center(), 360.0f * float(view) / float(options.impostor_views));
    atlas.cameras.push_back(camera);
    const float centre_depth = glm::length(camera.target - camera.position);
    atlas.depth_near = centre_depth - radius;
    atlas.depth_far = centre_depth + radius;
    const int x0 = (view % atlas.columns) * atlas.tile, y0 = (view / atlas.columns) * atlas.tile;
    render_options.pass = RenderPass::Shaded;
    blit(atlas.color, render(scene, camera, render_options), x0, y0);
    render_options.pass = RenderPass::Normal;
    blit(atlas.normal, render(scene, camera, render_options), x0, y0);
    render_options.pass = RenderPass::Depth;
    render_options.depth_near = atlas.depth_near;
    render_options.depth_far = atlas.depth_far;
    blit(atlas.depth, render(scene, camera, render_options), x0, y0);
  }
  return atlas;
}

void check(const LodOptions& o) {
  if (o.levels < 2)
    throw InvalidParameter("--levels " + std::to_string(o.levels) + ": at least 2 (LOD 0 and an impostor)");
  const auto reduced = static_cast<std::size_t>(o.levels - 2);
  if (!o.triangle_budgets.empty() && o.triangle_budgets.size() != reduced)
    throw InvalidParameter("--triangles: " + std::to_string(o.triangle_budgets.size()) + " budgets for " +
                           std::to_string(reduced) + " reduced levels (--levels " + std::to_string(o.levels) + ")");
  for (const std::size_t b : o.triangle_budgets)
    if (b == 0) throw InvalidParameter("--triangles: a budget must be at least 1 triangle");
  if (!(o.tolerance > 0.0f) || !std::isfinite(o.tolerance))
    throw InvalidParameter("--tolerance must be a positive number of metres");
  if (o.impostor_views < 2 || o.impostor_views > 64)
    throw InvalidParameter("--impostor-views " + std::to_string(o.impostor_views) + ": must be 2 .. 64");
  if (o.impostor_tile < 8 || o.impostor_tile > 4096)
    throw InvalidParameter("--impostor-tile " + std::to_string(o.impostor_tile) + ": must be 8 .. 4096");
  if (o.impostor_samples < 1 || o.impostor_samples > 4096)
    throw InvalidParameter("--impostor-samples " + std::to_string(o.impostor_samples) + ": must be 1 .. 4096");
  if (o.screen_height < 1) throw InvalidParameter("--screen-height must be at least 1 pixel");
}

}  // namespace

double largest_distance(const std::vector<glm::vec3>& points, const Mesh& mesh) {
  if (points.empty()) return 0.0;
  return NearestTriangle(mesh).largest(points);
}

LodChain make_lod_chain(const Tree& tree, const LodOptions& options) {
  check(options);
  LodChain chain;
  chain.scene.bark_color = tree.style.bark_color;
  chain.scene.leaf_color = tree.style.leaf_color;
  const std::vector<glm::vec3> normals = branch_initial_normals(tree);
  const std::vector<LeafInstance> instances = leaf_instances(tree, {.initial_normals = normals});
  Mesh prototype =
      make_leaf_prototype(tree.style.leaf_shape == LeafShape::Custom ? LeafShape::Blade : tree.style.leaf_shape,
                          {.aspect = tree.style.leaf_aspect});
  if (prototype.normals.empty()) prototype.normals = vertex_normals(prototype);

  // LOD 0.
  report_progress(options.progress, "LOD 0", 0.0);
  {
    TubeOptions t;
    t.tolerance = options.tolerance;
    t.initial_normals = normals;
    TubeMesh tubes = make_tubes(tree, t);
    LodLevelMesh level;
    level.name = "LOD 0";
    LodLevelReport r;
    r.kind = LodKind::Tubes;
    r.tolerance = options.tolerance;
    r.branches = take_bark(level, tree, tubes);
    if (!instances.empty()) level.leaves = merge_leaves(prototype, instances);
    r.bark_triangles = level.bark.triangles.size();
    r.leaf_triangles = level.leaves.triangles.size();
    chain.scene.levels.push_back(std::move(level));
    chain.levels.push_back(r);
  }
  const Mesh lod0 = combined(chain.scene.levels[0]);
  const NearestTriangle to_lod0(lod0);
  Box3 bounds;
  for (const glm::vec3& p : lod0.positions) bounds.extend(p);
  const float diagonal = bounds.empty() ? 1.0f : std::max(glm::length(bounds.size()), 1e-6f);

  // Reduced levels. The leaves take the finest cells within the share of the budget the
  // previous level gave its leaves (cells never shrink), and the bark the finest detail
  // within what they leave, at least 1.5 times the previous level's (LOD 0 counting as
  // 4 × tolerance, whose tubes have its tolerance), so tubes always coarsen.
  float bark_detail = 4.0f * options.tolerance, leaf_cell = 0.0f;
  const auto bark_estimate = [&](float h) {
    TreeSceneOptions s;
    s.tubes = reduced_tubes(h, options.tolerance, normals);
    s.leaves = false;
    return estimated_triangles(tree, s);
  };
  const auto leaf_estimate = [&](float h) { return leaf_card_triangles(instances, prototype, h); };
  // The smallest h in [lo, hi] (on a log scale) with triangles(h) <= budget; hi if none.
  const auto finest = [](const auto& triangles, float lo, float hi, std::size_t budget) {
    if (triangles(lo) <= budget) return lo;
    for (int step = 0; step < 20; ++step) {
      const float mid = std::sqrt(lo * hi);
      (triangles(mid) > budget ? lo : hi) = mid;
    }
    return hi;
  };
  for (int i = 1; i + 1 < options.levels; ++i) {
    throw_if_cancelled(options.progress);
    report_progress(options.progress, "LOD " + std::to_string(i), 0.0);
    const LodLevelReport& previous = chain.levels.back();
    const std::size_t budget = options.triangle_budgets.empty() ? std::max<std::size_t>(1, previous.triangles() / 2)
                                                                : options.triangle_budgets[std::size_t(i - 1)];
    const double leaf_share =
        previous.triangles() ? double(previous.leaf_triangles) / double(previous.triangles()) : 0.0;
    const auto leaf_budget = static_cast<std::size_t>(std::floor(double(budget) * leaf_share));
    const float leaf_lo = std::max(leaf_cell, 1e-3f * diagonal);
    leaf_cell = instances.empty() ? leaf_lo : finest(leaf_estimate, leaf_lo, std::max(diagonal, leaf_lo), leaf_budget);
    const std::size_t leaf_triangles = instances.empty() ? 0 : leaf_estimate(leaf_cell);
    const std::size_t bark_budget = budget > leaf_triangles ? budget - leaf_triangles : 0;
    bark_detail = finest(bark_estimate, 1.5f * bark_detail, std::max(diagonal, 1.5f * bark_detail), bark_budget);
    // The estimate bounds the tubes from above, close to them; the meshed level is checked.
    LodLevelMesh level;
    TubeMesh tubes;
    std::size_t leaf_card_count = 0;
    for (int round = 0;; ++round) {
      tubes = make_tubes(tree, reduced_tubes(bark_detail, options.tolerance, normals));
      LeafCards cards = instances.empty() ? LeafCards{} : leaf_cards(instances, prototype, leaf_cell);
      level.leaves = std::move(cards.mesh);
      leaf_card_count = cards.cards;
      if (tubes.mesh.triangles.size() + level.leaves.triangles.size() <= budget || round == 16) break;
      if (tubes.mesh.triangles.size() > bark_budget) bark_detail *= 1.25f;
      if (level.leaves.triangles.size() > leaf_budget) leaf_cell *= 1.25f;
    }
    level.name = "LOD " + std::to_string(i);
    LodLevelReport r;
    r.branches = take_bark(level, tree, tubes);
    r.kind = LodKind::Reduced;
    r.detail = bark_detail;
    r.leaf_cell = leaf_cell;
    const ReducedParams p = reduced_params(bark_detail, options.tolerance);
    r.tolerance = p.tolerance;
    r.min_radius = p.min_radius;
    r.budget = budget;
    r.bark_triangles = level.bark.triangles.size();
    r.leaf_triangles = level.leaves.triangles.size();
    r.leaf_cards = leaf_card_count;
    const Mesh surface = combined(level);
    r.error = std::max(NearestTriangle(surface).largest(lod0.positions), to_lod0.largest(surface.positions));
    chain.scene.levels.push_back(std::move(level));
    chain.levels.push_back(r);
  }

  // The impostor, rendered from LOD 0.
  throw_if_cancelled(options.progress);
  report_progress(options.progress, "impostor", 0.0);
  RenderScene full;
  {
    const LodLevelMesh& l0 = chain.scene.levels[0];
    SceneMesh bark{l0.bark, {}};
    bark.material.color = srgb_to_linear(tree.style.bark_color);
    full.meshes.push_back(std::move(bark));
    if (!l0.leaves.empty()) {
      SceneMesh leaves{l0.leaves, {}};
      leaves.material.color = srgb_to_linear(tree.style.leaf_color);
      full.meshes.push_back(std::move(leaves));
    }
  }
  chain.atlas = render_atlas(full, options);
  {
    LodLevelMesh level;
    level.name = "LOD " + std::to_string(options.levels - 1);
    const int quarter = std::max(1, (options.impostor_views + 2) / 4);
    for (const int view : {0, quarter})
      add_card(level.cards, level.card_tangents, chain.atlas.cameras[std::size_t(view)], chain.atlas,
               view % chain.atlas.columns, view / chain.atlas.columns);
    LodLevelReport r;
    r.kind = LodKind::Impostor;
    r.card_triangles = level.cards.triangles.size();
    r.budget = r.card_triangles;
    r.error = NearestTriangle(level.cards).largest(lod0.positions);
    chain.scene.levels.push_back(std::move(level));
    chain.levels.push_back(r);
  }
  chain.scene.atlas_color_png = encode_png(chain.atlas.color);
  chain.scene.atlas_normal_png = encode_png(chain.atlas.normal);

  // Level i is drawn down to the coverage at which level i + 1's error is one pixel.
  const float extent = std::max({bounds.size().x, bounds.size().y, bounds.size().z, 1e-6f});
  for (std::size_t i = 0; i < chain.levels.size(); ++i) {
    float coverage = 0.0f;
    if (i + 1 < chain.levels.size() && chain.levels[i + 1].error > 0.0)
      coverage = float(std::min(1.0, double(extent) / (chain.levels[i + 1].error * double(options.screen_height))));
    if (i > 0) coverage = std::min(coverage, chain.scene.levels[i - 1].screen_coverage);
    chain.scene.levels[i].screen_coverage = coverage;
  }
  report_progress(options.progress, "impostor", 1.0);
  return chain;
}

}  // namespace treekit
