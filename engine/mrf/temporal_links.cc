// engine/mrf/temporal_links.cc
// Scan meshes from ring-ordered lidar points, Embree ray casts of moved points, and the 20%
// shared-point rule of paper Sect. 6.1.
#include "engine/mrf/temporal_links.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "engine/embree_ray.h"

namespace ul::mrf {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

float WrapPi(float a) {
  while (a > kPi) a -= 2 * kPi;
  while (a <= -kPi) a += 2 * kPi;
  return a;
}

// One Embree device for the process; errors land in the thread's last message.
thread_local std::string g_embree_error;
void EmbreeError(void*, RTCError code, const char* str) {
  g_embree_error = "Embree error " + std::to_string(int(code)) + ": " + (str ? str : "");
}
RTCDevice Device() {
  static RTCDevice device = [] {
    RTCDevice d = rtcNewDevice(nullptr);
    if (d != nullptr) rtcSetDeviceErrorFunction(d, EmbreeError, nullptr);
    return d;
  }();
  return device;
}

Status CheckPose(const char* what, const Eigen::Matrix4d& T) {
  if (!T.allFinite()) {
    return Status(ErrorCode::kInvalidArgument, std::string("temporal links: ") + what +
                                                   " has a non-finite entry");
  }
  return Status::Ok();
}

}  // namespace

namespace {

// FindRings on the points' azimuths (atan2(y, x)), which ScanScene::Build needs as well.
std::vector<uint32_t> RingsFromAzimuths(const std::vector<float>& az) {
  const size_t n = az.size();
  std::vector<uint32_t> start{0};
  if (n < 2) {
    start.push_back(uint32_t(n));
    return start;
  }
  // The turning direction: the sign of most wrapped steps.
  long votes = 0;
  for (size_t k = 1; k < n; ++k) votes += WrapPi(az[k] - az[k - 1]) > 0 ? 1 : -1;
  const float dir = votes >= 0 ? 1.0f : -1.0f;
  float travelled = 0.0f;
  for (size_t k = 1; k < n; ++k) {
    const float raw = az[k] - az[k - 1];
    const float step = dir * WrapPi(raw);
    // A wrap-around after most of a turn, or a full turn: the next ring has begun.
    const bool wrapped = std::abs(raw) > kPi && travelled > 1.5f * kPi;
    if (wrapped || travelled + step >= 2 * kPi) {
      start.push_back(uint32_t(k));
      travelled = 0.0f;
    } else {
      travelled += std::max(step, 0.0f);
    }
  }
  start.push_back(uint32_t(n));
  return start;
}

std::vector<float> Azimuths(std::span<const io::LidarPoint> points) {
  std::vector<float> az(points.size());
  for (size_t k = 0; k < points.size(); ++k) az[k] = std::atan2(points[k].y, points[k].x);
  return az;
}

}  // namespace

std::vector<uint32_t> FindRings(std::span<const io::LidarPoint> points) {
  return RingsFromAzimuths(Azimuths(points));
}

Result<std::shared_ptr<const ScanScene>> ScanScene::Build(const LinkFrame& frame,
                                                          const ScanMeshOptions& options) {
  const auto& pts = frame.points;
  if (frame.patch_of_point.size() != pts.size()) {
    return Status(ErrorCode::kInvalidArgument,
                  "ScanScene::Build: " + std::to_string(frame.patch_of_point.size()) +
                      " patch ids for " + std::to_string(pts.size()) + " points");
  }
  for (size_t k = 0; k < pts.size(); ++k) {
    if (!std::isfinite(pts[k].x) || !std::isfinite(pts[k].y) || !std::isfinite(pts[k].z)) {
      return Status(ErrorCode::kInvalidArgument,
                    "ScanScene::Build: point " + std::to_string(k) + " is not finite");
    }
  }
  UL_RETURN_IF_ERROR(CheckPose("T_world_cam0", frame.T_world_cam0));
  UL_RETURN_IF_ERROR(CheckPose("T_cam0_lidar", frame.T_cam0_lidar));
  RTCDevice device = Device();
  if (device == nullptr) {
    return Status(ErrorCode::kInternal, "ScanScene::Build: rtcNewDevice failed");
  }

  std::shared_ptr<ScanScene> out(new ScanScene());
  out->T_world_lidar_ = frame.T_world_cam0 * frame.T_cam0_lidar;
  int32_t max_patch = -1;
  for (int32_t p : frame.patch_of_point) max_patch = std::max(max_patch, p);
  out->patch_size_.assign(size_t(max_patch + 1), 0);
  for (int32_t p : frame.patch_of_point) {
    if (p >= 0) ++out->patch_size_[p];
  }

  const std::vector<float> az = Azimuths(pts);
  const std::vector<uint32_t> rings = RingsFromAzimuths(az);
  out->num_rings_ = rings.size() - 1;
  std::vector<float> range(pts.size());
  for (size_t k = 0; k < pts.size(); ++k) {
    range[k] = std::sqrt(pts[k].x * pts[k].x + pts[k].y * pts[k].y + pts[k].z * pts[k].z);
  }
  // The meshed sector [centre - half, centre + half]: the complement of the largest azimuth gap
  // between patch points, widened by the margin.
  float centre = 0.0f, half = 2 * kPi;
  if (options.sector_margin_rad >= 0) {
    std::vector<float> patch_az;
    for (size_t k = 0; k < pts.size(); ++k) {
      if (frame.patch_of_point[k] >= 0) patch_az.push_back(az[k]);
    }
    if (!patch_az.empty()) {
      std::sort(patch_az.begin(), patch_az.end());
      float gap = patch_az.front() + 2 * kPi - patch_az.back(), gap_end = patch_az.front();
      for (size_t k = 1; k < patch_az.size(); ++k) {
        if (patch_az[k] - patch_az[k - 1] > gap) gap = patch_az[k] - patch_az[k - 1], gap_end = patch_az[k];
      }
      const float covered = 2 * kPi - gap;
      centre = WrapPi(gap_end + 0.5f * covered);
      half = 0.5f * covered + options.sector_margin_rad;
    }
  }
  // Per point, once: may it be a triangle's vertex (in the sector, beyond min_range_m)?
  std::vector<uint8_t> usable(pts.size());
  for (size_t k = 0; k < pts.size(); ++k) {
    usable[k] = range[k] >= options.min_range_m &&
                (half >= kPi || std::abs(WrapPi(az[k] - centre)) <= half);
  }
  auto dist = [&](uint32_t a, uint32_t b) {
    const float dx = pts[a].x - pts[b].x, dy = pts[a].y - pts[b].y, dz = pts[a].z - pts[b].z;
    return std::sqrt(dx * dx + dy * dy + dz * dz);
  };
  std::vector<uint32_t> tris;
  auto try_triangle = [&](uint32_t a, uint32_t b, uint32_t c) {
    if (!usable[a] || !usable[b] || !usable[c]) return;
    const float rmin = std::min({range[a], range[b], range[c]});
    const float limit = std::max(options.max_edge_m, options.max_edge_rel * rmin);
    if (dist(a, b) > limit || dist(b, c) > limit || dist(a, c) > limit) return;
    tris.insert(tris.end(), {a, b, c});
  };
  // Zip neighbouring rings together by azimuth progress (unwrapped from ring A's first point).
  std::vector<float> ta, tb;
  auto progress = [&](uint32_t begin, uint32_t end, float ref, float dir, std::vector<float>* t) {
    t->resize(end - begin);
    float acc = dir * WrapPi(az[begin] - ref);
    for (uint32_t k = begin; k < end; ++k) {
      if (k > begin) acc += dir * WrapPi(az[k] - az[k - 1]);
      (*t)[k - begin] = acc;
    }
  };
  for (size_t r = 0; r + 2 < rings.size(); ++r) {
    const uint32_t a0 = rings[r], a1 = rings[r + 1], b0 = rings[r + 1], b1 = rings[r + 2];
    if (a1 - a0 < 2 || b1 - b0 < 2) continue;
    // Turning direction of ring A from its unwrapped travel.
    float travel = 0.0f;
    for (uint32_t k = a0 + 1; k < a1; ++k) travel += WrapPi(az[k] - az[k - 1]);
    const float dir = travel >= 0 ? 1.0f : -1.0f;
    progress(a0, a1, az[a0], dir, &ta);
    progress(b0, b1, az[a0], dir, &tb);
    size_t i = 0, j = 0;
    const size_t na = ta.size(), nb = tb.size();
    while (i + 1 < na || j + 1 < nb) {
      if (j + 1 >= nb || (i + 1 < na && ta[i + 1] < tb[j + 1])) {
        try_triangle(a0 + uint32_t(i), a0 + uint32_t(i + 1), b0 + uint32_t(j));
        ++i;
      } else {
        try_triangle(a0 + uint32_t(i), b0 + uint32_t(j), b0 + uint32_t(j + 1));
        ++j;
      }
    }
  }

  out->triangle_patches_.resize(tris.size());
  for (size_t k = 0; k < tris.size(); ++k) out->triangle_patches_[k] = frame.patch_of_point[tris[k]];

  g_embree_error.clear();
  RTCScene scene = rtcNewScene(device);
  // Each scene is cast against by ~20k rays per later frame, a few windows' worth: a fast
  // (Morton) build pays more than a better tree.
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_LOW);
  out->scene_ = scene;  // released by ~ScanScene from here on
  if (!tris.empty()) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_LOW);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), pts.size()));
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), tris.size() / 3));
    if (vb == nullptr || ib == nullptr) {
      rtcReleaseGeometry(geom);
      return Status(ErrorCode::kInternal, "ScanScene::Build: " + g_embree_error);
    }
    for (size_t k = 0; k < pts.size(); ++k) {
      vb[3 * k] = pts[k].x, vb[3 * k + 1] = pts[k].y, vb[3 * k + 2] = pts[k].z;
    }
    std::copy(tris.begin(), tris.end(), ib);
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(scene);
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE || !g_embree_error.empty()) {
    return Status(ErrorCode::kInternal, "ScanScene::Build: " + g_embree_error);
  }
  return std::shared_ptr<const ScanScene>(std::move(out));
}

ScanScene::~ScanScene() {
  if (scene_ != nullptr) rtcReleaseScene(static_cast<RTCScene>(scene_));
}

int32_t ScanScene::patch_size(int32_t p) const {
  return p >= 0 && size_t(p) < patch_size_.size() ? patch_size_[p] : 0;
}

ScanScene::Hit ScanScene::HitOf(unsigned prim, float u, float v, float tfar) const {
  Hit hit;
  hit.hit = true;
  hit.distance_m = tfar;
  // Barycentric weights (1-u-v, u, v) of vertices 0, 1, 2: take the nearest vertex's patch.
  const float w0 = 1.0f - u - v;
  const int corner = (w0 >= u && w0 >= v) ? 0 : (u >= v ? 1 : 2);
  hit.patch = triangle_patches_[size_t(prim) * 3 + corner];
  return hit;
}

ScanScene::Hit ScanScene::Cast(const Eigen::Vector3f& direction, float max_distance_m) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh = MakeRayHit(Eigen::Vector3f::Zero(), direction, max_distance_m);
  rtcIntersect1(static_cast<RTCScene>(scene_), &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return Hit{};
  return HitOf(rh.hit.primID, rh.hit.u, rh.hit.v, rh.ray.tfar);
}

void ScanScene::CastPacket(const Eigen::Vector3f* directions, const float* max_distance_m, int n,
                           Hit* hits) const {
  UL_CHECK(n >= 0 && n <= 16);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  alignas(64) int valid[16] = {0};
  for (int l = 0; l < n; ++l) {
    SetRayHit16Lane(&rh, valid, l, Eigen::Vector3f::Zero(), directions[l], max_distance_m[l]);
  }
  rtcIntersect16(valid, static_cast<RTCScene>(scene_), &context, &rh);
  for (int l = 0; l < n; ++l) {
    hits[l] = rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID
                  ? Hit{}
                  : HitOf(rh.hit.primID[l], rh.hit.u[l], rh.hit.v[l], rh.ray.tfar[l]);
  }
}

Result<std::vector<PatchLink>> LinkPatches(const ScanScene& earlier, const LinkFrame& later,
                                           const TemporalLinkOptions& options, LinkStats* stats) {
  if (later.patch_of_point.size() != later.points.size()) {
    return Status(ErrorCode::kInvalidArgument,
                  "LinkPatches: " + std::to_string(later.patch_of_point.size()) +
                      " patch ids for " + std::to_string(later.points.size()) + " points");
  }
  UL_RETURN_IF_ERROR(CheckPose("T_world_cam0", later.T_world_cam0));
  UL_RETURN_IF_ERROR(CheckPose("T_cam0_lidar", later.T_cam0_lidar));
  // lidar_i -> cam0_i -> world -> cam0_{i-d} -> lidar_{i-d}.
  const Eigen::Matrix4d T_world_lidar_i = later.T_world_cam0 * later.T_cam0_lidar;
  const Eigen::Matrix4f T = (earlier.T_world_lidar().inverse() * T_world_lidar_i).cast<float>();
  const Eigen::Matrix3f R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3f t = T.topRightCorner<3, 1>();

  int32_t max_patch = -1;
  for (int32_t p : later.patch_of_point) max_patch = std::max(max_patch, p);
  std::vector<int32_t> later_size(size_t(max_patch + 1), 0);
  std::vector<uint64_t> pairs;  // (earlier << 32 | later) per landed point
  LinkStats local;
  // Rays go out in packets of 16 consecutive patch points (neighbours on a ring).
  Eigen::Vector3f dirs[16];
  float range[16], reach[16], tolerance[16];
  int32_t patch[16];
  ScanScene::Hit hits[16];
  int n = 0;
  auto flush = [&] {
    earlier.CastPacket(dirs, reach, n, hits);
    for (int l = 0; l < n; ++l) {
      if (!hits[l].hit) {
        ++local.missed;
      } else if (hits[l].distance_m < range[l] - tolerance[l]) {
        ++local.occluded;
      } else {
        ++local.landed;
        if (hits[l].patch >= 0) pairs.push_back(uint64_t(uint32_t(hits[l].patch)) << 32 | uint32_t(patch[l]));
      }
    }
    n = 0;
  };
  for (size_t k = 0; k < later.points.size(); ++k) {
    const int32_t p = later.patch_of_point[k];
    if (p < 0) continue;
    ++later_size[p];
    const auto& lp = later.points[k];
    const Eigen::Vector3f q = R * Eigen::Vector3f(lp.x, lp.y, lp.z) + t;
    const float r = q.norm();
    if (!(r > 1e-3f)) continue;
    ++local.rays;
    const float tol = std::max(options.range_tolerance_m, options.range_tolerance_rel * r);
    dirs[n] = q / r;
    range[n] = r;
    tolerance[n] = tol;
    reach[n] = r + tol;
    patch[n] = p;
    if (++n == 16) flush();
  }
  if (n > 0) flush();
  std::sort(pairs.begin(), pairs.end());
  std::vector<PatchLink> links;
  for (size_t k = 0; k < pairs.size();) {
    size_t m = k;
    while (m < pairs.size() && pairs[m] == pairs[k]) ++m;
    const int32_t e = int32_t(pairs[k] >> 32), l = int32_t(pairs[k] & 0xFFFFFFFFu);
    const int32_t shared = int32_t(m - k);
    const int32_t smaller = std::min(earlier.patch_size(e), later_size[l]);
    if (double(shared) > options.min_shared_fraction * double(smaller)) {
      links.push_back({e, l, shared});
    }
    k = m;
  }
  if (stats != nullptr) *stats = local;
  return links;
}

Result<std::shared_ptr<const ScanScene>> ScanSceneCache::Get(size_t frame_index,
                                                             const LinkFrame& frame,
                                                             const ScanMeshOptions& options) {
  std::lock_guard<std::mutex> lock(mu_);
  ++tick_;
  if (auto it = scenes_.find(frame_index); it != scenes_.end()) {
    it->second.first = tick_;
    return it->second.second;
  }
  UL_ASSIGN_OR_RETURN(auto scene, ScanScene::Build(frame, options));
  ++builds_;
  if (scenes_.size() >= capacity_ && !scenes_.empty()) {
    auto oldest = scenes_.begin();
    for (auto it = scenes_.begin(); it != scenes_.end(); ++it) {
      if (it->second.first < oldest->second.first) oldest = it;
    }
    scenes_.erase(oldest);
  }
  scenes_[frame_index] = {tick_, scene};
  return scene;
}

}  // namespace ul::mrf
