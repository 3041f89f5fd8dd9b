// engine/mrf/temporal_links.cc
// Scan meshes from ring-ordered lidar points, Embree ray casts of moved points, and the 20%
// shared-point rule of paper Sect. 6.1.
#include "engine/mrf/temporal_links.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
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

// One Embree device for the process; errors land in the thread's last message (Embree reports
// a failed build on the thread that called rtcCommitScene).
thread_local std::string g_embree_error;
void EmbreeError(void*, RTCError code, const char* str) {
  g_embree_error = "Embree error " + std::to_string(int(code)) + ": " + (str ? str : "");
}
// internal::SetEmbreeAllocationsFailForTesting. Embree's builders allocate on TBB workers, so
// the switch is process-wide rather than per thread.
std::atomic<bool> g_fail_allocations{false};
bool EmbreeMemoryMonitor(void*, ssize_t bytes, bool /*post*/) {
  // Returning false for an allocation (bytes > 0) makes Embree cancel the call with
  // RTC_ERROR_OUT_OF_MEMORY; frees are never refused.
  return !(bytes > 0 && g_fail_allocations.load(std::memory_order_relaxed));
}
RTCDevice Device() {
  static RTCDevice device = [] {
    RTCDevice d = rtcNewDevice(nullptr);
    if (d != nullptr) {
      rtcSetDeviceErrorFunction(d, EmbreeError, nullptr);
      rtcSetDeviceMemoryMonitorFunction(d, EmbreeMemoryMonitor, nullptr);
    }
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

// Per-thread scratch arrays of ScanScene::Build, kept between frames.
struct BuildScratch {
  std::vector<float> az, range, slope, patch_az, ta, tb;
  std::vector<uint8_t> usable;
  std::vector<int32_t> vertex_of_point;
  std::vector<std::pair<float, float>> gap_buckets;
};

void Azimuths(std::span<const io::LidarPoint> points, std::vector<float>* az) {
  az->resize(points.size());
  for (size_t k = 0; k < points.size(); ++k) (*az)[k] = std::atan2(points[k].y, points[k].x);
}

}  // namespace

namespace internal {

void SetEmbreeAllocationsFailForTesting(bool fail) { g_fail_allocations.store(fail); }

// O(n) by pigeonholes: n buckets over [min, max] are narrower than the largest of the n - 1
// gaps, so it lies between the maximum of one non-empty bucket and the minimum of the next,
// and those are the only gaps compared (in ascending order, with the same float differences).
AzimuthGap LargestAzimuthGap(std::span<const float> az,
                             std::vector<std::pair<float, float>>* buckets) {
  const auto [lo_it, hi_it] = std::minmax_element(az.begin(), az.end());
  const float lo = *lo_it, hi = *hi_it;
  AzimuthGap best{lo + 2 * kPi - hi, lo};
  const size_t n = az.size();
  if (n < 2 || !(hi > lo)) return best;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  buckets->assign(n, {kInf, -kInf});  // (min, max) per bucket; empty while min > max
  const double scale = double(n) / (double(hi) - double(lo));
  for (float a : az) {
    const size_t b = std::min(n - 1, size_t((double(a) - double(lo)) * scale));
    auto& [mn, mx] = (*buckets)[b];
    mn = std::min(mn, a);
    mx = std::max(mx, a);
  }
  float previous_max = (*buckets)[0].second;
  for (size_t b = 1; b < n; ++b) {
    const auto [mn, mx] = (*buckets)[b];
    if (mn > mx) continue;
    if (mn - previous_max > best.gap) best = {mn - previous_max, mn};
    previous_max = mx;
  }
  return best;
}

AzimuthGap LargestAzimuthGapRef(std::span<const float> az) {
  std::vector<float> sorted(az.begin(), az.end());
  std::sort(sorted.begin(), sorted.end());
  AzimuthGap best{sorted.front() + 2 * kPi - sorted.back(), sorted.front()};
  for (size_t k = 1; k < sorted.size(); ++k) {
    if (sorted[k] - sorted[k - 1] > best.gap) best = {sorted[k] - sorted[k - 1], sorted[k]};
  }
  return best;
}

}  // namespace internal

std::vector<uint32_t> FindRings(std::span<const io::LidarPoint> points) {
  std::vector<float> az;
  Azimuths(points, &az);
  return RingsFromAzimuths(az);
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

  // Per-thread scratch: a frame's arrays are the size of its scan (~120k points on KITTI), and
  // fresh ones each frame would cost page faults on every build.
  thread_local BuildScratch scratch;
  std::vector<float>& az = scratch.az;
  Azimuths(pts, &az);
  const std::vector<uint32_t> rings = RingsFromAzimuths(az);
  out->num_rings_ = rings.size() - 1;
  std::vector<float>& range = scratch.range;
  range.resize(pts.size());
  for (size_t k = 0; k < pts.size(); ++k) {
    range[k] = std::sqrt(pts[k].x * pts[k].x + pts[k].y * pts[k].y + pts[k].z * pts[k].z);
  }
  // The meshed sector [centre - half, centre + half]: the complement of the largest azimuth gap
  // between patch points, widened by the margin.
  float centre = 0.0f, half = 2 * kPi;
  struct {
    bool empty = true;
    float half = 2 * kPi;  // half the azimuth sector the patch points cover
    float slope_lo = 0.0f, slope_hi = 0.0f;  // their range of z / horizontal range
  } patch_az_cover;
  if (options.sector_margin_rad >= 0) {
    std::vector<float>& patch_az = scratch.patch_az;
    patch_az.clear();
    float slope_lo = std::numeric_limits<float>::infinity(), slope_hi = -slope_lo;
    for (size_t k = 0; k < pts.size(); ++k) {
      if (frame.patch_of_point[k] < 0) continue;
      patch_az.push_back(az[k]);
      const float rho = std::sqrt(pts[k].x * pts[k].x + pts[k].y * pts[k].y);
      const float slope = rho > 0.0f ? pts[k].z / rho : (pts[k].z >= 0 ? 1e30f : -1e30f);
      slope_lo = std::min(slope_lo, slope);
      slope_hi = std::max(slope_hi, slope);
    }
    if (!patch_az.empty()) {
      const internal::AzimuthGap g = internal::LargestAzimuthGap(patch_az, &scratch.gap_buckets);
      const float covered = 2 * kPi - g.gap;
      centre = WrapPi(g.gap_end + 0.5f * covered);
      half = 0.5f * covered + options.sector_margin_rad;
      patch_az_cover = {false, 0.5f * covered, slope_lo, slope_hi};
    }
  }
  // Per point, once: may it be a triangle's vertex (in the sector, beyond min_range_m)?
  std::vector<uint8_t>& usable = scratch.usable;
  usable.resize(pts.size());
  for (size_t k = 0; k < pts.size(); ++k) {
    usable[k] = range[k] >= options.min_range_m &&
                (half >= kPi || std::abs(WrapPi(az[k] - centre)) <= half);
  }
  auto dist = [&](uint32_t a, uint32_t b) {
    const float dx = pts[a].x - pts[b].x, dy = pts[a].y - pts[b].y, dz = pts[a].z - pts[b].z;
    return std::sqrt(dx * dx + dy * dy + dz * dz);
  };
  std::vector<uint32_t>& tris = out->full_.indices;  // point indices until compacted below
  tris.reserve(6 * size_t(std::count(usable.begin(), usable.end(), uint8_t{1})) + 6);
  auto try_triangle = [&](uint32_t a, uint32_t b, uint32_t c) {
    if (!usable[a] || !usable[b] || !usable[c]) return;
    const float rmin = std::min({range[a], range[b], range[c]});
    const float limit = std::max(options.max_edge_m, options.max_edge_rel * rmin);
    if (dist(a, b) > limit || dist(b, c) > limit || dist(a, c) > limit) return;
    tris.insert(tris.end(), {a, b, c});
  };
  // Zip neighbouring rings together by azimuth progress (unwrapped from ring A's first point).
  std::vector<float>& ta = scratch.ta;
  std::vector<float>& tb = scratch.tb;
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

  // The core mesh: the triangles whose directions from the sensor may lie in the core region
  // (the patch points' azimuth sector widened by core_margin_rad, their slope range widened by
  // core_slope_margin). A ray from the sensor hits only triangles whose azimuth and slope
  // ranges contain its own, so for a ray inside the core the core mesh gives the full mesh's
  // hit; rays outside it use the full mesh, built when first needed.
  const bool has_core = options.core_margin_rad >= 0 && !patch_az_cover.empty;
  const float core_half = patch_az_cover.half + options.core_margin_rad;
  const float slope_lo = patch_az_cover.slope_lo - options.core_slope_margin;
  const float slope_hi = patch_az_cover.slope_hi + options.core_slope_margin;
  // Float error of the azimuths, slopes and Embree's hit test is ~1e-6; triangles are kept
  // with this much to spare.
  constexpr float kSpare = 1e-3f;
  // Slope z / rho (rho: horizontal range) of each possible vertex; NaN on the axis (rho 0).
  std::vector<float>& slope = scratch.slope;
  slope.resize(pts.size());
  for (size_t k = 0; k < pts.size(); ++k) {
    if (!usable[k]) continue;
    const float rho = std::sqrt(pts[k].x * pts[k].x + pts[k].y * pts[k].y);
    slope[k] = rho > 0.0f ? pts[k].z / rho : std::numeric_limits<float>::quiet_NaN();
  }
  auto may_meet_core = [&](const uint32_t* v) {
    float rel_lo = kPi, rel_hi = -kPi, t_lo = std::numeric_limits<float>::infinity(),
          t_hi = -t_lo;
    for (int k = 0; k < 3; ++k) {
      const float t = slope[v[k]];
      if (std::isnan(t)) return true;  // on the sensor's axis
      const float rel = WrapPi(az[v[k]] - centre);
      rel_lo = std::min(rel_lo, rel);
      rel_hi = std::max(rel_hi, rel);
      t_lo = std::min(t_lo, t);
      t_hi = std::max(t_hi, t);
    }
    const float span = rel_hi - rel_lo;
    if (span > 0.5f * kPi) return true;  // wide or across the back (wrapped): keep
    if (core_half < kPi && (rel_hi < -core_half - kSpare || rel_lo > core_half + kSpare)) {
      return false;
    }
    // Along the triangle z / rho is a weighted mean of the vertices' slopes times a factor in
    // [1, 1 / cos(span / 2)] (rho shrinks at most by that between vertices within the span);
    // c <= cos(span / 2) (cos x >= 1 - x^2 / 2) widens that factor a little.
    const float c = 1.0f - 0.125f * span * span;
    const float lo = std::min(t_lo, t_lo / c) - kSpare, hi = std::max(t_hi, t_hi / c) + kSpare;
    return hi >= slope_lo && lo <= slope_hi;
  };
  out->full_.patches.resize(tris.size());
  for (size_t k = 0; k < tris.size(); ++k) out->full_.patches[k] = frame.patch_of_point[tris[k]];
  out->core_everywhere_ = true;
  if (has_core) {
    out->core_.indices.reserve(tris.size());
    out->core_.patches.reserve(tris.size());
    for (size_t k = 0; k < tris.size(); k += 3) {
      if (!may_meet_core(&tris[k])) continue;
      out->core_.indices.insert(out->core_.indices.end(), tris.begin() + k, tris.begin() + k + 3);
      out->core_.patches.insert(out->core_.patches.end(), out->full_.patches.begin() + k,
                                out->full_.patches.begin() + k + 3);
    }
    out->core_everywhere_ = out->core_.indices.size() == tris.size();
    if (!out->core_everywhere_) {
      out->core_cos_half_ = core_half < kPi ? std::cos(core_half) : -2.0f;
      out->core_dir_x_ = std::cos(centre);
      out->core_dir_y_ = std::sin(centre);
      out->core_slope_lo_ = slope_lo;
      out->core_slope_hi_ = slope_hi;
    }
  }

  // Only the triangles' vertices go to Embree (the sector holds about a third of the scan),
  // in a buffer the scene owns and shares with Embree instead of copying it.
  std::vector<int32_t>& vertex_of_point = scratch.vertex_of_point;
  vertex_of_point.assign(pts.size(), -1);
  auto compact = [&](std::vector<uint32_t>* indices) {
    for (uint32_t& v : *indices) {
      if (vertex_of_point[v] < 0) {
        vertex_of_point[v] = int32_t(out->vertices_.size());
        out->vertices_.push_back(pts[v]);
      }
      v = uint32_t(vertex_of_point[v]);
    }
  };
  compact(&tris);
  if (out->core_everywhere_) {
    out->core_.indices.clear();
    out->core_.patches.clear();
    std::swap(out->core_, out->full_);  // one mesh, cast against for every ray
  } else {
    compact(&out->core_.indices);
  }
  UL_RETURN_IF_ERROR(out->MakeEmbreeScene(
      &out->core_, out->core_everywhere_ ? "ScanScene::Build" : "ScanScene::Build (core mesh)"));
  return std::shared_ptr<const ScanScene>(std::move(out));
}

Status ScanScene::MakeEmbreeScene(Mesh* mesh, const std::string& what) const {
  const auto failed = [&] {
    return Status(ErrorCode::kInternal,
                  what + ": Embree cannot build the mesh of " +
                      std::to_string(mesh->indices.size() / 3) + " triangles (" +
                      (g_embree_error.empty() ? std::string("no message") : g_embree_error) + ")");
  };
  RTCDevice device = Device();
  g_embree_error.clear();
  if (device == nullptr) {
    g_embree_error = "rtcNewDevice failed";
    return failed();
  }
  RTCScene scene = rtcNewScene(device);
  if (scene == nullptr) return failed();
  // Each scene is cast against by ~20k rays per later frame, a few windows' worth: a fast
  // (Morton) build pays more than a better tree.
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_LOW);
  mesh->scene = scene;  // released by ~ScanScene from here on
  if (!mesh->indices.empty()) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_LOW);
    // x, y, z of each io::LidarPoint (16-byte stride, so Embree's 16-byte vertex loads stay in
    // the buffer).
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                               vertices_.data(), 0, sizeof(io::LidarPoint), vertices_.size());
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                               mesh->indices.data(), 0, 3 * sizeof(uint32_t),
                               mesh->indices.size() / 3);
    if (!g_embree_error.empty()) {
      rtcReleaseGeometry(geom);
      return failed();
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(scene);
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE || !g_embree_error.empty()) return failed();
  return Status::Ok();
}

ScanScene::~ScanScene() {
  if (core_.scene != nullptr) rtcReleaseScene(static_cast<RTCScene>(core_.scene));
  if (full_.scene != nullptr) rtcReleaseScene(static_cast<RTCScene>(full_.scene));
}

int32_t ScanScene::patch_size(int32_t p) const {
  return p >= 0 && size_t(p) < patch_size_.size() ? patch_size_[p] : 0;
}

bool ScanScene::InCore(const Eigen::Vector3f& d) const {
  if (core_everywhere_) return true;
  const float rho = std::sqrt(d.x() * d.x() + d.y() * d.y());
  if (!(rho > 0.0f)) return false;
  if (d.x() * core_dir_x_ + d.y() * core_dir_y_ < rho * core_cos_half_) return false;
  return d.z() >= core_slope_lo_ * rho && d.z() <= core_slope_hi_ * rho;
}

Result<const ScanScene::Mesh*> ScanScene::FullMesh() const {
  // call_once: one thread builds, the others wait and then see full_ and full_status_. A failed
  // build (Embree out of memory) is kept, not retried, so every window that needs this frame's
  // whole mesh fails the same way whatever the thread timing.
  std::call_once(full_once_, [&] {
    full_status_ = MakeEmbreeScene(&full_, "ScanScene: the whole-scan mesh (for rays outside "
                                           "the core)");
  });
  if (!full_status_.ok()) return full_status_;
  return &full_;
}

bool ScanScene::full_mesh_built() const {
  return core_everywhere_ || (full_.scene != nullptr && full_status_.ok());
}

size_t ScanScene::num_triangles() const {
  return (core_everywhere_ ? core_ : full_).patches.size() / 3;
}

ScanScene::Hit ScanScene::HitOf(const Mesh& mesh, unsigned prim, float u, float v,
                                float tfar) const {
  Hit hit;
  hit.hit = true;
  hit.distance_m = tfar;
  // Barycentric weights (1-u-v, u, v) of vertices 0, 1, 2: take the nearest vertex's patch.
  const float w0 = 1.0f - u - v;
  const int corner = (w0 >= u && w0 >= v) ? 0 : (u >= v ? 1 : 2);
  hit.patch = mesh.patches[size_t(prim) * 3 + corner];
  return hit;
}

Result<ScanScene::Hit> ScanScene::Cast(const Eigen::Vector3f& direction,
                                       float max_distance_m) const {
  const Result<const Mesh*> mesh_or = InCore(direction) ? &core_ : FullMesh();
  if (!mesh_or.ok()) return mesh_or.status();
  const Mesh& mesh = **mesh_or;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh = MakeRayHit(Eigen::Vector3f::Zero(), direction, max_distance_m);
  rtcIntersect1(static_cast<RTCScene>(mesh.scene), &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return Hit{};
  return HitOf(mesh, rh.hit.primID, rh.hit.u, rh.hit.v, rh.ray.tfar);
}

Result<int> ScanScene::CastPacket(const Eigen::Vector3f* directions, const float* max_distance_m,
                                  int n, Hit* hits) const {
  UL_CHECK(n >= 0 && n <= 16);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  alignas(64) int valid[16] = {0};
  alignas(64) int outside[16] = {0};
  int num_outside = 0;
  for (int l = 0; l < n; ++l) {
    SetRayHit16Lane(&rh, valid, l, Eigen::Vector3f::Zero(), directions[l], max_distance_m[l]);
    if (!InCore(directions[l])) {
      std::swap(valid[l], outside[l]);
      ++num_outside;
    }
  }
  if (num_outside < n) rtcIntersect16(valid, static_cast<RTCScene>(core_.scene), &context, &rh);
  if (num_outside > 0) {
    UL_ASSIGN_OR_RETURN(const Mesh* full, FullMesh());
    rtcIntersect16(outside, static_cast<RTCScene>(full->scene), &context, &rh);
  }
  for (int l = 0; l < n; ++l) {
    hits[l] = rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID
                  ? Hit{}
                  : HitOf(outside[l] ? full_ : core_, rh.hit.primID[l], rh.hit.u[l],
                          rh.hit.v[l], rh.ray.tfar[l]);
  }
  return num_outside;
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
  auto flush = [&]() -> Status {
    UL_ASSIGN_OR_RETURN(const int outside, earlier.CastPacket(dirs, reach, n, hits));
    local.outside_core += size_t(outside);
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
    return Status::Ok();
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
    if (++n == 16) UL_RETURN_IF_ERROR(flush());
  }
  if (n > 0) UL_RETURN_IF_ERROR(flush());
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
