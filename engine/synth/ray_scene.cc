// engine/synth/ray_scene.cc
// Embree device, scene building and ray casting for the synthetic city.
#include "engine/synth/ray_scene.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include "engine/embree_ray.h"

namespace ul::synth {

Result<std::shared_ptr<RayDevice>> RayDevice::Create() {
  std::shared_ptr<RayDevice> device(new RayDevice());
  device->device_ = rtcNewDevice(nullptr);
  if (device->device_ == nullptr) {
    return Status(ErrorCode::kInternal, "Embree: rtcNewDevice failed (error " +
                                            std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  }
  rtcSetDeviceErrorFunction(device->device_, &RayDevice::OnError, device.get());
  return device;
}

RayDevice::~RayDevice() {
  if (device_ != nullptr) rtcReleaseDevice(device_);
}

void RayDevice::OnError(void* user, RTCError code, const char* message) {
  auto* self = static_cast<RayDevice*>(user);
  std::lock_guard<std::mutex> lock(self->mutex_);
  if (self->error_.empty()) {
    self->error_ = "Embree error " + std::to_string(static_cast<int>(code)) + ": " +
                   (message != nullptr ? message : "(no message)");
  }
}

Status RayDevice::TakeError() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (error_.empty()) return Status::Ok();
  Status s(ErrorCode::kInternal, error_);
  error_.clear();
  return s;
}

Result<RayScene> RayScene::Build(std::shared_ptr<RayDevice> device, const TriangleMesh& mesh) {
  RayScene scene;
  scene.device_ = device;
  if (mesh.num_triangles() == 0) return scene;
  RTCGeometry geom = rtcNewGeometry(device->handle(), RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                               3 * sizeof(float), mesh.num_vertices()));
  auto* indices = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                 3 * sizeof(uint32_t), mesh.num_triangles()));
  if (vertices == nullptr || indices == nullptr) {
    rtcReleaseGeometry(geom);
    Status err = device->TakeError();
    return err.ok() ? Status(ErrorCode::kInternal, "Embree: cannot allocate geometry buffers") : err;
  }
  std::memcpy(vertices, mesh.xyz.data(), mesh.xyz.size() * sizeof(float));
  std::memcpy(indices, mesh.triangles.data(), mesh.triangles.size() * sizeof(uint32_t));
  rtcCommitGeometry(geom);
  scene.scene_ = rtcNewScene(device->handle());
  rtcSetSceneBuildQuality(scene.scene_, RTC_BUILD_QUALITY_HIGH);
  rtcAttachGeometryByID(scene.scene_, geom, 0);
  rtcReleaseGeometry(geom);
  rtcCommitScene(scene.scene_);
  UL_RETURN_IF_ERROR(device->TakeError());
  return scene;
}

RayScene::RayScene(RayScene&& other) noexcept
    : device_(std::move(other.device_)), scene_(std::exchange(other.scene_, nullptr)) {}

RayScene& RayScene::operator=(RayScene&& other) noexcept {
  if (this != &other) {
    if (scene_ != nullptr) rtcReleaseScene(scene_);
    device_ = std::move(other.device_);
    scene_ = std::exchange(other.scene_, nullptr);
  }
  return *this;
}

RayScene::~RayScene() {
  if (scene_ != nullptr) rtcReleaseScene(scene_);
}

namespace {

bool HasTraffic(const SceneView& v) { return v.traffic != nullptr && !v.traffic->empty(); }

Eigen::Vector3f FacingNormal(float nx, float ny, float nz, const Eigen::Vector3f& dir) {
  Eigen::Vector3f n(nx, ny, nz);
  const float len = n.norm();
  n = len > 0.0f ? Eigen::Vector3f(n / len) : Eigen::Vector3f(0.0f, 0.0f, 1.0f);
  return n.dot(dir) > 0.0f ? Eigen::Vector3f(-n) : n;
}

}  // namespace

RayHit SceneView::Cast(const Eigen::Vector3f& origin, const Eigen::Vector3f& dir, float tfar) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh = MakeRayHit(origin, dir, tfar);
  rtcIntersect1(city->handle(), &ctx, &rh);
  RayHit out;
  if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
    out.hit = true;
    out.primitive = rh.hit.primID;
    out.material = (*city_mesh).material[rh.hit.primID];
    out.t = rh.ray.tfar;
    out.normal = FacingNormal(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z, dir);
  }
  if (HasTraffic(*this)) {
    const float before = rh.ray.tfar;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(traffic->handle(), &ctx, &rh);
    if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID && rh.ray.tfar < before) {
      out.hit = true;
      out.dynamic = true;
      out.primitive = rh.hit.primID;
      out.material = (*traffic_mesh).material[rh.hit.primID];
      out.t = rh.ray.tfar;
      out.normal = FacingNormal(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z, dir);
    }
  }
  return out;
}

void SetRay(RayPacket16* p, int i, const Eigen::Vector3f& origin, const Eigen::Vector3f& dir, float tfar) {
  SetRayHit16Lane(&p->rh, p->valid, i, origin, dir, tfar);
  p->dynamic[i] = false;
}

void Intersect16(const SceneView& view, RayPacket16* p) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcIntersect16(p->valid, view.city->handle(), &ctx, &p->rh);
  if (!HasTraffic(view)) return;
  // A second packet against the traffic, clipped at the city hit: it only reports closer hits.
  alignas(64) RTCRayHit16 second;
  std::memcpy(&second.ray, &p->rh.ray, sizeof(RTCRay16));
  for (int i = 0; i < 16; ++i) {
    second.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    second.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(p->valid, view.traffic->handle(), &ctx, &second);
  for (int i = 0; i < 16; ++i) {
    if (p->valid[i] == 0 || second.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) continue;
    if (!(second.ray.tfar[i] < p->rh.ray.tfar[i])) continue;
    p->rh.ray.tfar[i] = second.ray.tfar[i];
    p->rh.hit.geomID[i] = second.hit.geomID[i];
    p->rh.hit.primID[i] = second.hit.primID[i];
    p->rh.hit.Ng_x[i] = second.hit.Ng_x[i];
    p->rh.hit.Ng_y[i] = second.hit.Ng_y[i];
    p->rh.hit.Ng_z[i] = second.hit.Ng_z[i];
    p->dynamic[i] = true;
  }
}

RayHit HitOf(const SceneView& view, const RayPacket16& p, int i) {
  RayHit out;
  if (p.valid[i] == 0 || p.rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) return out;
  out.hit = true;
  out.dynamic = p.dynamic[i];
  out.primitive = p.rh.hit.primID[i];
  out.material = (out.dynamic ? *view.traffic_mesh : *view.city_mesh).material[out.primitive];
  out.t = p.rh.ray.tfar[i];
  const Eigen::Vector3f dir(p.rh.ray.dir_x[i], p.rh.ray.dir_y[i], p.rh.ray.dir_z[i]);
  out.normal = FacingNormal(p.rh.hit.Ng_x[i], p.rh.hit.Ng_y[i], p.rh.hit.Ng_z[i], dir);
  return out;
}

void Occluded16(const SceneView& view, const int valid[16], RTCRay16* rays, bool occluded[16]) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcOccluded16(valid, view.city->handle(), &ctx, rays);
  alignas(64) int still[16];
  bool any = false;
  for (int i = 0; i < 16; ++i) {
    occluded[i] = valid[i] != 0 && rays->tfar[i] == -std::numeric_limits<float>::infinity();
    still[i] = (valid[i] != 0 && !occluded[i]) ? -1 : 0;
    any = any || still[i] != 0;
  }
  if (!HasTraffic(view) || !any) return;
  rtcOccluded16(still, view.traffic->handle(), &ctx, rays);
  for (int i = 0; i < 16; ++i) {
    if (still[i] != 0 && rays->tfar[i] == -std::numeric_limits<float>::infinity()) occluded[i] = true;
  }
}

}  // namespace ul::synth
