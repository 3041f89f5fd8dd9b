// engine/synth/camera.h
// The synthetic colour camera (issue 3): a pinhole with KITTI-like intrinsics ray-traced through
// Embree, lit by sun (with shadow rays) and sky, with exposure changes and sensor noise; it also
// writes the exact per-pixel paper7 class (the image_2_labels ground truth).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>

#include "engine/synth/ray_scene.h"

namespace ul::synth {

/// Pinhole intrinsics; pixel (u, v) covers [u, u+1) x [v, v+1), its ray goes through its centre.
struct CameraIntrinsics {
  int width = 1241;
  int height = 376;
  double fx = 718.856, fy = 718.856;  ///< pixels
  double cx = 607.1928, cy = 185.2157;
};

/// KITTI's intrinsics (sequence 00) scaled to width x height (square pixels, centre kept
/// proportionally): the default 1241 x 376 gives KITTI's numbers exactly.
CameraIntrinsics KittiLikeIntrinsics(int width, int height);

/// Illumination of one frame.
struct Lighting {
  Eigen::Vector3f sun_dir{0.3f, 0.4f, 0.8f};     ///< unit, world, towards the sun
  Eigen::Vector3f sun_rgb{2.4f, 2.25f, 2.0f};    ///< linear radiance scale
  Eigen::Vector3f sky_rgb{0.42f, 0.5f, 0.65f};   ///< ambient from the sky dome
  Eigen::Vector3f zenith_rgb{0.25f, 0.42f, 0.78f};
  Eigen::Vector3f horizon_rgb{0.72f, 0.78f, 0.86f};
  float exposure = 1.0f;                         ///< multiplies radiance before tone mapping
};

struct CameraImage {
  cv::Mat bgr;     ///< CV_8UC3
  cv::Mat labels;  ///< CV_8UC1, paper7 raw id per pixel (0 = sky)
};

/// Renders the view of a camera at `T_world_cam` (camera axes: x right, y down, z forward).
/// Pure function of its inputs; `noise_seed` drives the sensor noise. Thread-safe.
CameraImage RenderCamera(const SceneView& view, const CameraIntrinsics& K, const Eigen::Matrix4d& T_world_cam,
                         const Lighting& light, uint64_t noise_seed);

}  // namespace ul::synth
