// engine/synth/lidar.h
// The synthetic rotating multi-beam lidar (issue 3), by default like KITTI's HDL-64E: 64 beams
// from +2 to -24.8 deg, range noise, dropouts, maximum range, reflectance from the material.
// Points come ring by ring (top beam first), each ring in increasing azimuth from -180 deg (behind)
// counter-clockwise, as in KITTI files, so consumers can rebuild the scan's range image / mesh.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "engine/io/kitti.h"
#include "engine/synth/ray_scene.h"

namespace ul::synth {

struct LidarConfig {
  int beams = 64;
  double fov_up_deg = 2.0;
  double fov_down_deg = -24.8;
  /// 0.17 deg: the HDL-64E's step at 10 Hz (its 0.09 deg is at 5 Hz); gives KITTI's ~120k points.
  double azimuth_step_deg = 0.17;
  double max_range_m = 100.0;
  double min_range_m = 1.0;
  double range_noise_m = 0.015;   ///< standard deviation
  double dropout = 0.015;         ///< base probability that a return is lost
};

/// LidarScan::column holds a column in 16 bits.
inline constexpr int kMaxAzimuthColumns = 65536;
/// Number of azimuth columns of a revolution: round(360 / azimuth_step_deg), clamped to
/// 1..kMaxAzimuthColumns (1 for a step that is not a positive number).
int AzimuthColumns(const LidarConfig& config);

/// Unit direction (lidar frame: x forward, y left, z up) of beam `ring` (0 = top) at column `col`.
Eigen::Vector3f LidarRayDirection(const LidarConfig& config, int ring, int col);

struct LidarScan {
  std::vector<io::LidarPoint> points;  ///< lidar frame, metres; reflectance 0..1
  std::vector<uint32_t> labels;        ///< paper7 raw id of the primitive the ray hit
  std::vector<uint16_t> ring;          ///< beam of each point (not written to files)
  std::vector<uint16_t> column;        ///< azimuth column of each point (not written)
  std::vector<RayHit> hits;            ///< what each point's ray hit (for tests; not written)
};

/// Scans the scene from `T_world_lidar`. Pure function of its inputs (`seed` drives noise and
/// dropouts). Thread-safe.
LidarScan ScanLidar(const SceneView& view, const LidarConfig& config, const Eigen::Matrix4d& T_world_lidar,
                    uint64_t seed);

}  // namespace ul::synth
