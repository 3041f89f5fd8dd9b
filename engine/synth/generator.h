// engine/synth/generator.h
// `urbanlabel synth`: generates synthetic city drives in the KITTI odometry layout of SPEC
// section 1 (image_2, velodyne, labels, calib.txt, poses.txt, times.txt) plus per-pixel ground
// truth image_2_labels/<frame>.png (8-bit paper7 ids). Frames render in parallel with TBB; output
// is byte-identical for the same options whatever the thread count.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "engine/io/kitti.h"
#include "engine/status.h"
#include "engine/synth/camera.h"
#include "engine/synth/drive.h"
#include "engine/synth/lidar.h"
#include "engine/synth/ray_scene.h"
#include "engine/synth/world.h"

namespace ul::synth {

struct SynthOptions {
  int sequences = 1;              ///< 1..100, named 00, 01, ...
  int frames = 100;               ///< per sequence, 1..100000, one every 0.1 s
  uint64_t seed = 1;
  int width = 1241;               ///< image size, 16..8192
  int height = 376;
  int beams = 64;                 ///< lidar beams, 1..512
  double azimuth_step_deg = 0.17; ///< lidar column step, 0.01..10
  int threads = 0;                ///< 0: all cores
  double odometry_noise = 0.0;    ///< 0..1, see DriftingPoses; > 0 writes poses_true.txt as well
};

/// kInvalidArgument naming the option and its value when out of range.
Status ValidateSynthOptions(const SynthOptions& options);

inline constexpr double kFramePeriodS = 0.1;

/// Sensor mounting (KITTI-like): body frame on the ground under the lidar (x forward, y left,
/// z up), lidar 1.73 m up, camera 0 1.65 m up and 0.27 m ahead, camera 2 0.06 m left of camera 0.
struct Rig {
  CameraIntrinsics K;
  Eigen::Matrix4d T_body_lidar;
  Eigen::Matrix4d T_body_cam0;
  Eigen::Matrix4d T_cam0_cam2;                 ///< camera 2 centre in camera-0 coordinates
  std::array<Eigen::Matrix<double, 3, 4>, 4> P;  ///< P0..P3 (rectified, camera-0 coordinates)
  io::Calibration calibration() const;         ///< {P2, Tr = T_cam0_lidar}
};
Rig MakeRig(const SynthOptions& options);

/// One rendered frame.
struct SynthFrame {
  CameraImage image;
  LidarScan scan;
  Eigen::Matrix4d T_world_cam0;  ///< true pose in the city's world frame
};

/// One sequence: its city, Embree scene, drive and lighting. Render() is const and thread-safe.
class SynthSequence {
 public:
  static Result<std::unique_ptr<SynthSequence>> Create(const SynthOptions& options, int sequence_index,
                                                       std::shared_ptr<RayDevice> device);
  /// Renders frame `frame` (0-based). kInternal on an Embree failure.
  Result<SynthFrame> Render(int frame) const;
  /// poses.txt rows: world = camera 0 of frame 0 (KITTI convention), true poses.
  std::vector<Eigen::Matrix4d> KittiPoses() const;
  /// The frame's world view (static city + traffic at that instant); `traffic` receives the
  /// per-frame scene it points into.
  Result<SceneView> ViewAt(int frame, TriangleMesh* traffic_mesh, RayScene* traffic) const;
  Lighting LightingAt(int frame) const;

  const World& world() const { return world_; }
  const std::vector<BodyPose>& drive() const { return drive_; }
  const Rig& rig() const { return rig_; }
  const LidarConfig& lidar() const { return lidar_; }
  uint64_t seed() const { return seed_; }

 private:
  SynthSequence() = default;
  SynthOptions options_;
  uint64_t seed_ = 0;
  World world_;
  std::shared_ptr<RayDevice> device_;
  RayScene city_;
  std::vector<BodyPose> drive_;
  Rig rig_;
  LidarConfig lidar_;
  Lighting base_light_;
  double exposure_phase_ = 0.0;
};

/// Counts over everything written.
struct SynthSummary {
  std::array<uint64_t, kNumPaper7Ids> pixels_per_class{};
  std::array<uint64_t, kNumPaper7Ids> points_per_class{};
  size_t frames = 0;
  size_t points = 0;
};

/// Writes `options.sequences` sequences under `out/sequences/`, and a contact sheet to
/// `preview_png` when it is not empty. kInvalidArgument for bad options, kIoError naming the path
/// that cannot be written.
Result<SynthSummary> WriteSynthDataset(const std::filesystem::path& out, const SynthOptions& options,
                                       const std::filesystem::path& preview_png = {});

/// Encodes and writes one frame's four files into the sequence folder `seq_dir`.
Status WriteSynthFrame(const std::filesystem::path& seq_dir, int frame, const SynthFrame& data);

/// calib.txt text (P0..P3, Tr; KITTI format).
std::string CalibrationText(const Rig& rig);
/// poses.txt text: one 3x4 row-major matrix per line.
std::string PosesText(const std::vector<Eigen::Matrix4d>& poses);

}  // namespace ul::synth
