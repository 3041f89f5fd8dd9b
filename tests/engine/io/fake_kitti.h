// tests/engine/io/fake_kitti.h
// A tiny fabricated KITTI-layout dataset for bad-input tests: written into a MakeTempDir folder
// (never into ../shared/data), with a geometry simple enough that every count is known exactly.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "engine/io/kitti.h"

namespace ul::testing {

/// True when `haystack` holds `needle`: error messages must name the file and the fault.
inline bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}
#define EXPECT_MESSAGE_HAS(status, text)                                    \
  EXPECT_TRUE(::ul::testing::Contains((status).message(), (text)))        \
      << (status).message()

/// Image of the fake camera: f = 32 px, principal point at the centre, so +-45 degrees across.
inline constexpr int kFakeWidth = 64;
inline constexpr int kFakeHeight = 48;

/// Per fake scan (100 points): 12 road points (raw 40) ahead on the ground, in view and below the
/// horizon; 8 wall points (raw 50, with an instance id in the high bits) ahead and above the
/// horizon; 70 vegetation points (raw 70) and 10 unlabelled points (raw 0) behind the sensor.
inline constexpr size_t kFakePoints = 100;
inline constexpr size_t kFakeRoadInView = 12;
inline constexpr size_t kFakeWallInView = 8;
inline constexpr size_t kFakeInView = kFakeRoadInView + kFakeWallInView;

/// "000042": the KITTI spelling of frame number i.
inline std::string FrameId(size_t i) {
  char id[32];
  std::snprintf(id, sizeof(id), "%06zu", i);
  return id;
}

struct FakeScan {
  std::vector<io::LidarPoint> points;
  std::vector<uint32_t> labels;
};

inline FakeScan MakeFakeScan() {
  FakeScan s;
  for (size_t i = 0; i < kFakeRoadInView; ++i) {  // x ahead 4..15 m, on the ground 1.7 m down
    s.points.push_back({4.0f + float(i), 0.5f - 0.1f * float(i % 3), -1.7f, 0.3f});
    s.labels.push_back(40);
  }
  for (size_t i = 0; i < kFakeWallInView; ++i) {  // a wall 10 m ahead, 0.5..2.25 m up
    s.points.push_back({10.0f, -1.0f + 0.25f * float(i), 0.5f + 0.25f * float(i), 0.6f});
    s.labels.push_back((uint32_t(i + 1) << 16) | 50u);
  }
  for (size_t i = 0; i < 80; ++i) {  // behind the sensor: never in view
    s.points.push_back({-3.0f - 0.1f * float(i), 0.2f * float(i % 7), 0.1f * float(i % 5), 0.1f});
    s.labels.push_back(i < 70 ? 70u : 0u);
  }
  return s;
}

inline void WriteBytes(const std::filesystem::path& path, const void* data, size_t size) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  ASSERT_TRUE(out.good()) << path;
}

inline void WriteText(const std::filesystem::path& path, const std::string& text) {
  WriteBytes(path, text.data(), text.size());
}

inline void WriteScan(const std::filesystem::path& path, const std::vector<io::LidarPoint>& pts) {
  WriteBytes(path, pts.data(), pts.size() * sizeof(io::LidarPoint));
}

inline void WriteLabelsRaw(const std::filesystem::path& path, const std::vector<uint32_t>& labels) {
  WriteBytes(path, labels.data(), labels.size() * sizeof(uint32_t));
}

inline void WritePng(const std::filesystem::path& path, int width = kFakeWidth,
                     int height = kFakeHeight) {
  std::filesystem::create_directories(path.parent_path());
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(40, 120, 200));
  ASSERT_TRUE(cv::imwrite(path.string(), image)) << path;
}

/// calib.txt of the fake rig: P2 a pinhole with f = 32 px; Tr takes lidar (x ahead, y left,
/// z up) to camera (x right, y down, z ahead).
inline std::string FakeCalibText(bool with_p2 = true, bool with_tr = true,
                                 const std::string& tr_key = "Tr") {
  std::string text = "P0: 32 0 32 0 0 32 24 0 0 0 1 0\n";
  if (with_p2) text += "P2: 32 0 32 0 0 32 24 0 0 0 1 0\n";
  if (with_tr) text += tr_key + ": 0 -1 0 0 0 0 -1 0 1 0 0 0\n";
  return text;
}

/// One 3x4 pose line per frame: a translation of i metres ahead (z of camera 0).
inline std::string FakePosesText(size_t rows) {
  std::string text;
  for (size_t i = 0; i < rows; ++i) {
    text += "1 0 0 0 0 1 0 0 0 0 1 " + std::to_string(i) + "\n";
  }
  return text;
}

/// Writes <root>/sequences/<seq>/ with `frames` frames (000000...), each a copy of MakeFakeScan()
/// with its labels and a 64x48 PNG, plus calib.txt, poses.txt and times.txt. Returns the sequence
/// folder.
inline std::filesystem::path WriteFakeSequence(const std::filesystem::path& root,
                                               const std::string& seq, size_t frames) {
  const auto dir = root / "sequences" / seq;
  const FakeScan scan = MakeFakeScan();
  std::string times;
  for (size_t i = 0; i < frames; ++i) {
    const std::string id = FrameId(i);
    WriteScan(dir / "velodyne" / (id + ".bin"), scan.points);
    WriteLabelsRaw(dir / "labels" / (id + ".label"), scan.labels);
    WritePng(dir / "image_2" / (id + ".png"));
    times += std::to_string(0.1 * double(i)) + "\n";
  }
  WriteText(dir / "calib.txt", FakeCalibText());
  WriteText(dir / "poses.txt", FakePosesText(frames));
  WriteText(dir / "times.txt", times);
  return dir;
}

}  // namespace ul::testing
