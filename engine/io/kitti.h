// engine/io/kitti.h
// Data layer (SPEC section 1): reads one frame of the KITTI odometry layout (image_2/<f>.png,
// velodyne/<f>.bin, labels/<f>.label, calib.txt, poses.txt, times.txt) and projects lidar points
// into the left colour camera (pixel = P2 * Tr * X). Sequence/Dataset enumeration: dataset.h.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "engine/status.h"

namespace ul::io {

/// One lidar return, lidar frame, metres; reflectance as stored (KITTI: 0..1).
struct LidarPoint {
  float x, y, z, reflectance;
};
static_assert(sizeof(LidarPoint) == 16, "KITTI .bin layout is 4 x float32");

/// Rectified KITTI calibration of one sequence.
struct Calibration {
  Eigen::Matrix<double, 3, 4> P2;  ///< left colour camera projection (rectified, cam0 coords)
  Eigen::Matrix4d T_cam0_lidar;    ///< Tr: lidar -> camera 0
};

/// One frame. Points are the finite returns of the scan in file order; `source_index[i]` is the
/// index of points[i] in the .bin file, so per-point outputs can be written at full length.
struct Scene {
  std::string sequence;                ///< "00"
  std::string frame;                   ///< "000123" (file stem)
  size_t frame_index = 0;              ///< line of poses.txt / times.txt
  cv::Mat image;                       ///< CV_8UC3, BGR; empty when loaded without the image
  std::vector<LidarPoint> points;      ///< finite points only
  std::vector<uint32_t> source_index;  ///< points[i] was point source_index[i] of the file
  size_t num_file_points = 0;          ///< points in the .bin, finite or not
  size_t nonfinite_dropped = 0;        ///< NaN/inf points dropped (counted, not fatal)
  std::vector<uint32_t> labels;        ///< raw uint32 label of points[i]; empty without labels
  Eigen::Matrix4d T_world_cam0 = Eigen::Matrix4d::Identity();  ///< poses.txt row
  Calibration calib;
  std::optional<double> time_s;        ///< times.txt row, when the sequence has times.txt
};

/// Which parts of a frame LoadScene reads (the scan is always read).
struct SceneParts {
  bool image = true;   ///< false: Scene::image stays empty (no PNG decode)
  bool labels = true;  ///< false: labels/<frame>.label is not read even when it exists
};

/// Parses calib.txt ("KEY: numbers" per line; P0..P3, Tr, any other keys are parsed and ignored).
/// Needs P2 and Tr (also accepts "Tr_velo_to_cam") with 12 numbers each. kNotFound when the file
/// is missing; kCorruptData naming the file and the missing key, or the line and the token that
/// is not a finite number, or a Tr whose rotation part is not a rotation.
Result<Calibration> LoadCalibration(const std::filesystem::path& calib_txt);

/// Parses poses.txt (or any file of 3x4 row-major matrices, one per line; blank lines skipped).
/// kCorruptData naming the file, the line and the token when a line does not hold 12 finite
/// numbers, or naming the line when its rotation part is not a rotation (|R R^T - I| >= 1e-2 or
/// det R <= 0).
Result<std::vector<Eigen::Matrix4d>> LoadPoses(const std::filesystem::path& poses_txt);

/// Parses times.txt: one finite number (seconds) per non-blank line. kCorruptData naming the file
/// and the line otherwise.
Result<std::vector<double>> LoadTimes(const std::filesystem::path& times_txt);

/// Reads a .bin scan. kCorruptData when the size is not a multiple of 16, the scan is empty, or
/// no point of it is finite. Non-finite points are dropped and counted in the returned Scene
/// fields (num_file_points, nonfinite_dropped, source_index).
Status LoadScan(const std::filesystem::path& bin, Scene* scene);

/// Reads a .label file of one uint32 per point of the file; kCorruptData if the count differs.
Result<std::vector<uint32_t>> LoadLabels(const std::filesystem::path& label_file,
                                         size_t expected_count);

/// Decodes a colour image into CV_8UC3 BGR. kNotFound when missing, kCorruptData naming the file
/// when it cannot be decoded.
Result<cv::Mat> LoadImage(const std::filesystem::path& image_file);

/// Loads frame `frame` ("000005") of the sequence folder `seq_dir` (…/sequences/00).
/// `frame_index` selects the poses.txt row. Labels are read when labels/<frame>.label exists.
/// Besides the errors of LoadImage, LoadScan and LoadLabels: kCorruptData naming the image when
/// the principal point of `calib`'s P2 falls outside it (an image of another camera or size).
Result<Scene> LoadScene(const std::filesystem::path& seq_dir, const std::string& frame,
                        size_t frame_index, const Calibration& calib,
                        const Eigen::Matrix4d& T_world_cam0);

/// As above, reading only `parts` (the scan is always read).
Result<Scene> LoadScene(const std::filesystem::path& seq_dir, const std::string& frame,
                        size_t frame_index, const Calibration& calib,
                        const Eigen::Matrix4d& T_world_cam0, const SceneParts& parts);

/// Points of a scan that the camera sees, in the scan's point order.
struct CameraView {
  std::vector<uint32_t> point;         ///< index into Scene::points
  std::vector<Eigen::Vector2f> pixel;  ///< (u, v) in pixels, 0 <= u < width, 0 <= v < height
  std::vector<float> depth_m;          ///< camera depth (> 0)
  std::vector<Eigen::Vector3f> xyz_cam0;  ///< the point in camera-0 coordinates (y down, z ahead)
  size_t size() const { return point.size(); }
};

/// Projects points with P2 * Tr; keeps those with depth > 0 that land inside width x height.
CameraView ProjectToCamera(const Calibration& calib, std::span<const LidarPoint> points, int width,
                           int height);

/// Transform taking camera-0 coordinates of frame i to those of frame j: inv(pose_j) * pose_i.
Eigen::Matrix4d RelativeTransform(const Eigen::Matrix4d& T_world_cam0_i,
                                  const Eigen::Matrix4d& T_world_cam0_j);

}  // namespace ul::io
