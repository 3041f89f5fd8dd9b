// engine/mrf/temporal_links.h
// Temporal edges of the spatio-temporal MRF (paper Sect. 6.1, SPEC section 5): frame i's laser
// points are moved into frame i-d by odometry and cast with Embree against a triangle mesh of
// frame i-d's scan; patches sharing more than 20% of the smaller patch's points are linked.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "engine/io/kitti.h"
#include "engine/status.h"

namespace ul::mrf {

/// One frame's scan as temporal linking needs it. The spans must outlive the call they are
/// passed to (ScanScene copies what it keeps).
struct LinkFrame {
  /// Lidar frame, in file order: ring by ring (one laser after the other), each ring in azimuth
  /// order, as KITTI HDL-64 scans and the synthetic city store them.
  std::span<const io::LidarPoint> points;
  std::span<const int32_t> patch_of_point;  ///< patch id per point, -1 for points in no patch
  Eigen::Matrix4d T_world_cam0 = Eigen::Matrix4d::Identity();  ///< poses.txt row
  Eigen::Matrix4d T_cam0_lidar = Eigen::Matrix4d::Identity();  ///< Calibration::T_cam0_lidar
};

/// Ring boundaries of a ring-ordered scan: ring r is points [start[r], start[r+1]). Rings are
/// rebuilt from azimuth wrap-around: the sensor turns one way (the sign of most consecutive
/// azimuth steps), a ring ends where the azimuth jumps by more than pi against that way (the
/// laser's next ring starting over at the back), and a ring also ends where the azimuth
/// travelled since its start exceeds 2 pi. Returns {0, n} for scans under 2 points.
std::vector<uint32_t> FindRings(std::span<const io::LidarPoint> points);

namespace internal {
struct AzimuthGap {
  float gap = 0.0f;      ///< radians
  float gap_end = 0.0f;  ///< the azimuth that ends it
};
/// The largest circular gap between the azimuths `az` (in (-pi, pi], not empty), as scanning the
/// sorted values gives it (LargestAzimuthGapRef): the wrap-around gap (front + 2 pi - back)
/// unless a gap between neighbours in ascending order is strictly larger, the first such on
/// ties. O(n); `buckets` is scratch.
AzimuthGap LargestAzimuthGap(std::span<const float> az,
                             std::vector<std::pair<float, float>>* buckets);
AzimuthGap LargestAzimuthGapRef(std::span<const float> az);
/// For tests of the out-of-memory paths: while `fail` is true, every allocation of the
/// process's Embree device is refused (its memory monitor returns false), so scene builds fail
/// as they do when memory runs out. Not for use while other threads build scenes.
void SetEmbreeAllocationsFailForTesting(bool fail);
}  // namespace internal

struct ScanMeshOptions {
  /// A triangle is dropped when an edge is longer than max(max_edge_m, max_edge_rel * the
  /// nearer vertex's range): depth discontinuities are not surfaces, while ground rings spread
  /// with range.
  float max_edge_m = 0.5f;
  float max_edge_rel = 0.15f;
  float min_range_m = 1.0f;  ///< points nearer the sensor (the vehicle itself) form no triangles
  /// Only the azimuth sector covered by the frame's own patch points, widened by this margin
  /// on each side, is meshed: later frames' patch points fall there, and the camera sees about
  /// a quarter of a KITTI scan. Negative: mesh the whole scan.
  float sector_margin_rad = 0.35f;
  /// Rays are cast against the part of that mesh that directions near the frame's own patch
  /// points can meet: within core_margin_rad of their azimuth sector and core_slope_margin of
  /// their range of slopes (z over horizontal range); the camera sees a band of the lidar's
  /// rings and later frames' points fall near it. The hits are the whole mesh's; a ray outside
  /// the core is cast against the whole mesh, which is then built (once, on first need).
  /// Negative core_margin_rad: one mesh, built at once.
  float core_margin_rad = 0.05f;
  float core_slope_margin = 0.02f;
};

namespace internal {
/// A scan's triangles before Embree sees them (3 vertex indices a triangle, in the order the
/// ring zipping makes them), and the core region they were filtered by (ScanMeshOptions).
struct ScanMesh {
  /// Point index of each vertex (MeshScan: the points that may be vertices, ascending); empty:
  /// the vertices are the points (MeshScanRef).
  std::vector<uint32_t> vertex_points;
  std::vector<uint32_t> triangles;       ///< the whole mesh
  std::vector<uint32_t> core_triangles;  ///< those that may meet the core, in the same order
  size_t num_rings = 0;
  bool has_core = false;  ///< core_triangles filled (else no core: the whole mesh is cast at)
  float centre = 0.0f;    ///< azimuth of the meshed sector's centre
  float core_half = 0.0f;  ///< the core: azimuths within core_half of centre ...
  float slope_lo = 0.0f, slope_hi = 0.0f;  ///< ... and slopes z / rho in [slope_lo, slope_hi]
};
/// The scan mesh of ScanScene::Build, fast: each point's azimuth, range, slope and azimuth
/// step computed once, triangles filtered into the core as they are made. `frame` must have
/// been validated (sizes, finite points). Output vectors are overwritten.
void MeshScan(const LinkFrame& frame, const ScanMeshOptions& options, ScanMesh* mesh);
/// The plain version MeshScan must equal exactly (same triangles of the same points in the same
/// order, triangles indexing the points themselves): every quantity
/// recomputed where it is used, the core filter a pass of its own.
ScanMesh MeshScanRef(const LinkFrame& frame, const ScanMeshOptions& options);
}  // namespace internal

/// The Embree scene of one frame's scan: triangles between neighbouring rings and azimuth
/// steps over the points that may be vertices (in the meshed sector, beyond min_range_m), each
/// vertex carrying its point's patch id. Built once per frame and shared (via
/// shared_ptr) by every window that uses the frame as the earlier frame. Cast() is thread-safe.
/// The whole mesh, when it differs from the core, is built on the first cast that needs it; if
/// Embree fails then (out of memory), that cast and every later one that needs it return the
/// same kInternal Status (casts inside the core keep working).
class ScanScene {
 public:
  /// kInvalidArgument if patch_of_point's size differs from points' or a point is not finite;
  /// kInternal naming Embree's error if Embree fails.
  static Result<std::shared_ptr<const ScanScene>> Build(const LinkFrame& frame,
                                                        const ScanMeshOptions& options = {});
  ~ScanScene();
  ScanScene(const ScanScene&) = delete;
  ScanScene& operator=(const ScanScene&) = delete;

  /// Triangles of the whole mesh, and of its core (what Build hands to Embree at once).
  size_t num_triangles() const;
  size_t num_core_triangles() const { return core_.indices.size() / 3; }
  /// The points that may be vertices (some of them in no triangle).
  size_t num_vertices() const { return vertices_.size(); }
  /// Whether a ray in `direction` is cast against the core mesh alone.
  bool InCore(const Eigen::Vector3f& direction) const;
  /// Whether the whole mesh has an Embree scene (always when the core is all of it). For tests:
  /// not synchronised with a first build running in another thread.
  bool full_mesh_built() const;
  size_t num_rings() const { return num_rings_; }
  /// Points of patch p in this frame (0 for unknown ids).
  int32_t patch_size(int32_t p) const;
  const Eigen::Matrix4d& T_world_lidar() const { return T_world_lidar_; }

  struct Hit {
    bool hit = false;
    float distance_m = 0.0f;  ///< along the ray, from the sensor
    int32_t patch = -1;       ///< patch of the hit triangle's vertex nearest the hit point
  };
  /// First surface along the ray from the sensor origin in `direction` (unit, lidar frame of
  /// this scan) up to max_distance_m. kInternal naming Embree's error when the ray needs the
  /// whole mesh and Embree cannot build it.
  Result<Hit> Cast(const Eigen::Vector3f& direction, float max_distance_m) const;
  /// Cast for n <= 16 rays at once (one rtcIntersect16 packet): hits[l] for directions[l].
  /// Neighbouring points of a scan give coherent rays, which a packet traverses together.
  /// Returns how many of the rays were outside the core; the errors of Cast (then `hits` is
  /// unspecified).
  Result<int> CastPacket(const Eigen::Vector3f* directions, const float* max_distance_m, int n,
                         Hit* hits) const;

 private:
  struct Mesh {
    void* scene = nullptr;          // RTCScene
    std::vector<uint32_t> indices;  // 3 per triangle, into vertices_ (Embree's shared buffer)
  };
  ScanScene() = default;
  /// `what` names the mesh in error messages.
  Status MakeEmbreeScene(Mesh* mesh, const std::string& what) const;
  /// The whole mesh, its Embree scene built on the first call (thread-safe), or why it could
  /// not be.
  Result<const Mesh*> FullMesh() const;
  Hit HitOf(const Mesh& mesh, unsigned prim, float u, float v, float tfar) const;
  std::vector<io::LidarPoint> vertices_;  // the triangles' vertices (x, y, z; 16-byte stride)
  std::vector<int32_t> vertex_patch_;     // patch of each vertex (-1: none)
  Mesh core_;
  mutable Mesh full_;  // its scene built on first need (unless core_everywhere_)
  mutable std::once_flag full_once_;
  mutable Status full_status_;  // of that build; written once, under full_once_
  bool core_everywhere_ = true;  // core_ is the whole mesh
  // The core: unit azimuth direction, cos of its half-width (-2: all azimuths), slope range.
  float core_dir_x_ = 1.0f, core_dir_y_ = 0.0f, core_cos_half_ = -2.0f;
  float core_slope_lo_ = 0.0f, core_slope_hi_ = 0.0f;
  std::vector<int32_t> patch_size_;
  size_t num_rings_ = 0;
  Eigen::Matrix4d T_world_lidar_ = Eigen::Matrix4d::Identity();
};

struct TemporalLinkOptions {
  /// A ray that hits within max(range_tolerance_m, range_tolerance_rel * range) of the moved
  /// point's range lands on the hit patch; one that hits nearer is occluded.
  float range_tolerance_m = 0.3f;
  float range_tolerance_rel = 0.02f;
  float min_shared_fraction = 0.2f;  ///< paper: > 20% of the smaller patch's points
};

/// A temporal edge between patch `earlier` of frame i-d and patch `later` of frame i.
struct PatchLink {
  int32_t earlier = -1;
  int32_t later = -1;
  int32_t shared_points = 0;  ///< points of `later` that landed on `earlier`
};

struct LinkStats {
  size_t rays = 0;      ///< points of frame i in a patch that were cast
  size_t landed = 0;    ///< hit a surface within tolerance
  size_t occluded = 0;  ///< hit something nearer: hidden from frame i-d
  size_t missed = 0;    ///< no surface (outside the earlier mesh)
  size_t outside_core = 0;  ///< cast against the earlier scan's whole mesh (ScanMeshOptions)
};

/// Links the patches of `later` (frame i) to those of the scene of frame i-d: each patch point
/// goes lidar_i -> cam0_i -> world -> cam0_{i-d} -> lidar_{i-d} and is cast from frame i-d's
/// sensor. Links sorted by (earlier, later). kInvalidArgument on size mismatches or non-finite
/// poses; kInternal when a cast needs the earlier scan's whole mesh and Embree cannot build it.
Result<std::vector<PatchLink>> LinkPatches(const ScanScene& earlier, const LinkFrame& later,
                                           const TemporalLinkOptions& options = {},
                                           LinkStats* stats = nullptr);

/// Scenes by frame index, so a frame's mesh is built once however many windows use it. Keeps
/// the `capacity` most recently used. Thread-safe.
class ScanSceneCache {
 public:
  explicit ScanSceneCache(size_t capacity = 4) : capacity_(capacity) {}
  /// The cached scene of `frame_index`, or Build(frame) stored under it.
  Result<std::shared_ptr<const ScanScene>> Get(size_t frame_index, const LinkFrame& frame,
                                               const ScanMeshOptions& options = {});
  size_t builds() const { return builds_; }

 private:
  size_t capacity_;
  size_t builds_ = 0;
  uint64_t tick_ = 0;
  std::mutex mu_;
  std::map<size_t, std::pair<uint64_t, std::shared_ptr<const ScanScene>>> scenes_;
};

}  // namespace ul::mrf
