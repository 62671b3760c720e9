// The integrator: camera rays, sun and sky lighting with one shadow ray and one ambient-
// occlusion ray a sample, the ground plane, wireframe edges and tone mapping.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <numbers>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <glm/matrix.hpp>
#include <glm/trigonometric.hpp>

#include "ray_scene_impl.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;
constexpr float kInfinity = std::numeric_limits<float>::infinity();
constexpr int kTileSize = 32;
constexpr float kWireMinTrianglePixels = 4.0f;

// Counter-based random numbers: a hash of (seed, pixel, sample, dimension), so every value
// is fixed by where it is used, never by which thread drew what before.
std::uint32_t mix32(std::uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

struct PixelRandom {
  std::uint32_t key;
  PixelRandom(std::uint32_t seed, std::uint32_t pixel) : key(mix32(mix32(seed ^ 0x9e3779b9U) + pixel)) {}
  std::uint32_t bits(std::uint32_t sample, std::uint32_t dimension) const {
    return mix32(mix32(key + dimension * 0x632be59bU) ^ sample);
  }
  float uniform(std::uint32_t sample, std::uint32_t dimension) const {
    return float(bits(sample, dimension) >> 8) * (1.0f / 16777216.0f);
  }
};

enum Dimension : std::uint32_t {
  kPixelShuffle,
  kSunShuffle,
  kAoShuffle,
  kPixelX,
  kPixelY,
  kSunU,
  kSunV,
  kAoU,
  kAoV,
};

// Strata of a kx × ky grid with at least `samples` cells; sample s of a dimension uses cell
// perm[s] of its own shuffle, so every 2D sample set is spread over the square.
struct Strata {
  int kx = 1, ky = 1;
  explicit Strata(int samples) {
    kx = std::max(1, static_cast<int>(std::floor(std::sqrt(double(samples)))));
    ky = (samples + kx - 1) / kx;
  }
  glm::vec2 point(int cell, float jx, float jy) const {
    return {(float(cell % kx) + jx) / float(kx), (float(cell / kx) + jy) / float(ky)};
  }
};

void shuffle_cells(const PixelRandom& rng, std::uint32_t dimension, int cells, std::vector<int>& perm) {
  perm.resize(static_cast<std::size_t>(cells));
  for (int i = 0; i < cells; ++i) perm[static_cast<std::size_t>(i)] = i;
  for (int i = cells - 1; i > 0; --i) {
    const int j = static_cast<int>(rng.bits(static_cast<std::uint32_t>(i), dimension) % std::uint32_t(i + 1));
    std::swap(perm[static_cast<std::size_t>(i)], perm[static_cast<std::size_t>(j)]);
  }
}

struct Frame3 {
  glm::vec3 t, b, n;
};
Frame3 frame_around(glm::vec3 n) {
  // Duff et al. 2017, branchless orthonormal basis.
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float b = n.x * n.y * a;
  return {{1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x}, {b, sign + n.y * n.y * a, -n.y}, n};
}

glm::vec3 cosine_direction(glm::vec3 n, glm::vec2 u) {
  const float r = std::sqrt(u.x);
  const float phi = 2.0f * kPi * u.y;
  const Frame3 f = frame_around(n);
  const float z = std::sqrt(std::max(0.0f, 1.0f - u.x));
  return glm::normalize(f.t * (r * std::cos(phi)) + f.b * (r * std::sin(phi)) + f.n * z);
}

glm::vec3 cone_direction(glm::vec3 axis, float cos_max, glm::vec2 u) {
  const float cos_theta = 1.0f - u.x * (1.0f - cos_max);
  const float sin_theta = std::sqrt(std::max(0.0f, 1.0f - cos_theta * cos_theta));
  const float phi = 2.0f * kPi * u.y;
  const Frame3 f = frame_around(axis);
  return glm::normalize(f.t * (sin_theta * std::cos(phi)) + f.b * (sin_theta * std::sin(phi)) + f.n * cos_theta);
}

// Narkowicz's fit of the ACES filmic curve, then the sRGB transfer function.
float tone_map(float x) {
  x = std::max(0.0f, x);
  const float y = (x * (2.51f * x + 0.03f)) / (x * (2.43f * x + 0.59f) + 0.14f);
  return std::clamp(y, 0.0f, 1.0f);
}
float srgb_encode(float linear) {
  linear = std::clamp(linear, 0.0f, 1.0f);
  return linear <= 0.0031308f ? 12.92f * linear : 1.055f * std::pow(linear, 1.0f / 2.4f) - 0.055f;
}
std::uint8_t to_byte(float v) { return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); }

struct CameraRays {
  glm::vec3 origin, forward, right, up;
  float tan_h = 0, tan_v = 0;    // perspective
  float half_w = 0, half_h = 0;  // orthographic
  bool ortho = false;
  float near_clip = 0;
  float pixel_angle = 0;  // world size of a pixel at distance 1 (perspective) or the pixel size (orthographic)

  CameraRays(const Camera& cam, int width, int height) {
    origin = cam.position;
    forward = glm::normalize(cam.target - cam.position);
    right = glm::cross(forward, cam.up);
    if (glm::dot(right, right) < 1e-12f) right = glm::cross(forward, glm::vec3(0, 1, 0));
    right = glm::normalize(right);
    up = glm::cross(right, forward);
    const float aspect = float(width) / float(height);
    ortho = cam.projection == Projection::Orthographic;
    near_clip = std::max(0.0f, cam.near_clip);
    if (ortho) {
      half_h = 0.5f * cam.ortho_height;
      half_w = half_h * aspect;
      pixel_angle = cam.ortho_height / float(height);
    } else {
      tan_v = std::tan(glm::radians(0.5f * std::clamp(cam.vertical_fov_degrees, 0.1f, 179.0f)));
      tan_h = tan_v * aspect;
      pixel_angle = 2.0f * tan_v / float(height);
    }
  }

  // (sx, sy) in [-1, 1], +y up.
  void make(float sx, float sy, glm::vec3& o, glm::vec3& d, float& tnear) const {
    if (ortho) {
      o = origin + right * (sx * half_w) + up * (sy * half_h);
      d = forward;
      tnear = near_clip;
    } else {
      o = origin;
      d = glm::normalize(forward + right * (sx * tan_h) + up * (sy * tan_v));
      tnear = near_clip / std::max(1e-6f, glm::dot(d, forward));
    }
  }
  float footprint(float t) const { return ortho ? pixel_angle : pixel_angle * t; }
};

// Every other square of RenderOptions::bark_checker: dark enough to read under any light.
constexpr float kCheckerDark = 0.45f;

// The texture coordinates at barycentrics (bu, bv) of triangle t (as Embree gives them: the
// weights of its second and third corners), from its corner UVs or else its vertex UVs;
// false where the mesh has neither.
bool surface_uv(const Mesh& m, std::uint32_t t, float bu, float bv, glm::vec2& uv) {
  const float bw = 1.0f - bu - bv;
  if (!m.corner_uvs.empty()) {
    uv = bw * m.corner_uvs[3 * std::size_t{t}] + bu * m.corner_uvs[3 * std::size_t{t} + 1] +
         bv * m.corner_uvs[3 * std::size_t{t} + 2];
    return true;
  }
  if (m.uvs.empty()) return false;
  const glm::uvec3 tri = m.triangles[t];
  uv = bw * m.uvs[tri.x] + bu * m.uvs[tri.y] + bv * m.uvs[tri.z];
  return true;
}

// 1 or kCheckerDark: the square of a checker with `squares` a unit that `uv` falls in.
float checker(glm::vec2 uv, float squares) {
  // In doubles, and by fmod rather than an integer cast, so no UV is too large for it.
  const double sum = std::floor(double(uv.x) * squares) + std::floor(double(uv.y) * squares);
  return std::fmod(sum, 2.0) == 0.0 ? 1.0f : kCheckerDark;
}

struct Lighting {
  glm::vec3 sun_dir;
  float sun_cos_max;
  glm::vec3 sun_radiance_scale;  // sun_color * irradiance / π
  glm::vec3 ground_bounce;       // radiance of the lit ground seen from above
  float ground_z;
  float ao_distance;
  float haze_distance;
  float epsilon_scale;
};

struct Hit {
  bool found = false;
  float t = kInfinity;
  glm::vec3 ng{0, 0, 1};  // geometric normal, world, unit
  glm::vec3 ns{0, 0, 1};  // shading normal, world, unit
  glm::vec3 albedo{0.5f};
  float translucency = 0;
  float edge_distance = kInfinity;  // world distance to the nearest triangle edge (wireframe)
  float triangle_height = 0;        // the triangle's smallest altitude (wireframe)
  bool ground = false;
};

class Tracer {
 public:
  Tracer(const RayScene::Impl& scene, const RenderOptions& options, const Lighting& light)
      : s_(scene), o_(options), l_(light) {
    rtcInitIntersectContext(&context_);
  }

  glm::vec3 sky(glm::vec3 d) const {
    const float h = std::clamp(d.z, 0.0f, 1.0f);
    return glm::mix(o_.sky_horizon, o_.sky_zenith, std::sqrt(h));
  }

  // Radiance arriving along d from the environment (sky above, lit ground below).
  glm::vec3 environment(glm::vec3 d) const {
    if (d.z >= 0.0f || !o_.ground) return sky(glm::vec3(d.x, d.y, std::abs(d.z) * 0.25f));
    return l_.ground_bounce;
  }

  Hit intersect(glm::vec3 o, glm::vec3 d, float tnear) {
    RTCRayHit rh;
    rh.ray.org_x = o.x;
    rh.ray.org_y = o.y;
    rh.ray.org_z = o.z;
    rh.ray.dir_x = d.x;
    rh.ray.dir_y = d.y;
    rh.ray.dir_z = d.z;
    rh.ray.tnear = tnear;
    rh.ray.tfar = kInfinity;
    rh.ray.time = 0.0f;
    rh.ray.mask = 0xFFFFFFFFu;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(s_.top, &context_, &rh);

    Hit hit;
    float t_ground = kInfinity;
    if (o_.ground && d.z < 0.0f && o.z > l_.ground_z) {
      t_ground = (l_.ground_z - o.z) / d.z;
      if (t_ground < tnear) t_ground = kInfinity;
    }
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID && t_ground == kInfinity) return hit;
    if (t_ground < rh.ray.tfar || rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
      hit.found = true;
      hit.ground = true;
      hit.t = t_ground;
      hit.ng = hit.ns = {0, 0, 1};
      hit.albedo = o_.ground_color;
      return hit;
    }
    hit.found = true;
    hit.t = rh.ray.tfar;
    const bool instanced = rh.hit.instID[0] != RTC_INVALID_GEOMETRY_ID;
    const RayScene::Impl::GeometryRef& ref = s_.geometry[instanced ? rh.hit.instID[0] : rh.hit.geomID];
    const Mesh* mesh;
    const Material* material;
    const glm::mat4* transform = nullptr;
    if (ref.instanced) {
      const InstancedMesh& group = s_.scene.instanced[ref.group];
      mesh = &group.prototype;
      material = &group.material;
      transform = &group.transforms[ref.instance];
    } else {
      const SceneMesh& m = s_.scene.meshes[ref.group];
      mesh = &m.mesh;
      material = &m.material;
    }
    const glm::uvec3 tri = mesh->triangles[rh.hit.primID];
    const float bu = rh.hit.u, bv = rh.hit.v, bw = 1.0f - bu - bv;
    glm::vec3 p0 = mesh->positions[tri.x], p1 = mesh->positions[tri.y], p2 = mesh->positions[tri.z];
    glm::vec3 ng = glm::cross(p1 - p0, p2 - p0);
    glm::vec3 ns =
        mesh->normals.empty() ? ng : bw * mesh->normals[tri.x] + bu * mesh->normals[tri.y] + bv * mesh->normals[tri.z];
    if (transform) {
      const glm::mat3 normal_matrix = glm::transpose(glm::inverse(glm::mat3(*transform)));
      ng = normal_matrix * ng;
      ns = normal_matrix * ns;
    }
    ng = glm::normalize(ng);
    ns = glm::dot(ns, ns) > 1e-20f ? glm::normalize(ns) : ng;
    // Two-sided: face the viewer.
    if (glm::dot(ng, d) > 0.0f) ng = -ng;
    if (glm::dot(ns, ng) < 0.0f) ns = -ns;
    hit.ng = ng;
    hit.ns = ns;
    hit.albedo = material->color;
    hit.translucency = material->translucency;
    if (ref.instanced && material->instance_variation > 0.0f) {
      // Per instance, and per part of a merged prototype (each leaf of a shared tree).
      const std::uint32_t parts = s_.scene.instanced[ref.group].triangles_per_part;
      std::uint32_t h = mix32(ref.instance * 0x9e3779b9U + ref.group);
      if (parts > 0) h = mix32(h + (rh.hit.primID / parts) * 0x85ebca6bU);
      const float v = material->instance_variation;
      const float brightness = 1.0f + v * (float(h & 0xFFFF) / 65535.0f * 2.0f - 1.0f);
      const float warmth = v * (float(h >> 16) / 65535.0f);
      hit.albedo = glm::clamp(material->color * brightness + glm::vec3(0.6f, 0.35f, -0.2f) * warmth * material->color.y,
                              0.0f, 1.0f);
    }
    glm::vec2 uv;
    if (o_.bark_checker > 0.0f && material->bark && surface_uv(*mesh, rh.hit.primID, bu, bv, uv))
      hit.albedo *= checker(uv, o_.bark_checker);
    if (o_.wireframe && material->wireframe) {
      // Distance to the edge opposite vertex i = barycentric_i × the triangle's height there,
      // in the prototype's frame for an instance (a shared tree: placements scale uniformly).
      const float twice_area = glm::length(glm::cross(p1 - p0, p2 - p0));
      const float e0 = glm::length(p2 - p1), e1 = glm::length(p0 - p2), e2 = glm::length(p1 - p0);
      hit.triangle_height = twice_area / std::max({e0, e1, e2, 1e-30f});
      if (twice_area > 0.0f)
        hit.edge_distance = std::min({bw * twice_area / std::max(e0, 1e-30f), bu * twice_area / std::max(e1, 1e-30f),
                                      bv * twice_area / std::max(e2, 1e-30f)});
      else
        hit.edge_distance = 0.0f;
      if (transform) {
        const float scale = std::cbrt(std::abs(glm::determinant(glm::mat3(*transform))));
        hit.triangle_height *= scale;
        hit.edge_distance *= scale;
      }
    }
    return hit;
  }

  bool occluded(glm::vec3 o, glm::vec3 d, float tfar) {
    RTCRay ray;
    ray.org_x = o.x;
    ray.org_y = o.y;
    ray.org_z = o.z;
    ray.dir_x = d.x;
    ray.dir_y = d.y;
    ray.dir_z = d.z;
    ray.tnear = 0.0f;
    ray.tfar = tfar;
    ray.time = 0.0f;
    ray.mask = 0xFFFFFFFFu;
    ray.id = 0;
    ray.flags = 0;
    rtcOccluded1(s_.top, &context_, &ray);
    return ray.tfar < 0.0f;
  }

  // Radiance leaving `hit` towards the camera.
  glm::vec3 shade(const Hit& hit, glm::vec3 o, glm::vec3 d, glm::vec2 sun_u, glm::vec2 ao_u) {
    if (o_.unlit) return hit.albedo;
    const glm::vec3 p = o + d * hit.t;
    const float eps = l_.epsilon_scale * (std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)}) + hit.t);
    glm::vec3 radiance(0.0f);

    // Sun, through one shadow ray to a point of its disc.
    const glm::vec3 l = cone_direction(l_.sun_dir, l_.sun_cos_max, sun_u);
    const float cos_g = glm::dot(hit.ng, l);
    float weight = 0.0f;
    glm::vec3 side = hit.ng;
    if (cos_g > 0.0f) {
      weight = std::max(0.0f, glm::dot(hit.ns, l));
    } else if (hit.translucency > 0.0f) {
      weight = hit.translucency * -cos_g;
      side = -hit.ng;
    }
    if (weight > 0.0f && !occluded(p + side * eps, l, kInfinity))
      radiance += hit.albedo * l_.sun_radiance_scale * weight;

    // Sky and ground bounce, through one cosine-distributed occlusion ray.
    glm::vec3 a = cosine_direction(hit.ns, ao_u);
    if (glm::dot(a, hit.ng) <= 0.0f) a = a - 2.0f * glm::dot(a, hit.ng) * hit.ng;
    if (!occluded(p + hit.ng * eps, a, l_.ao_distance)) radiance += hit.albedo * environment(a);

    if (hit.ground) {
      // Aerial haze towards the horizon hides where the plane ends.
      const float haze = 1.0f - std::exp(-hit.t / l_.haze_distance);
      radiance = glm::mix(radiance, sky(glm::vec3(d.x, d.y, 0.0f)), haze);
    }
    return radiance;
  }

 private:
  const RayScene::Impl& s_;
  const RenderOptions& o_;
  const Lighting& l_;
  RTCIntersectContext context_;
};

// A data pass's value at `hit`, seen along `d` (shading normal towards the viewer).
glm::vec3 pass_value(const CameraRays& rays, const RenderOptions& options, const Hit& hit, glm::vec3 d) {
  if (options.pass == RenderPass::Normal) {
    glm::vec3 n = hit.ns;
    if (glm::dot(n, d) > 0.0f) n = -n;
    const glm::vec3 view(glm::dot(n, rays.right), glm::dot(n, rays.up), -glm::dot(n, rays.forward));
    return 0.5f + 0.5f * view;
  }
  const float along = hit.t * glm::dot(d, rays.forward);
  const float span = std::max(options.depth_far - options.depth_near, 1e-12f);
  return glm::vec3(std::clamp((along - options.depth_near) / span, 0.0f, 1.0f));
}

Lighting make_lighting(const RayScene::Impl& scene, const RenderOptions& options) {
  Lighting l{};
  const float az = glm::radians(options.sun_azimuth_degrees), el = glm::radians(options.sun_elevation_degrees);
  l.sun_dir = glm::normalize(glm::vec3(std::cos(az) * std::cos(el), std::sin(az) * std::cos(el), std::sin(el)));
  l.sun_cos_max = std::cos(glm::radians(std::clamp(options.sun_angular_radius_degrees, 0.0f, 45.0f)));
  l.sun_radiance_scale = options.sun_color * (options.sun_irradiance / kPi);
  const glm::vec3 sky_average = 0.5f * (options.sky_zenith + options.sky_horizon);
  l.ground_bounce = options.ground_color *
                    (options.sun_color * (options.sun_irradiance * std::max(0.0f, l.sun_dir.z) / kPi) + sky_average);
  const Box3& b = scene.bounds;
  const float diagonal = b.empty() ? 1.0f : std::max(glm::length(b.size()), 1e-6f);
  l.ground_z = b.empty() ? 0.0f : b.min.z - 1e-4f * diagonal;
  l.ao_distance = std::max(1e-6f, options.ao_distance * diagonal);
  l.haze_distance = 12.0f * diagonal;
  l.epsilon_scale = 2e-5f;
  return l;
}

}  // namespace

Image render(const RayScene& ray_scene, const Camera& camera, const RenderOptions& options) {
  if (options.samples < 1 || options.samples > 4096)
    throw InvalidParameter("samples " + std::to_string(options.samples) + " is outside 1 .. 4096");
  const RayScene::Impl& scene = *ray_scene.impl_;
  const int width = options.width, height = options.height;
  const bool transparent = options.transparent_background;
  Image image = make_image(width, height, transparent ? 4 : 3);
  const Lighting light = make_lighting(scene, options);
  const CameraRays rays(camera, width, height);
  const Strata strata(options.samples);
  const int cells = strata.kx * strata.ky;

  const int tiles_x = (width + kTileSize - 1) / kTileSize, tiles_y = (height + kTileSize - 1) / kTileSize;
  const std::size_t tile_count = std::size_t(tiles_x) * std::size_t(tiles_y);
  std::atomic<std::size_t> tiles_done{0};
  std::mutex report_mutex;
  report_progress(options.progress, "rendering", 0.0);

  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, tile_count, 1),
      [&](const tbb::blocked_range<std::size_t>& range) {
        Tracer tracer(scene, options, light);
        std::vector<int> pixel_perm, sun_perm, ao_perm;
        for (std::size_t tile = range.begin(); tile != range.end(); ++tile) {
          if (cancel_requested(options.progress)) return;
          const int x0 = int(tile % std::size_t(tiles_x)) * kTileSize,
                    y0 = int(tile / std::size_t(tiles_x)) * kTileSize;
          const int x1 = std::min(width, x0 + kTileSize), y1 = std::min(height, y0 + kTileSize);
          for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
              const PixelRandom rng(options.seed, static_cast<std::uint32_t>(y * width + x));
              shuffle_cells(rng, kPixelShuffle, cells, pixel_perm);
              shuffle_cells(rng, kSunShuffle, cells, sun_perm);
              shuffle_cells(rng, kAoShuffle, cells, ao_perm);
              glm::vec3 sum(0.0f), hit_sum(0.0f);
              int hits = 0;
              for (int s = 0; s < options.samples; ++s) {
                const auto us = static_cast<std::uint32_t>(s);
                const std::size_t si = static_cast<std::size_t>(s);
                const glm::vec2 jitter =
                    strata.point(pixel_perm[si], rng.uniform(us, kPixelX), rng.uniform(us, kPixelY));
                const glm::vec2 sun_u = strata.point(sun_perm[si], rng.uniform(us, kSunU), rng.uniform(us, kSunV));
                const glm::vec2 ao_u = strata.point(ao_perm[si], rng.uniform(us, kAoU), rng.uniform(us, kAoV));
                const float sx = 2.0f * (float(x) + jitter.x) / float(width) - 1.0f;
                const float sy = 1.0f - 2.0f * (float(y) + jitter.y) / float(height);
                glm::vec3 o, d;
                float tnear;
                rays.make(sx, sy, o, d, tnear);
                Hit hit = tracer.intersect(o, d, tnear);
                if (hit.found && hit.ground && transparent) hit.found = false;
                glm::vec3 radiance;
                if (hit.found && options.pass != RenderPass::Shaded) {
                  radiance = pass_value(rays, options, hit, d);
                  ++hits;
                  hit_sum += radiance;
                } else if (!hit.found) {
                  radiance = options.unlit ? options.sky_horizon : tracer.sky(d);
                } else {
                  radiance = tracer.shade(hit, o, d, sun_u, ao_u);
                  // Edges only on triangles a few pixels across: a far, dense mesh stays shaded.
                  const float pixel = rays.footprint(hit.t);
                  if (hit.edge_distance < 0.5f * options.wire_width_pixels * pixel &&
                      hit.triangle_height > kWireMinTrianglePixels * options.wire_width_pixels * pixel)
                    radiance = options.wire_color;
                  ++hits;
                  hit_sum += radiance;
                }
                sum += radiance;
              }
              std::uint8_t* px = image.at(x, y);
              const glm::vec3 mean =
                  transparent ? (hits > 0 ? hit_sum / float(hits) : glm::vec3(0.0f)) : sum / float(options.samples);
              for (int c = 0; c < 3; ++c) {
                if (options.pass != RenderPass::Shaded) {
                  px[c] = to_byte(mean[c]);
                  continue;
                }
                const float v = options.unlit ? mean[c] : tone_map(mean[c] * options.exposure);
                px[c] = to_byte(srgb_encode(v));
              }
              if (transparent) px[3] = to_byte(float(hits) / float(options.samples));
            }
          const std::size_t done = tiles_done.fetch_add(1) + 1;
          if (options.progress && report_mutex.try_lock()) {
            report_progress(options.progress, "rendering", double(done) / double(tile_count));
            report_mutex.unlock();
          }
        }
      },
      tbb::simple_partitioner());
  throw_if_cancelled(options.progress);
  report_progress(options.progress, "rendering", 1.0);
  return image;
}

}  // namespace treekit
