// engine/io/kitti.cc
// Data layer (SPEC section 1): KITTI odometry text files (calib, poses, times), scans, labels,
// images, and the P2 * Tr projection. Every fault names the file and, for text, the line.
#include "engine/io/kitti.h"

#include <Eigen/LU>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <string_view>

#include "engine/io/atomic_file.h"
#include "engine/io/input_file.h"
#include "engine/io/png_decode.h"

namespace ul::io {
namespace fs = std::filesystem;

namespace {

std::string Quoted(const fs::path& p) { return std::string("'") + p.string() + "'"; }

// Finite x, y and z, tested on the exponent bits so that a loop over points vectorises.
bool IsFinite(const LidarPoint& p) {
  constexpr uint32_t kExponent = 0x7f800000u;  // all ones: inf or NaN
  return ((std::bit_cast<uint32_t>(p.x) & kExponent) != kExponent) &
         ((std::bit_cast<uint32_t>(p.y) & kExponent) != kExponent) &
         ((std::bit_cast<uint32_t>(p.z) & kExponent) != kExponent);
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f'; }

// Splits `text` at '\n' and calls fn(line, 1-based line number) for each line that holds
// anything but whitespace; stops at the first error.
template <typename Fn>
Status ForEachLine(std::string_view text, Fn&& fn) {
  size_t line_no = 0;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    ++line_no;
    const std::string_view line = text.substr(start, end - start);
    start = end + 1;
    bool blank = true;
    for (char c : line) blank = blank && IsSpace(c);
    if (blank) continue;
    UL_RETURN_IF_ERROR(fn(line, line_no));
  }
  return Status::Ok();
}

// Parses whitespace-separated finite numbers. On a token that is not one, returns false and
// sets *bad_token. std::from_chars: locale-independent, and strict about trailing garbage.
bool ParseNumbers(std::string_view text, std::vector<double>* out, std::string* bad_token) {
  out->clear();
  size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && IsSpace(text[i])) ++i;
    if (i == text.size()) break;
    size_t j = i;
    while (j < text.size() && !IsSpace(text[j])) ++j;
    std::string_view token = text.substr(i, j - i);
    i = j;
    std::string_view digits = token;
    if (digits.size() > 1 && digits[0] == '+') digits.remove_prefix(1);  // from_chars rejects '+'
    double v = 0.0;
    const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
    if (ec != std::errc() || end != digits.data() + digits.size() || !std::isfinite(v)) {
      *bad_token = std::string(token);
      return false;
    }
    out->push_back(v);
  }
  return true;
}

Status MalformedLine(const std::string& what, const fs::path& file, size_t line_no,
                     const std::string& detail) {
  return Status(ErrorCode::kCorruptData, what + " " + Quoted(file) + " line " +
                                             std::to_string(line_no) + ": " + detail);
}

// Reads `file` (`what` names it in messages) as rows of exactly `count` finite numbers, blank
// lines skipped, and calls on_row(values, line_no) -> Status per row; the first bad line is the
// error.
template <typename OnRow>
Status ForEachNumberRow(const fs::path& file, const char* what, size_t count, const char* layout,
                        OnRow&& on_row) {
  auto text = ReadFile(file);
  if (!text.ok()) return Status(text.status().code(), what + (": " + text.status().message()));
  std::vector<double> values;
  std::string bad;
  return ForEachLine(*text, [&](std::string_view line, size_t line_no) -> Status {
    if (!ParseNumbers(line, &values, &bad)) {
      return MalformedLine(what, file, line_no, "'" + bad + "' is not a finite number");
    }
    if (values.size() != count) {
      return MalformedLine(what, file, line_no,
                           std::to_string(values.size()) + " numbers; expected " +
                               std::to_string(count) + " (" + layout + ")");
    }
    return on_row(values, line_no);
  });
}

// A rigid motion's rotation part: R R^T = I (to 1e-2, as printed calibrations and poses carry
// 6 to 9 digits) and det R > 0. Empty when it is one, else what is wrong with it.
std::string NotARotation(const Eigen::Matrix4d& T) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double orthogonality_error = (R * R.transpose() - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality_error < 1e-2 && R.determinant() > 0.0) return {};
  return "the rotation part is not a rotation (|R R^T - I| = " +
         std::to_string(orthogonality_error) + ", det = " + std::to_string(R.determinant()) + ")";
}

Eigen::Matrix4d To4x4(const std::vector<double>& row_major_3x4) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = row_major_3x4[r * 4 + c];
  return m;
}

// The principal point of P2 (the image of the optical axis: x0 = M m3 / |m3|^2 for P = [M | p4]
// with m3 the third row of M; Hartley & Zisserman 6.2.2) lies inside any image of that camera.
// An image of another camera or scale (a thumbnail, a crop) would otherwise be labelled from
// the few points that happen to project into it.
Status CheckImageFitsCalibration(const fs::path& image_path, const cv::Mat& image,
                                 const Calibration& calib) {
  const Eigen::Matrix3d M = calib.P2.leftCols<3>();
  const Eigen::Vector3d m3 = M.row(2).transpose();
  const Eigen::Vector3d x0 = M * m3 / m3.squaredNorm();
  const double u = x0.x() / x0.z(), v = x0.y() / x0.z();
  if (u >= 0.0 && v >= 0.0 && u < double(image.cols) && v < double(image.rows)) return Status::Ok();
  char where[96];
  std::snprintf(where, sizeof(where), "(%.1f, %.1f)", u, v);
  return Status(ErrorCode::kCorruptData,
                "image " + Quoted(image_path) + " is " + std::to_string(image.cols) + "x" +
                    std::to_string(image.rows) + " but the calibration's P2 puts the principal point at " +
                    where + ", outside it (an image of another camera or size?)");
}

}  // namespace

Result<Calibration> LoadCalibration(const fs::path& calib_txt) {
  auto text = ReadFile(calib_txt);
  if (!text.ok()) {
    return Status(text.status().code(), "calibration: " + text.status().message());
  }
  std::map<std::string, std::vector<double>, std::less<>> entries;
  std::vector<double> values;
  std::string bad;
  UL_RETURN_IF_ERROR(ForEachLine(*text, [&](std::string_view line, size_t line_no) -> Status {
    const auto colon = line.find(':');
    if (colon == std::string_view::npos) {
      return MalformedLine("calibration", calib_txt, line_no, "expected 'KEY: numbers'");
    }
    std::string_view key = line.substr(0, colon);
    while (!key.empty() && IsSpace(key.front())) key.remove_prefix(1);
    while (!key.empty() && IsSpace(key.back())) key.remove_suffix(1);
    if (!ParseNumbers(line.substr(colon + 1), &values, &bad)) {
      return MalformedLine("calibration", calib_txt, line_no,
                           std::string(key) + ": '" + bad + "' is not a finite number");
    }
    entries[std::string(key)] = values;
    return Status::Ok();
  }));

  const auto get12 = [&](std::initializer_list<const char*> keys,
                         const std::string& what) -> Result<std::vector<double>> {
    for (const char* key : keys) {
      const auto it = entries.find(std::string_view(key));
      if (it == entries.end()) continue;
      if (it->second.size() != 12) {
        return Status(ErrorCode::kCorruptData,
                      "calibration " + Quoted(calib_txt) + ": " + key + " has " +
                          std::to_string(it->second.size()) + " numbers; expected 12 (3x4)");
      }
      return it->second;
    }
    return Status(ErrorCode::kCorruptData, "calibration " + Quoted(calib_txt) + " has no " + what +
                                               " line");
  };
  Calibration calib;
  UL_ASSIGN_OR_RETURN(const std::vector<double> p2, get12({"P2"}, "P2"));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) calib.P2(r, c) = p2[r * 4 + c];
  UL_ASSIGN_OR_RETURN(const std::vector<double> tr,
                      get12({"Tr", "Tr_velo_to_cam"}, "Tr (or Tr_velo_to_cam)"));
  calib.T_cam0_lidar = To4x4(tr);
  // A Tr that is not a rigid motion (a transposed or mistyped matrix) would project every point
  // to nonsense; catch it here rather than as an empty camera view later.
  if (const std::string wrong = NotARotation(calib.T_cam0_lidar); !wrong.empty()) {
    return Status(ErrorCode::kCorruptData, "calibration " + Quoted(calib_txt) + ": Tr: " + wrong);
  }
  if (calib.P2.row(2).head<3>().norm() == 0.0) {
    return Status(ErrorCode::kCorruptData,
                  "calibration " + Quoted(calib_txt) + ": P2's third row is zero (no depth)");
  }
  return calib;
}

Result<std::vector<Eigen::Matrix4d>> LoadPoses(const fs::path& poses_txt) {
  std::vector<Eigen::Matrix4d> poses;
  UL_RETURN_IF_ERROR(ForEachNumberRow(
      poses_txt, "poses", 12, "3x4 row-major",
      [&](const std::vector<double>& row, size_t line_no) -> Status {
        poses.push_back(To4x4(row));
        // Temporal links move points by these poses (and invert them): a scaled, sheared or
        // zeroed row would link unrelated patches or none, silently.
        if (const std::string wrong = NotARotation(poses.back()); !wrong.empty()) {
          return MalformedLine("poses", poses_txt, line_no, wrong);
        }
        return Status::Ok();
      }));
  return poses;
}

Result<std::vector<double>> LoadTimes(const fs::path& times_txt) {
  std::vector<double> times;
  UL_RETURN_IF_ERROR(ForEachNumberRow(times_txt, "times", 1, "seconds",
                                      [&](const std::vector<double>& row, size_t) {
                                        times.push_back(row[0]);
                                        return Status::Ok();
                                      }));
  return times;
}

Status LoadScan(const fs::path& bin, Scene* scene) {
  auto file = InputFile::Open(bin);
  if (!file.ok()) return Status(file.status().code(), "scan: " + file.status().message());
  const size_t bytes = file->size();
  if (bytes % sizeof(LidarPoint) != 0) {
    return Status(ErrorCode::kCorruptData,
                  "scan " + Quoted(bin) + " has " + std::to_string(bytes) +
                      " bytes; expected a multiple of 16 (x, y, z, reflectance as float32)");
  }
  const size_t n = bytes / sizeof(LidarPoint);
  if (n == 0) return Status(ErrorCode::kCorruptData, "scan " + Quoted(bin) + " is empty (0 points)");
  if (n > UINT32_MAX) {
    return Status(ErrorCode::kCorruptData, "scan " + Quoted(bin) + " has " + std::to_string(n) +
                                               " points; at most 2^32 - 1 are supported");
  }
  // Straight into the point vector (LidarPoint is the file's record): no staging copy.
  scene->points.resize(n);
  if (Status read = file->ReadExactly(scene->points.data(), bytes); !read.ok()) {
    return Status(read.code(), "scan: " + read.message());
  }
  scene->num_file_points = n;
  // Real scans hold no NaN: one branch-free (vectorised) pass proves it, then the index is
  // the identity. Otherwise drop the non-finite points in place, keeping file order.
  size_t nonfinite = 0;
  for (const LidarPoint& p : scene->points) nonfinite += IsFinite(p) ? 0 : 1;
  scene->source_index.resize(n - nonfinite);
  if (nonfinite == 0) {
    uint32_t* index = scene->source_index.data();
    for (uint32_t i = 0; i < static_cast<uint32_t>(n); ++i) index[i] = i;
  } else {
    size_t kept = 0;
    for (size_t i = 0; i < n; ++i) {
      if (!IsFinite(scene->points[i])) continue;
      scene->points[kept] = scene->points[i];
      scene->source_index[kept++] = static_cast<uint32_t>(i);
    }
    scene->points.resize(kept);
  }
  scene->nonfinite_dropped = nonfinite;
  if (scene->points.empty()) {
    return Status(ErrorCode::kCorruptData, "scan " + Quoted(bin) + " has " + std::to_string(n) +
                                               " points and none is finite");
  }
  return Status::Ok();
}

Result<std::vector<uint32_t>> LoadLabels(const fs::path& label_file, size_t expected_count) {
  auto file = InputFile::Open(label_file);
  if (!file.ok()) return Status(file.status().code(), "labels: " + file.status().message());
  const size_t bytes = file->size();
  if (bytes % sizeof(uint32_t) != 0 || bytes / sizeof(uint32_t) != expected_count) {
    return Status(ErrorCode::kCorruptData,
                  "labels " + Quoted(label_file) + " hold " + std::to_string(bytes) +
                      " bytes; expected " + std::to_string(expected_count * sizeof(uint32_t)) +
                      " (" + std::to_string(expected_count) +
                      " uint32 labels, one per point of the scan)");
  }
  std::vector<uint32_t> labels(expected_count);
  if (Status read = file->ReadExactly(labels.data(), bytes); !read.ok()) {
    return Status(read.code(), "labels: " + read.message());
  }
  return labels;
}

Result<cv::Mat> LoadImage(const fs::path& image_file) {
  auto bytes = ReadFile(image_file);
  if (!bytes.ok()) return Status(bytes.status().code(), "image: " + bytes.status().message());
  const std::string what = "image " + Quoted(image_file) + " (" + std::to_string(bytes->size()) +
                           " bytes) cannot be decoded";
  // The common PNG forms take the fast strict decoder; other forms and formats go to OpenCV.
  cv::Mat image;
  if (Status png = DecodePng(*bytes, &image); png.ok()) {
    return image;
  } else if (png.code() != ErrorCode::kUnsupported) {
    return Status(png.code(), what + " as a PNG: " + png.message());
  }
  if (bytes->empty()) return Status(ErrorCode::kCorruptData, what + ": the file is empty");
  if (bytes->size() > size_t{INT32_MAX}) {
    return Status(ErrorCode::kCorruptData, what + ": OpenCV reads at most 2^31 - 1 bytes");
  }
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes->size()), CV_8UC1, bytes->data());
    image = cv::imdecode(buffer, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return Status(ErrorCode::kCorruptData, what + ": " + e.what());
  }
  if (image.empty()) return Status(ErrorCode::kCorruptData, what + " as an image");
  return image;
}

Result<Scene> LoadScene(const fs::path& seq_dir, const std::string& frame, size_t frame_index,
                        const Calibration& calib, const Eigen::Matrix4d& T_world_cam0) {
  return LoadScene(seq_dir, frame, frame_index, calib, T_world_cam0, SceneParts{});
}

Result<Scene> LoadScene(const fs::path& seq_dir, const std::string& frame, size_t frame_index,
                        const Calibration& calib, const Eigen::Matrix4d& T_world_cam0,
                        const SceneParts& parts) {
  Scene scene;
  scene.sequence = seq_dir.filename().string();
  scene.frame = frame;
  scene.frame_index = frame_index;
  scene.calib = calib;
  scene.T_world_cam0 = T_world_cam0;
  if (parts.image) {
    const fs::path image_path = seq_dir / "image_2" / (frame + ".png");
    UL_ASSIGN_OR_RETURN(scene.image, LoadImage(image_path));
    UL_RETURN_IF_ERROR(CheckImageFitsCalibration(image_path, scene.image, calib));
  }
  UL_RETURN_IF_ERROR(LoadScan(seq_dir / "velodyne" / (frame + ".bin"), &scene));
  const fs::path label_path = seq_dir / "labels" / (frame + ".label");
  std::error_code ec;
  if (parts.labels && fs::exists(label_path, ec)) {
    UL_ASSIGN_OR_RETURN(scene.labels, LoadLabels(label_path, scene.num_file_points));
    if (scene.nonfinite_dropped > 0) {
      // source_index[i] >= i, so the gather can run in place, front to back.
      for (size_t i = 0; i < scene.points.size(); ++i) {
        scene.labels[i] = scene.labels[scene.source_index[i]];
      }
      scene.labels.resize(scene.points.size());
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
