#pragma once
// A CPU ray tracer on Embree for preview pictures of trees and meshes.
//
// Light: an analytic sky (zenith-to-horizon gradient) and a sun of finite angular size.
// Each pixel sample traces one camera ray; a surface it hits gathers the sun through one
// shadow ray towards a random point of the sun's disc (soft shadows) and the sky through
// one cosine-distributed ambient-occlusion ray (the sky where that ray escapes, light
// bounced off the ground where it points down, nothing where the scene blocks it within
// `ao_distance`). Thin surfaces (leaves) are two-sided and let a fraction of the sun through.
// A ground plane under the scene receives shadows and fades into the horizon haze.
//
// Sampling: `samples` camera rays a pixel, stratified over a jittered grid in the pixel
// and, with independent shuffles, over the sun disc and the hemisphere. Every random number
// is a hash of (seed, pixel, sample, dimension), and every pixel writes only its own slot,
// so the image is the same byte for byte whatever the number of threads or tiles.

#include <cstdint>
#include <memory>

#include <glm/vec3.hpp>

#include "treekit/render/camera.h"
#include "treekit/render/image.h"
#include "treekit/render/render_scene.h"
#include "treekit/tree/progress.h"

namespace treekit {

class RayScene;

// What a pixel holds. Normal: the surface normal nearest the camera in the camera's frame
// (x right, y up, z towards the camera), as 0.5 + 0.5 n a channel, the way a normal map
// stores it; Depth: the distance along the view axis from depth_near (0) to depth_far (1),
// grey. Both are averaged over the camera rays that hit, with no lighting, tone mapping or
// sRGB encoding, and take alpha from transparent_background like a shaded picture.
enum class RenderPass : std::uint8_t { Shaded, Normal, Depth };

struct RenderOptions {
  int width = 1024;
  int height = 1024;
  int samples = 6;  // camera rays a pixel
  std::uint32_t seed = 0;

  // Direction towards the sun, by compass angle (counter-clockwise from +X) and elevation.
  float sun_azimuth_degrees = -100.0f;  // front-left of the three-quarter camera
  float sun_elevation_degrees = 45.0f;
  float sun_angular_radius_degrees = 2.5f;  // larger: softer shadows
  glm::vec3 sun_color{1.0f, 0.93f, 0.82f};
  float sun_irradiance = 2.6f;                // on a surface facing the sun
  glm::vec3 sky_zenith{0.20f, 0.36f, 0.75f};  // radiance, linear
  glm::vec3 sky_horizon{0.62f, 0.72f, 0.88f};
  // Ambient-occlusion rays reach this far, as a fraction of the scene's bounding-box
  // diagonal; blockers further away do not darken.
  float ao_distance = 0.2f;

  bool ground = true;
  glm::vec3 ground_color{0.20f, 0.22f, 0.14f};
  // No sky and no ground behind the scene: an RGBA image whose alpha is the fraction of
  // camera rays that hit the scene.
  bool transparent_background = false;
  // Unlit: every surface shows its albedo, with no shadows or occlusion (masks, diffs).
  bool unlit = false;
  RenderPass pass = RenderPass::Shaded;
  float depth_near = 0.0f;  // RenderPass::Depth: metres along the view axis from the camera
  float depth_far = 1.0f;

  // Triangle edges, about `wire_width_pixels` wide, over surfaces whose material allows it,
  // on triangles at least four line widths across (smaller ones would be all edge).
  bool wireframe = false;
  float wire_width_pixels = 1.0f;
  glm::vec3 wire_color{0.02f, 0.05f, 0.12f};

  // Bark (Material::bark) as a checker of this many squares a texture-coordinate unit, every
  // other square darkened, to see where its UVs put a texture and where their seams run;
  // 0: off. The UVs are the hit's, interpolated from the triangle's corner UVs (or its
  // vertex UVs: split tubes at their seam first, TreeSceneOptions::continuous_bark_uvs).
  float bark_checker = 0.0f;

  float exposure = 1.0f;
  const Progress* progress = nullptr;
};

// Renders `scene` seen by `camera`. Throws Cancelled when progress asks to stop.
Image render(const RayScene& scene, const Camera& camera, const RenderOptions& options = {});

// A RenderScene with its acceleration structure built (leaf prototypes in scenes of their
// own, instanced once per leaf). Build once, render many views (turntables).
class RayScene {
 public:
  explicit RayScene(RenderScene scene);
  ~RayScene();
  RayScene(RayScene&&) noexcept;
  RayScene& operator=(RayScene&&) noexcept;

  const RenderScene& scene() const;
  const Box3& bounds() const;

  struct Impl;  // defined privately in the render library, around Embree's types

 private:
  friend Image render(const RayScene& scene, const Camera& camera, const RenderOptions& options);
  std::unique_ptr<Impl> impl_;
};

}  // namespace treekit
