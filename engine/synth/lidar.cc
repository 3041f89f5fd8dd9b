// engine/synth/lidar.cc
// Casts each ring in 16-ray packets along azimuth; returns keep the ray's exact primitive class.
#include "engine/synth/lidar.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "engine/synth/random.h"

namespace ul::synth {

int AzimuthColumns(const LidarConfig& config) {
  // Clamped in double before rounding: a step of 0 or NaN (a LidarConfig not from
  // ValidateSynthOptions, which allows 0.01..10 deg: 36..36000 columns) would put an infinite or
  // NaN count through lround, whose result is then unspecified.
  const double columns = 360.0 / config.azimuth_step_deg;
  return static_cast<int>(std::lround(columns >= 1.0 ? std::min(columns, double(kMaxAzimuthColumns)) : 1.0));
}

Eigen::Vector3f LidarRayDirection(const LidarConfig& config, int ring, int col) {
  constexpr double kDeg = std::numbers::pi / 180.0;
  const double el = config.beams > 1
                        ? config.fov_up_deg - ring * (config.fov_up_deg - config.fov_down_deg) / (config.beams - 1)
                        : 0.5 * (config.fov_up_deg + config.fov_down_deg);
  const double az = -180.0 + (col + 0.5) * 360.0 / AzimuthColumns(config);
  return Eigen::Vector3d(std::cos(el * kDeg) * std::cos(az * kDeg), std::cos(el * kDeg) * std::sin(az * kDeg),
                         std::sin(el * kDeg))
      .cast<float>();
}

LidarScan ScanLidar(const SceneView& view, const LidarConfig& config, const Eigen::Matrix4d& T_world_lidar,
                    uint64_t seed) {
  LidarScan scan;
  const int cols = AzimuthColumns(config);
  const size_t expected = static_cast<size_t>(config.beams) * cols;
  scan.points.reserve(expected);
  scan.labels.reserve(expected);
  scan.ring.reserve(expected);
  scan.column.reserve(expected);
  scan.hits.reserve(expected);
  const Eigen::Matrix3f R = T_world_lidar.block<3, 3>(0, 0).cast<float>();
  const Eigen::Vector3f origin = T_world_lidar.block<3, 1>(0, 3).cast<float>();
  const auto& materials = *view.materials;
  const float max_range = static_cast<float>(config.max_range_m), min_range = static_cast<float>(config.min_range_m);
  RayPacket16 packet;
  Eigen::Vector3f local[16];
  for (int ring = 0; ring < config.beams; ++ring) {
    for (int c0 = 0; c0 < cols; c0 += 16) {
      for (int i = 0; i < 16; ++i) {
        const int col = std::min(c0 + i, cols - 1);
        local[i] = LidarRayDirection(config, ring, col);
        SetRay(&packet, i, origin, R * local[i], max_range);
        if (c0 + i >= cols) packet.valid[i] = 0;
      }
      Intersect16(view, &packet);
      for (int i = 0; i < 16; ++i) {
        const RayHit hit = HitOf(view, packet, i);
        if (!hit.hit) continue;
        const int col = c0 + i;
        const Material& m = materials[hit.material];
        const uint64_t h = HashCombine(seed, static_cast<uint64_t>(ring) * 65536u + static_cast<uint64_t>(col));
        const float cos_inc = std::abs(hit.normal.dot(R * local[i]));
        float p_drop = static_cast<float>(config.dropout) + m.dropout + 0.12f * (hit.t / max_range) * (hit.t / max_range);
        if (cos_inc < 0.1f) p_drop += 0.4f * (1.0f - cos_inc / 0.1f);
        if (ToUnit(h) < p_drop) continue;
        const float range = hit.t + static_cast<float>(config.range_noise_m) * HashNormal(Mix64(h ^ 0x5eedULL));
        if (range < min_range || range > max_range) continue;
        const float reflect = std::clamp(
            m.reflectance * (0.45f + 0.55f * cos_inc) + 0.03f * HashNormal(Mix64(h ^ 0xabcdULL)), 0.0f, 1.0f);
        const Eigen::Vector3f p = local[i] * range;
        scan.points.push_back({p.x(), p.y(), p.z(), reflect});
        scan.labels.push_back(m.label);
        scan.ring.push_back(static_cast<uint16_t>(ring));
        scan.column.push_back(static_cast<uint16_t>(col));
        scan.hits.push_back(hit);
      }
    }
  }
  return scan;
}

}  // namespace ul::synth
