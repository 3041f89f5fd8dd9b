#include "engine/io/kitti.h"

#include <Eigen/LU>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "engine/io/atomic_file.h"

namespace ul::io {
namespace fs = std::filesystem;

namespace {

// Parses exactly `count` numbers from `text`; false on anything else.
bool ParseNumbers(const std::string& text, size_t count, std::vector<double>* out) {
  std::istringstream in(text);
  out->clear();
  double v;
  while (in >> v) out->push_back(v);
  if (!in.eof()) return false;  // a token that is not a number
  return out->size() == count;
}

Eigen::Matrix4d To4x4(const std::vector<double>& row_major_3x4) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = row_major_3x4[r * 4 + c];
  return m;
}

}  // namespace

Result<Calibration> LoadCalibration(const fs::path& calib_txt) {
  std::ifstream in(calib_txt);
  if (!in) {
    return Status(ErrorCode::kNotFound, "calibration '" + calib_txt.string() + "' cannot be opened");
  }
  std::map<std::string, std::vector<double>> entries;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos) {
      return Status(ErrorCode::kCorruptData, "calibration '" + calib_txt.string() + "' line " +
                                                 std::to_string(line_no) + ": expected 'KEY: 12 numbers'");
    }
    std::string key = line.substr(0, colon);
    key.erase(key.find_last_not_of(" \t") + 1);
    std::vector<double> values;
    if (!ParseNumbers(line.substr(colon + 1), 12, &values)) {
      return Status(ErrorCode::kCorruptData, "calibration '" + calib_txt.string() + "' line " +
                                                 std::to_string(line_no) + " (" + key +
                                                 "): expected 12 numbers");
    }
    entries[key] = std::move(values);
  }
  Calibration calib;
  auto p2 = entries.find("P2");
  if (p2 == entries.end()) {
    return Status(ErrorCode::kCorruptData, "calibration '" + calib_txt.string() + "' has no P2 line");
  }
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) calib.P2(r, c) = p2->second[r * 4 + c];
  auto tr = entries.find("Tr");
  if (tr == entries.end()) tr = entries.find("Tr_velo_to_cam");
  if (tr == entries.end()) {
    return Status(ErrorCode::kCorruptData, "calibration '" + calib_txt.string() +
                                               "' has no Tr (or Tr_velo_to_cam) line");
  }
  calib.T_cam0_lidar = To4x4(tr->second);
  return calib;
}

Result<std::vector<Eigen::Matrix4d>> LoadPoses(const fs::path& poses_txt) {
  std::ifstream in(poses_txt);
  if (!in) return Status(ErrorCode::kNotFound, "poses '" + poses_txt.string() + "' cannot be opened");
  std::vector<Eigen::Matrix4d> poses;
  std::string line;
  std::vector<double> values;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    if (!ParseNumbers(line, 12, &values)) {
      return Status(ErrorCode::kCorruptData, "poses '" + poses_txt.string() + "' line " +
                                                 std::to_string(poses.size() + 1) +
                                                 ": expected 12 numbers (3x4 row-major)");
    }
    poses.push_back(To4x4(values));
  }
  return poses;
}

Status LoadScan(const fs::path& bin, Scene* scene) {
  UL_ASSIGN_OR_RETURN(const std::string bytes, ReadFile(bin));
  if (bytes.size() % sizeof(LidarPoint) != 0) {
    return Status(ErrorCode::kCorruptData,
                  "scan '" + bin.string() + "' has " + std::to_string(bytes.size()) +
                      " bytes; expected a multiple of 16 (x, y, z, reflectance as float32)");
  }
  const size_t n = bytes.size() / sizeof(LidarPoint);
  if (n == 0) return Status(ErrorCode::kCorruptData, "scan '" + bin.string() + "' is empty");
  scene->num_file_points = n;
  scene->points.clear();
  scene->source_index.clear();
  scene->points.reserve(n);
  scene->source_index.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    LidarPoint p;
    std::memcpy(&p, bytes.data() + i * sizeof(LidarPoint), sizeof(LidarPoint));
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    scene->points.push_back(p);
    scene->source_index.push_back(static_cast<uint32_t>(i));
  }
  scene->nonfinite_dropped = n - scene->points.size();
  return Status::Ok();
}

Result<std::vector<uint32_t>> LoadLabels(const fs::path& label_file, size_t expected_count) {
  UL_ASSIGN_OR_RETURN(const std::string bytes, ReadFile(label_file));
  if (bytes.size() % sizeof(uint32_t) != 0 || bytes.size() / sizeof(uint32_t) != expected_count) {
    return Status(ErrorCode::kCorruptData,
                  "labels '" + label_file.string() + "' hold " + std::to_string(bytes.size()) +
                      " bytes; expected " + std::to_string(expected_count) +
                      " uint32 labels (one per point of the scan)");
  }
  std::vector<uint32_t> labels(expected_count);
  std::memcpy(labels.data(), bytes.data(), bytes.size());
  return labels;
}

Result<Scene> LoadScene(const fs::path& seq_dir, const std::string& frame, size_t frame_index,
                        const Calibration& calib, const Eigen::Matrix4d& T_world_cam0) {
  Scene scene;
  scene.sequence = seq_dir.filename().string();
  scene.frame = frame;
  scene.frame_index = frame_index;
  scene.calib = calib;
  scene.T_world_cam0 = T_world_cam0;
  const fs::path image_path = seq_dir / "image_2" / (frame + ".png");
  std::error_code ec;
  if (!fs::exists(image_path, ec)) {
    return Status(ErrorCode::kNotFound, "image '" + image_path.string() + "' does not exist");
  }
  try {
    scene.image = cv::imread(image_path.string(), cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return Status(ErrorCode::kCorruptData, "image '" + image_path.string() + "': " + e.what());
  }
  if (scene.image.empty()) {
    return Status(ErrorCode::kCorruptData,
                  "image '" + image_path.string() + "' cannot be decoded as PNG");
  }
  UL_RETURN_IF_ERROR(LoadScan(seq_dir / "velodyne" / (frame + ".bin"), &scene));
  const fs::path label_path = seq_dir / "labels" / (frame + ".label");
  if (fs::exists(label_path, ec)) {
    UL_ASSIGN_OR_RETURN(std::vector<uint32_t> file_labels,
                        LoadLabels(label_path, scene.num_file_points));
    scene.labels.resize(scene.points.size());
    for (size_t i = 0; i < scene.points.size(); ++i) {
      scene.labels[i] = file_labels[scene.source_index[i]];
    }
  }
  return scene;
}

CameraView ProjectToCamera(const Calibration& calib, std::span<const LidarPoint> points, int width,
                           int height) {
  CameraView view;
  const Eigen::Matrix4f T = calib.T_cam0_lidar.cast<float>();
  const Eigen::Matrix<float, 3, 4> P = calib.P2.cast<float>();
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector4f X(points[i].x, points[i].y, points[i].z, 1.0f);
    const Eigen::Vector4f cam = T * X;
    const Eigen::Vector3f uvw = P * cam;
    if (!(uvw.z() > 0.0f) || !(cam.z() > 0.0f)) continue;
    const float u = uvw.x() / uvw.z();
    const float v = uvw.y() / uvw.z();
    if (!(u >= 0.0f && v >= 0.0f && u < static_cast<float>(width) && v < static_cast<float>(height)))
      continue;
    view.point.push_back(static_cast<uint32_t>(i));
    view.pixel.emplace_back(u, v);
    view.depth_m.push_back(cam.z());
    view.xyz_cam0.emplace_back(cam.x(), cam.y(), cam.z());
  }
  return view;
}

Eigen::Matrix4d RelativeTransform(const Eigen::Matrix4d& T_world_cam0_i,
                                  const Eigen::Matrix4d& T_world_cam0_j) {
  return T_world_cam0_j.inverse() * T_world_cam0_i;
}

}  // namespace ul::io
