// engine/synth/ray_scene.h
// Embree 3 wrappers for the synthetic city (issue 3): a device with a registered error function,
// triangle scenes built from TriangleMesh, and the per-frame view (static city + moving traffic)
// that the camera and the lidar cast rays into. Every hit resolves to (mesh, primitive) and so to
// a material and a paper7 class.
#pragma once

#include <embree3/rtcore.h>

#include <Eigen/Core>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "engine/status.h"
#include "engine/synth/materials.h"
#include "engine/synth/mesh.h"

namespace ul::synth {

/// Owns an RTCDevice. Thread-safe (Embree devices are); errors reported by Embree are kept and
/// returned by TakeError().
class RayDevice {
 public:
  /// kInternal when Embree cannot create a device.
  static Result<std::shared_ptr<RayDevice>> Create();
  ~RayDevice();
  RayDevice(const RayDevice&) = delete;
  RayDevice& operator=(const RayDevice&) = delete;

  RTCDevice handle() const { return device_; }
  /// The first Embree error since the last call, as a Status (ok when none).
  Status TakeError();

 private:
  RayDevice() = default;
  static void OnError(void* user, RTCError code, const char* message);
  RTCDevice device_ = nullptr;
  std::mutex mutex_;
  std::string error_;
};

/// A committed Embree scene of one TriangleMesh (geometry id 0, primID = triangle index).
/// Move-only; read-only after Build, so rays may be cast from many threads.
class RayScene {
 public:
  /// kInternal when Embree reports an error while building. An empty mesh gives an empty scene.
  static Result<RayScene> Build(std::shared_ptr<RayDevice> device, const TriangleMesh& mesh);
  RayScene() = default;
  RayScene(RayScene&& other) noexcept;
  RayScene& operator=(RayScene&& other) noexcept;
  ~RayScene();

  RTCScene handle() const { return scene_; }
  bool empty() const { return scene_ == nullptr; }

 private:
  std::shared_ptr<RayDevice> device_;
  RTCScene scene_ = nullptr;
};

/// What a ray hit.
struct RayHit {
  bool hit = false;
  float t = 0.0f;              ///< distance in units of the ray direction
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();  ///< unit geometric normal facing the ray origin
  uint16_t material = 0;
  bool dynamic = false;        ///< true: traffic mesh, false: static city
  uint32_t primitive = 0;      ///< triangle index in its mesh
};

/// A frame's world: the static city and (optionally) the traffic of that instant.
struct SceneView {
  const RayScene* city = nullptr;
  const TriangleMesh* city_mesh = nullptr;
  const RayScene* traffic = nullptr;       ///< may be null or empty
  const TriangleMesh* traffic_mesh = nullptr;
  const std::vector<Material>* materials = nullptr;

  /// Closest hit of one ray (rtcIntersect1 on both scenes). `dir` need not be unit length.
  RayHit Cast(const Eigen::Vector3f& origin, const Eigen::Vector3f& dir, float tfar) const;
  /// paper7 class of a hit (kNothing for a miss).
  uint8_t ClassOf(const RayHit& hit) const {
    return hit.hit ? (*materials)[hit.material].label : static_cast<uint8_t>(kNothing);
  }
};

/// 16-ray packet cast helpers (64-byte aligned Embree packets).
struct alignas(64) RayPacket16 {
  RTCRayHit16 rh;
  int valid[16];
  bool dynamic[16];
};

/// Initialises lane `i` of `p` (origin, direction, [0, tfar]).
void SetRay(RayPacket16* p, int i, const Eigen::Vector3f& origin, const Eigen::Vector3f& dir, float tfar);
/// Closest hits of the valid lanes against city then traffic; `p->dynamic[i]` says which won.
void Intersect16(const SceneView& view, RayPacket16* p);
/// Fills `hit` for lane i of an intersected packet.
RayHit HitOf(const SceneView& view, const RayPacket16& p, int i);
/// Occlusion of valid lanes against city and traffic: occluded[i] true when anything is hit.
void Occluded16(const SceneView& view, const int valid[16], RTCRay16* rays, bool occluded[16]);

}  // namespace ul::synth
