#pragma once
// Private: what a RayScene holds. Embree types stay inside the render library.

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include <embree3/rtcore.h>

#include "treekit/render/render.h"

namespace treekit {

struct RayScene::Impl {
  // What a top-level geometry id stands for: a mesh, or one instance of a group.
  struct GeometryRef {
    std::uint32_t group = 0;     // index into meshes, or into instanced
    std::uint32_t instance = 0;  // index into the group's transforms
    bool instanced = false;
  };

  RenderScene scene;
  Box3 bounds;
  RTCDevice device = nullptr;
  RTCScene top = nullptr;
  std::vector<RTCScene> prototypes;   // per instanced group
  std::vector<GeometryRef> geometry;  // by top-level geometry id
  std::mutex error_mutex;             // Embree may report from any of its build threads
  std::string first_error;

  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl();
  void throw_on_error();
};

}  // namespace treekit
