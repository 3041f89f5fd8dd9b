// engine/frontend/frontend.cc
// Runs the four front end stages of SPEC section 2 in order for one scene and times each.
#include "engine/frontend/frontend.h"

#include <chrono>
#include <string>

namespace ul::frontend {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

Eigen::Vector3f VerticalAxisCam0(const io::Calibration& calib) {
  const Eigen::Vector3d up = calib.T_cam0_lidar.block<3, 3>(0, 0) * Eigen::Vector3d::UnitZ();
  const double len = up.norm();
  if (!(len > 1e-9) || !up.allFinite()) return Eigen::Vector3f(0, -1, 0);
  return (up / len).cast<float>();
}

Result<FrontendResult> RunFrontend(const cv::Mat& bgr, const io::CameraView& view,
                                   const Eigen::Vector3f& up_cam0, const FrontendConfig& config) {
  if (bgr.empty() || bgr.type() != CV_8UC3 || bgr.cols < kWindow || bgr.rows < kWindow) {
    return Status(ErrorCode::kInvalidArgument,
                  "RunFrontend: the image is " + std::to_string(bgr.cols) + "x" +
                      std::to_string(bgr.rows) + " of OpenCV type " + std::to_string(bgr.type()) +
                      "; expected CV_8UC3 (BGR) of at least 15x15");
  }
  const size_t n = view.size();
  if (view.pixel.size() != n || view.xyz_cam0.size() != n || view.depth_m.size() != n) {
    return Status(ErrorCode::kInvalidArgument, "RunFrontend: the CameraView's arrays differ in length");
  }
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2f& px = view.pixel[i];
    if (!(px.x() >= 0.0f && px.y() >= 0.0f && px.x() < static_cast<float>(bgr.cols) &&
          px.y() < static_cast<float>(bgr.rows))) {
      return Status(ErrorCode::kInvalidArgument,
                    "RunFrontend: view point " + std::to_string(i) + " projects to (" +
                        std::to_string(px.x()) + ", " + std::to_string(px.y()) + "), outside the " +
                        std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                        " image (was the view projected for another image size?)");
    }
  }
  FrontendResult out;
  out.up_cam0 = up_cam0;

  auto t0 = std::chrono::steady_clock::now();
  UL_ASSIGN_OR_RETURN(out.superpixels, ComputeSuperpixels(bgr, config.superpixels));
  out.timings.superpixels_ms = MsSince(t0);

  t0 = std::chrono::steady_clock::now();
  UL_ASSIGN_OR_RETURN(out.planes, SegmentPlanes(view.xyz_cam0, config.planes));
  out.timings.planes_ms = MsSince(t0);

  t0 = std::chrono::steady_clock::now();
  UL_ASSIGN_OR_RETURN(out.patches, BuildPatches(out.superpixels, view.pixel, view.xyz_cam0,
                                                out.planes.segment, config.patches));
  out.timings.patches_ms = MsSince(t0);

  t0 = std::chrono::steady_clock::now();
  std::vector<Eigen::Vector2f> px;
  std::vector<Eigen::Vector3f> normals;
  for (size_t i = 0; i < n; ++i) {
    if (out.patches.patch_of_point[i] < 0) continue;
    out.feature_point.push_back(static_cast<uint32_t>(i));
    px.push_back(view.pixel[i]);
    normals.push_back(out.planes.normal[i]);
  }
  UL_ASSIGN_OR_RETURN(out.features, ComputePointFeatures(bgr, px, normals, up_cam0));
  out.timings.features_ms = MsSince(t0);
  return out;
}

Result<FrontendResult> RunFrontend(const io::Scene& scene, const FrontendConfig& config,
                                   io::CameraView* view_out) {
  // The projection (~0.5 ms a KITTI scene) is the first step of the lidar geometry, so it is
  // charged to the planes stage: the stage times then add up to the front end's total.
  const auto t0 = std::chrono::steady_clock::now();
  io::CameraView view = io::ProjectToCamera(scene.calib, scene.points, scene.image.cols, scene.image.rows);
  const double projection_ms = MsSince(t0);
  auto result = RunFrontend(scene.image, view, VerticalAxisCam0(scene.calib), config);
  if (result.ok()) result->timings.planes_ms += projection_ms;
  if (view_out != nullptr) *view_out = std::move(view);
  return result;
}

}  // namespace ul::frontend
