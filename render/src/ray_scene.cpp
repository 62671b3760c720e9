// RayScene: the Embree device and scenes behind a RenderScene. Meshes go straight into the
// top-level scene; each instanced group's prototype is a scene of its own, referenced by one
// instance geometry per transform, so a canopy costs a transform per leaf, not its triangles.

#include "ray_scene_impl.h"

#include <algorithm>
#include <cstring>
#include <string>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

void on_embree_error(void* user, RTCError code, const char* message) {
  auto* impl = static_cast<RayScene::Impl*>(user);
  const std::lock_guard lock(impl->error_mutex);
  if (impl->first_error.empty())
    impl->first_error = "Embree error " + std::to_string(static_cast<int>(code)) + ": " + (message ? message : "");
}

RTCGeometry triangle_geometry(RTCDevice device, const Mesh& mesh) {
  RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  if (!geometry) return nullptr;
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                               3 * sizeof(float), mesh.positions.size()));
  auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                 3 * sizeof(unsigned), mesh.triangles.size()));
  if (vertices && !mesh.positions.empty())
    std::memcpy(vertices, mesh.positions.data(), mesh.positions.size() * sizeof(glm::vec3));
  if (indices && !mesh.triangles.empty())
    std::memcpy(indices, mesh.triangles.data(), mesh.triangles.size() * sizeof(glm::uvec3));
  rtcCommitGeometry(geometry);
  return geometry;
}

void check_mesh(const Mesh& mesh, const char* what, std::size_t index) {
  const std::size_t n = mesh.positions.size();
  for (const glm::uvec3& t : mesh.triangles)
    if (t.x >= n || t.y >= n || t.z >= n)
      throw InvalidParameter(std::string(what) + " " + std::to_string(index) + ": a triangle indexes vertex " +
                             std::to_string(std::max({t.x, t.y, t.z})) + " of " + std::to_string(n));
  if (!mesh.normals.empty() && mesh.normals.size() != n)
    throw InvalidParameter(std::string(what) + " " + std::to_string(index) + ": " +
                           std::to_string(mesh.normals.size()) + " normals for " + std::to_string(n) + " positions");
  if (!mesh.uvs.empty() && mesh.uvs.size() != n)
    throw InvalidParameter(std::string(what) + " " + std::to_string(index) + ": " + std::to_string(mesh.uvs.size()) +
                           " UVs for " + std::to_string(n) + " positions");
  if (!mesh.corner_uvs.empty() && mesh.corner_uvs.size() != 3 * mesh.triangles.size())
    throw InvalidParameter(std::string(what) + " " + std::to_string(index) + ": " +
                           std::to_string(mesh.corner_uvs.size()) + " corner UVs for " +
                           std::to_string(mesh.triangles.size()) + " triangles");
}

}  // namespace

RayScene::Impl::~Impl() {
  if (top) rtcReleaseScene(top);
  for (RTCScene s : prototypes)
    if (s) rtcReleaseScene(s);
  if (device) rtcReleaseDevice(device);
}

void RayScene::Impl::throw_on_error() {
  const std::lock_guard lock(error_mutex);
  if (!first_error.empty()) throw Error(first_error);
}

RayScene::RayScene(RenderScene scene) : impl_(std::make_unique<Impl>()) {
  Impl& impl = *impl_;
  for (std::size_t i = 0; i < scene.meshes.size(); ++i) check_mesh(scene.meshes[i].mesh, "mesh", i);
  for (std::size_t i = 0; i < scene.instanced.size(); ++i)
    check_mesh(scene.instanced[i].prototype, "instanced mesh", i);
  impl.scene = std::move(scene);
  impl.bounds = scene_bounds(impl.scene);

  impl.device = rtcNewDevice(nullptr);
  if (!impl.device)
    throw Error("Embree: cannot create a device (error " + std::to_string(int(rtcGetDeviceError(nullptr))) + ")");
  rtcSetDeviceErrorFunction(impl.device, on_embree_error, &impl);

  impl.top = rtcNewScene(impl.device);
  // Embree's fast traversal: the robust mode's watertightness costs about a sixth of the
  // render time, and a pixel's samples hide the rare ray that slips between two triangles.
  rtcSetSceneFlags(impl.top, RTC_SCENE_FLAG_NONE);
  rtcSetSceneBuildQuality(impl.top, RTC_BUILD_QUALITY_MEDIUM);

  for (std::size_t i = 0; i < impl.scene.meshes.size(); ++i) {
    const Mesh& mesh = impl.scene.meshes[i].mesh;
    if (mesh.triangles.empty()) continue;
    RTCGeometry g = triangle_geometry(impl.device, mesh);
    impl.throw_on_error();
    const unsigned id = rtcAttachGeometry(impl.top, g);
    rtcReleaseGeometry(g);
    if (impl.geometry.size() <= id) impl.geometry.resize(id + 1);
    impl.geometry[id] = {static_cast<std::uint32_t>(i), 0, false};
  }

  impl.prototypes.resize(impl.scene.instanced.size(), nullptr);
  for (std::size_t gi = 0; gi < impl.scene.instanced.size(); ++gi) {
    const InstancedMesh& group = impl.scene.instanced[gi];
    if (group.prototype.triangles.empty() || group.transforms.empty()) continue;
    RTCScene proto = rtcNewScene(impl.device);
    rtcSetSceneFlags(proto, RTC_SCENE_FLAG_NONE);
    rtcSetSceneBuildQuality(proto, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry g = triangle_geometry(impl.device, group.prototype);
    rtcAttachGeometry(proto, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(proto);
    impl.prototypes[gi] = proto;
    impl.throw_on_error();
    for (std::size_t k = 0; k < group.transforms.size(); ++k) {
      RTCGeometry inst = rtcNewGeometry(impl.device, RTC_GEOMETRY_TYPE_INSTANCE);
      rtcSetGeometryInstancedScene(inst, proto);
      rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, &group.transforms[k][0][0]);
      rtcCommitGeometry(inst);
      const unsigned id = rtcAttachGeometry(impl.top, inst);
      rtcReleaseGeometry(inst);
      if (impl.geometry.size() <= id) impl.geometry.resize(id + 1);
      impl.geometry[id] = {static_cast<std::uint32_t>(gi), static_cast<std::uint32_t>(k), true};
    }
    impl.throw_on_error();
  }
  rtcCommitScene(impl.top);
  impl.throw_on_error();
}

RayScene::~RayScene() = default;
RayScene::RayScene(RayScene&&) noexcept = default;
RayScene& RayScene::operator=(RayScene&&) noexcept = default;

const RenderScene& RayScene::scene() const { return impl_->scene; }
const Box3& RayScene::bounds() const { return impl_->bounds; }

}  // namespace treekit
