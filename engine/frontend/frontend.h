// engine/frontend/frontend.h
// The scene front end (SPEC section 2, steps 1-4) for one scene: superpixels, lidar planes,
// patches and their spatial graph, and the raw 35-d feature vector of every kept laser point.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "engine/frontend/features.h"
#include "engine/frontend/patches.h"
#include "engine/frontend/planes.h"
#include "engine/frontend/superpixels.h"
#include "engine/io/kitti.h"
#include "engine/status.h"

namespace ul::frontend {

struct FrontendConfig {
  SuperpixelConfig superpixels;
  PlaneConfig planes;
  PatchConfig patches;
};

/// Wall-clock per stage of the last run, milliseconds. planes_ms includes the lidar-to-camera
/// projection (io::ProjectToCamera) when RunFrontend(scene) projects the scan.
struct FrontendTimings {
  double superpixels_ms = 0, planes_ms = 0, patches_ms = 0, features_ms = 0;
  double total_ms() const { return superpixels_ms + planes_ms + patches_ms + features_ms; }
};

struct FrontendResult {
  Superpixels superpixels;  ///< label image (CV_32S) and adjacency
  /// Per in-view point (index into the CameraView): plane segment, normal (camera-0 frame),
  /// validity, inlier flag; and the segments.
  PlaneResult planes;
  /// Patches (point indices into the CameraView), their spatial edges, drop counts.
  PatchResult patches;
  /// Raw features, row-major, feature_point.size() rows of kFeatureDim (features.h layout).
  std::vector<float> features;
  /// Row r of `features` belongs to CameraView point feature_point[r]: the kept points (those in
  /// a patch), ascending.
  std::vector<uint32_t> feature_point;
  /// Vertical axis used for the cos(normal, vertical) feature, camera-0 frame (unit).
  Eigen::Vector3f up_cam0 = Eigen::Vector3f(0, -1, 0);
  FrontendTimings timings;
};

/// The vertical axis in camera-0 coordinates: the lidar's z axis rotated by Tr (KITTI mounts the
/// lidar upright, so this is "up" of the vehicle; close to -y of camera 0).
Eigen::Vector3f VerticalAxisCam0(const io::Calibration& calib);

/// Runs steps 1-4 on a BGR image and the CameraView of its scan (from io::ProjectToCamera at the
/// image's size). An empty view gives superpixels and empty planes/patches/features.
/// kInvalidArgument for an image smaller than 15x15 or not CV_8UC3, a view whose arrays differ in
/// length, a pixel outside the image (e.g. a view projected for another image size), a
/// non-unit `up_cam0`, or a bad config. Single-threaded; thread-safe.
Result<FrontendResult> RunFrontend(const cv::Mat& bgr, const io::CameraView& view,
                                   const Eigen::Vector3f& up_cam0, const FrontendConfig& config);

/// Projects the scene's points (ProjectToCamera) and runs RunFrontend with VerticalAxisCam0.
/// `view_out` (optional) receives the CameraView the result's point indices refer to.
Result<FrontendResult> RunFrontend(const io::Scene& scene, const FrontendConfig& config,
                                   io::CameraView* view_out = nullptr);

}  // namespace ul::frontend
