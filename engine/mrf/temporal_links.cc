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
#include <tuple>

#include "engine/embree_ray.h"
#include "engine/mrf/scan_polar.h"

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

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

float RangeOf(const io::LidarPoint& p) { return std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z); }
// z over the horizontal range; NaN on the sensor's axis (horizontal range 0).
float SlopeOf(const io::LidarPoint& p) {
  const float rho = std::sqrt(p.x * p.x + p.y * p.y);
  return rho > 0.0f ? p.z / rho : kNaN;
}
// The slope of a patch point for the core's slope range: +-1e30 on the axis.
float CoverSlope(const io::LidarPoint& p, float slope) {
  return std::isnan(slope) ? (p.z >= 0 ? 1e30f : -1e30f) : slope;
}

// step[k] = WrapPi(az[k] - az[k - 1]), step[0] = 0: the azimuth travelled from point k - 1.
void AzimuthSteps(std::span<const float> az, std::vector<float>* step) {
  step->resize(az.size());
  if (!az.empty()) (*step)[0] = 0.0f;
  for (size_t k = 1; k < az.size(); ++k) (*step)[k] = WrapPi(az[k] - az[k - 1]);
}

// FindRings on the points' azimuths (atan2(y, x)) and their steps (AzimuthSteps).
std::vector<uint32_t> RingsFromSteps(std::span<const float> az, std::span<const float> steps) {
  const size_t n = az.size();
  std::vector<uint32_t> start{0};
  if (n < 2) {
    start.push_back(uint32_t(n));
    return start;
  }
  // The turning direction: the sign of most wrapped steps.
  long votes = 0;
  for (size_t k = 1; k < n; ++k) votes += steps[k] > 0 ? 1 : -1;
  const float dir = votes >= 0 ? 1.0f : -1.0f;
  float travelled = 0.0f;
  for (size_t k = 1; k < n; ++k) {
    const float raw = az[k] - az[k - 1];
    const float step = dir * steps[k];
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

void Azimuths(std::span<const io::LidarPoint> points, std::vector<float>* az) {
  az->resize(points.size());
  for (size_t k = 0; k < points.size(); ++k) (*az)[k] = std::atan2(points[k].y, points[k].x);
}

// The meshed sector [centre - half, centre + half] and the patch points' cover.
struct MeshRegion {
  float centre = 0.0f, half = 2 * kPi;
  bool cover_empty = true;
  float cover_half = 2 * kPi;  // half the azimuth sector the patch points cover
  float slope_lo = 0.0f, slope_hi = 0.0f;  // their range of z / horizontal range
};
// The complement of the largest azimuth gap between the patch points (azimuths `patch_az`,
// slopes in [slope_lo, slope_hi]), widened by the margin; the whole scan when the margin is
// negative or there are no patch points.
MeshRegion RegionOfPatchPoints(std::span<const float> patch_az, float slope_lo, float slope_hi,
                               const ScanMeshOptions& options,
                               std::vector<std::pair<float, float>>* buckets) {
  MeshRegion region;
  if (options.sector_margin_rad < 0 || patch_az.empty()) return region;
  const internal::AzimuthGap g = internal::LargestAzimuthGap(patch_az, buckets);
  const float covered = 2 * kPi - g.gap;
  region.centre = WrapPi(g.gap_end + 0.5f * covered);
  region.half = 0.5f * covered + options.sector_margin_rad;
  region.cover_empty = false;
  region.cover_half = 0.5f * covered;
  region.slope_lo = slope_lo;
  region.slope_hi = slope_hi;
  return region;
}

// Whether triangle (a, b, c) with vertex ranges ra, rb, rc has no edge longer than
// max(max_edge_m, max_edge_rel * the nearest vertex's range).
bool EdgesWithinLimit(std::span<const io::LidarPoint> pts, uint32_t a, uint32_t b, uint32_t c,
                      float ra, float rb, float rc, const ScanMeshOptions& options) {
  auto dist = [&](uint32_t u, uint32_t v) {
    const float dx = pts[u].x - pts[v].x, dy = pts[u].y - pts[v].y, dz = pts[u].z - pts[v].z;
    return std::sqrt(dx * dx + dy * dy + dz * dz);
  };
  const float limit = std::max(options.max_edge_m, options.max_edge_rel * std::min({ra, rb, rc}));
  return !(dist(a, b) > limit || dist(b, c) > limit || dist(a, c) > limit);
}

// Float error of the azimuths, slopes and Embree's hit test is ~1e-6; triangles are kept
// with this much to spare.
constexpr float kSpare = 1e-3f;

// Whether a triangle whose vertices have azimuths `rel` (relative to the sector's centre,
// wrapped) and slopes `slope` may meet a direction of the core (ScanMesh::core_half,
// slope_lo, slope_hi). A ray from the sensor hits only triangles whose azimuth and slope ranges
// contain its own, so for a ray inside the core the core mesh gives the full mesh's hit.
bool MayMeetCore(const float rel[3], const float slope[3], const internal::ScanMesh& core) {
  float rel_lo = kPi, rel_hi = -kPi, t_lo = kInf, t_hi = -kInf;
  for (int k = 0; k < 3; ++k) {
    if (std::isnan(slope[k])) return true;  // on the sensor's axis
    rel_lo = std::min(rel_lo, rel[k]);
    rel_hi = std::max(rel_hi, rel[k]);
    t_lo = std::min(t_lo, slope[k]);
    t_hi = std::max(t_hi, slope[k]);
  }
  const float span = rel_hi - rel_lo;
  if (span > 0.5f * kPi) return true;  // wide or across the back (wrapped): keep
  if (core.core_half < kPi &&
      (rel_hi < -core.core_half - kSpare || rel_lo > core.core_half + kSpare)) {
    return false;
  }
  // Along the triangle z / rho is a weighted mean of the vertices' slopes times a factor in
  // [1, 1 / cos(span / 2)] (rho shrinks at most by that between vertices within the span);
  // c <= cos(span / 2) (cos x >= 1 - x^2 / 2) widens that factor a little.
  const float c = 1.0f - 0.125f * span * span;
  const float lo = std::min(t_lo, t_lo / c) - kSpare, hi = std::max(t_hi, t_hi / c) + kSpare;
  return hi >= core.slope_lo && lo <= core.slope_hi;
}

// The core region of a mesh whose sector is `region`.
void SetCoreRegion(const MeshRegion& region, const ScanMeshOptions& options,
                   internal::ScanMesh* mesh) {
  mesh->has_core = options.core_margin_rad >= 0 && !region.cover_empty;
  mesh->centre = region.centre;
  mesh->core_half = region.cover_half + options.core_margin_rad;
  mesh->slope_lo = region.slope_lo - options.core_slope_margin;
  mesh->slope_hi = region.slope_hi + options.core_slope_margin;
}

// Zips ring A (points a0 + i, azimuth progress ta[i]) to ring B (b0 + j, tb[j]) by azimuth
// progress: emit(a, b, c) for each candidate triangle, in order.
template <class Emit>
void ZipRingPair(uint32_t a0, std::span<const float> ta, uint32_t b0, std::span<const float> tb,
                 const Emit& emit) {
  size_t i = 0, j = 0;
  const size_t na = ta.size(), nb = tb.size();
  while (i + 1 < na || j + 1 < nb) {
    if (j + 1 >= nb || (i + 1 < na && ta[i + 1] < tb[j + 1])) {
      emit(a0 + uint32_t(i), a0 + uint32_t(i + 1), b0 + uint32_t(j));
      ++i;
    } else {
      emit(a0 + uint32_t(i), b0 + uint32_t(j), b0 + uint32_t(j + 1));
      ++j;
    }
  }
}

// Per-thread scratch arrays of ScanScene::Build, kept between frames: a frame's arrays are the
// size of its scan (~120k points on KITTI), and fresh ones each frame would cost page faults
// on every build.
struct BuildScratch {
  std::vector<float> az, step, range, slope, rel, patch_az, ta, tb;
  std::vector<uint8_t> usable;
  std::vector<int32_t> vertex_of_point;
  std::vector<std::pair<float, float>> gap_buckets;
};
BuildScratch& Scratch() {
  thread_local BuildScratch scratch;
  return scratch;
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

// Cost model (KITTI HDL-64: n ~ 125k points, 64 rings, ~18k patch points, ~42k usable points,
// ~78k triangles of which ~43k in the core). Per point: ScanPolar reads its 16 bytes once and
// gives azimuth (glibc's atan2f to the bit: the rings and every azimuth comparison depend on
// its exact values), range and slope, a vector of 16 points at a time (~0.27 ms a scan against
// 1.3 ms for the scalar calls, BM_ScanPolar); then one WrapPi for its azimuth step and one for
// its azimuth about the sector's centre, and its vertex number; 6 arrays of 4 bytes and a
// byte (~3 MB of per-thread scratch, reused). The zipping visits every point twice (as ring A
// and as ring B) with one add and one compare; each of the ~78k emitted triangles reads its 3
// points and costs 3 sqrtf, and the core test reads 2 floats a vertex (instead of recomputing
// a WrapPi and a slope a vertex): ~2.8 ms a scan in all (BM_MeshScan/1). The reference
// recomputes azimuth steps, ranges, slopes and azimuths about the centre at every use and
// filters the core in a pass of its own (~6.7 ms, BM_MeshScan/0). Embree's Morton build of
// the core is ~2.7 ms more (ScanScene::Build: ~6.3 ms a scan at one thread).
void MeshScan(const LinkFrame& frame, const ScanMeshOptions& options, ScanMesh* mesh) {
  const auto& pts = frame.points;
  const size_t n = pts.size();
  BuildScratch& s = Scratch();
  for (auto* v : {&s.az, &s.step, &s.range, &s.slope, &s.rel}) v->resize(n);
  s.usable.resize(n);
  // Raw pointers: the byte stores to `usable` could alias the vectors' own pointers, which the
  // loops would then reload at every point.
  float* const az = s.az.data();
  float* const step = s.step.data();
  float* const range = s.range.data();
  float* const slope = s.slope.data();
  float* const rel = s.rel.data();
  uint8_t* const usable = s.usable.data();
  const int32_t* const patch = frame.patch_of_point.data();
  ScanPolar(pts, az, range, slope);  // std::atan2, RangeOf and SlopeOf, a vector at a time
  AzimuthSteps(s.az, &s.step);
  const std::vector<uint32_t> rings = RingsFromSteps(s.az, s.step);
  mesh->num_rings = rings.size() - 1;

  s.patch_az.clear();
  float slope_lo = kInf, slope_hi = -kInf;
  for (size_t k = 0; k < n; ++k) {
    if (patch[k] < 0) continue;
    s.patch_az.push_back(az[k]);
    const float t = CoverSlope(pts[k], slope[k]);
    slope_lo = std::min(slope_lo, t);
    slope_hi = std::max(slope_hi, t);
  }
  const MeshRegion region =
      RegionOfPatchPoints(s.patch_az, slope_lo, slope_hi, options, &s.gap_buckets);
  SetCoreRegion(region, options, mesh);
  // Per point, once: its azimuth about the centre; may it be a triangle's vertex (in the
  // sector, beyond min_range_m)?
  // The usable points, in point order, are the mesh's vertices.
  const float centre = region.centre, half = region.half, min_range = options.min_range_m;
  s.vertex_of_point.resize(n);
  int32_t* const vertex = s.vertex_of_point.data();
  mesh->vertex_points.clear();
  for (size_t k = 0; k < n; ++k) {
    rel[k] = WrapPi(az[k] - centre);
    usable[k] = range[k] >= min_range && (half >= kPi || std::abs(rel[k]) <= half);
    vertex[k] = usable[k] ? int32_t(mesh->vertex_points.size()) : -1;
    if (usable[k]) mesh->vertex_points.push_back(uint32_t(k));
  }
  const size_t num_usable = mesh->vertex_points.size();
  // Each triangle steps past one usable point of ring A or B, and a point is in two rings'
  // zippings: at most 2 triangles a usable point.
  std::vector<uint32_t>& tris = mesh->triangles;
  std::vector<uint32_t>& core = mesh->core_triangles;
  const bool has_core = mesh->has_core;
  tris.clear();
  tris.reserve(6 * num_usable + 6);
  core.clear();
  if (has_core) core.reserve(6 * num_usable + 6);
  const auto try_triangle = [&](uint32_t a, uint32_t b, uint32_t c) {
    if (!(usable[a] & usable[b] & usable[c])) return;
    if (!EdgesWithinLimit(pts, a, b, c, range[a], range[b], range[c], options)) return;
    // One push_back a vertex: insert({a, b, c}) goes through a stack array whose 4-byte
    // stores the 8-byte copy loads back (a store-forwarding stall, a quarter of the zipping).
    const uint32_t va = uint32_t(vertex[a]), vb = uint32_t(vertex[b]), vc = uint32_t(vertex[c]);
    tris.push_back(va);
    tris.push_back(vb);
    tris.push_back(vc);
    const float rel3[3] = {rel[a], rel[b], rel[c]};
    const float slope3[3] = {slope[a], slope[b], slope[c]};
    if (has_core && MayMeetCore(rel3, slope3, *mesh)) {
      core.push_back(va);
      core.push_back(vb);
      core.push_back(vc);
    }
  };
  // Azimuth progress of ring [begin, end) unwrapped from `ref` in turning direction `dir`.
  const auto progress = [&](uint32_t begin, uint32_t end, float ref, float dir,
                            std::vector<float>* t) {
    t->resize(end - begin);
    float* const out = t->data();
    float acc = dir * WrapPi(az[begin] - ref);
    out[0] = acc;
    for (uint32_t k = begin + 1; k < end; ++k) out[k - begin] = acc += dir * step[k];
  };
  for (size_t r = 0; r + 2 < rings.size(); ++r) {
    const uint32_t a0 = rings[r], a1 = rings[r + 1], b0 = rings[r + 1], b1 = rings[r + 2];
    if (a1 - a0 < 2 || b1 - b0 < 2) continue;
    // Turning direction of ring A from its unwrapped travel.
    float travel = 0.0f;
    for (uint32_t k = a0 + 1; k < a1; ++k) travel += step[k];
    const float dir = travel >= 0 ? 1.0f : -1.0f;
    progress(a0, a1, az[a0], dir, &s.ta);
    progress(b0, b1, az[a0], dir, &s.tb);
    ZipRingPair(a0, s.ta, b0, s.tb, try_triangle);
  }
}

ScanMesh MeshScanRef(const LinkFrame& frame, const ScanMeshOptions& options) {
  const auto& pts = frame.points;
  ScanMesh mesh;
  std::vector<float> az;
  Azimuths(pts, &az);
  const std::vector<uint32_t> rings = FindRings(pts);
  mesh.num_rings = rings.size() - 1;
  std::vector<float> patch_az;
  float slope_lo = kInf, slope_hi = -kInf;
  for (size_t k = 0; k < pts.size(); ++k) {
    if (frame.patch_of_point[k] < 0) continue;
    patch_az.push_back(az[k]);
    slope_lo = std::min(slope_lo, CoverSlope(pts[k], SlopeOf(pts[k])));
    slope_hi = std::max(slope_hi, CoverSlope(pts[k], SlopeOf(pts[k])));
  }
  std::vector<std::pair<float, float>> buckets;
  const MeshRegion region = RegionOfPatchPoints(patch_az, slope_lo, slope_hi, options, &buckets);
  SetCoreRegion(region, options, &mesh);
  auto usable = [&](uint32_t k) {
    return RangeOf(pts[k]) >= options.min_range_m &&
           (region.half >= kPi || std::abs(WrapPi(az[k] - region.centre)) <= region.half);
  };
  for (size_t r = 0; r + 2 < rings.size(); ++r) {
    const uint32_t a0 = rings[r], a1 = rings[r + 1], b0 = rings[r + 1], b1 = rings[r + 2];
    if (a1 - a0 < 2 || b1 - b0 < 2) continue;
    float travel = 0.0f;
    for (uint32_t k = a0 + 1; k < a1; ++k) travel += WrapPi(az[k] - az[k - 1]);
    const float dir = travel >= 0 ? 1.0f : -1.0f;
    std::vector<float> ta, tb;
    for (auto [begin, end, t] : {std::tuple{a0, a1, &ta}, std::tuple{b0, b1, &tb}}) {
      float acc = dir * WrapPi(az[begin] - az[a0]);
      for (uint32_t k = begin; k < end; ++k) {
        if (k > begin) acc += dir * WrapPi(az[k] - az[k - 1]);
        t->push_back(acc);
      }
    }
    ZipRingPair(a0, ta, b0, tb, [&](uint32_t a, uint32_t b, uint32_t c) {
      if (!usable(a) || !usable(b) || !usable(c)) return;
      if (!EdgesWithinLimit(pts, a, b, c, RangeOf(pts[a]), RangeOf(pts[b]), RangeOf(pts[c]),
                            options)) {
        return;
      }
      mesh.triangles.insert(mesh.triangles.end(), {a, b, c});
    });
  }
  if (!mesh.has_core) return mesh;
  for (size_t k = 0; k < mesh.triangles.size(); k += 3) {
    const uint32_t* v = &mesh.triangles[k];
    float rel[3], slope[3];
    for (int c = 0; c < 3; ++c) {
      rel[c] = WrapPi(az[v[c]] - mesh.centre);
      slope[c] = SlopeOf(pts[v[c]]);
    }
    if (MayMeetCore(rel, slope, mesh)) mesh.core_triangles.insert(mesh.core_triangles.end(), v, v + 3);
  }
  return mesh;
}

}  // namespace internal

std::vector<uint32_t> FindRings(std::span<const io::LidarPoint> points) {
  std::vector<float> az, steps;
  Azimuths(points, &az);
  AzimuthSteps(az, &steps);
  return RingsFromSteps(az, steps);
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

  internal::ScanMesh mesh;
  internal::MeshScan(frame, options, &mesh);
  out->num_rings_ = mesh.num_rings;
  out->core_everywhere_ =
      !mesh.has_core || mesh.core_triangles.size() == mesh.triangles.size();
  if (!out->core_everywhere_) {
    out->core_cos_half_ = mesh.core_half < kPi ? std::cos(mesh.core_half) : -2.0f;
    out->core_dir_x_ = std::cos(mesh.centre);
    out->core_dir_y_ = std::sin(mesh.centre);
    out->core_slope_lo_ = mesh.slope_lo;
    out->core_slope_hi_ = mesh.slope_hi;
  }

  // Only the usable points (the sector holds about a third of the scan) go to Embree, in a
  // buffer the scene owns and shares with Embree instead of copying it. (Which points the
  // vertex buffer holds and in what order does not matter to Embree's hits: its leaves and
  // Morton codes are made from each triangle's three vertex positions, in the triangle's
  // order; points no triangle uses are never read.)
  out->vertices_.resize(mesh.vertex_points.size());
  out->vertex_patch_.resize(mesh.vertex_points.size());
  for (size_t v = 0; v < mesh.vertex_points.size(); ++v) {
    out->vertices_[v] = pts[mesh.vertex_points[v]];
    out->vertex_patch_[v] = frame.patch_of_point[mesh.vertex_points[v]];
  }
  if (out->core_everywhere_) {
    out->core_.indices = std::move(mesh.triangles);  // one mesh, cast against for every ray
  } else {
    out->core_.indices = std::move(mesh.core_triangles);
    out->full_.indices = std::move(mesh.triangles);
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
  return (core_everywhere_ ? core_ : full_).indices.size() / 3;
}

ScanScene::Hit ScanScene::HitOf(const Mesh& mesh, unsigned prim, float u, float v,
                                float tfar) const {
  Hit hit;
  hit.hit = true;
  hit.distance_m = tfar;
  // Barycentric weights (1-u-v, u, v) of vertices 0, 1, 2: take the nearest vertex's patch.
  const float w0 = 1.0f - u - v;
  const int corner = (w0 >= u && w0 >= v) ? 0 : (u >= v ? 1 : 2);
  hit.patch = vertex_patch_[mesh.indices[size_t(prim) * 3 + corner]];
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
