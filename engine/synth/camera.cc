// engine/synth/camera.cc
// Tile-wise ray tracing: 4x4 pixel tiles map onto one 16-ray Embree packet (coherent rays), then
// one 16-ray shadow packet towards the sun; shading is Lambert sun + hemispherical sky.
#include "engine/synth/camera.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "engine/synth/random.h"

namespace ul::synth {
namespace {

// Linear radiance -> 8-bit display value (gamma 2.2, hard clip), sampled finely enough that the
// table step is below one grey level.
struct ToneCurve {
  static constexpr int kSize = 4096;
  static constexpr float kMax = 1.6f;
  std::array<float, kSize> table;
  ToneCurve() {
    for (int i = 0; i < kSize; ++i) {
      const float x = kMax * static_cast<float>(i) / (kSize - 1);
      table[i] = 255.0f * std::pow(std::min(1.0f, x), 1.0f / 2.2f);
    }
  }
  float operator()(float x) const {
    const int i = static_cast<int>(std::clamp(x, 0.0f, kMax) * ((kSize - 1) / kMax));
    return table[i];
  }
};

const ToneCurve& Tone() {
  static const ToneCurve curve;
  return curve;
}

Eigen::Vector3f SkyColour(const Lighting& light, const Eigen::Vector3f& dir) {
  const float up = std::clamp(dir.z() * 3.0f, 0.0f, 1.0f);
  Eigen::Vector3f c = light.horizon_rgb + (light.zenith_rgb - light.horizon_rgb) * up;
  float g = std::max(0.0f, dir.dot(light.sun_dir));
  g *= g;
  g *= g;
  g *= g;  // ^8: a soft glow around the sun
  return c + Eigen::Vector3f(0.5f, 0.45f, 0.35f) * g;
}

}  // namespace

CameraIntrinsics KittiLikeIntrinsics(int width, int height) {
  CameraIntrinsics K;
  const double sx = width / 1241.0, sy = height / 376.0;
  K.width = width;
  K.height = height;
  K.fx = K.fy = 718.856 * sx;
  K.cx = 607.1928 * sx;
  K.cy = 185.2157 * sy;
  return K;
}

CameraImage RenderCamera(const SceneView& view, const CameraIntrinsics& K, const Eigen::Matrix4d& T_world_cam,
                         const Lighting& light, uint64_t noise_seed) {
  CameraImage out;
  out.bgr.create(K.height, K.width, CV_8UC3);
  out.labels.create(K.height, K.width, CV_8UC1);
  const Eigen::Matrix3f R = T_world_cam.block<3, 3>(0, 0).cast<float>();
  const Eigen::Vector3f origin = T_world_cam.block<3, 1>(0, 3).cast<float>();
  const ToneCurve& tone = Tone();
  const float inv_fx = static_cast<float>(1.0 / K.fx), inv_fy = static_cast<float>(1.0 / K.fy);
  const float cx = static_cast<float>(K.cx), cy = static_cast<float>(K.cy);
  const float half_diag2 = 0.25f * static_cast<float>(K.width * K.width + K.height * K.height);
  const auto& materials = *view.materials;

  RayPacket16 packet;
  alignas(64) RTCRay16 shadow;
  alignas(64) int shadow_valid[16];
  bool occluded[16];
  std::array<RayHit, 16> hits;
  std::array<Eigen::Vector3f, 16> dirs;
  for (int ty = 0; ty < K.height; ty += 4) {
    for (int tx = 0; tx < K.width; tx += 4) {
      for (int i = 0; i < 16; ++i) {
        const int u = tx + (i & 3), v = ty + (i >> 2);
        const Eigen::Vector3f d_cam((u + 0.5f - cx) * inv_fx, (v + 0.5f - cy) * inv_fy, 1.0f);
        dirs[i] = (R * d_cam).normalized();
        SetRay(&packet, i, origin, dirs[i], std::numeric_limits<float>::infinity());
        if (u >= K.width || v >= K.height) packet.valid[i] = 0;
      }
      Intersect16(view, &packet);
      for (int i = 0; i < 16; ++i) {
        hits[i] = HitOf(view, packet, i);
        shadow_valid[i] = 0;
        if (!hits[i].hit || hits[i].normal.dot(light.sun_dir) <= 0.0f) continue;
        const Eigen::Vector3f p = origin + dirs[i] * hits[i].t + hits[i].normal * 0.01f;
        shadow.org_x[i] = p.x();
        shadow.org_y[i] = p.y();
        shadow.org_z[i] = p.z();
        shadow.dir_x[i] = light.sun_dir.x();
        shadow.dir_y[i] = light.sun_dir.y();
        shadow.dir_z[i] = light.sun_dir.z();
        shadow.tnear[i] = 0.0f;
        shadow.tfar[i] = 1000.0f;
        shadow.time[i] = 0.0f;
        shadow.mask[i] = 0xffffffffu;
        shadow.id[i] = static_cast<unsigned>(i);
        shadow.flags[i] = 0;
        shadow_valid[i] = -1;
      }
      Occluded16(view, shadow_valid, &shadow, occluded);
      for (int i = 0; i < 16; ++i) {
        if (packet.valid[i] == 0) continue;
        const int u = tx + (i & 3), v = ty + (i >> 2);
        Eigen::Vector3f radiance;
        uint8_t label = kNothing;
        if (hits[i].hit) {
          const Material& m = materials[hits[i].material];
          label = m.label;
          const Eigen::Vector3f& n = hits[i].normal;
          const Eigen::Vector3f p = origin + dirs[i] * hits[i].t;
          const Eigen::Vector3f albedo = Albedo(m, p, n);
          const float sun = (shadow_valid[i] != 0 && !occluded[i]) ? n.dot(light.sun_dir) : 0.0f;
          const Eigen::Vector3f irradiance = light.sky_rgb * (0.55f + 0.45f * n.z()) + light.sun_rgb * sun;
          radiance = albedo.cwiseProduct(irradiance);
          // Distance haze keeps far facades from looking pasted on.
          const float haze = 1.0f - std::exp(-hits[i].t * 0.0015f);
          radiance += (light.horizon_rgb - radiance) * haze;
        } else {
          radiance = SkyColour(light, dirs[i]);
        }
        const float du = u + 0.5f - 0.5f * K.width, dv = v + 0.5f - 0.5f * K.height;
        const float vignette = 1.0f - 0.22f * (du * du + dv * dv) / half_diag2;
        radiance *= light.exposure * vignette;
        // Sensor noise: three uniform draws of +-3 grey levels from one hash per pixel.
        const uint64_t h = Mix64(noise_seed ^ (static_cast<uint64_t>(v) * 0x1f1f1f1fULL + static_cast<uint64_t>(u)));
        auto noise = [&](int c) { return 6.0f * (static_cast<float>((h >> (21 * c)) & 0x1fffff) * (1.0f / 2097152.0f) - 0.5f); };
        uint8_t* px = out.bgr.ptr<uint8_t>(v) + 3 * u;
        px[0] = static_cast<uint8_t>(std::clamp(tone(radiance.z()) + noise(0) + 0.5f, 0.0f, 255.0f));
        px[1] = static_cast<uint8_t>(std::clamp(tone(radiance.y()) + noise(1) + 0.5f, 0.0f, 255.0f));
        px[2] = static_cast<uint8_t>(std::clamp(tone(radiance.x()) + noise(2) + 0.5f, 0.0f, 255.0f));
        out.labels.at<uint8_t>(v, u) = label;
      }
    }
  }
  return out;
}

}  // namespace ul::synth
